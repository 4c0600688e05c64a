"""Hits from the sound and the ball track together (`extract.hit_fusion`), and
`courtnav extract --hits-model M --events-model E`."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
import torch
from typer.testing import CliRunner

from courtnav.extract.hit_fusion import (
    FusionConfig,
    ball_candidates,
    fuse_hit_table,
    fuse_hits,
)

# Round numbers for hand-made inputs (the defaults are tuned values and may move).
RULE = FusionConfig(
    sound_threshold=0.5,
    sound_floor=0.2,
    confirm_p=0.3,
    window_s=0.05,
    sound_lag_s=0.1,
    bounce_veto_p=0.9,
    ball_only_p=0.9,
    ball_gap_s=0.3,
    nms_s=0.1,
)


def ball(*rows: tuple[float, float, float]) -> pd.DataFrame:
    """Ball-track candidates from (t, p_hit, p_bounce) rows."""
    return pd.DataFrame(rows, columns=["t", "p_hit", "p_bounce"], dtype=float)


NO_BALL = ball()


@pytest.mark.parametrize(
    ("sound_p", "events", "expected"),
    [
        # A clear sound is a hit by itself, whatever the ball track says (short of a bounce).
        (0.8, NO_BALL, "sound"),
        (0.8, ball((1.0, 0.5, 0.1)), "sound+ball"),
        # A weak sound needs a break with P(hit) >= confirm_p in its window ...
        (0.3, ball((1.0, 0.5, 0.1)), "sound+ball"),
        (0.3, ball((1.0, 0.1, 0.1)), None),
        (0.3, NO_BALL, None),
        # ... and must be over the floor.
        (0.1, ball((1.0, 0.5, 0.1)), None),
        # The ball says it bounced: dropped, however loud.
        (0.99, ball((1.0, 0.05, 0.95)), None),
    ],
)
def test_sound_candidate_rules(sound_p, events, expected):
    table = fuse_hit_table(np.array([1.0]), np.array([sound_p]), events, RULE)
    if expected is None:
        assert table.empty
    else:
        assert table["source"].tolist() == [expected]
        assert table["t"].tolist() == [1.0]  # timed at the sound


@pytest.mark.parametrize(
    ("ball_t", "confirms"),
    [
        (1.0, True),
        (0.96, True),
        (1.04, True),
        # The sound may lag the picture by up to sound_lag_s: a break before it confirms ...
        (0.86, True),
        # ... one after it only within window_s.
        (1.08, False),
        (0.8, False),
    ],
)
def test_window_allows_for_the_sound_lagging_the_picture(ball_t, confirms):
    hits = fuse_hits(np.array([1.0]), np.array([0.3]), ball((ball_t, 0.8, 0.0)), RULE)
    assert hits.tolist() == ([1.0] if confirms else [])


def test_clear_ball_hit_the_sound_missed_is_timed_by_the_ball():
    events = ball((2.0, 0.95, 0.0), (5.0, 0.95, 0.0), (8.0, 0.5, 0.0))
    table = fuse_hit_table(np.array([5.02]), np.array([0.9]), events, RULE)
    # 2.0: ball alone; 5.0: the sound has it; 8.0: too unsure alone.
    assert table["t"].tolist() == [2.0, 5.02]
    assert table["source"].tolist() == ["ball", "sound+ball"]
    assert np.isnan(table["p_sound"].iloc[0]) and table["p_hit"].iloc[0] == 0.95
    off = fuse_hits(np.array([5.02]), np.array([0.9]), events, replace(RULE, ball_only_p=None))
    assert off.tolist() == [5.02]


def test_ball_only_hits_are_thinned_to_one_per_gap():
    events = ball((2.0, 0.92, 0.0), (2.1, 0.97, 0.0), (3.0, 0.95, 0.0))
    assert fuse_hits(np.zeros(0), np.zeros(0), events, RULE).tolist() == [2.1, 3.0]


def test_close_sounds_keep_the_likelier():
    hits = fuse_hits(np.array([1.0, 1.05, 1.5]), np.array([0.6, 0.9, 0.7]), NO_BALL, RULE)
    assert hits.tolist() == [1.05, 1.5]


def test_without_the_ball_track_it_is_the_sound_at_its_threshold():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 100, 300))
    p = rng.uniform(0, 1, 300)
    hits = fuse_hits(t, p, NO_BALL, replace(RULE, nms_s=1e-6))
    np.testing.assert_array_equal(hits, t[p >= RULE.sound_threshold])


def test_event_order_and_extra_columns_do_not_matter():
    events = ball((3.0, 0.95, 0.0), (1.0, 0.5, 0.0)).assign(kind=["hit", "none"])
    a = fuse_hit_table(np.array([1.0]), np.array([0.3]), events, RULE)
    b = fuse_hit_table(np.array([1.0]), np.array([0.3]), events.iloc[::-1], RULE)
    pd.testing.assert_frame_equal(a, b)
    assert a["t"].tolist() == [1.0, 3.0]


def test_empty_inputs_give_no_hits():
    table = fuse_hit_table(np.zeros(0), np.zeros(0), NO_BALL)
    assert table.empty and list(table.columns) == ["t", "source", "p_sound", "p_hit"]
    assert fuse_hits(np.zeros(0), np.zeros(0), NO_BALL).shape == (0,)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("sound_threshold", 1.5),
        ("sound_floor", -0.1),
        ("sound_floor", 0.6),  # over sound_threshold
        ("confirm_p", float("nan")),
        ("bounce_veto_p", 2.0),
        ("ball_only_p", True),
        ("window_s", -0.01),
        ("sound_lag_s", 0.8),
        ("ball_gap_s", float("inf")),
        ("nms_s", "0.1"),
    ],
)
def test_config_validation(field, value):
    with pytest.raises(ValueError, match=field):
        replace(RULE, **{field: value})


@pytest.mark.parametrize(
    ("sound_t", "sound_p", "events", "match"),
    [
        (np.array([1.0, 2.0]), np.array([0.5]), NO_BALL, "sound_t and sound_p"),
        (np.array([np.nan]), np.array([0.5]), NO_BALL, "sound_t"),
        (np.array([[1.0]]), np.array([[0.5]]), NO_BALL, "sound_t"),
        (np.array([1.0]), np.array([1.5]), NO_BALL, "sound_p"),
        (np.array([1.0]), np.array([0.5]), pd.DataFrame({"t": [1.0]}), "p_bounce"),
        (np.array([1.0]), np.array([0.5]), ball((1.0, 1.2, 0.0)), "p_hit"),
        (np.array([1.0]), np.array([0.5]), ball((np.inf, 0.2, 0.0)), "events.t"),
        (np.array([1.0]), np.array([0.5]), [(1.0, 0.2, 0.0)], "DataFrame"),
    ],
)
def test_bad_inputs(sound_t, sound_p, events, match):
    with pytest.raises(ValueError, match=match):
        fuse_hits(sound_t, sound_p, events, RULE)


# -- the models' candidates -------------------------------------------------------------------


def random_detector(context: bool):
    """An untrained (seeded) hit detector, with or without a rally context, that hears
    something: enough to check the candidates' plumbing, not their quality."""
    from courtnav.extract.hit_context import ContextConfig, RallyContext
    from courtnav.extract.hits import HitDetectConfig, HitDetector, HitFeatureConfig, HitMLP

    torch.manual_seed(0)
    features = HitFeatureConfig()
    rally = None
    if context:
        # Candidates closer than the default nms: the quieter peaks between the clicks stay
        # candidates under the threshold.
        config = ContextConfig(nms_s=0.1)
        weight = np.zeros(config.feature_dim)
        weight[0] = 8.0  # the context's P follows the candidate's own P(hit)
        rally = RallyContext(
            config, np.full(config.feature_dim, 0.5), np.ones(config.feature_dim), weight, 0.0
        )
    return HitDetector(
        HitMLP(features.dim),
        features,
        np.zeros(features.dim),
        np.full(features.dim, 30.0),
        HitDetectConfig(threshold=0.5),
        context=rally,
    )


def clicks(seconds: float = 4.0, rate: int = 22050) -> np.ndarray:
    """Noise with a sharp click every 0.37 s: `(N,)`."""
    rng = np.random.default_rng(1)
    x = 0.003 * rng.standard_normal(int(seconds * rate))
    for t in np.arange(0.2, seconds - 0.2, 0.37):
        i = int(t * rate)
        x[i : i + 200] += 0.5 * np.exp(-np.arange(200) / 30.0) * rng.standard_normal(200)
    return x.astype(np.float32)


@pytest.mark.parametrize("context", [False, True])
def test_sound_candidates_over_the_threshold_are_the_detectors_hits(context):
    detector = random_detector(context)
    x = clicks()
    sound_t, sound_p, threshold = detector.candidates(x, 22050)
    expected = detector.detect(x, 22050)
    assert len(sound_t) > len(expected) > 0
    assert np.all(np.diff(sound_t) >= 0)
    assert threshold == (detector.context.config if context else detector.detection).threshold
    config = FusionConfig(sound_threshold=threshold, sound_floor=threshold)
    np.testing.assert_allclose(fuse_hits(sound_t, sound_p, NO_BALL, config), expected)


def random_events_model():
    from courtnav.extract.ball_events import CLASSES, INPUTS, BallEventModel

    rng = np.random.default_rng(2)
    n = len(INPUTS)
    return BallEventModel(
        np.zeros(n), np.ones(n), [rng.normal(size=(n, 8)), rng.normal(size=(8, len(CLASSES)))],
        [np.zeros(8), np.zeros(len(CLASSES))],
    )  # fmt: skip


def test_ball_candidates_are_every_break_the_model_scores():
    from courtnav.extract.ball_events import candidate_events
    from courtnav.synth.event_tracks import simulate_event_track

    model = random_events_model()
    track = simulate_event_track(60.0, 25.0, 5)
    args = (track.t, track.uv, track.height, track.width)
    table = ball_candidates(model, *args)
    times, _, _ = candidate_events(*args, model.config)
    np.testing.assert_array_equal(table["t"], times)
    np.testing.assert_allclose(table[["p_hit", "p_bounce", "p_none"]].sum(axis=1), 1.0)
    found = model.find_events(*args)
    assert set(found["t"]) <= set(table["t"])
    empty = ball_candidates(model, track.t, np.full_like(track.uv, np.nan), 720, 1280)
    assert empty.empty and {"t", "p_hit", "p_bounce"} <= set(empty.columns)


def test_event_track_of_a_script_is_the_simulated_track():
    from courtnav.synth.event_tracks import event_track_of, simulate_event_track
    from courtnav.synth.rally import generate_match

    rng = np.random.default_rng(3)
    script = generate_match(40.0, 25.0, int(rng.integers(2**31 - 1)))
    mine = event_track_of(script, 1280, 720, None, rng)
    theirs = simulate_event_track(40.0, 25.0, 3)
    np.testing.assert_array_equal(mine.uv, theirs.uv)
    pd.testing.assert_frame_equal(mine.events, theirs.events)
    hits = script.events.loc[script.events["kind"] == "hit", "t"].to_numpy()
    np.testing.assert_array_equal(mine.events.loc[mine.events["kind"] == "hit", "t"], hits)


# -- the pipeline and the CLI -----------------------------------------------------------------


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    folder = tmp_path_factory.mktemp("models")
    hits = random_detector(context=True).save(folder / "hits.safetensors")
    events = random_events_model().save(folder / "events.safetensors")
    return hits, events


@pytest.fixture(scope="module")
def match(tmp_path_factory):
    from courtnav.synth.writer import MatchSpec, write_match

    out = tmp_path_factory.mktemp("match")
    write_match(out, MatchSpec(duration_s=12.0, seed=11, width=640, height=360))
    return out


def test_both_models_fuse_in_the_pipeline(match, models):
    from courtnav.data import default_canonical_camera
    from courtnav.extract.ball_events import BallEventModel
    from courtnav.extract.hits import HitDetector
    from courtnav.extract.media import read_audio
    from courtnav.extract.pipeline import ExtractConfig, extract_video, fused_hits

    hits_model, events_model = models
    config = ExtractConfig(
        oracle=("court", "ball", "player"),
        hits_model=str(hits_model),
        events_model=str(events_model),
    )
    run = extract_video(match / "match.mp4", "m", config, default_canonical_camera().H)
    assert run.summary["hits_from"] == "sound and ball track"
    detector = HitDetector.load(hits_model)
    x, rate = read_audio(match / "match.mp4", sample_rate=detector.features.sample_rate)
    sound = detector.candidates(x, rate)
    expected = fused_hits(run.tracks, BallEventModel.load(events_model), 640, 360, sound)
    assert len(expected) > 0
    np.testing.assert_array_equal(run.hit_times, expected)
    assert run.tracks["hit"].sum() == len(expected)


def test_extract_config_takes_both_models_but_not_with_the_truth():
    from courtnav.extract.pipeline import ExtractConfig

    config = ExtractConfig(hits_model="h.safetensors", events_model="e.safetensors")
    assert config.to_dict()["hits_model"] == "h.safetensors"
    with pytest.raises(ValueError, match="one source"):
        ExtractConfig(oracle=("hits",), hits_model="h.safetensors", events_model="e.safetensors")


def test_cli_extract_with_both_models(match, models, tmp_path):
    from courtnav.cli.main import app

    hits_model, events_model = models
    result = CliRunner().invoke(
        app,
        ["extract", str(match / "match.mp4"), "--out", str(tmp_path / "ds")]
        + ["--oracle", "court,ball,player", "--hits-model", str(hits_model)]
        + ["--events-model", str(events_model), "--json"],
    )
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["videos"][0]["hits_from"] == "sound and ball track"
