"""The broadcast matchplay renderer: truth matches pixels, lines land where projected."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from courtnav.geometry import COURT_LINES, LINE_WIDTHS, broadcast_camera, look_at
from courtnav.synth.render import (
    BALL_RADIUS,
    FrameState,
    MatchplayRenderer,
    RenderOutput,
    _Projection,
    player_body_points,
)
from courtnav.synth.styles import STYLES, Style, get_style

W, H = 960, 540  # small enough to keep the reference views quick


def clean(name: str = "olympic_blue", **changes) -> Style:
    """A style with no noise, no lighting drift and no optical blur: pixels are exact."""
    base = dict(noise_sigma=0.0, lighting_range=(1.0, 1.0), blur_sigma=0.0)
    base.update(changes)
    return dataclasses.replace(get_style(name), **base)


AWAY = np.array(
    [[0.0, -80.0, math.pi / 2, 0, 0], [0.0, -80.0, -math.pi / 2, 0, 0]]
)  # behind the camera
PLAYERS = np.array([[1.0, -12.5, math.pi / 2, 0, 0], [-1.5, 12.8, -math.pi / 2, 0, 0]])


def state(ball=(np.nan,) * 3, vel=(0.0, 0.0, 0.0), players=PLAYERS, swing=(0.0, 0.0), t=0.0):
    ball = np.asarray(ball, float)
    vel = np.full(3, np.nan) if np.isnan(ball).any() else np.asarray(vel, float)
    return FrameState(
        t=t,
        ball_position=ball,
        ball_velocity=vel,
        players=np.asarray(players, float),
        swing=np.asarray(swing, float),
        handedness=np.array([1.0, -1.0]),
        score_text="6-4 2-1 30-15",
        server=0,
    )


@pytest.fixture(scope="module")
def renderer() -> MatchplayRenderer:
    # No shadows either: the ball's shadow would count as "towards the ball colour" on a line.
    return MatchplayRenderer(clean(shadow_strength=0.0), W, H, seed=5)


@pytest.fixture(scope="module")
def camera():
    return broadcast_camera(W, H, k1=-0.025)


# --- styles ----------------------------------------------------------------------------------


def test_required_styles_exist_and_lookup_fails_clearly():
    for name in ("olympic_blue", "green_hard", "clay", "indoor_grey"):
        assert get_style(name).name == name
    with pytest.raises(ValueError, match="olympic_blue"):
        get_style("grass")


@pytest.mark.parametrize(
    "change",
    [
        {"court": (0, 0, 256)},
        {"line": (1, 2)},
        {"noise_sigma": -1.0},
        {"lighting_range": (1.1, 0.9)},
        {"light_direction": (0.0, 0.0, -1.0)},
        {"crowd_palette": ((1, 2, 3),)},
        {"scoreboard_corner": "middle"},
        {"net_mesh_alpha": math.nan},
    ],
)
def test_style_rejects_bad_values(change):
    with pytest.raises(ValueError):
        dataclasses.replace(STYLES["clay"], **change)


# --- input checks ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "size", [(639, 360), (640, 359), (1921, 1080), (1920, 1081), (0, 0), (1280.0, 720)]
)
def test_bad_sizes_raise(size):
    with pytest.raises(ValueError, match="width|height"):
        MatchplayRenderer("clay", size[0], size[1], seed=0)


def test_camera_of_another_size_raises(renderer):
    with pytest.raises(ValueError, match="960x540"):
        renderer.render(broadcast_camera(1280, 720), state())


@pytest.mark.parametrize(
    "kwargs",
    [
        {"players": np.zeros((2, 4))},
        {"players": np.full((2, 5), np.nan)},
        {"swing": (0.0, 1.5)},
        {"ball": (1.0, np.nan, 1.0)},
    ],
)
def test_bad_frame_state_raises(kwargs):
    with pytest.raises(ValueError):
        state(**kwargs)


def test_bad_exposure_raises(renderer, camera):
    with pytest.raises(ValueError, match="exposure"):
        renderer.render(camera, state(), exposure=-0.01)


@pytest.mark.parametrize("size", [(640, 360), (1000, 563), (1920, 1080)])
def test_any_allowed_size_renders(size):
    w, h = size
    r = MatchplayRenderer("green_hard", w, h, seed=1)
    out = r.render(broadcast_camera(w, h, k1=-0.02), state(ball=(0.5, -3.0, 1.0), vel=(0, -20, 2)))
    assert isinstance(out, RenderOutput)
    assert out.image.shape == (h, w, 3) and out.image.dtype == np.uint8
    assert out.player_pixels.shape == (2, 2) and np.isfinite(out.player_pixels).all()
    assert out.ball_visible


@pytest.mark.parametrize("k1", [0.0, -0.006, -0.037, 0.02])
@pytest.mark.parametrize("size", [(640, 360), (1920, 1080)])
def test_drawing_projection_is_the_cameras(k1, size):
    """Objects are drawn with a faster projection; it must give camera.project's pixels."""
    cam = broadcast_camera(*size, k1=k1, hfov_deg=48.0)
    X = np.random.default_rng(0).uniform([-30, -30, 0], [30, 30, 20], (5000, 3))
    X[::9] = [0.0, -80.0, 1.0]  # behind the camera
    expected = cam.project(X, behind="nan")
    got = _Projection(cam).project(X)
    assert np.array_equal(np.isnan(expected), np.isnan(got))
    assert np.nanmax(np.abs(got - expected)) < 1e-6


# --- the ball lands at ball_pixel ------------------------------------------------------------


def ball_weights(with_ball: np.ndarray, without: np.ndarray, colour) -> np.ndarray:
    """Per-pixel weight of the ball: how far each pixel moved towards the ball's colour."""
    diff = with_ball.astype(float) - without.astype(float)
    towards = np.asarray(colour, float) - without.astype(float)
    norm = np.linalg.norm(towards, axis=2) + 1e-9
    return np.clip((diff * towards).sum(axis=2) / norm, 0, None)


@pytest.mark.parametrize("k1", [0.0, -0.035])
@pytest.mark.parametrize(
    "ball",
    [(1.2, -8.0, 1.0), (-3.5, 9.0, 2.5), (4.0, -13.0, 0.6), (0.3, 2.0, 4.0), (-5.0, -2.0, 0.3)],
)
def test_static_ball_centroid_is_ball_pixel(renderer, ball, k1):
    cam = broadcast_camera(W, H, k1=k1)
    # Players out of view so that nothing but the ball differs.
    with_ball = renderer.render(cam, state(ball=ball, players=AWAY), exposure=0.0)
    without = renderer.render(cam, state(players=AWAY), exposure=0.0)
    weight = ball_weights(with_ball.image, without.image, renderer.style.ball)
    assert weight.sum() > 0
    vs, us = np.mgrid[0:H, 0:W]
    centroid = np.array([(weight * us).sum(), (weight * vs).sum()]) / weight.sum()
    assert np.linalg.norm(centroid - with_ball.ball_pixel) < 1.5
    assert np.allclose(with_ball.ball_pixel, cam.project(np.asarray(ball, float)))
    assert with_ball.ball_visible and with_ball.ball_occluder == ""
    assert with_ball.ball_radius_px == pytest.approx(
        BALL_RADIUS * cam.K[0, 0] / cam.depth(np.asarray(ball))
    )


def test_motion_blur_streaks_along_the_image_velocity(renderer, camera):
    ball, vel = np.array([0.0, -5.0, 1.5]), np.array([8.0, -20.0, 0.0])
    blurred = renderer.render(camera, state(ball=ball, vel=vel, players=AWAY), exposure=1 / 25)
    without = renderer.render(camera, state(players=AWAY), exposure=1 / 25)
    weight = ball_weights(blurred.image, without.image, renderer.style.ball)
    vs, us = np.mgrid[0:H, 0:W]
    m = weight.sum()
    c = np.array([(weight * us).sum(), (weight * vs).sum()]) / m
    d = np.stack([us - c[0], vs - c[1]], axis=-1)
    cov = np.einsum("hwi,hwj,hw->ij", d, d, weight) / m
    evals, evecs = np.linalg.eigh(cov)
    axis = evecs[:, -1]
    step = camera.project(ball + vel * 0.005) - camera.project(ball - vel * 0.005)
    # Elongated along the projected velocity, centred on the frame-time position.
    assert evals[-1] > 10 * evals[0]
    assert abs(axis @ step) / np.linalg.norm(step) > 0.98
    assert np.linalg.norm(c - blurred.ball_pixel) < 1.5


# --- lines land where the camera projects them -----------------------------------------------


def line_samples(cam, offset=0.0):
    """Ground points along every line's centre (shifted sideways by ``offset`` m), their
    projected pixels and the lines' projected thickness there."""
    pts, widths = [], []
    for name, seg in COURT_LINES.items():
        a, b = np.asarray(seg, float)
        d = (b - a) / np.linalg.norm(b - a)
        n = np.array([-d[1], d[0]])
        s = np.linspace(0.1, 0.9, 12)[:, None]
        p = a + s * (b - a) + offset * n
        pts.append(p)
        half = LINE_WIDTHS[name] / 2
        ends = [cam.project(np.column_stack([p + k * half * n, np.zeros(len(p))])) for k in (-1, 1)]
        widths.append(np.linalg.norm(ends[1] - ends[0], axis=1))
    xy = np.concatenate(pts)
    uv = cam.project(np.column_stack([xy, np.zeros(len(xy))]))
    return xy, uv, np.concatenate(widths)


def sample(img, uv):
    """Bilinear pixel values (N, 3) at ``uv`` (N, 2)."""
    u0, v0 = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
    fu, fv = (uv[:, 0] - u0)[:, None], (uv[:, 1] - v0)[:, None]
    f = img.astype(float)
    return (
        f[v0, u0] * (1 - fu) * (1 - fv)
        + f[v0, u0 + 1] * fu * (1 - fv)
        + f[v0 + 1, u0] * (1 - fu) * fv
        + f[v0 + 1, u0 + 1] * fu * fv
    )


def behind_net(cam, xy):
    """Ground points (N, 2) whose view from ``cam`` passes through the net (or its posts)."""
    c = cam.centre
    s = c[1] / (c[1] - xy[:, 1])
    cross = c + s[:, None] * (np.column_stack([xy, np.zeros(len(xy))]) - c)
    return (c[1] * xy[:, 1] < 0) & (np.abs(cross[:, 0]) < 6.6) & (cross[:, 2] < 1.15)


def usable(xy, uv, renderer, cam):
    """Samples inside the image, clear of the net's footprint and of the overlays."""
    ok = (uv[:, 0] > 1) & (uv[:, 0] < W - 2) & (uv[:, 1] > 1) & (uv[:, 1] < H - 2)
    ok &= ~behind_net(cam, xy) & (np.abs(xy[:, 1]) > 0.3)
    x0, y0, x1, y1 = renderer._overlay.box(renderer.names, "6-4 2-1 30-15", 0)
    ok &= ~((uv[:, 0] >= x0 - 3) & (uv[:, 0] < x1 + 3) & (uv[:, 1] >= y0 - 3) & (uv[:, 1] < y1 + 3))
    return ok


@pytest.mark.parametrize(
    "cam",
    [
        broadcast_camera(W, H, k1=-0.03),
        broadcast_camera(W, H, distance=30.0, height_m=12.0, hfov_deg=30.0, k1=-0.01),
        # Panned and zoomed about the default centre: the same reference view, remapped.
        look_at(broadcast_camera(W, H).centre, (2.5, 0.0, 0.0), 34.0, W, H, k1=-0.02),
    ],
    ids=["default", "far_high", "panned"],
)
def test_court_lines_land_where_projected(renderer, cam):
    out = renderer.render(cam, state(players=AWAY))
    st = renderer.style
    line, ground = np.array(st.line, float), np.array(st.court, float)

    def towards_line(px):
        return ((px - ground) @ (line - ground)) / np.sum((line - ground) ** 2)

    xy, uv, width = line_samples(cam)
    ok = usable(xy, uv, renderer, cam)
    assert ok.sum() > 80
    t = towards_line(sample(out.image, uv[ok]))
    # After the resampling blur a line w px wide still lifts its centre by at least 0.3 w.
    assert (t > np.minimum(0.7, 0.3 * width[ok])).all(), np.sort(t)[:5]
    # Half a metre to the side there is no line (the court or the run-off).
    xy2, uv2, _ = line_samples(cam, offset=0.5)
    inside = (np.abs(xy2[:, 0]) < 5.3) & (np.abs(xy2[:, 1]) < 11.7)
    ok2 = usable(xy2, uv2, renderer, cam) & inside
    ok2 &= ~np.isclose(np.abs(xy2[:, 0]), 4.115, atol=0.06) & ~np.isclose(
        np.abs(xy2[:, 1]), 6.4, atol=0.06
    )
    ok2 &= ~np.isclose(np.abs(xy2[:, 0]), 0.0, atol=0.06)
    assert ok2.sum() > 40
    assert (towards_line(sample(out.image, uv2[ok2])) < 0.25).all()


def test_a_camera_at_another_centre_sees_the_court_where_it_projects(renderer):
    cam = look_at((6.0, -30.0, 7.0), (0.0, 0.0, 0.0), 45.0, W, H, k1=-0.015)
    out = renderer.render(cam, state(players=AWAY))
    line, ground = np.array(renderer.style.line, float), np.array(renderer.style.court, float)
    xy, uv, width = line_samples(cam)
    ok = usable(xy, uv, renderer, cam) & (width > 1.5)
    assert ok.sum() > 40
    t = ((sample(out.image, uv[ok]) - ground) @ (line - ground)) / np.sum((line - ground) ** 2)
    assert np.median(t) > 0.7 and (t > 0.4).all()


# --- occlusion truth -------------------------------------------------------------------------


def point_on_ray(cam, through, factor):
    """The point on the camera's ray through ``through`` at ``factor`` times its distance."""
    c = cam.centre
    return c + factor * (np.asarray(through, float) - c)


def test_ball_behind_a_players_torso_is_hidden(renderer, camera):
    players = np.array([[0.5, -11.0, math.pi / 2, 0, 0], AWAY[1]])
    body = player_body_points(players[0], 0.0, 1.0)
    chest = 0.5 * (body["hip"] + body["shoulder"])
    behind = renderer.render(
        camera, state(ball=point_on_ray(camera, chest, 1.08), players=players), exposure=0
    )
    assert not behind.ball_visible and behind.ball_occluder == "player"
    in_front = renderer.render(
        camera, state(ball=point_on_ray(camera, chest, 0.93), players=players), exposure=0
    )
    assert in_front.ball_visible
    # The pixel truth stays the projection even when hidden.
    assert np.allclose(behind.ball_pixel, camera.project(point_on_ray(camera, chest, 1.08)))


@pytest.mark.parametrize(
    "crossing, factor, visible, occluder",
    [
        ((0.4, 0.0, 0.80), 1.25, False, "net"),  # beyond the net, seen through the mesh
        ((-3.0, 0.0, 0.90), 1.25, False, "net"),  # behind the band near its top
        ((0.4, 0.0, 1.30), 1.25, True, ""),  # over the net
        ((0.4, 0.0, 0.80), 0.85, True, ""),  # this side of the net, in front of the mesh
        ((7.5, 0.0, 0.50), 1.25, True, ""),  # beside the post
    ],
)
def test_net_occlusion_rule(renderer, camera, crossing, factor, visible, occluder):
    ball = point_on_ray(camera, crossing, factor)
    out = renderer.render(camera, state(ball=ball, players=AWAY), exposure=0)
    assert out.ball_visible is visible
    assert out.ball_occluder == occluder


def test_ball_outside_the_image_or_missing_is_not_visible(renderer, camera):
    far_left = renderer.render(camera, state(ball=(-30.0, 5.0, 1.0)))
    assert not far_left.ball_visible and far_left.ball_occluder == "outside"
    assert far_left.ball_pixel[0] < 0
    none = renderer.render(camera, state())
    assert not none.ball_visible and np.isnan(none.ball_pixel).all()


def test_ball_under_the_scoreboard_is_not_visible(renderer, camera):
    x0, y0, x1, y1 = renderer._overlay.box(renderer.names, "6-4 2-1 30-15", 0)
    ground = camera.ground_point(np.array([(x0 + x1) / 2, (y0 + y1) / 2]))
    out = renderer.render(camera, state(ball=(ground[0], ground[1], 0.0335), players=AWAY))
    assert out.ball_occluder == "overlay" and not out.ball_visible


# --- players ---------------------------------------------------------------------------------


def test_player_pixels_are_the_projected_foot_points(renderer, camera):
    out = renderer.render(camera, state())
    expected = camera.project(np.column_stack([PLAYERS[:, :2], np.zeros(2)]))
    assert np.allclose(out.player_pixels, expected)


def test_players_are_drawn_at_their_perspective_height():
    r = MatchplayRenderer(clean(shadow_strength=0.0), W, H, seed=2)
    cam = broadcast_camera(W, H)
    players = np.array([[0.0, -12.0, math.pi / 2, 0, 0], AWAY[1]])
    # At contact the racket is at waist height, so the head is the top of the figure.
    shown = r.render(cam, state(players=players, swing=(0.5, 0.0))).image.astype(int)
    empty = r.render(cam, state(players=AWAY)).image.astype(int)
    changed = np.abs(shown - empty).sum(axis=2) > 30
    rows = np.flatnonzero(changed.any(axis=1))
    body = player_body_points(players[0], 0.5, 1.0)
    assert body["racket_head"][2] < body["shoulder"][2]
    head_top = body["head_top"]
    assert 1.2 <= head_top[2] <= 1.35  # a seated player's head
    top_v = cam.project(head_top)[1]
    assert abs(rows.min() - top_v) < 2.5
    foot_v = cam.project(body["foot"])[1]
    assert abs(rows.max() - foot_v) < 3.0  # the wheels touch the ground at the foot point


@pytest.mark.parametrize("hand", [1.0, -1.0])
def test_racket_is_on_the_handedness_side_at_contact(hand):
    st = np.array([0.0, -12.0, math.pi / 2, 0.0, 0.0])
    contact = player_body_points(st, 0.5, hand)
    side = (contact["racket_head"] - contact["foot"]) @ contact["r"]
    assert hand * side > 0.5
    rest = player_body_points(st, 0.0, hand)
    back = player_body_points(st, 0.3, hand)
    # The swing moves the racket: back in the backswing, forward at contact.
    assert (back["racket_head"] - back["foot"]) @ back["f"] < (
        contact["racket_head"] - contact["foot"]
    ) @ contact["f"]
    assert np.linalg.norm(rest["racket_head"] - contact["racket_head"]) > 0.4


# --- determinism -----------------------------------------------------------------------------


def test_same_seed_same_frames_in_any_order():
    w, h = 640, 360
    camera = broadcast_camera(w, h, k1=-0.02)
    a = MatchplayRenderer("clay", w, h, seed=11)
    b = MatchplayRenderer("clay", w, h, seed=11)
    s1 = state(ball=(1.0, -4.0, 1.0), vel=(1, -20, 2), t=1.0)
    s2 = state(ball=(0.0, 4.0, 2.0), vel=(1, 20, -2), t=1.04, swing=(0.4, 0.1))
    a1, a2 = a.render(camera, s1).image, a.render(camera, s2).image
    b2, b1 = b.render(camera, s2).image, b.render(camera, s1).image
    assert np.array_equal(a1, b1) and np.array_equal(a2, b2)
    other = MatchplayRenderer("clay", w, h, seed=12).render(camera, s1).image
    assert not np.array_equal(a1, other)


def test_a_frame_does_not_depend_on_the_cameras_drawn_before():
    w, h = 640, 360
    centre = broadcast_camera(w, h).centre
    pans = [look_at(centre, (x, -4.0, 0.0), 40.0, w, h, k1=-0.02) for x in (-3.0, 0.3, 3.5)]
    s = state(ball=(1.0, -4.0, 1.0), vel=(1, -20, 2))
    fresh = MatchplayRenderer("olympic_blue", w, h, seed=4).render(pans[1], s).image
    busy = MatchplayRenderer("olympic_blue", w, h, seed=4)
    busy.render(pans[0], s)
    busy.render(pans[2], s)
    assert np.array_equal(busy.render(pans[1], s).image, fresh)


def test_noise_and_lighting_change_between_frames(camera):
    r = MatchplayRenderer(
        dataclasses.replace(get_style("indoor_grey"), lighting_period_s=2.0), W, H, seed=3
    )
    f0 = r.render(camera, state(t=0.0)).image.astype(float)
    f1 = r.render(camera, state(t=0.5)).image.astype(float)
    assert np.abs(f0 - f1).mean() > 1.0
    assert abs(f0.mean() - f1.mean()) > 0.5  # the brightness drifts, not only the noise
