"""Near-player tracking (extraction step 5): footprint, filter, court-plane view, silhouettes,
the frame stage on rendered broadcasts, and the real ATP clips where they are present."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.errors import UserError
from courtnav.extract.player import (
    STANDING,
    WHEELCHAIR,
    CourtPlaneGrid,
    FootEKF,
    Footprint,
    HogDetector,
    PlayerConfig,
    PlayerTracker,
    YoloDetector,
    draw_player,
    evaluate_player,
    motion_blobs,
    rts_smooth,
    track_frames,
)
from courtnav.geometry import (
    apply_homography,
    broadcast_camera,
    distort,
    invert_homography,
    look_at,
    undistort,
)

W, H_PX = 1280, 720


@pytest.fixture(scope="module")
def camera():
    return broadcast_camera(W, H_PX, k1=-0.02)


# --- configuration and footprint -------------------------------------------------------------


@pytest.mark.parametrize(
    "field, value",
    [
        ("cell", (0.0, 0.04)),
        ("cell", (0.08,)),
        ("margin", -1.0),
        ("history", 1),
        ("detect_every", 0),
        ("detector", "sift"),
        ("footprint", "skates"),
        ("gate", 0.0),
        ("min_area_m2", math.nan),
        ("background_ratio", 1.5),
        ("shadow_ratio", (0.9, 0.3)),
        ("max_area_m2", 0.1),
        ("max_blob_m2", 10.0),
        ("still_every", 0),
        ("still_diff", -1.0),
        ("still_search_s", math.inf),
    ],
)
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        PlayerConfig(**{field: value})


def test_yolo_needs_weights_and_ultralytics(tmp_path):
    with pytest.raises(ValueError, match="yolo_weights"):
        PlayerConfig(detector="yolo")
    with pytest.raises(UserError, match="not found"):
        YoloDetector(tmp_path / "missing.pt")
    weights = tmp_path / "player.pt"
    weights.write_bytes(b"not a model")
    # Either ultralytics is absent (this project's default) or the file is no model.
    with pytest.raises(UserError, match="ultralytics|cannot load"):
        YoloDetector(weights)


@pytest.mark.parametrize(
    "heading, expected",
    [
        (math.pi / 2, 0.02),  # facing the net: the big wheels' contacts are the near edge
        (0.0, 0.37),  # side-on: the near wheel is 0.35 m nearer the camera
        (math.pi, 0.37),
        (-math.pi / 2, 0.52),  # facing the camera: the casters lead by 0.5 m
    ],
)
def test_wheelchair_footprint_offset(heading, expected):
    assert float(WHEELCHAIR.edge_offset(heading)) == pytest.approx(expected, abs=1e-9)


@given(st.floats(-10, 10))
def test_footprint_offsets_are_bounded(heading):
    off = float(WHEELCHAIR.edge_offset(heading))
    # No contact lies further from the foot point than the casters, sqrt(0.5^2 + 0.17^2).
    reach = max(math.hypot(a, b) for a, b in WHEELCHAIR.contacts)
    assert WHEELCHAIR.radius - 1e-9 <= off <= reach + WHEELCHAIR.radius + 1e-9
    assert float(STANDING.edge_offset(heading)) == pytest.approx(STANDING.radius)


def test_footprint_is_batched_and_validated():
    offsets = WHEELCHAIR.edge_offset(np.linspace(-np.pi, np.pi, 7))
    assert offsets.shape == (7,)
    with pytest.raises(ValueError, match="contacts"):
        Footprint(contacts=(), radius=0.1)
    with pytest.raises(ValueError, match="radius"):
        Footprint(contacts=((0.0, 0.0),), radius=-0.1)
    with pytest.raises(ValueError, match="heading"):
        WHEELCHAIR.edge_offset(math.nan)


# --- the filter ------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(st.floats(-8, 8), st.floats(-17, -1))
def test_measurement_jacobian_matches_finite_differences(camera, x, y):
    from courtnav.extract.player import _projection

    Hm = camera.H
    uv, J = _projection(Hm, np.array([x, y]))
    assert np.allclose(uv, apply_homography(Hm, [x, y]))
    eps = 1e-5
    for k in range(2):
        d = np.zeros(2)
        d[k] = eps
        numeric = (
            apply_homography(Hm, np.array([x, y]) + d) - apply_homography(Hm, np.array([x, y]) - d)
        ) / (2 * eps)
        assert np.allclose(J[:, k], numeric, rtol=1e-5, atol=1e-6)


def _noisy_track(camera, n=150, sigma=3.0, seed=0):
    rng = np.random.default_rng(seed)
    dt = 0.04
    t = np.arange(n) * dt
    truth = np.column_stack([-3.0 + 1.5 * t, -14.0 + 0.4 * t])
    z = apply_homography(camera.H, truth) + rng.normal(0, sigma, (n, 2))
    return dt, truth, z


def test_ekf_follows_a_constant_velocity_player(camera):
    dt, truth, z = _noisy_track(camera)
    ekf = FootEKF(truth[0] + [0.3, -0.3], np.diag([0.5, 0.5, 4.0, 4.0]), accel_sigma=1.0)
    for k in range(1, len(truth)):
        ekf.predict(dt)
        ekf.update(camera.H, z[k], 3.0)
    assert np.linalg.norm(ekf.x[:2] - truth[-1]) < 0.1
    assert np.allclose(ekf.x[2:], [1.5, 0.4], atol=0.3)
    assert np.all(np.linalg.eigvalsh(ekf.P) > 0)
    # The gate: the true position is close, a point 3 m away is not.
    assert ekf.mahalanobis2(camera.H, apply_homography(camera.H, truth[-1]), 3.0) < 9.0
    far = apply_homography(camera.H, truth[-1] + [3.0, 0.0])
    assert ekf.mahalanobis2(camera.H, far, 3.0) > 100.0
    with pytest.raises(ValueError, match="dt"):
        ekf.predict(-0.1)


def test_rts_smoother_beats_the_filter(camera):
    dt, truth, z = _noisy_track(camera, sigma=4.0, seed=3)
    ekf = FootEKF(truth[0], np.diag([0.2, 0.2, 4.0, 4.0]), accel_sigma=1.0)
    xf, Pf, xp, Pp, F = [ekf.x.copy()], [ekf.P.copy()], [ekf.x.copy()], [ekf.P.copy()], [np.eye(4)]
    for k in range(1, len(truth)):
        F.append(ekf.predict(dt))
        xp.append(ekf.x.copy())
        Pp.append(ekf.P.copy())
        ekf.update(camera.H, z[k], 4.0)
        xf.append(ekf.x.copy())
        Pf.append(ekf.P.copy())
    xs = rts_smooth(*(np.array(a) for a in (xf, Pf, xp, Pp, F)))
    err_f = np.linalg.norm(np.array(xf)[:, :2] - truth, axis=1)[20:].mean()
    err_s = np.linalg.norm(xs[:, :2] - truth, axis=1)[20:].mean()
    assert err_s < 0.8 * err_f


# --- the court-plane view --------------------------------------------------------------------


@pytest.mark.parametrize("k1", [0.0, -0.03])
def test_court_plane_maps_round_trip(k1):
    cam = broadcast_camera(W, H_PX, k1=k1)
    grid = CourtPlaneGrid(6.0, (0.08, 0.04))
    map_u, map_v, valid = grid.maps(cam.H, k1, W, H_PX)
    assert map_u.shape == grid.shape and valid.any() and not valid.all()
    rows, cols = np.nonzero(valid)
    pick = np.linspace(0, len(rows) - 1, 500).astype(int)
    uv = np.column_stack([map_u[rows[pick], cols[pick]], map_v[rows[pick], cols[pick]]])
    back = apply_homography(invert_homography(cam.H), undistort(uv, k1, W, H_PX))
    truth = grid.court_xy(rows[pick], cols[pick])
    # Interpolating between exactly mapped nodes costs well under a centimetre.
    assert np.abs(back - truth).max() < 0.01
    # Cells marked invalid lie outside the frame.
    r, c = np.nonzero(~valid)
    seen = distort(
        apply_homography(cam.H, grid.court_xy(r[::50], c[::50])), k1, W, H_PX, allow_nan=True
    )
    inside = (
        (seen[:, 0] >= 1) & (seen[:, 0] <= W - 2) & (seen[:, 1] >= 1) & (seen[:, 1] <= H_PX - 2)
    )
    assert not inside.any()


def _blob_mask(grid, map_u, camera, x: float, y: float, shadow_below: float = 0.0):
    """A fake MOG2 mask of an upright player standing at (x, y): the cells whose image column
    is within 0.35 m of the foot's, from the foot to 3 m away from the camera (a body smears
    along its image column in the court plane), with an optional shadow (127) reaching
    ``shadow_below`` m nearer the camera."""
    fg = np.zeros(grid.shape, np.uint8)
    uv = apply_homography(camera.H, [[x, y], [x + 0.35, y]])
    foot_u, half = uv[0, 0], uv[1, 0] - uv[0, 0]
    column = np.abs(map_u - foot_u) <= half
    body = (grid.y >= y) & (grid.y <= y + 3.0)
    fg[column & body[:, None]] = 255
    if shadow_below:
        shadow = (grid.y < y) & (grid.y >= y - shadow_below)
        fg[column & shadow[:, None]] = 127
    return fg


def test_motion_blobs_find_the_near_edge(camera):
    config = PlayerConfig()
    grid = CourtPlaneGrid(config.margin, config.cell)
    # A pinhole camera, so that the test's image columns are the homography's.
    map_u, map_v, valid = grid.maps(camera.H, 0.0, W, H_PX)
    view = np.zeros((*grid.shape, 3), np.uint8)
    fg = _blob_mask(grid, map_u, camera, 1.2, -14.0, shadow_below=0.6)
    fg[10:12, 10:12] = 255  # a speck
    blobs, labels = motion_blobs(fg, valid, view, None, grid, map_u, map_v, config, 3.0)
    assert len(blobs) == 1
    (blob,) = blobs
    # The shadow joins the silhouette but does not move its near edge.
    assert blob.edge_xy == pytest.approx([1.2, -14.0], abs=0.06)
    assert labels[grid.shape[0] // 2, 0] == 0 and blob.label > 0
    u0, v0, u1, v1 = blob.box
    foot_uv = apply_homography(camera.H, [1.2, -14.0])
    assert u0 <= foot_uv[0] <= u1 and v1 == pytest.approx(foot_uv[1], abs=2.0)
    # A silhouette that the bottom of the frame cuts is no measurement.
    cut = valid.copy()
    edge_row = int(np.argmin(np.abs(grid.y + 14.0)))
    cut[edge_row + 1 :] = False
    assert motion_blobs(fg, cut, view, None, grid, map_u, map_v, config, 3.0)[0] == []


@pytest.mark.parametrize(
    "height_share, starts",
    [
        (0.3, False),  # a score graphic sliding in the view under a small pan
        (0.45, False),  # the racket arm of a still player whom the model has learnt in
        (0.55, True),
        (0.75, True),  # a seated wheelchair player (0.72-0.8 on the renders)
        (1.0, True),  # a standing player
    ],
)
def test_only_a_body_tall_silhouette_starts_a_track(camera, height_share, starts):
    from courtnav.extract.player import Detection, _projection

    edge = np.array([-4.6, -17.5])
    _, J = _projection(camera.H, edge)
    u, v = apply_homography(camera.H, edge)
    tall = height_share * 1.8 * abs(J[0, 0])
    box = np.array([u - 40.0, v - tall, u + 40.0, v])
    det = Detection(edge, box, 2.0, 4.0, "motion", 1)
    tracker = PlayerTracker(PlayerConfig())
    got = tracker._from_detections(0.0, camera.H, [det], [det], None)
    assert (got is det) is starts
    # A person detector's box is a person whatever its height.
    boxed = Detection(edge, box, 1.0, 6.0, "hog")
    assert tracker._from_detections(0.0, camera.H, [boxed], [], None) is boxed


def test_motion_blobs_drop_streaks_and_ghosts(camera):
    config = PlayerConfig()
    grid = CourtPlaneGrid(config.margin, config.cell)
    map_u, map_v, valid = grid.maps(camera.H, 0.0, W, H_PX)
    fg = _blob_mask(grid, map_u, camera, -1.0, -13.0)
    # A court line's edge under a drifting view: long, one cell wide.
    line = np.argmin(np.abs(grid.x - 3.0))
    fg[(grid.y > -15.0) & (grid.y < -9.0), line] = 255
    court = np.full((*grid.shape, 3), (150, 90, 40), np.uint8)
    player = court.copy()
    player[fg == 255] = (30, 30, 200)
    # In the view the player is there: a real silhouette, not a streak.
    blobs, _ = motion_blobs(fg, valid, player, court, grid, map_u, map_v, config, 3.0)
    assert len(blobs) == 1 and blobs[0].edge_xy[0] == pytest.approx(-1.0, abs=0.1)
    # The same mask where the view shows plain court and the background the learnt player:
    # the hole a player leaves behind, no measurement.
    ghosts, _ = motion_blobs(fg, valid, court, player, grid, map_u, map_v, config, 3.0)
    assert ghosts == []


def test_overlay_mask_finds_a_screen_fixed_graphic():
    from courtnav.extract.player import OverlayMask

    frames, _ = _render_sequence("olympic_blue", 16, pan_deg=6.0, move=False)
    overlay = OverlayMask()
    for _, _, bgr, Hm, _ in frames:
        img = bgr.copy()
        cv2.rectangle(img, (60, 560), (420, 680), (20, 20, 20), -1)
        cv2.putText(
            img, "SCORE 6-4 3-2", (75, 635), cv2.FONT_HERSHEY_SIMPLEX, 1.2, (255, 255, 255), 3
        )
        overlay.update(img, Hm)
    grid = CourtPlaneGrid(6.0, (0.08, 0.04))
    map_u, map_v, valid = grid.maps(frames[-1][3], frames[-1][4], W, H_PX)
    hidden = overlay.cells(map_u, map_v)
    assert hidden is not None
    in_box = valid & (map_u > 80) & (map_u < 400) & (map_v > 580) & (map_v < 660)
    elsewhere = valid & ((map_u > 600) | (map_v < 450))
    assert hidden[in_box].mean() > 0.8
    assert hidden[elsewhere].mean() < 0.02


def test_evaluate_player_scores_and_validates():
    truth = np.array([[0.0, -12.0], [1.0, -12.0], [2.0, -13.0], [np.nan, np.nan]])
    pred = np.array([[0.1, -12.0], [np.nan, np.nan], [2.0, -13.3], [5.0, 5.0]])
    res = evaluate_player(pred, truth)
    assert res["tracked_fraction"] == pytest.approx(2 / 3)
    assert res["median_error_m"] == pytest.approx(0.2)
    assert res["p90_error_m"] == pytest.approx(0.1 + 0.9 * 0.2)
    assert math.isnan(evaluate_player(np.full((2, 2), np.nan), truth[:2])["median_error_m"])
    with pytest.raises(ValueError, match="pred_xy"):
        evaluate_player(pred[:, :1], truth)
    with pytest.raises(ValueError, match="shape"):
        evaluate_player(pred[:2], truth)
    with pytest.raises(ValueError, match="no finite"):
        evaluate_player(pred, np.full_like(truth, np.nan))


# --- the frame stage -------------------------------------------------------------------------


def test_stage_without_court_writes_nan_and_counts():
    tracker = PlayerTracker()
    assert tracker.name == "player"
    row = {"H": None, "k1": 0.0}
    tracker.update(0, 0.0, np.zeros((H_PX, W, 3), np.uint8), row)
    assert all(math.isnan(row[c]) for c in ("player_u", "player_v", "player_x", "player_y"))
    assert tracker.stats["no_court"] == 1
    with pytest.raises(ValueError, match="frame_index"):
        tracker.update(0, 0.04, np.zeros((H_PX, W, 3), np.uint8), {"H": None})
    with pytest.raises(ValueError, match="bgr"):
        tracker.update(1, 0.04, np.zeros((H_PX, W), np.uint8), {"H": None})


def _render_sequence(
    style: str, n: int, pan_deg: float, move: bool, seed: int = 0, still_s: float = 0.0
):
    """Frames of a near player driving across the baseline (or sitting still) under a main
    camera that pans about its centre, with the exact H, k1 and truth foot points; a moving
    player waits ``still_s`` before he drives off."""
    render = pytest.importorskip("courtnav.synth.render")
    base = broadcast_camera(W, H_PX, distance=20.0, height_m=10.0, hfov_deg=42.0, k1=-0.015)
    renderer = render.MatchplayRenderer(style, W, H_PX, seed)
    frames, truth = [], []
    for i in range(n):
        t = i / 25.0
        if move and t < still_s:
            x, heading, speed = -2.5, 0.0, 0.0
        elif move:
            t -= still_s
            # Drives forward along +x, then turns to face the net and waits.
            x = -2.5 + 1.6 * min(t, 2.0)
            heading = 0.0 if t < 2.0 else math.pi / 2
            speed = 1.6 if t < 2.0 else 0.0
        else:
            x, heading, speed = 0.8, math.pi / 2, 0.0
        players = np.array([[x, -13.8, heading, speed, 0.0], [0.5, 13.0, -math.pi / 2, 0, 0]])
        state = render.FrameState(
            i / 25.0, np.full(3, np.nan), np.full(3, np.nan), players, np.zeros(2), np.ones(2)
        )
        angle = math.radians(pan_deg) * i / max(n - 1, 1)
        target = np.array([20.0 * math.sin(angle), -4.0, 0.0])
        cam = look_at(base.centre, target, 42.0, W, H_PX, k1=-0.015)
        frames.append((i, t, renderer.render(cam, state).image, cam.H, cam.k1))
        truth.append([x, -13.8])
    return frames, np.array(truth)


def test_court_plane_background_ignores_a_pan():
    frames, _ = _render_sequence("olympic_blue", 12, pan_deg=3.0, move=False)
    tracker = PlayerTracker()
    fractions = []
    for i, t, bgr, Hm, k1 in frames:
        tracker.update(i, t, bgr, {"H": Hm.ravel().tolist(), "k1": k1})
        if i:
            mu, mv, valid = tracker._maps
            view = cv2.remap(bgr, mu, mv, cv2.INTER_LINEAR)
            fg = tracker._background.foreground(view)
            fractions.append(float((fg[valid] == 255).mean()))
    # The camera turned by 3 degrees (about 90 px), yet the court stays background.
    assert max(fractions) < 0.01


def test_tracker_follows_a_rendered_player():
    frames, truth = _render_sequence("olympic_blue", 70, pan_deg=2.0, move=True)
    tracks, tracker = track_frames(frames, PlayerConfig())
    pred = tracks[["player_x", "player_y"]].to_numpy()
    res = evaluate_player(pred[5:], truth[5:])
    assert res["tracked_fraction"] > 0.85
    assert res["median_error_m"] < 0.25
    assert tracker.stats["tracks"] >= 1
    # The pixels written are the court position seen through each frame's H and lens.
    i = int(np.nonzero(np.isfinite(pred[:, 0]))[0][-1])
    _, _, _, Hm, k1 = frames[i]
    uv = distort(apply_homography(Hm, pred[i]), k1, W, H_PX)
    assert uv == pytest.approx(tracks[["player_u", "player_v"]].to_numpy()[i], abs=1e-6)
    img = draw_player(frames[i][2], tracks.iloc[i].to_dict(), label="test")
    assert img.shape == frames[i][2].shape and (img != frames[i][2]).any()


def test_finish_bridges_short_gaps():
    frames, truth = _render_sequence("olympic_blue", 40, pan_deg=0.0, move=True)
    # Three frames lose the court in the middle of the drive: the stage has no H there, so it
    # cannot write a position, and the track before and after is one gap apart.
    gap = {20, 21, 22}
    blanked = [(i, t, bgr, None if i in gap else Hm, k1) for i, t, bgr, Hm, k1 in frames]
    tracks, _ = track_frames(blanked, PlayerConfig())
    assert tracks.loc[tracks["frame"].isin(gap), "player_x"].isna().all()
    # With the H back, the same gap of measurements is bridged.
    tracker = PlayerTracker(PlayerConfig())
    rows = []
    for i, t, bgr, Hm, k1 in frames:
        row = {"frame": i, "t": t, "H": Hm.ravel().tolist(), "k1": k1}
        tracker.update(i, t, np.zeros_like(bgr) if i in gap else bgr, row)
        rows.append(row)
    import pandas as pd

    tracks = pd.DataFrame(rows)
    tracks.loc[tracks["frame"].isin(gap), ["player_x", "player_y"]] = np.nan
    out = tracker.finish(tracks)
    bridged = out.loc[out["frame"].isin(gap), ["player_x", "player_y"]].to_numpy()
    assert np.isfinite(bridged).all()
    assert np.abs(bridged - truth[sorted(gap)]).max() < 0.5


def test_a_player_still_in_the_first_view_is_found_where_he_stood():
    # He waits in the first view, so the model learns him in and sees him only once he
    # drives off; the background learnt after that shows the empty spot he left.
    frames, truth = _render_sequence("olympic_blue", 90, pan_deg=1.0, move=True, still_s=1.2)
    tracks, tracker = track_frames(frames, PlayerConfig(still_search_s=20.0))
    first = min(seg.frames[0] for seg in tracker._segments)
    assert first > 5  # invisible while still
    (still,) = [s for s in tracker._stills if s.xy is not None]
    before = tracks[["player_x", "player_y"]].to_numpy()[:first]
    assert np.isfinite(before).all()
    assert np.abs(before - truth[:first]).max() < 0.4
    # Without the search (the default), those frames stay empty.
    off, _ = track_frames(frames, PlayerConfig())
    assert off[["player_x", "player_y"]].iloc[:first].isna().all().all()


def test_a_view_darkened_all_over_is_no_player():
    # The first frames after a cutaway, or a cloud: the model takes the whole view for
    # shadow. That is neither a silhouette nor a track.
    frames, _ = _render_sequence("olympic_blue", 16, pan_deg=0.0, move=False)
    tracker = PlayerTracker()
    for i, t, bgr, Hm, k1 in frames:
        dark = i >= 10
        img = (bgr * 0.75).astype(np.uint8) if dark else bgr
        tracker.update(i, t, img, {"H": Hm.ravel().tolist(), "k1": k1})
        if dark:
            assert tracker.last_blobs == [] and tracker._ekf is None
    assert tracker.stats["tracks"] == 0


@pytest.mark.parametrize("line_below", [0.8, 1.8])
def test_a_shadowed_court_line_is_not_the_near_edge(camera, line_below):
    """The player's shadow falls across a court line nearer the camera; the shadowed line is
    not shadow-like (foreground) and joins the silhouette through the shadow. (A line within
    ``edge_gap_m`` of the feet is not told apart.)"""
    config = PlayerConfig()
    grid = CourtPlaneGrid(config.margin, config.cell)
    map_u, map_v, valid = grid.maps(camera.H, 0.0, W, H_PX)
    view = np.zeros((*grid.shape, 3), np.uint8)
    fg = _blob_mask(grid, map_u, camera, 1.2, -9.0, shadow_below=2.0)
    shadow = fg == 127
    line = np.abs(grid.y - (-9.0 - line_below)) < 0.05
    fg[shadow & line[:, None]] = 255
    blobs, _ = motion_blobs(fg, valid, view, None, grid, map_u, map_v, config, 3.0)
    assert len(blobs) == 1
    assert blobs[0].edge_xy == pytest.approx([1.2, -9.0], abs=0.08)


def test_a_ghost_joined_to_the_player_is_left_out(camera):
    """A player learnt into the first view leaves a ghost where he stood; once his shadow
    joins it to his silhouette, the ghost must neither give the near edge nor be held."""
    config = PlayerConfig()
    grid = CourtPlaneGrid(config.margin, config.cell)
    map_u, map_v, valid = grid.maps(camera.H, 0.0, W, H_PX)
    player = _blob_mask(grid, map_u, camera, -1.0, -12.0) == 255
    ghost = _blob_mask(grid, map_u, camera, 1.5, -13.0) == 255
    fg = np.where(player | ghost, 255, 0).astype(np.uint8)
    # His shadow on the ground between the two, nearer the camera than both.
    bridge = (grid.y < -12.0) & (grid.y >= -13.4)
    across = (grid.x >= -1.4) & (grid.x <= 1.9)
    fg[bridge[:, None] & across[None, :] & (fg == 0)] = 127
    court = np.full((*grid.shape, 3), (150, 90, 40), np.uint8)
    view, background = court.copy(), court.copy()
    view[player] = (30, 30, 200)
    background[ghost] = (30, 30, 200)
    blobs, labels = motion_blobs(fg, valid, view, background, grid, map_u, map_v, config, 3.0)
    assert len(blobs) == 1
    assert blobs[0].edge_xy == pytest.approx([-1.0, -12.0], abs=0.1)
    # Held out of learning under the track: the player's cells, not the ghost's.
    held = labels == blobs[0].label
    assert held[player].all() and not held[ghost].any()


# --- real broadcasts -------------------------------------------------------------------------


def _real_clip(real, clip_name: str):
    from courtnav.geometry import KEYPOINT_NAMES, KEYPOINTS, fit_homography

    tennis = real / "tennis"
    court = json.loads((tennis / "court_labels.json").read_text())
    labels = json.loads((tennis / "player_labels.json").read_text())["frames"]
    entry = next(e for e in court["frames"] if e["clip"].endswith(clip_name))
    uv = np.array([entry["keypoints"][name] for name in KEYPOINT_NAMES])
    # court_xy in the labels: this plain homography on the seen pixels (no lens term).
    H = fit_homography(KEYPOINTS, uv, ransac=False)
    rows = [f for f in labels if f["clip"] == entry["clip"]]
    return real / entry["clip"], H, rows


@pytest.mark.real
def test_hog_finds_a_standing_player_on_a_real_frame(real):
    from courtnav.extract.media import iter_frames
    from courtnav.extract.player import FrameView, _projection

    path, H, rows = _real_clip(real, "atp_vienna_a.mp4")
    label = next(f for f in rows if f["frame_index"] == 30)
    bgr = next(img for i, _, img in iter_frames(path) if i == 30)
    _, J = _projection(H, np.array(label["court_xy"]))
    dets = HogDetector().detect(FrameView(bgr, H, 0.0, [], None, 1.8 * abs(J[0, 0])))
    errors = [np.linalg.norm(d.edge_xy - label["court_xy"]) for d in dets]
    assert errors and min(errors) < 0.6


@pytest.mark.real
@pytest.mark.slow
@pytest.mark.parametrize(
    ("clip", "max_median_m"),
    [
        ("atp_vienna_a.mp4", 0.5),
        # Before the ghost-part and body-edge rules: 1.46, 1.56 and 1.30 m, the track on
        # the service line or on the ghost of where he stood when the clip began.
        ("atp_artlabss_4.mp4", 0.8),  # his shadow on the service line as he runs to the net
        ("atp_artlabss_6.mp4", 0.8),  # learnt in at the start: his ghost joins him
        ("atp_vienna_b.mp4", 0.8),  # a ghost and shadowed lines in front of him
    ],
)
def test_tracker_on_real_clips(real, clip, max_median_m):
    from courtnav.extract.media import iter_frames

    path, H, rows = _real_clip(real, clip)
    frames = ((i, t, bgr, H, 0.0) for i, t, bgr in iter_frames(path))
    tracks, _ = track_frames(frames, PlayerConfig(footprint="standing"))
    by_frame = tracks.set_index("frame")
    rows = [f for f in rows if f["court_xy"] is not None]
    pred = by_frame.loc[[f["frame_index"] for f in rows], ["player_x", "player_y"]].to_numpy()
    res = evaluate_player(pred, np.array([f["court_xy"] for f in rows]))
    assert res["tracked_fraction"] > 0.8
    assert res["median_error_m"] < max_median_m
