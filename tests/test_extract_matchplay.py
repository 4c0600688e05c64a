"""The matchplay filter: features, clustering, the cluster choice, segments and scores."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.extract.matchplay import (
    N_LINE_FEATURES,
    MatchplayConfig,
    MatchplayFilter,
    classify,
    court_lines,
    evaluate_matchplay,
    fit_predict,
    is_court_like,
    preprocess,
    segments_of,
    smooth_segments,
)
from courtnav.geometry import look_at
from courtnav.geometry.court import HALF_LENGTH
from courtnav.synth import CutawayRenderer, FrameState, MatchplayRenderer, get_style, replay_badge
from courtnav.synth.director import frame_court, replay_cameras, replay_view

W, H = 640, 360
# The test broadcasts keep a few frames a second: the shots' lengths in time are realistic,
# the frame count is small.
FPS = 4.0
SHOTS = (
    ("matchplay", 7.0),
    ("closeup", 3.0),
    ("matchplay", 5.0),
    ("crowd", 3.0),
    ("replay", 5.0),  # from behind the far baseline: a court in perspective too
    ("graphic", 3.0),
    ("matchplay", 5.0),
)
DEV_STYLES = ("olympic_blue", "green_hard", "clay")


def _state(t: float) -> FrameState:
    """Both players drifting along their baselines, the ball in a slow arc between them."""
    near_x, far_x = 2.5 * math.sin(0.4 * t), -2.0 * math.sin(0.3 * t + 1.0)
    phase = (t % 2.0) / 2.0
    ball = np.array(
        [
            near_x + (far_x - near_x) * phase,
            -11.0 + 22.0 * phase,
            0.5 + 3.0 * math.sin(math.pi * phase),
        ]
    )
    return FrameState(
        t=t,
        ball_position=ball,
        ball_velocity=np.array([0.0, 11.0, 0.0]),
        players=np.array([[near_x, -12.6, math.pi / 2, 0, 0], [far_x, 12.6, -math.pi / 2, 0, 0]]),
        swing=np.array([0.0, 0.0]),
        handedness=np.array([1.0, -1.0]),
        score_text="6-4 2-1 30-15",
        server=0,
    )


@cache
def broadcast(style: str, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A short broadcast of SHOTS rendered with the synth renderers: the frames' features
    (F, D) and their scene labels (F,). The main camera follows play from a fixed centre."""
    rng = np.random.default_rng(seed)
    centre = np.array([0.0, -HALF_LENGTH - 21.0, 10.0])
    aim_y, hfov = frame_court(centre, W, H, span=0.65, far_v=0.24)
    main = MatchplayRenderer(style, W, H, seed, fps=FPS)
    other = MatchplayRenderer(style, W, H, seed + 1, fps=FPS)
    cutaways = CutawayRenderer(get_style(style), W, H, seed + 2)
    replay_base = replay_cameras(W, H, rng)[0]
    features, scenes = [], []
    t = 0.0
    for kind, seconds in SHOTS:
        shot_seed = int(rng.integers(2**31))
        n = round(seconds * FPS)
        for k in range(n):
            t += 1.0 / FPS
            state = _state(t)
            if kind == "matchplay":
                aim = np.array([0.35 * state.players[:, 0].mean(), aim_y, 0.0])
                image = main.render(look_at(centre, aim, hfov, W, H, k1=-0.02), state).image
            elif kind == "replay":
                camera = replay_view(replay_base, state.ball_position)
                image = replay_badge(other.render(camera, state).image, get_style(style))
            else:
                image = cutaways.render(kind, k / FPS, shot_seed, seconds)
            features.append(preprocess(image))
            scenes.append(kind)
    return np.stack(features), np.array(scenes)


# ----------------------------------------------------------------------------------------------
# Synthetic broadcasts
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("style", DEV_STYLES)
def test_synthetic_broadcast_accuracy(style):
    features, scenes = broadcast(style)
    result = fit_predict(features, FPS)
    scores = evaluate_matchplay(result.matchplay, scenes)
    assert scores["accuracy"] >= 0.98, (scores, result.explanation)
    # The replay shows the court too: the court-line test alone would keep it.
    assert not result.matchplay[scenes == "replay"].any()
    assert result.matchplay_cluster >= 0
    assert len(result.segments) == 3  # the three main-camera shots
    assert "match play" in result.explanation


def test_court_line_test_tells_courts_from_cutaways():
    features, scenes = broadcast("olympic_blue")
    court = is_court_like(features)
    assert court[scenes == "matchplay"].mean() >= 0.9
    for kind in ("closeup", "crowd", "graphic"):
        assert court[scenes == kind].mean() <= 0.2, kind


def test_all_matchplay_keeps_every_frame():
    features, scenes = broadcast("green_hard")
    first = features[scenes == "matchplay"][: round(7 * FPS)]  # the first shot only
    result = fit_predict(first, FPS)
    assert result.matchplay.all()
    assert result.segments == [(0, len(first))]
    assert len(result.matchplay_clusters) >= 1


def test_no_court_keeps_nothing():
    features, scenes = broadcast("clay")
    result = fit_predict(features[np.isin(scenes, ["closeup", "crowd", "graphic"])], FPS)
    assert not result.matchplay.any()
    assert result.matchplay_cluster == -1
    assert result.segments == []
    assert "no match play" in result.explanation


def test_deterministic():
    features, _ = broadcast("olympic_blue")
    a, b = fit_predict(features, FPS), fit_predict(features.copy(), FPS)
    np.testing.assert_array_equal(a.matchplay, b.matchplay)
    np.testing.assert_array_equal(a.labels, b.labels)
    assert a.explanation == b.explanation


def test_sampled_fit_assigns_the_rest():
    """Fitting on a sample of the frames and assigning the rest gives the same answer."""
    features, scenes = broadcast("clay")
    full = fit_predict(features, FPS)
    sampled = fit_predict(features, FPS, MatchplayConfig(sample_size=40))
    assert sampled.stats["sample"] == 40
    assert evaluate_matchplay(sampled.matchplay, scenes)["accuracy"] >= 0.98
    assert (sampled.matchplay == full.matchplay).mean() >= 0.98


def _court_view(shift: float) -> np.ndarray:
    """The pixels (P,) of a smooth court-like picture, panned by `shift` (in half-widths)."""
    cfg = MatchplayConfig()
    u = np.linspace(-1.0, 1.0, cfg.width)[None, :]
    v = np.linspace(0.0, 1.0, cfg.height)[:, None]
    return np.exp(-(((u - shift) / (0.25 + 0.3 * v)) ** 2)).ravel()


COURT_LINES = [6, 2, 2, 1]  # line numbers that say court-like


def _drifting_court(n: int, jump: bool) -> np.ndarray:
    """Features of one court view panning steadily across the frame over n frames (under
    0.01 RMS a frame, 0.68 RMS end to end), or (jump) cutting halfway between its first and
    last position."""
    shifts = np.linspace(-0.6, 0.6, n)
    if jump:
        shifts = np.where(np.arange(n) < n // 2, -0.6, 0.6)
    return np.stack([np.concatenate([_court_view(s), COURT_LINES]) for s in shifts]).astype(
        np.float32
    )


def test_similar_view_from_another_camera_is_dropped():
    """A shot of another camera whose picture is close to the main view (0.13 RMS: inside the
    bandwidth, so in the main cluster) sits to one side of the mode for its whole length."""
    rng = np.random.default_rng(0)
    parts = [(0.0, 250), (0.1, 60), (0.0, 250), (0.1, 60), (0.0, 250)]
    frames, main = [], []
    for shift, n in parts:
        for i in range(n):
            pan = 0.03 * math.sin(i / 20)  # the main camera follows play a little
            pixels = _court_view(shift + pan) + rng.normal(0, 0.01, MatchplayConfig().n_pixels)
            frames.append(np.concatenate([pixels, COURT_LINES]))
            main.append(shift == 0.0)
    features, main = np.stack(frames).astype(np.float32), np.array(main)
    result = fit_predict(features, 25.0, MatchplayConfig(bandwidth=0.2))
    assert len(result.clusters) == 1
    np.testing.assert_array_equal(result.matchplay, main)
    assert result.stats["off_centre_frames"] == 120
    assert "off its centre" in result.explanation
    lenient = fit_predict(features, 25.0, MatchplayConfig(bandwidth=0.2, min_run_radius=0.5))
    assert lenient.matchplay.all()


def test_split_view_kept_when_the_camera_pans_into_it():
    fixed = MatchplayConfig(bandwidth=0.1, min_bandwidth=0.05)
    panning = fit_predict(_drifting_court(200, jump=False), 25.0, fixed)
    assert len(panning.clusters) >= 3  # Mean Shift splits the pan...
    assert len(panning.matchplay_clusters) == len(panning.clusters)  # ...and all of it is kept
    assert panning.matchplay.all()
    assert "without a cut" in panning.explanation
    cut = fit_predict(_drifting_court(200, jump=True), 25.0, fixed)
    assert len(cut.clusters) == 2
    assert cut.matchplay_clusters == (cut.matchplay_cluster,)  # a cut is another shot
    assert cut.matchplay.sum() == 100


def test_filter_object_and_classify_agree():
    features, scenes = broadcast("olympic_blue")
    filt = MatchplayFilter()
    np.testing.assert_array_equal(
        filt.fit_predict(features, FPS).matchplay, fit_predict(features, FPS).matchplay
    )
    image = np.full((H, W, 3), 90, np.uint8)
    np.testing.assert_array_equal(filt.preprocess(image), preprocess(image))
    # classify on raw frames: a flat grey clip has no court, so nothing is match play.
    assert not classify(np.stack([image] * 12), fps=FPS).any()


# ----------------------------------------------------------------------------------------------
# Per-frame features
# ----------------------------------------------------------------------------------------------


def test_preprocess_shape_range_and_exposure_invariance():
    cfg = MatchplayConfig()
    yy, xx = np.mgrid[0:720, 0:1280]
    grey = 60 + 80 * np.sin(xx / 150.0) ** 2 + 60 * (yy / 720.0)  # a smooth scene, 60..200
    image = np.repeat(grey[..., None], 3, axis=2).astype(np.uint8)
    f = preprocess(image, cfg)
    assert f.shape == (cfg.feature_dim,) and f.dtype == np.float32
    pixels = f[: cfg.n_pixels]
    assert pixels.min() >= 0.0 and pixels.max() <= 1.0
    # Rescaling the intensity makes a darker exposure of the same frame look the same.
    darker = (image.astype(np.float32) * 0.7).astype(np.uint8)
    assert np.sqrt(np.mean((preprocess(darker, cfg)[: cfg.n_pixels] - pixels) ** 2)) < 0.02
    flat = preprocess(np.full((360, 640, 3), 128, np.uint8), cfg)
    assert np.all(flat[: cfg.n_pixels] == 0.0) and np.all(flat[-N_LINE_FEATURES:] == 0.0)


def test_court_lines_find_a_drawn_trapezoid():
    import cv2

    grey = np.full((90, 160), 70, np.uint8)
    for a, b in (
        ((30, 80), (60, 20)),
        ((130, 80), (100, 20)),
        ((30, 80), (130, 80)),
        ((60, 20), (100, 20)),
        ((45, 50), (115, 50)),
    ):
        cv2.line(grey, a, b, 200, 1)
    lines = court_lines(grey)
    assert lines[0] >= 2 and lines[1] >= 1 and lines[2] >= 1 and lines[3] == 1.0
    # The same lines without perspective (a grid, like a graphic's table) are no court.
    grid = np.full((90, 160), 70, np.uint8)
    for x in (30, 80, 130):
        cv2.line(grid, (x, 10), (x, 80), 200, 1)
    for y in (10, 45, 80):
        cv2.line(grid, (30, y), (130, y), 200, 1)
    assert court_lines(grid)[3] == 0.0


# ----------------------------------------------------------------------------------------------
# Segments
# ----------------------------------------------------------------------------------------------


def test_segment_rule_examples():
    fps = 10.0  # min_run 0.5 s = 5 frames, min_segment 2 s = 20 frames
    keep = np.zeros(100, bool)
    keep[10:60] = True
    keep[30:33] = False  # a 3-frame dropout inside a segment: filled
    keep[80:83] = True  # a 3-frame blip: removed
    out = smooth_segments(keep, fps)
    assert segments_of(out) == [(10, 60)]
    keep = np.zeros(100, bool)
    keep[40:52] = True  # 1.2 s of match play between cutaways: dropped
    assert not smooth_segments(keep, fps).any()
    short = np.ones(12, bool)  # a whole clip shorter than min_segment is kept
    assert smooth_segments(short, fps).all()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.booleans(), min_size=1, max_size=300), st.integers(1, 8), st.integers(0, 6))
def test_segment_rule_properties(bits, run_frames, extra):
    keep = np.repeat(np.array(bits), 3)
    fps = 10.0
    min_run_s, min_segment_s = run_frames / fps, (run_frames + extra) / fps
    out = smooth_segments(keep, fps, min_run_s, min_segment_s)
    for start, end in segments_of(out):
        assert end - start >= round(min_segment_s * fps) or end - start == len(out)
    # Applying the rule again changes nothing.
    np.testing.assert_array_equal(smooth_segments(out, fps, min_run_s, min_segment_s), out)


# ----------------------------------------------------------------------------------------------
# Scores and bad input
# ----------------------------------------------------------------------------------------------


def test_evaluate_matchplay():
    scenes = np.array(["matchplay"] * 6 + ["crowd", "replay", "graphic", "closeup"])
    pred = np.array([True] * 5 + [False] + [True, False, False, False])
    m = evaluate_matchplay(pred, scenes)
    assert m["accuracy"] == pytest.approx(0.8)
    assert m["precision"] == pytest.approx(5 / 6)
    assert m["recall"] == pytest.approx(5 / 6)
    assert m["removed_fraction"] == pytest.approx(0.4)
    assert m["true_removed_fraction"] == pytest.approx(0.4)
    assert math.isnan(evaluate_matchplay(np.zeros(3, bool), scenes[:3])["precision"])


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((360, 640), np.uint8),
        np.zeros((360, 640, 4), np.uint8),
        np.zeros((360, 640, 3), np.float32),
        np.zeros((8, 8, 3), np.uint8),
    ],
)
def test_preprocess_rejects_bad_frames(bad):
    with pytest.raises(ValueError, match="bgr"):
        preprocess(bad)


def test_fit_predict_rejects_bad_input():
    d = MatchplayConfig().feature_dim
    good = np.zeros((10, d), np.float32)
    with pytest.raises(ValueError, match="features"):
        fit_predict(np.zeros((10, d + 1), np.float32), 25.0)
    with pytest.raises(ValueError, match="features"):
        fit_predict(np.zeros((0, d), np.float32), 25.0)
    with pytest.raises(ValueError, match="features"):
        fit_predict(np.zeros(d, np.float32), 25.0)
    nan = good.copy()
    nan[3, 5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fit_predict(nan, 25.0)
    for fps in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="fps"):
            fit_predict(good, fps)
    with pytest.raises(ValueError, match="keep"):
        smooth_segments(np.zeros(5, int), 25.0)
    with pytest.raises(ValueError, match="pred"):
        evaluate_matchplay(np.zeros(3, bool), np.array(["matchplay"] * 4))
    with pytest.raises(ValueError, match="frames_small"):
        classify(np.zeros((4, 36, 64), np.uint8))


@pytest.mark.parametrize(
    "changes",
    [
        {"width": 4},
        {"pca_components": 0},
        {"sample_size": 1},
        {"bandwidth": 0.0},
        {"bandwidth": float("nan")},
        {"min_bandwidth": 0.3, "max_bandwidth": 0.2},
        {"rescale_percentiles": (99.0, 1.0)},
        {"court_fraction": 0.0},
        {"min_run_s": -1.0},
        {"line_width": 10},
        {"width": 64.0},
    ],
)
def test_config_validation(changes):
    with pytest.raises(ValueError, match="MatchplayConfig"):
        MatchplayConfig(**changes)


# ----------------------------------------------------------------------------------------------
# Real broadcasts and full-length matches
# ----------------------------------------------------------------------------------------------


def _video_features(path: Path, config: MatchplayConfig) -> tuple[np.ndarray, float]:
    try:
        from courtnav.extract.media import iter_frames, probe
    except ImportError:  # media reading not landed: decode with PyAV directly
        import av

        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            feats = [
                preprocess(f.to_ndarray(format="bgr24"), config) for f in container.decode(stream)
            ]
            return np.stack(feats), float(stream.average_rate)
    fps = probe(path).fps
    return np.stack([preprocess(bgr, config) for _, _, bgr in iter_frames(path)]), fps


@pytest.mark.real
def test_real_clips_keep_every_frame(real):
    clips = sorted((real / "tennis" / "clips").glob("*.mp4"))
    if not clips:
        pytest.skip("no real tennis clips")
    config = MatchplayConfig()
    for clip in clips:
        features, fps = _video_features(clip, config)
        result = fit_predict(features, fps, config)
        assert result.matchplay.all(), (clip.name, result.explanation)


@pytest.mark.slow
@pytest.mark.parametrize("style", (*DEV_STYLES, "indoor_grey"))
def test_full_length_match(style, tmp_path):
    from courtnav.synth import MatchSpec, write_match

    write_match(tmp_path, MatchSpec(duration_s=180.0, seed=31, style=style, width=W, height=H))
    config = MatchplayConfig()
    features, fps = _video_features(tmp_path / "match.mp4", config)
    scenes = pd.read_parquet(tmp_path / "truth.parquet")["scene"].to_numpy()
    assert len(scenes) == len(features)
    result = fit_predict(features, fps, config)
    scores = evaluate_matchplay(result.matchplay, scenes)
    assert scores["accuracy"] >= 0.98, (scores, result.explanation)
