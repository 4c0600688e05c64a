"""Ball tracking: scores, the classic detector and trajectory stage, the TrackNet network."""

from __future__ import annotations

import functools
import glob
import math
import warnings
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.errors import UserError
from courtnav.extract.ball import (
    CAND_COLUMNS,
    BallConfig,
    BallTracker,
    ClassicDetector,
    DetectorConfig,
    FrameCandidates,
    RedetectConfig,
    TrackConfig,
    colour_score,
    detect_single,
    evaluate_ball,
    link_tracks,
    make_ball_tracker,
)
from courtnav.extract.tracknet import (
    BallTrackerNet,
    NetworkDetector,
    TrackNetConfig,
    TrackNetModel,
    heat_candidates,
    load_ball_model,
    load_public_tracknet,
)

BALL_BGR = (40, 225, 215)  # a yellow-green ball


# --- a small synthetic broadcast: textured court, drifting camera, a ball and a "player" --------


def _canvas(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    noise = rng.normal(0, 1, (h, w)).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), 6)
    court = 95 + 60 * smooth / (np.abs(smooth).max() + 1e-6)
    img = np.dstack([court + 40, court + 5, court - 20]).clip(0, 255).astype(np.uint8)
    for x in range(60, w, 150):  # painted lines: sharp, bright, long
        cv2.line(img, (x, 0), (x + 80, h - 1), (235, 235, 235), 3, cv2.LINE_AA)
    cv2.line(img, (0, h // 2), (w - 1, h // 2 + 10), (235, 235, 235), 3, cv2.LINE_AA)
    return img


def ball_path(n: int) -> np.ndarray:
    """(n, 2) a ballistic arc across a 640x360 frame."""
    f = np.arange(n, dtype=np.float64)
    return np.column_stack([60 + 12.5 * f, 300 - 17.0 * f + 0.45 * f**2])


@functools.lru_cache(maxsize=8)
def toy_video(
    n: int = 40,
    seed: int = 0,
    hide: tuple[int, ...] = (),
    repeat_every: int = 0,
    drift: tuple[float, float] = (0.35, 0.15),
) -> tuple[list[np.ndarray], np.ndarray]:
    """Frames (360x640 BGR) and the ball's pixel per frame (NaN where hidden); cached, so
    callers must not modify them."""
    rng = np.random.default_rng(seed)
    canvas = _canvas(440, 760, rng)
    path = ball_path(n)
    frames, truth = [], []
    for src in range(n):
        dx, dy = 40 + drift[0] * src, 40 + drift[1] * src
        m = np.float32([[1, 0, -dx], [0, 1, -dy]])
        img = cv2.warpAffine(canvas, m, (640, 360), flags=cv2.INTER_LINEAR)
        # A slow, large dark "player" and a small flickering patch of crowd.
        px = int(300 + 1.2 * src)
        cv2.rectangle(img, (px, 262), (px + 36, 352), (40, 40, 60), -1)
        img[5:25, 20:80] = rng.integers(0, 255, (20, 60, 3), dtype=np.uint8)
        uv = path[src]
        if src not in hide:
            centre = (int(round(uv[0] * 16)), int(round(uv[1] * 16)))
            cv2.circle(img, centre, 3 * 16, BALL_BGR, -1, cv2.LINE_AA, shift=4)
            truth.append(uv)
        else:
            truth.append((np.nan, np.nan))
        noise = rng.normal(0, 1.5, img.shape)
        frames.append((img.astype(np.float64) + noise).clip(0, 255).astype(np.uint8))
    truth = np.asarray(truth)
    if repeat_every:  # frame-rate conversion: every k-th frame repeats the one before
        for f in range(repeat_every - 1, n, repeat_every):
            frames[f], truth[f] = frames[f - 1].copy(), truth[f - 1]
    return frames, truth


def run_tracker(frames: list[np.ndarray], tracker: BallTracker | None = None) -> pd.DataFrame:
    tracker = tracker or BallTracker()
    return tracker.track((i, i / 25.0, bgr) for i, bgr in enumerate(frames))


# --- evaluate_ball -----------------------------------------------------------------------------


def test_evaluate_perfect_and_shifted():
    truth = ball_path(20)
    vis = np.ones(20, bool)
    perfect = evaluate_ball(truth, vis, truth, vis)
    assert perfect["precision"] == perfect["recall"] == perfect["f1"] == 1.0
    assert perfect["median_error_px"] == 0.0
    off = truth + [3.0, 4.0]  # 5 px away
    assert evaluate_ball(off, vis, truth, vis, tol_px=4)["f1"] == 0.0
    assert evaluate_ball(off, vis, truth, vis, tol_px=5)["f1"] == 1.0


@pytest.mark.parametrize(
    ("pred_vis", "truth_vis", "precision", "recall"),
    [
        ([1, 1, 1, 1], [1, 1, 0, 0], 0.5, 1.0),  # two false alarms
        ([1, 0, 0, 0], [1, 1, 1, 1], 1.0, 0.25),  # three misses
        ([0, 0, 0, 0], [0, 0, 0, 0], 1.0, 1.0),  # nothing to find, nothing claimed
    ],
)
def test_evaluate_counts(pred_vis, truth_vis, precision, recall):
    uv = np.zeros((4, 2))
    r = evaluate_ball(uv, np.array(pred_vis, bool), uv, np.array(truth_vis, bool))
    assert r["precision"] == pytest.approx(precision)
    assert r["recall"] == pytest.approx(recall)


@given(st.integers(1, 30), st.floats(0.1, 20.0), st.integers(0, 10_000))
@settings(max_examples=30, deadline=None)
def test_evaluate_within_tolerance_is_true_positive(n, tol, seed):
    rng = np.random.default_rng(seed)
    truth = rng.uniform(0, 1000, (n, 2))
    angle = rng.uniform(0, 2 * np.pi, n)
    r = rng.uniform(0, tol * 0.999, n)
    pred = truth + np.column_stack([np.cos(angle), np.sin(angle)]) * r[:, None]
    vis = np.ones(n, bool)
    out = evaluate_ball(pred, vis, truth, vis, tol_px=tol)
    assert out["tp"] == n and out["f1"] == 1.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pred_uv": np.zeros((3, 3))}, "pred_uv"),
        ({"truth_visible": np.ones(2, bool)}, "truth_visible"),
        ({"tol_px": -1.0}, "tol_px"),
        ({"pred_uv": np.full((3, 2), np.nan)}, "finite"),
    ],
)
def test_evaluate_rejects_bad_input(kwargs, match):
    args = {
        "pred_uv": np.zeros((3, 2)),
        "pred_visible": np.ones(3, bool),
        "truth_uv": np.zeros((3, 2)),
        "truth_visible": np.ones(3, bool),
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        evaluate_ball(**args)


# --- configs ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("factory", "kwargs"),
    [
        (DetectorConfig, {"work_width": 10}),
        (DetectorConfig, {"max_downscale": 0.5}),
        (TrackConfig, {"feet_px": -1.0}),
        (TrackConfig, {"feet_share": 0.0}),
        (DetectorConfig, {"max_downscale": float("nan")}),
        (DetectorConfig, {"min_contrast": 0.0}),
        (DetectorConfig, {"gap_pairs": ()}),
        (DetectorConfig, {"gap_pairs": ((0, 2),)}),
        (DetectorConfig, {"ball_hue_deg": (90.0, 40.0)}),
        (DetectorConfig, {"colour_weight": 2.0}),
        (DetectorConfig, {"max_area_px": float("nan")}),
        (TrackConfig, {"gap_hole_s": float("inf")}),
        (TrackConfig, {"max_speed": 2.0}),
        (TrackConfig, {"max_gap": -1}),
        (TrackConfig, {"min_detections": 2}),
        (TrackConfig, {"gate_px": 0.0}),
        (TrackConfig, {"min_attached": 2}),
        (TrackConfig, {"min_brief_score": -1.0}),
        (TrackConfig, {"gap_seed_score": -0.1}),
        (TrackConfig, {"gap_mean_score": float("nan")}),
        (TrackConfig, {"gap_hole_s": -1.0}),
        (TrackConfig, {"lone_gap": 0}),
        (DetectorConfig, {"duplicate_fraction": 1.5}),
        (TrackNetConfig, {"widths": (8, 8, 8)}),
        (TrackNetConfig, {"out_channels": 3}),
        (TrackNetConfig, {"height": 100}),
    ],
)
def test_configs_validate(factory, kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        factory(**kwargs)


# --- the classic tracker on the toy broadcast ----------------------------------------------------


def test_classic_tracker_follows_the_ball():
    frames, truth = toy_video(40)
    tracks = run_tracker(frames)
    uv = tracks[["ball_u", "ball_v"]].to_numpy()
    vis = tracks["ball_visible"].to_numpy(bool)
    tvis = np.isfinite(truth).all(axis=1)
    scores = evaluate_ball(np.nan_to_num(uv), vis, np.nan_to_num(truth), tvis, tol_px=2.0)
    # The first frames, compared with the frames after them, count too (0.85 without that).
    assert scores["precision"] >= 0.95
    assert scores["recall"] >= 0.97
    assert scores["median_error_px"] < 0.8


def test_classic_detector_ignores_camera_drift_and_static_texture():
    frames, _ = toy_video(20, drift=(1.3, -0.6))
    det = ClassicDetector()
    results = [det.detect(f) for f in frames]
    ok = [r for r in results if r.status == "ok"]
    assert ok, "the detector never warmed up"
    # Each compared frame has the ball among its candidates and no more than a handful else
    # (the lines and texture move with the camera and leave no trace).
    for f, r in enumerate(results):
        if r.status != "ok":
            continue
        d = np.hypot(*(r.cands[:, :2] - ball_path(20)[f]).T)
        assert d.min() < 1.5
        assert r.cands[np.argmin(d), 2] == r.cands[:, 2].max()


def test_a_small_ball_is_not_crowded_out_by_the_larger_blobs_a_pan_leaves():
    """In a pan the edges it leaves behind (stands, chairs, net posts) give hundreds of blobs
    of change, most larger than the ball, packed together. The detector's first cut must not
    rank by size alone, or the ball never reaches its candidates (real Rome clip, frames
    96-111): it ranks by contrast, isolation, and size only up to a ball's."""
    frames, _ = toy_video(20)
    rng = np.random.default_rng(3)
    det = ClassicDetector()
    for f, frame in enumerate(frames):
        img = frame.copy()
        # 96 flickering 8x8 squares, 3 px apart, away from the ball's arc.
        for r in range(8):
            for c in range(12):
                y, x = 200 + 11 * r, 400 + 11 * c
                img[y : y + 8, x : x + 8] = rng.integers(0, 255, dtype=np.uint8)
        res = det.detect(img)
        if res.status != "ok":
            continue
        assert len(res.cands) == det.config.max_candidates  # the frame is full of change
        d = np.hypot(*(res.cands[:, :2] - ball_path(20)[f]).T)
        assert d.min() < 1.5, f
        assert np.argmin(d) < 3  # among the best


def test_hidden_ball_is_filled_along_the_trajectory():
    frames, truth = toy_video(40, hide=(22, 23, 24))
    tracker = BallTracker()
    tracks = run_tracker(frames, tracker)
    uv = tracks[["ball_u", "ball_v"]].to_numpy()
    assert tracks.loc[[22, 23, 24], "ball_visible"].all()
    err = np.hypot(*(uv[[22, 23, 24]] - ball_path(40)[[22, 23, 24]]).T)
    assert err.max() < 2.0
    assert tracker.stats["ball_filled"] >= 3


@pytest.mark.parametrize("fps, repeat_every, expected", [(25.0, 0, 25.0), (60.0, 6, 50.0)])
def test_the_trajectory_stage_gets_the_rate_of_distinct_frames(
    monkeypatch, fps, repeat_every, expected
):
    """The hole search is in seconds, so the ball stage tells the trajectory stage how many
    distinct frames a second it has: a 60 fps clip that repeats every 6th frame has 50. The
    jump over a cutaway (frames 20-29 not matchplay) does not count."""
    import courtnav.extract.ball as ball_module

    seen = {}
    real_link = ball_module.link_tracks

    def spy(*args, **kwargs):
        seen["rate"] = args[6] if len(args) > 6 else kwargs["frame_rate"]
        return real_link(*args, **kwargs)

    monkeypatch.setattr(ball_module, "link_tracks", spy)
    frames, _ = toy_video(42, repeat_every=repeat_every)
    tracker = BallTracker()
    rows = []
    for i, bgr in enumerate(frames):
        row = {"frame": i, "t": i / fps, "matchplay": not 20 <= i < 30}
        tracker.update(i, i / fps, bgr, row)
        rows.append(row)
    tracker.finish(pd.DataFrame(rows))
    assert seen["rate"] == pytest.approx(expected, rel=0.05)  # not 60, nor 25


def test_repeated_frames_copy_the_frame_they_repeat():
    frames, _ = toy_video(42, repeat_every=6)
    tracker = BallTracker()
    tracks = run_tracker(frames, tracker)
    rep = list(range(5, 42, 6))
    assert tracker.stats["duplicate_frames"] == len(rep)
    for f in rep:
        if tracks.loc[f - 1, "ball_visible"]:
            assert tracks.loc[f, "ball_u"] == tracks.loc[f - 1, "ball_u"]
            assert tracks.loc[f, "ball_v"] == tracks.loc[f - 1, "ball_v"]


def test_finish_keeps_the_ball_to_matchplay_frames():
    frames, _ = toy_video(40)
    tracker = BallTracker()
    rows = []
    for i, bgr in enumerate(frames):
        row = {"frame": i, "t": i / 25, "matchplay": i < 30}
        tracker.update(i, i / 25, bgr, row)
        rows.append(row)
        # update writes a provisional ball into the row, as the pipeline contract asks
        assert {"ball_u", "ball_v", "ball_visible"} <= set(row)
    tracks = tracker.finish(pd.DataFrame(rows))
    assert not tracks.loc[30:, "ball_visible"].any()
    assert tracks.loc[10:29, "ball_visible"].all()
    assert tracker.stats["ball_lost"] == int((~tracks.loc[:29, "ball_visible"]).sum())
    assert tracker.name == "ball"


def test_scene_cut_resets_the_detector():
    frames, _ = toy_video(16)
    det = ClassicDetector()
    for f in frames[:10]:
        det.detect(f)
    cut = det.detect(np.full_like(frames[0], 255))
    assert cut.status == "cut" and len(cut.cands) == 0
    assert det.detect(frames[10]).status == "cut"  # back from white: another cut
    assert det.detect(frames[11]).status == "warmup"


@pytest.mark.parametrize("repeat_every", [0, 4])
def test_warmup_frames_get_candidates_once_frames_follow(repeat_every):
    frames, truth = toy_video(16, repeat_every=repeat_every)
    det = ClassicDetector()
    warm = []
    for k, f in enumerate(frames):
        res = det.detect(f)
        if res.status in ("warmup", "cut"):
            warm.append(k)
            assert det.take_warmup() is None
        elif res.status == "ok":
            break
    late = det.take_warmup()
    assert det.take_warmup() is None  # once per shot
    assert late is not None and len(late) == len(warm) == det.config.max_gap
    for k, cands in zip(warm, late, strict=True):
        # The ball leads among the first frame's candidates, as it does in later frames.
        d = np.hypot(*(cands[:, :2] - truth[k]).T)
        assert d.min() < 1.0, (k, cands[:3])
        assert d[0] < 1.0


def test_tracker_finds_the_ball_from_the_first_frame_of_a_shot():
    frames, truth = toy_video(30)
    white = np.full_like(frames[0], 255)
    # A cut to white and back in the middle: each shot's first frames count again.
    video = [*frames[:12], white, *frames[12:]]
    true = np.vstack([truth[:12], [np.nan, np.nan], truth[12:]])
    tracks = run_tracker(video)
    uv = tracks[["ball_u", "ball_v"]].to_numpy()
    vis = tracks["ball_visible"].to_numpy(bool)
    near = vis & (np.nan_to_num(np.hypot(*(uv - true).T), nan=99.0) < 1.5)
    assert near[:3].all()  # the video's first frames
    assert near[13:16].all()  # the first frames after the cut
    scores = evaluate_ball(
        np.nan_to_num(uv), vis, np.nan_to_num(true), np.isfinite(true).all(axis=1), tol_px=2.0
    )
    assert scores["recall"] >= 0.95 and scores["precision"] >= 0.95


def test_a_detector_without_warmup_candidates_leaves_the_first_frames_empty():
    class PastOnly:
        def __init__(self):
            self.inner = ClassicDetector()

        def detect(self, bgr):
            return self.inner.detect(bgr)

        def reset(self):
            self.inner.reset()

    frames, _ = toy_video(20)
    tracks = run_tracker(frames, BallTracker(detector=PastOnly()))
    assert not tracks["ball_visible"].to_numpy(bool)[:3].any()


@pytest.mark.parametrize(
    ("width", "config", "expected"),
    [
        (1280, {}, 640),  # the size the thresholds were set at: 720p halved
        (640, {}, 640),  # never wider than the frame
        (480, {}, 480),
        (1920, {}, 960),  # 1080p: halved too, not cut to a third
        (3840, {}, 1920),
        (1920, {"max_downscale": float("inf")}, 640),
        (1920, {"work_width": 1280}, 1280),
    ],
)
def test_work_size_downscales_by_at_most_max_downscale(width, config, expected):
    assert DetectorConfig(**config).work_size(width) == expected


def test_a_1080p_frame_is_compared_at_half_its_width():
    frames, truth = toy_video(12)
    big = [cv2.resize(f, (1920, 1080), interpolation=cv2.INTER_LINEAR) for f in frames]
    det = ClassicDetector()
    for f in big:
        res = det.detect(f)
    assert det._hist[-1][0].shape == (540, 960)
    # Candidates and the camera come back in the frame's own pixels.
    d = np.hypot(*(res.cands[:, :2] - 3.0 * truth[-1] - 1.0).T)
    assert d.min() < 2.0


def test_a_cheaply_coded_repeat_counts_as_a_duplicate():
    """A repeat that the encoder coded with a little weak residue is a duplicate (for this
    video, where every distinct frame changes over a thousand pixels); a frame where only the
    ball moved is not, however few pixels change."""
    frames, _ = toy_video(24)
    rng = np.random.default_rng(9)
    det = ClassicDetector()
    for bgr in frames[:20]:
        det.detect(bgr)
    residue = frames[19].astype(np.int16)
    residue[rng.integers(0, 360, 80), rng.integers(0, 640, 80)] += 20
    repeat = det.detect(residue.clip(0, 255).astype(np.uint8))
    assert repeat.status == "duplicate"
    moved = frames[19].copy()
    cv2.circle(moved, (500, 80), 3, BALL_BGR, -1)
    assert det.detect(moved).status == "ok"


def test_frame_candidates_validate_the_camera():
    assert FrameCandidates(np.zeros((0, len(CAND_COLUMNS)))).camera.tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match="camera"):
        FrameCandidates(np.zeros((0, len(CAND_COLUMNS))), camera=(np.nan, 0.0))


def test_classic_detector_reports_the_camera_drift():
    frames, _ = toy_video(20, drift=(1.3, -0.6))
    det = ClassicDetector()
    camera = np.array([det.detect(f).camera for f in frames])
    # The canvas moves by -drift px per frame in the picture; the sub-pixel estimates from
    # half-size phase correlation run about 7 % short over 19 frames here, enough to tell a
    # ball from the scene (TrackConfig.min_speed_px).
    np.testing.assert_allclose(camera[-1] - camera[0], [-1.3 * 19, 0.6 * 19], rtol=0.12)


def test_detector_rejects_bad_frames():
    det = ClassicDetector()
    with pytest.raises(ValueError, match="bgr"):
        det.detect(np.zeros((100, 100), np.uint8))
    with pytest.raises(ValueError, match="bgr"):
        det.detect(np.zeros((100, 100, 3), np.float32))


# --- link_tracks on synthetic candidates ----------------------------------------------------------


def _cands(points: np.ndarray, rng: np.random.Generator, clutter: int = 6) -> list[np.ndarray]:
    """Per-frame candidates: the ball (score 2.5, where finite) among random weak clutter."""
    out = []
    for p in points:
        junk = np.column_stack(
            [
                rng.uniform(0, 1280, clutter),
                rng.uniform(0, 720, clutter),
                rng.uniform(0.2, 1.0, clutter),
            ]
        )
        rows = [junk] if not np.isfinite(p).all() else [np.r_[p, 2.5][None], junk]
        c = np.vstack(rows)
        out.append(np.column_stack([c, np.zeros((len(c), len(CAND_COLUMNS) - 3))]))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_link_tracks_picks_the_arc_among_clutter(seed):
    rng = np.random.default_rng(seed)
    path = 2 * ball_path(40)
    res = link_tracks(_cands(path, rng), np.zeros(40, bool), 1280)
    assert res.visible.all()
    assert np.hypot(*(res.uv - path).T).max() < 1e-6
    assert res.tracks == 1


def test_link_tracks_leaves_a_shoe_at_the_players_feet():
    """A white shoe: a strong, smooth, slow blob at the feet, taking frames that a weaker
    ball flight also crosses. Given the feet, the ball wins those frames."""
    rng = np.random.default_rng(5)
    n = 40
    ball = 2 * ball_path(n)
    feet = np.column_stack([300 + 1.5 * np.arange(n), np.full(n, 650.0)])
    shoe = feet + [12.0, -4.0] + 0.3 * np.sin(np.arange(n) / 3)[:, None]
    cands = _cands(ball, rng)
    for k in range(n):
        cands[k][0, 2] = 1.6  # the ball, fainter than the shoe
        row = np.zeros(len(CAND_COLUMNS))
        row[:3] = [*shoe[k], 2.4]
        cands[k] = np.vstack([cands[k], row])
    config = TrackConfig(min_speed_px=1.0, feet_px=30.0)
    blind = link_tracks(cands, np.zeros(n, bool), 1280, config)
    on_shoe = np.hypot(*(blind.uv - shoe).T) < 1.0
    assert on_shoe.sum() > n // 2  # the shoe's weight beats the ball where both run
    seen = link_tracks(cands, np.zeros(n, bool), 1280, config, feet=feet)
    assert seen.visible.all()
    assert np.hypot(*(seen.uv - ball).T).max() < 1e-6
    # No feet known (NaN) is the same as none given.
    unknown = link_tracks(cands, np.zeros(n, bool), 1280, config, feet=np.full((n, 2), np.nan))
    assert np.array_equal(np.nan_to_num(unknown.uv), np.nan_to_num(blind.uv))


def test_link_tracks_fills_short_gaps_only():
    rng = np.random.default_rng(3)
    path = 2 * ball_path(50)
    holed = path.copy()
    holed[[10, 11, 12]] = np.nan  # 3 frames: filled
    holed[30:38] = np.nan  # 8 frames: longer than max_gap, left empty
    config = TrackConfig(max_gap=4, bridge_gap_s=0.16)  # 4 frames at 25 fps
    res = link_tracks(_cands(holed, rng), np.zeros(50, bool), 1280, config)
    assert res.visible[[10, 11, 12]].all() and (res.source[[10, 11, 12]] == 2).all()
    assert np.hypot(*(res.uv[10:13] - path[10:13]).T).max() < 0.5
    assert not res.visible[31:37].any()
    # Bridged when the tracklets on both sides meet and the gap is within bridge_gap_s.
    bridged = link_tracks(_cands(holed, rng), np.zeros(50, bool), 1280, TrackConfig(max_gap=4))
    assert bridged.visible[30:38].all()
    assert np.hypot(*(bridged.uv[30:38] - path[30:38]).T).max() < 0.5


@pytest.mark.parametrize(("frame_rate", "bridged"), [(25.0, False), (50.0, True)])
def test_the_bridge_over_a_hole_is_in_seconds(frame_rate, bridged):
    """The top of a lob, 16 frames unseen: 0.64 s at 25 fps, too long for the 0.48 s bridge;
    0.32 s at 50 fps (the same flight filmed twice as often), bridged."""
    rng = np.random.default_rng(3)
    path = 2 * ball_path(60)
    holed = path.copy()
    holed[30:46] = np.nan
    config = TrackConfig(max_gap=4, gap_hole_s=0.0)
    res = link_tracks(_cands(holed, rng), np.zeros(60, bool), 1280, config, frame_rate=frame_rate)
    assert res.visible[30:46].all() == bridged
    assert not res.visible[30:46].any() or bridged


def test_link_tracks_removes_an_outlier():
    rng = np.random.default_rng(4)
    path = 2 * ball_path(30)
    bad = path.copy()
    bad[15] += (0.0, 7.5)  # a merged blob pulls the centroid away: inside the gate, off the fit
    res = link_tracks(_cands(bad, rng, clutter=0), np.zeros(30, bool), 1280)
    # Dropped (as an outlier, or never taken into a tracklet) and filled from the fit.
    assert res.source[15] == 2
    assert np.hypot(*(res.uv[15] - path[15])) < 0.5
    assert (res.source[np.arange(30) != 15] == 1).all()


@pytest.mark.parametrize(("bounce", "rest"), [(20.45, 0.6), (20.5, 0.7), (20.55, 0.9)])
def test_link_tracks_keeps_the_last_point_before_a_bounce(bounce, rest):
    """A far-court ball falls ever faster to a bounce at frame ``bounce``; growth takes the
    one frame seen after it, which leaves the fit. That point bends the fit of the last one
    before the bounce, so both were dropped; the last one is now judged again without it
    (render s901, frames 227-228)."""
    f = np.arange(24.0)
    path = np.column_stack([600 + 1.5 * f, 100 + 0.15 * f**2])
    at_bounce = 100 + 0.15 * bounce**2
    path[21, 1] = at_bounce - rest * 0.3 * bounce * (21 - bounce)  # rising again
    path[22:] = np.nan  # hidden by the far player
    res = link_tracks(_cands(path, np.random.default_rng(0)), np.zeros(24, bool), 1280)
    assert (res.source[:21] == 1).all()
    assert np.hypot(*(res.uv[20] - path[20])) < 0.5


def test_link_tracks_does_not_cross_a_break():
    rng = np.random.default_rng(5)
    path = 2 * ball_path(40)
    breaks = np.zeros(40, bool)
    breaks[20] = True
    holed = path.copy()
    holed[19:21] = np.nan
    res = link_tracks(_cands(holed, rng), breaks, 1280)
    assert not res.visible[19:21].any()  # not filled across the cut
    assert res.visible[:19].all() and res.visible[21:].all()


def test_link_tracks_ignores_an_edge_the_camera_carries():
    """A blob that moves exactly with the camera (a net post's edge as the camera pans) is
    tracked as motion by a still-camera model, and dropped once the camera is known."""
    rng = np.random.default_rng(7)
    n = 30
    camera = np.column_stack([4.0 * np.arange(n), -0.5 * np.arange(n)])
    post = np.array([600.0, 300.0]) + camera
    cands = _cands(post, rng, clutter=0)
    assert link_tracks(cands, np.zeros(n, bool), 1280).visible.all()
    assert not link_tracks(cands, np.zeros(n, bool), 1280, camera=camera).visible.any()
    # The ball in flight is measured against the scene too, and kept.
    ball = 2 * ball_path(n) + camera
    assert link_tracks(_cands(ball, rng), np.zeros(n, bool), 1280, camera=camera).visible.all()


def test_link_tracks_keeps_a_short_flight_after_a_hit():
    """Four frames of the ball after a hit (then hidden) are kept because they start where
    the incoming flight ends; the same four frames alone, away from any flight, are not."""
    rng = np.random.default_rng(8)
    f = np.arange(30.0)
    path = np.full((46, 2), np.nan)
    path[:30] = np.column_stack([300 + 10 * f, 400 - 6 * f])
    after = np.arange(1.0, 5.0)[:, None]
    path[30:34] = path[29] + after * (-12.0, -3.0)
    path[40:44] = (900.0, 200.0) + after * (-12.0, -3.0)
    res = link_tracks(_cands(path, rng), np.zeros(46, bool), 1280)
    assert (res.source[30:34] == 1).all()
    assert np.hypot(*(res.uv[30:34] - path[30:34]).T).max() < 1e-6
    assert not res.visible[40:44].any()


def _tracks_cands(
    tracks: list[tuple[np.ndarray, float]], n: int, rng: np.random.Generator, clutter: int = 6
) -> list[np.ndarray]:
    """Per-frame candidates of several paths (n, 2), each with its score (NaN rows: unseen),
    among random weak clutter."""
    out = []
    for f in range(n):
        rows = [
            np.column_stack(
                [
                    rng.uniform(0, 1280, clutter),
                    rng.uniform(0, 720, clutter),
                    rng.uniform(0.2, 1.0, clutter),
                ]
            )
        ]
        rows += [np.r_[pts[f], score][None] for pts, score in tracks if np.isfinite(pts[f]).all()]
        c = np.vstack(rows)
        out.append(np.column_stack([c, np.zeros((len(c), len(CAND_COLUMNS) - 3))]))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_link_tracks_bridges_the_top_of_a_toss_over_what_moves_meanwhile(seed):
    """The ball hangs unseen for 7 frames at the top of its arc while a weaker blob moves
    smoothly elsewhere; the selection fills the hole with that blob, but the flight into and
    out of the hole meets on one quadratic, so the hole is bridged and the blob dropped."""
    n = 40
    f = np.arange(n, dtype=np.float64)
    ball = np.column_stack([120 + 25 * f, 600 - 34 * f + 0.9 * f**2])  # top at frame 19
    seen = ball.copy()
    seen[16:23] = np.nan
    other = np.column_stack([300 + 9 * f, 650 - 2.0 * f])
    cands = _tracks_cands([(seen, 2.5), (other, 1.6)], n, np.random.default_rng(seed))
    res = link_tracks(cands, np.zeros(n, bool), 1280)
    assert res.visible.all()
    assert (res.source[16:23] == 2).all()
    assert np.hypot(*(res.uv - ball).T).max() < 1e-3


def test_link_tracks_bridges_past_a_bounce_inside_the_fit():
    """A gentle bounce that growth rides through leaves the tracklet's last fit window spanning
    it; the hole after it is bridged by one quadratic through the points after the bounce and
    those beyond the hole, not by the bent fit (which is 24 px off)."""
    n = 45
    f = np.arange(n, dtype=np.float64)
    after = f - 20
    v = np.where(after <= 0, 300 + 3 * after, 300 - 3 * after + 0.1 * after**2)
    ball = np.column_stack([100 + 20 * f, v])
    seen = ball.copy()
    seen[24:32] = np.nan  # 8 frames: more than max_gap, within bridge_gap_s
    res = link_tracks(
        _tracks_cands([(seen, 2.5)], n, np.random.default_rng(0)), np.zeros(n, bool), 1280
    )
    assert res.visible[24:32].all()
    assert np.hypot(*(res.uv[24:32] - ball[24:32]).T).max() < 0.5


def _hit_weak_bounce(start, incoming, weak, outgoing, n_weak: int, n_out: int):
    """A flight of 20 frames from ``start`` (px), a hit, ``n_weak`` frames of weak blobs, a
    bounce, and ``n_out`` frames after it; each piece ``((vx, vy), ay)`` in px per frame
    (squared). Returns (path, strong, weak_only), each (20 + n_weak + n_out, 2): the whole
    path, the path with the weak stretch NaN, and the weak stretch alone."""
    (vx, vy), ay = incoming
    f = np.arange(20, dtype=np.float64)
    before = np.asarray(start, dtype=np.float64) + np.column_stack([vx * f, vy * f + ay * f**2])
    (wx, wy), wy2 = weak
    g = np.arange(1.0, n_weak + 2)  # the weak frames, then the bounce
    after_hit = before[-1] + np.column_stack([wx * g, wy * g + wy2 * g**2])
    (ox, oy), oy2 = outgoing
    h = np.arange(float(n_out))
    after_bounce = after_hit[-1] + np.column_stack([ox * h, oy * h + oy2 * h**2])
    path = np.vstack([before, after_hit[:-1], after_bounce])
    strong = path.copy()
    strong[20 : 20 + n_weak] = np.nan
    weak_only = np.full_like(path, np.nan)
    weak_only[20 : 20 + n_weak] = after_hit[:-1]
    return path, strong, weak_only


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_link_tracks_finds_a_weak_flight_between_a_hit_and_a_bounce(seed):
    """Twelve frames of weak blobs (score 0.6: a ball beside a player, too cluttered to seed a
    tracklet) between a hit and a bounce are found because they lead into the flight after the
    bounce; the same weak flight elsewhere in the frame, meeting nothing, is not."""
    n = 60
    path, strong, weak_only = _hit_weak_bounce(
        (200, 500), ((10, -12), 0.3), ((-9, 6), 0.4), ((-9, -14), 0.4), 12, 28
    )
    decoy = weak_only + (500.0, -250.0)
    cands = _tracks_cands(
        [(strong, 2.5), (weak_only, 0.6), (decoy, 0.6)], n, np.random.default_rng(seed)
    )
    res = link_tracks(cands, np.zeros(n, bool), 1280)
    assert (res.source[20:32] == 1).all()
    assert np.hypot(*(res.uv - path).T).max() < 1e-6
    # With the search of the holes off, they are lost.
    off = link_tracks(cands, np.zeros(n, bool), 1280, TrackConfig(gap_hole_s=0.0))
    assert not off.visible[20:32].any()


@pytest.mark.parametrize("seed", [0, 1])
def test_the_hole_search_reaches_as_far_in_time_at_any_frame_rate(seed):
    """A weak flight of 30 frames between a hit and a bounce: 0.6 s at 50 distinct frames a
    second (a 60 fps broadcast that repeats every 6th frame), searched; 1.2 s at 25, longer
    than ``gap_hole_s`` (a ball unseen that long has left play), not searched."""
    n = 80
    _, strong, weak_only = _hit_weak_bounce(
        (300, 500), ((6, -8), 0.2), ((-5, 3), 0.1), ((-5, -9), 0.2), 30, 30
    )
    cands = _tracks_cands([(strong, 2.5), (weak_only, 0.6)], n, np.random.default_rng(seed))
    fast = link_tracks(cands, np.zeros(n, bool), 1280, frame_rate=50.0)
    assert (fast.source[20:50] == 1).all()
    slow = link_tracks(cands, np.zeros(n, bool), 1280, frame_rate=25.0)
    assert not slow.visible[25:45].any()
    with pytest.raises(ValueError, match="frame_rate"):
        link_tracks(cands, np.zeros(n, bool), 1280, frame_rate=0.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_link_tracks_drops_a_lone_end_point_after_misses(seed):
    """The ball hides behind a player at frame 30; four frames later growth, its gate at its
    widest, takes the player's blob 6 px off the path. That lone last point is dropped, so the
    run before it is not filled towards it (before: five filled frames, the last 4.4 px off)."""
    n = 45
    f = np.arange(n, dtype=np.float64)
    ball = np.column_stack([100 + 20 * f, 600 - 15 * f + 0.2 * f**2])
    seen = ball.copy()
    seen[30:] = np.nan
    blob = np.full((n, 2), np.nan)
    blob[34] = ball[34] + (0.0, 6.0)
    cands = _tracks_cands([(seen, 2.5), (blob, 1.5)], n, np.random.default_rng(seed))
    res = link_tracks(cands, np.zeros(n, bool), 1280)
    assert res.visible[:30].all()
    assert not res.visible[30:].any()
    # With lone_gap above the four missed frames, the blob is kept and the run filled towards it.
    loose = link_tracks(cands, np.zeros(n, bool), 1280, TrackConfig(lone_gap=5))
    assert loose.visible[30:35].all()


def test_link_tracks_rejects_bad_input():
    with pytest.raises(ValueError, match="breaks"):
        link_tracks([np.zeros((0, 8))], np.zeros(2, bool), 1280)
    with pytest.raises(ValueError, match="cands"):
        link_tracks([np.full((1, 8), np.nan)], np.zeros(1, bool), 1280)


# --- single frames and colour -----------------------------------------------------------------


def test_detect_single_finds_a_blob_not_a_line():
    rng = np.random.default_rng(6)
    img = _canvas(360, 640, rng)
    cv2.circle(img, (400 * 16, 123 * 16), 3 * 16, BALL_BGR, -1, cv2.LINE_AA, shift=4)
    cands = detect_single(img)
    assert cands.shape[1] == len(CAND_COLUMNS)
    d = np.hypot(cands[:, 0] - 400, cands[:, 1] - 123)
    assert d[0] < 1.0  # the best candidate is the ball, not the painted lines


def test_colour_needs_the_ball_colour_to_be_new():
    img = np.full((64, 64, 3), (40, 225, 215), np.uint8)  # everything is ball-coloured
    bg = img.copy()
    cfg = DetectorConfig()
    assert colour_score(img, np.array([[32.0, 32.0]]), cfg, background=bg)[0] == 0.0
    assert colour_score(img, np.array([[32.0, 32.0]]), cfg)[0] == 0.0  # ring says: surface
    grey = np.full((64, 64, 3), 120, np.uint8)
    cv2.circle(grey, (32, 32), 3, (40, 225, 215), -1)
    assert colour_score(grey, np.array([[32.0, 32.0]]), cfg)[0] == 1.0


# --- the TrackNet network ----------------------------------------------------------------------

TINY = (4, 8, 8, 8)


def test_tracknet_layout_mirrors_the_public_model():
    net = BallTrackerNet(TINY, 256)
    keys = set(net.state_dict())
    for k in range(1, 19):
        for part in (
            "block.0.weight",
            "block.0.bias",
            "block.2.weight",
            "block.2.bias",
            "block.2.running_mean",
            "block.2.running_var",
            "block.2.num_batches_tracked",
        ):
            assert f"conv{k}.{part}" in keys
    assert len(keys) == 18 * 7
    out = net(torch.rand(2, 9, 32, 48))
    assert out.shape == (2, 256, 32, 48)


def test_public_state_dict_loads_and_predicts_the_same(tmp_path):
    torch.manual_seed(0)
    net = BallTrackerNet(TINY, 256).eval()
    path = tmp_path / "tracknet.pt"
    torch.save(net.state_dict(), path)
    model = load_public_tracknet(path)
    assert model.config.widths == TINY and model.config.out_channels == 256
    assert (model.config.height, model.config.width) == (360, 640)
    x = np.random.default_rng(0).random((1, 9, 32, 48), dtype=np.float32)
    with torch.no_grad():
        want = net(torch.from_numpy(x)).argmax(dim=1).numpy() / 255.0
    np.testing.assert_allclose(model.predict(x), want)
    assert isinstance(load_ball_model(path), TrackNetModel)  # by content, not by suffix


@pytest.mark.parametrize("content", ["text", "missing", "shape", "tensorless"])
def test_wrong_model_files_raise_user_error(tmp_path, content):
    path = tmp_path / "model.pt"
    if content == "text":
        path.write_text("not a model")
    elif content == "missing":
        state = BallTrackerNet(TINY, 256).state_dict()
        del state["conv7.block.0.weight"]
        torch.save(state, path)
    elif content == "shape":
        state = BallTrackerNet(TINY, 256).state_dict()
        state["conv12.block.0.weight"] = torch.zeros(3, 3, 3, 3)
        torch.save(state, path)
    else:
        torch.save({"weights": [1, 2, 3]}, path)
    with pytest.raises(UserError, match=str(path)):
        load_ball_model(path)
    with pytest.raises(UserError, match="no such"):
        load_ball_model(tmp_path / "absent.pt")


def test_own_model_round_trip(tmp_path):
    torch.manual_seed(1)
    model = TrackNetModel(TrackNetConfig(widths=TINY, height=64, width=96), info={"a": 1})
    path = model.save(tmp_path / "ball.safetensors")
    back = load_ball_model(path)
    assert back.config == model.config and back.info == {"a": 1}
    x = np.random.default_rng(1).random((1, 9, 64, 96), dtype=np.float32)
    np.testing.assert_allclose(back.predict(x), model.predict(x), atol=1e-6)


def test_heat_candidates_centroid_in_frame_pixels():
    yy, xx = np.mgrid[0:90, 0:160]
    heat = np.exp(-((xx - 40.0) ** 2 + (yy - 30.0) ** 2) / (2 * 2.0**2)).astype(np.float32)
    c = heat_candidates(heat, 0.5, (720, 1280))
    assert len(c) == 1 and c.shape[1] == len(CAND_COLUMNS)
    # network pixel 40 -> frame pixel (40 + 0.5) * 8 - 0.5
    np.testing.assert_allclose(c[0, :2], [(40.5) * 8 - 0.5, (30.5) * 8 - 0.5], atol=1e-3)
    assert heat_candidates(np.zeros((90, 160), np.float32), 0.5, (720, 1280)).shape == (0, 9)


def test_network_detector_feeds_the_tracker():
    model = TrackNetModel(TrackNetConfig(widths=TINY, height=64, width=96))
    frames, _ = toy_video(8)
    tracker = BallTracker(detector=NetworkDetector(model))
    tracks = run_tracker(frames, tracker)
    assert len(tracks) == 8 and tracker.stats["frames"] == 8
    res = NetworkDetector(model).detect(frames[0])
    assert isinstance(res, FrameCandidates) and res.cands.shape[1] == len(CAND_COLUMNS)


def test_make_ball_tracker(tmp_path):
    assert isinstance(make_ball_tracker().detector, ClassicDetector)
    path = TrackNetModel(TrackNetConfig(widths=TINY)).save(tmp_path / "m.safetensors")
    assert isinstance(make_ball_tracker(str(path)).detector, NetworkDetector)
    assert isinstance(make_ball_tracker(config=BallConfig()), BallTracker)


# --- the command line -------------------------------------------------------------------------


def test_cli_train_rejects_a_missing_match(tmp_path):
    from typer.testing import CliRunner

    from courtnav.cli.ball import app

    result = CliRunner().invoke(
        app, ["train", str(tmp_path / "none"), "--out", str(tmp_path / "m.safetensors")]
    )
    assert result.exit_code != 0
    assert isinstance(result.exception, UserError)


def test_cli_track_writes_the_ball_of_every_frame(tmp_path):
    import json

    import av
    from typer.testing import CliRunner

    from courtnav.cli.ball import app

    frames, truth = toy_video(30)
    video = tmp_path / "toy.mp4"
    with av.open(str(video), "w") as container:
        stream = container.add_stream("libx264", rate=25)
        stream.width, stream.height, stream.pix_fmt = 640, 360, "yuv420p"
        stream.options = {"crf": "12"}
        for i, bgr in enumerate(frames):
            frame = av.VideoFrame.from_ndarray(bgr, format="bgr24")
            frame.pts = i
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))
    out = tmp_path / "sub" / "ball.csv"
    result = CliRunner().invoke(app, ["track", str(video), "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output.strip().splitlines()[-1])
    assert summary["csv"] == str(out) and summary["frames"] == 30
    table = pd.read_csv(out)
    assert list(table.columns) == ["frame", "t", "ball_u", "ball_v", "ball_visible"]
    assert table["frame"].tolist() == list(range(30))
    seen = table["ball_visible"].to_numpy(bool)
    err = np.hypot(*(table[["ball_u", "ball_v"]].to_numpy()[seen] - truth[seen]).T)
    assert seen.mean() >= 0.9 and np.median(err) < 1.0


# --- slow: synthetic broadcasts from the renderer -------------------------------------------------


def _render(tmp_path: Path, style: str, seed: int, minutes: float) -> Path:
    from typer.testing import CliRunner

    from courtnav.cli.main import app

    out = tmp_path / f"{style}_{seed}"
    result = CliRunner().invoke(
        app,
        [
            "synth",
            "match",
            "--out",
            str(out),
            "--minutes",
            str(minutes),
            "--seed",
            str(seed),
            "--style",
            style,
            "--size",
            "1280x720",
        ],
    )
    assert result.exit_code == 0, result.output
    return out


def _evaluate_match(match: Path, tracker: BallTracker) -> dict:
    from courtnav.extract.media import iter_frames

    truth = pd.read_parquet(match / "truth.parquet").set_index("frame")
    rows = []
    for i, t, bgr in iter_frames(match / "match.mp4"):
        row = {"frame": i, "t": t, "matchplay": truth.loc[i, "scene"] == "matchplay"}
        tracker.update(i, t, bgr, row)
        rows.append(row)
    tracks = tracker.finish(pd.DataFrame(rows))
    truth = truth.loc[tracks["frame"]]
    mp = (truth["scene"] == "matchplay").to_numpy()
    tv = truth["ball_visible"].to_numpy(bool) & mp
    tuv = np.where(tv[:, None], truth[["ball_u", "ball_v"]].to_numpy(), 0.0)
    uv = tracks[["ball_u", "ball_v"]].to_numpy()
    vis = tracks["ball_visible"].to_numpy(bool) & mp
    return evaluate_ball(np.nan_to_num(uv), vis, tuv, tv, tol_px=4.0)


@pytest.mark.slow
def test_classic_tracker_on_a_held_out_synthetic_match(tmp_path):
    """The held-out style, a seed never used in development: precision and recall within
    4 px on matchplay frames (the issue asks 0.95; see the report for what it reaches)."""
    match = _render(tmp_path, "indoor_grey", 4242, 1.0)
    scores = _evaluate_match(match, BallTracker())
    print(scores)
    assert scores["n_truth"] > 200
    # Measured here: precision 0.982, recall 0.991. On the held-out indoor_grey renders of
    # seeds 901, 903, 905 and 907 (1.5 minutes each): precision 0.981-0.995, recall
    # 0.951-0.987 (docs/results.md).
    assert scores["precision"] >= 0.95 and scores["recall"] >= 0.95


@pytest.mark.slow
def test_tracknet_trains_briefly_on_synthetic_frames(tmp_path):
    from courtnav.extract.tracknet import BallTrainConfig, train_tracknet

    match = _render(tmp_path, "green_hard", 77, 0.5)
    epochs = []
    model = train_tracknet(
        [match],
        training=BallTrainConfig(epochs=10, samples_per_match=160),
        progress=lambda *a: epochs.append(a),
    )
    print(model.info["val_f1"], model.info["history"])
    assert len(epochs) == 10
    assert model.info["val_loss"] < model.info["history"][0]["val_loss"] * 1.01
    back = load_ball_model(model.save(tmp_path / "ball.safetensors"))
    assert back.info["val_f1"] == model.info["val_f1"]
    assert model.info["val_f1"] > 0.3


# --- real footage (../shared/real) ------------------------------------------------------------


def _yolo_ball(label: Path, width: int, height: int) -> tuple[float, float] | None:
    parts = label.read_text().split()
    if len(parts) < 5:
        return None
    cx, cy = float(parts[1]), float(parts[2])
    return cx * width - 0.5, cy * height - 0.5


@pytest.mark.real
def test_single_frame_detector_on_real_broadcast_frames(real):
    """Single real frames: no motion, so only the appearance detector runs. The ball must be
    among its candidates (the ones the trajectory stage would choose from) in most frames."""
    labels = sorted(glob.glob(str(real / "tennis/ball_frames/*/labels/*.txt")))[::4]
    found = total = 0
    for lab in labels:
        img = cv2.imread(lab.replace("labels", "images").rsplit(".", 1)[0] + ".jpg")
        ball = _yolo_ball(Path(lab), img.shape[1], img.shape[0])
        if img is None or ball is None:
            continue
        c = detect_single(img, max_candidates=24)
        total += 1
        found += bool(len(c)) and np.hypot(c[:, 0] - ball[0], c[:, 1] - ball[1]).min() <= 5
    assert total > 100
    # Measured: 0.75 on these 132 frames (0.72 on all 526; the best candidate alone: 0.08).
    assert found / total >= 0.7


# The ball's pixel in frames of the shared ATP clips (frame, u, v), checked by eye on 4x
# crops to within 5 px (bench/check_ball_real.py): the first frames of each clip, which the
# detector compares with the frames after them, and fast balls whose faint streak only a
# 1080p frame compared at 960 px (not 640) scores high enough to track.
HAND_CHECKED_BALLS = {
    "atp_artlabss_4": [
        (3, 942.9, 425.1),
        (6, 1043.5, 405.6),
        (9, 1158.9, 391.5),
        (12, 1219.5, 391.2),
        (15, 1281.4, 317.1),
        (18, 1314.6, 261.9),
    ],
    "atp_artlabss_5": [
        (6, 1087.3, 599.9),
        (30, 1040.4, 246.9),
        (33, 1039.8, 244.2),
        (36, 1039.5, 245.8),
        (39, 1039.7, 251.8),
        (42, 1041.0, 264.9),
        (45, 1041.5, 275.4),
        (48, 1043.3, 270.3),
        (51, 1045.7, 251.5),
        (54, 1049.4, 230.9),
        (81, 528.3, 729.1),
        (84, 438.6, 751.0),
    ],
    "atp_artlabss_6": [
        (0, 1279.9, 591.7),
        (3, 1340.2, 605.7),
        (6, 1401.1, 631.6),
        (9, 1463.1, 670.6),
    ],
    "atp_artlabss_8": [(3, 677.4, 594.4), (6, 652.9, 610.4), (159, 689.5, 130.5)],
    "atp_vienna_a": [(0, 1006.1, 369.8), (6, 1027.3, 337.9)],
    "atp_vienna_b": [
        (0, 1182.9, 202.1),
        (6, 1179.2, 190.3),
        (180, 775.2, 147.9),
        (186, 803.1, 200.4),
        (192, 830.5, 261.6),
        (198, 857.7, 333.9),
        (294, 973.6, 422.9),
    ],
}


@pytest.mark.real
@pytest.mark.slow
def test_classic_tracker_on_hand_checked_real_tennis_frames(real):
    """Measured: all 34 found (session 5's tracker, without either change: none)."""
    from courtnav.extract.media import iter_frames

    found = total = 0
    for name, balls in HAND_CHECKED_BALLS.items():
        clip = real / "tennis" / "clips" / f"{name}.mp4"
        tracks = BallTracker().track(iter_frames(clip))  # one frame at a time: 1080p
        uv = tracks[["ball_u", "ball_v"]].to_numpy()
        vis = tracks["ball_visible"].to_numpy(bool)
        for frame, u, v in balls:
            found += bool(vis[frame] and math.hypot(uv[frame, 0] - u, uv[frame, 1] - v) <= 5.0)
            total += 1
    assert found >= 0.9 * total, (found, total)


@pytest.mark.real
@pytest.mark.slow
def test_with_the_player_stage_the_near_players_shoe_is_no_ball(real):
    """Vienna b, frames 300-320: the ball flies toward the near player while his white shoe
    moves below it; alone, the ball stage took the shoe (a long, strong tracklet), with the
    player stage's foot point it keeps to the ball (checked by eye, 5 px)."""
    from courtnav.extract.media import iter_frames
    from courtnav.extract.pipeline import ExtractConfig, default_frame_stages, run_frame_stages

    clip = real / "tennis" / "clips" / "atp_vienna_b.mp4"
    stages = default_frame_stages(ExtractConfig(oracle=("hits",)))
    tracks = run_frame_stages(iter_frames(clip), stages)
    uv = tracks[["ball_u", "ball_v"]].to_numpy()
    for frame, ball in ((306, (972.2, 378.7)), (312, (971.0, 367.2))):
        assert math.hypot(*(uv[frame] - ball)) <= 5.0, (frame, uv[frame])
    shoe = np.array([1001.7, 608.0])  # where the ball stage alone put the ball at frame 318
    seen = tracks["ball_visible"].to_numpy(bool)
    assert not seen[318] or math.hypot(*(uv[318] - shoe)) > 20.0


@pytest.mark.real
@pytest.mark.slow
def test_classic_tracker_on_real_badminton_rallies(real):
    """Shuttle labels on BWF rallies: the tracker's precision and recall within 5 px."""
    from courtnav.extract.media import iter_frames

    tp = n_pred = n_truth = 0
    for csv in sorted(glob.glob(str(real / "badminton/*.csv")))[:8]:
        lab = pd.read_csv(csv).set_index("Frame")
        tracker = BallTracker()
        size = None
        for i, t, bgr in iter_frames(csv[:-4] + ".mp4"):
            tracker.update(i, t, bgr, {})
            size = bgr.shape[:2]
        uv, vis, _ = tracker.track_arrays()
        lab = lab.reindex(np.asarray(tracker._frames))
        tv = lab["Ball"].fillna(0).to_numpy() == 1
        tuv = np.column_stack(
            [lab["x"].to_numpy() * size[1] - 0.5, lab["y"].to_numpy() * size[0] - 0.5]
        )
        r = evaluate_ball(np.nan_to_num(uv), vis, np.nan_to_num(tuv), tv, tol_px=5.0)
        tp, n_pred, n_truth = tp + r["tp"], n_pred + r["n_pred"], n_truth + r["n_truth"]
    assert n_truth > 1000
    # Measured (first 8 clips): precision 0.84, recall 0.56; all 33: 0.79, 0.54. Of the
    # labelled frames, 16 % repeat the frame before and 63 % have a candidate within 5 px:
    # the detector, not the linking, bounds the recall here.
    assert tp / n_pred >= 0.78 and tp / n_truth >= 0.52


def test_a_one_point_tracklet_meets_by_the_other_side_only():
    from courtnav.extract.ball import _meet, _Tracklet

    frames = [10, 11, 12, 13, 14]
    flight = _Tracklet(frames, [0] * 5, [np.array([100.0 + 5 * k, 200.0]) for k in range(5)])
    on_path = _Tracklet([15], [0], [np.array([125.0, 200.0])])
    off_path = _Tracklet([15], [0], [np.array([125.0, 260.0])])
    segment = np.zeros(20, int)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no mean of an empty slice
        assert _meet(flight, on_path, segment, 1.0, TrackConfig())
        assert not _meet(flight, off_path, segment, 1.0, TrackConfig())
        assert not _meet(on_path, off_path, segment, 1.0, TrackConfig())


# --- re-detection near the predicted path ---------------------------------------------------


@functools.lru_cache(maxsize=4)
def crossing_video(
    colour: tuple[int, int, int], n: int = 45, seed: int = 1
) -> tuple[list[np.ndarray], np.ndarray]:
    """A small disc (the ball, radius 3 px) flying across a 640x360 court and in front of a
    larger, textured, slowly moving blob (a player) in frames ~18-31. Frames are cached."""
    rng = np.random.default_rng(seed)
    canvas = _canvas(360, 640, rng)
    blocks = rng.integers(30, 130, (25, 20)).astype(np.uint8)
    body = np.dstack([cv2.resize(blocks, (80, 100), interpolation=cv2.INTER_NEAREST)] * 3)
    frames, truth = [], []
    for f in range(n):
        img = canvas.copy()
        x0 = 260 + 2 * f
        img[150:250, x0 : x0 + 80] = body
        uv = np.array([150.0 + 8 * f, 230.0 - 3.0 * f + 0.08 * f**2])
        centre = (int(round(uv[0] * 16)), int(round(uv[1] * 16)))
        cv2.circle(img, centre, 3 * 16, colour, -1, cv2.LINE_AA, shift=4)
        noise = rng.normal(0, 1.5, img.shape)
        frames.append((img + noise).clip(0, 255).astype(np.uint8))
        truth.append(uv)
    return frames, np.asarray(truth)


def test_redetect_splits_the_ball_from_the_blob_it_is_merged_into():
    frames, truth = crossing_video((230, 230, 230))
    det = ClassicDetector()
    merged = found = 0
    for f, bgr in enumerate(frames):
        cands = det.detect(bgr).cands
        d = np.hypot(cands[:, 0] - truth[f, 0], cands[:, 1] - truth[f, 1])
        over_body = 260 + 2 * f <= truth[f, 0] <= 340 + 2 * f  # crossing_video's player
        if f < 18 or not over_body or (len(d) and d.min() <= 4):
            continue
        # The ball is part of the player's blob of change: no candidate of its own.
        merged += 1
        row = det.redetect(0, truth[f] + (2.0, -1.5), 6.0, 6.0)
        assert row is not None and row.shape == (len(CAND_COLUMNS),)
        found += np.hypot(*(row[:2] - truth[f])) <= 1.5
    assert merged >= 3 and found == merged
    # Earlier frames are searched from the buffer; plain court and unkept frames give nothing.
    assert det.redetect(3, truth[41] + (1.0, 1.0), 6.0, 6.0) is not None
    assert det.redetect(0, np.array([40.0, 40.0]), 6.0, 6.0) is None
    assert det.redetect(500, truth[10], 6.0, 6.0) is None
    off = ClassicDetector(DetectorConfig(redetect_frames=0))
    for bgr in frames[:10]:
        off.detect(bgr)
    assert off.redetect(0, truth[9], 6.0, 6.0) is None


def test_tracker_with_redetection_keeps_the_ball_in_front_of_a_player():
    frames, truth = crossing_video(BALL_BGR)
    errs = {}
    for on in (False, True):
        tracker = BallTracker(BallConfig(redetect=RedetectConfig(enabled=on)))
        out = run_tracker(frames, tracker)
        uv = out[["ball_u", "ball_v"]].to_numpy()
        errs[on] = np.hypot(*(uv - truth).T)[18:32]
        assert (tracker.stats["redetected"] > 0) == on
    # Beside the player the ball's blob is too cluttered for the trajectory stage alone.
    assert np.mean(errs[False] <= 2.0) < 0.5
    assert np.mean(errs[True] <= 2.0) >= 0.9


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"min_ratio": 0.5}, "min_ratio"),
        ({"score": 0.0}, "score"),
        ({"max_run": 0}, "max_run"),
        ({"max_tracks": 0}, "max_tracks"),
        ({"max_misses": -1}, "max_misses"),
        ({"enabled": 1}, "enabled"),
        ({"seed_score": float("nan")}, "seed_score"),
        ({"contrast_frac": 1.5}, "contrast_frac"),
        ({"min_points": 2}, "min_points"),
        ({"max_new": 0}, "max_new"),
        ({"min_track_score": -1.0}, "min_track_score"),
    ],
)
def test_redetect_config_validates(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RedetectConfig(**kwargs)


def test_redetected_candidates_stay_below_the_seed_score():
    with pytest.raises(ValueError, match="gap_mean_score"):
        BallConfig(redetect=RedetectConfig(score=0.9))
    with pytest.raises(ValueError, match="gap_mean_score"):
        BallConfig(track=TrackConfig(gap_mean_score=0.3))
    with pytest.raises(ValueError, match="redetect_frames"):
        DetectorConfig(redetect_frames=-1)


@pytest.mark.parametrize("off_px", [4.0, 4.5])
def test_growth_gives_up_a_point_off_the_ball_that_bent_its_fit(off_px):
    # A ball slowing towards the top of its arc, whose blob in frame 12 sits a few px off it
    # (merged with something beside it): the fit through that point bends away from the ball,
    # and growth must not stop there (leaving the rest to a second tracklet) but drop it.
    n = 30
    t = np.arange(n, dtype=float)
    ball = np.column_stack([600 - 2.4 * t, 260 - 12.0 * t + 0.35 * t**2])
    cands = [np.array([[*ball[f], 2.5]]) for f in range(n)]
    cands[12] = np.array([[ball[12, 0] + 1.0, ball[12, 1] + off_px, 0.9]])
    r = link_tracks(cands, np.zeros(n, bool), 1280)
    assert r.tracks == 1
    assert 12 not in r.tracklets[0].frames
    assert r.visible.all()
    assert np.hypot(*(r.uv - ball).T).max() < 1.0
