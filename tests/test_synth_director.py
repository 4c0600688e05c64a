"""The broadcast director: shot schedule and camera paths."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.geometry import look_at, to_canonical
from courtnav.geometry.court import DOUBLES_HALF_WIDTH, HALF_LENGTH
from courtnav.synth.director import (
    SCENES,
    DirectorConfig,
    Shot,
    fit_two_rows,
    frame_rows,
    keep_near_player_in,
    place_main_camera,
    plan_broadcast,
)
from courtnav.synth.rally import generate_match
from courtnav.synth.render import MatchplayRenderer
from courtnav.synth.styles import STYLES
from courtnav.synth.writer import state_at


@pytest.fixture(scope="module")
def script():
    return generate_match(150.0, 25.0, seed=3)


@pytest.fixture(scope="module")
def plan(script):
    return plan_broadcast(script, 640, 360, seed=5)


def test_every_frame_has_one_shot(plan, script):
    assert plan.n_frames == len(script.t)
    assert plan.shots[0].start == 0 and plan.shots[-1].end == plan.n_frames
    for a, b in zip(plan.shots, plan.shots[1:], strict=False):
        assert a.end == b.start
    assert set(np.unique(plan.scene)) <= set(SCENES)


def test_points_are_on_the_main_camera(plan, script):
    for row in script.points.itertuples():
        frames = np.arange(round(row.t_start * 25), min(round(row.t_end * 25), plan.n_frames))
        assert np.all(plan.scene[frames] == "matchplay"), row.point_id


def test_broadcast_mix_is_realistic(plan):
    share = np.mean(plan.scene == "matchplay")
    # Reference footage keeps about 46 % of frames as matchplay.
    assert 0.3 < share < 0.65, share
    assert len({s.kind for s in plan.shots}) >= 4


def test_main_camera_has_a_fixed_centre_and_moves(plan):
    centres = np.array([c.centre for c in plan.main_cameras[::25]])
    np.testing.assert_allclose(centres - centres[0], 0.0, atol=1e-6)
    rotations = np.array([c.R for c in plan.main_cameras[::25]])
    assert np.abs(rotations - rotations[0]).max() > 1e-3  # it pans


def test_canonical_mapping_is_exact_for_an_airborne_point(plan):
    a, b = plan.main_cameras[0], plan.main_cameras[-1]
    point = np.array([[2.0, 5.0, 1.5]])
    a0 = a.__class__(a.K, a.R, a.t, a.width, a.height)  # pinhole: no lens term
    b0 = b.__class__(b.K, b.R, b.t, b.width, b.height)
    mapped = to_canonical(a0.H, b0.H) @ np.append(b0.project(point)[0], 1.0)
    np.testing.assert_allclose(mapped[:2] / mapped[2], a0.project(point)[0], atol=1e-6)


def test_same_seed_same_plan(script, plan):
    again = plan_broadcast(script, 640, 360, seed=5)
    assert again.shots == plan.shots
    assert plan_broadcast(script, 640, 360, seed=6).shots != plan.shots


@pytest.mark.parametrize(
    "kwargs",
    [
        {"replay_probability": 1.5},
        {"replay_rate": 0.0},
        {"cutaway_weights": {"crowd": 1.0}},
        {"near_baseline_height": (0.8, 0.7)},
        {"far_baseline_height": (0.2, 0.6)},
        {"near_baseline_span": (0.5, 1.2)},
        {"feet_bottom": 0.7},
        {"camera_distance": (-5.0, 30.0)},
        {"hfov_deg": (20.0, 200.0)},
        {"fit_sigma_s": 0.0},
    ],
)
def test_bad_config_raises(kwargs):
    with pytest.raises(ValueError):
        DirectorConfig(**kwargs)


def test_bad_shot_raises():
    with pytest.raises(ValueError, match="kind"):
        Shot(kind="advert", start=0, end=3, seed=0)
    with pytest.raises(ValueError, match="non-empty"):
        Shot(kind="crowd", start=5, end=5, seed=0)


# --- framing of the main camera -----------------------------------------------------------
#
# DESIGN.md's ranges, measured on real broadcast frames.
SPAN, FAR_V, NEAR_V = (0.54, 0.75), (0.19, 0.30), (0.71, 0.81)
W, H = 1280, 720
COURT_ROWS = np.array(
    [
        [-DOUBLES_HALF_WIDTH, -HALF_LENGTH, 0.0],
        [DOUBLES_HALF_WIDTH, -HALF_LENGTH, 0.0],
        [0.0, -HALF_LENGTH, 0.0],
        [0.0, HALF_LENGTH, 0.0],
    ]
)


@given(
    distance=st.floats(17.0, 41.0),
    height_m=st.floats(8.0, 13.5),
    far_v=st.floats(0.15, 0.35),
    near_v=st.floats(0.65, 0.85),
)
@settings(max_examples=40, deadline=None)
def test_frame_rows_puts_the_baselines_on_the_asked_rows(distance, height_m, far_v, near_v):
    framing = frame_rows(np.array([0.0, -HALF_LENGTH - distance, height_m]), W, H, far_v, near_v)
    c = framing.centre
    forward = np.array([0.0, math.cos(framing.tilt), -math.sin(framing.tilt)])
    camera = look_at(c, c + forward, framing.hfov_deg, W, H)
    rows = camera.project(COURT_ROWS[2:])[:, 1] / H
    np.testing.assert_allclose(rows, [near_v, far_v], atol=1e-6)


def test_fit_two_rows_bad_input_raises():
    with pytest.raises(ValueError, match="phi_top < phi_bottom"):
        fit_two_rows(0.5, 0.3, -100.0, 100.0)
    with pytest.raises(ValueError, match="row_top < 0"):
        fit_two_rows(0.3, 0.5, 10.0, 100.0)
    with pytest.raises(ValueError, match="far_v"):
        frame_rows(np.array([0.0, -33.0, 10.0]), W, H, 0.6, 0.7)
    with pytest.raises(ValueError, match="centre"):
        frame_rows(np.array([0.0, -33.0, np.nan]), W, H, 0.24, 0.76)
    framing = frame_rows(np.array([0.0, -33.0, 10.0]), W, H, 0.24, 0.76)
    one = np.zeros(1)
    with pytest.raises(ValueError, match="near_xy"):
        keep_near_player_in(framing, one, one + 0.3, one + 900, np.zeros((2, 2)), 0.95, 0.19)


@pytest.mark.parametrize("seed", range(6))
def test_main_camera_is_placed_and_framed_like_real_broadcasts(seed):
    config = DirectorConfig()
    framing = place_main_camera(W, H, np.random.default_rng(seed), config)
    c = framing.centre
    assert 17.0 <= -HALF_LENGTH - c[1] <= 41.0 and 8.0 <= c[2] <= 13.5 and abs(c[0]) < 0.2
    assert 21.0 <= framing.hfov_deg <= 48.0
    forward = np.array([0.0, math.cos(framing.tilt), -math.sin(framing.tilt)])
    near_l, near_r, near_c, far_c = look_at(c, c + forward, framing.hfov_deg, W, H).project(
        COURT_ROWS
    )
    # The pinhole framing is exactly the drawn one, so well inside the real ranges.
    assert config.near_baseline_span[0] - 0.01 <= (near_r[0] - near_l[0]) / W
    assert (near_r[0] - near_l[0]) / W <= config.near_baseline_span[1] + 0.01
    lo, hi = config.near_baseline_height
    assert lo - 1e-6 <= near_c[1] / H <= hi + 1e-6
    lo, hi = config.far_baseline_height
    assert lo - 1e-6 <= far_c[1] / H <= hi + 1e-6


@pytest.mark.parametrize("near_y", [-12.0, -15.0, -16.5, -18.0])
@pytest.mark.parametrize("near_x", [-4.0, 0.0, 5.0])
def test_camera_tilts_and_zooms_to_keep_a_deep_player_in(near_x, near_y):
    """A player far behind the baseline ends at or above the feet row; the far baseline does
    not leave the top of the broadcast's range; a player already in frame changes nothing."""
    config = DirectorConfig()
    c = np.array([0.0, -HALF_LENGTH - 21.0, 10.0])
    framing = frame_rows(c, W, H, 0.24, 0.78)
    pan = np.array([math.atan2(0.35 * near_x, 25.0)])
    tilt, focal = np.array([framing.tilt]), np.array([framing.focal])
    new_tilt, new_focal = keep_near_player_in(
        framing, pan, tilt, focal, np.array([[near_x, near_y]]), config.feet_bottom, 0.19
    )
    forward = np.array(
        [
            math.cos(new_tilt[0]) * math.sin(pan[0]),
            math.cos(new_tilt[0]) * math.cos(pan[0]),
            -math.sin(new_tilt[0]),
        ]
    )
    hfov = math.degrees(2 * math.atan(W / (2 * new_focal[0])))
    feet = np.array([[near_x, near_y, 0.0], [0.0, HALF_LENGTH, 0.0]])
    feet_v, far_v = look_at(c, c + forward, hfov, W, H).project(feet)[:, 1]
    assert feet_v / H <= config.feet_bottom + 1e-6
    assert far_v / H >= 0.19 - 0.01
    forward[2] = -math.sin(tilt[0])
    forward[:2] = math.cos(tilt[0]) * np.array([math.sin(pan[0]), math.cos(pan[0])])
    before = look_at(c, c + forward, framing.hfov_deg, W, H).project(feet[0])[1] / H
    if before <= config.feet_bottom:  # in frame already: nothing moves
        assert new_tilt[0] == tilt[0] and new_focal[0] == focal[0]
    else:
        assert new_tilt[0] > tilt[0]
    assert new_focal[0] <= focal[0]
    assert near_y > -16.0 or before > config.feet_bottom  # the deep cases do need a move


# Two seeds per style, as `courtnav synth match --seed S --style STYLE` renders them: the
# director's plan comes from the seed alone (write_match uses seed + 7919), whatever the style.
STYLE_SEEDS = [(style, 11 * i + k) for i, style in enumerate(sorted(STYLES)) for k in (1, 4)]


@cache
def _match(seed: int):
    script = generate_match(30.0, 25.0, seed)
    return script, plan_broadcast(script, W, H, seed=seed + 7919)


def _near_rows(script, plan) -> tuple[np.ndarray, np.ndarray]:
    """Per matchplay frame: near player's feet pixel (F, 2) and court rows (F, 4) of the near
    baseline's left, right, centre and the far baseline's centre, all as seen (lens included)."""
    frames = np.flatnonzero(plan.scene == "matchplay")
    feet, court = [], []
    for f in frames:
        camera = plan.main_cameras[f]
        x, y = script.player_state[f, 0, :2]
        seen = camera.project(np.vstack([[x, y, 0.0], COURT_ROWS]))
        feet.append(seen[0])
        court.append(np.concatenate([seen[1:3, 0] / W, seen[3:, 1] / H]))
    return np.array(feet), np.array(court)


def _in_design_ranges(court: np.ndarray) -> np.ndarray:
    span = court[:, 1] - court[:, 0]
    near_v, far_v = court[:, 2], court[:, 3]
    return (
        (SPAN[0] <= span)
        & (span <= SPAN[1])
        & (NEAR_V[0] <= near_v)
        & (near_v <= NEAR_V[1])
        & (FAR_V[0] <= far_v)
        & (far_v <= FAR_V[1])
    )


@pytest.mark.parametrize(("style", "seed"), STYLE_SEEDS)
def test_near_players_feet_stay_in_the_matchplay_frame(style, seed):
    script, plan = _match(seed)
    feet, court = _near_rows(script, plan)
    assert len(feet) > 100
    inside = (feet[:, 0] >= 0) & (feet[:, 0] < W) & (feet[:, 1] >= 0) & (feet[:, 1] < H)
    assert inside.mean() >= 0.95, (style, seed, inside.mean())
    # Following a deep player lifts the near baseline a little above the measured range on
    # some frames (a player 5 m behind the baseline cannot be in frame otherwise), never far.
    assert _in_design_ranges(court).mean() >= 0.8, (style, seed)
    assert court[:, 2].min() >= 0.66 and court[:, 3].min() >= 0.18, (style, seed)


def test_matchplay_frames_keep_the_design_ranges_overall():
    courts = [_near_rows(*_match(seed))[1] for _, seed in STYLE_SEEDS]
    assert _in_design_ranges(np.concatenate(courts)).mean() >= 0.95


@pytest.mark.parametrize("style", sorted(STYLES))
def test_rendered_matchplay_frame_shows_the_deep_near_player(style):
    """Through the renderer of every style (held-out indoor_grey too): at the matchplay frame
    where the near player stands deepest, the chair is drawn inside the frame."""
    seed = dict(STYLE_SEEDS)[style]
    script, plan = _match(seed)
    frames = np.flatnonzero(plan.scene == "matchplay")
    f = int(frames[np.argmin(script.player_state[frames, 0, 1])])
    w, h = 640, 360
    small = plan_broadcast(script, w, h, seed=seed + 7919)
    renderer = MatchplayRenderer(style, w, h, seed)
    camera = small.main_cameras[f]
    out = renderer.render(camera, state_at(script, f / plan.fps))
    u, v = out.player_pixels[0]
    assert 0 <= u < w and 0 <= v < h, (u, v)
    changed = np.abs(out.image.astype(int) - renderer.background(camera).astype(int)).max(axis=2)
    box = changed[max(0, int(v) - 40) : int(v) + 1, max(0, int(u) - 20) : int(u) + 21]
    assert (box > 40).mean() > 0.1
