"""Hits and bounces from a ball track (extract/ball_events.py) and its simulated training
tracks (synth/event_tracks.py)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from courtnav.cli.main import app
from courtnav.errors import UserError
from courtnav.extract.ball_events import (
    CLASSES,
    FEATURES,
    BallEventConfig,
    BallEventModel,
    candidate_events,
    f1_of,
    fit_ball_events,
    label_candidates,
    read_action_track,
    score_events,
    track_pieces,
)
from courtnav.synth.event_tracks import TrackerNoise, simulate_event_track, spoil

CFG = BallEventConfig()
JOINS = BallEventConfig(onsets=False)  # candidates where pieces meet, no one-sided ones
ONSETS = BallEventConfig(onsets=True)


def _kinked(fps: float = 50.0, scale: float = 1.0, kick: float = 900.0) -> tuple:
    """A ball pixel path of two parabolas meeting at t = 1 s, where its vertical image
    velocity jumps by ``kick`` px/s (a bounce's upward kick): t (N,), uv (N, 2)."""
    t = np.arange(0.0, 2.0, 1.0 / fps)
    u = 300 + 400 * t
    v = np.where(
        t < 1.0, 200 + 300 * t + 150 * t**2, 650 + (450 - kick) * (t - 1) + 150 * (t - 1) ** 2
    )
    return t, np.column_stack([u, v]) * scale


@pytest.mark.parametrize(
    "field, value",
    [
        ("tol_px", 0.0),
        ("min_points", 2),
        ("min_hit_p", 1.5),
        ("join_gap_s", float("nan")),
        ("tol_speed", -1.0),
        ("window_s", True),
        ("onsets", 1),
    ],
)
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        BallEventConfig(**{field: value})


def test_a_kink_splits_the_path_and_is_a_candidate():
    t, uv = _kinked()
    pieces = track_pieces(t, uv, 1080.0, CFG)
    assert len(pieces) == 2
    assert abs(t[pieces[0][-1]] - 1.0) <= 0.04 and abs(t[pieces[1][0]] - 1.0) <= 0.04
    times, where, feats = candidate_events(t, uv, 1080.0, 1920.0, JOINS)
    assert times.shape == (1,) and feats.shape == (1, len(FEATURES))
    assert abs(times[0] - 1.0) <= 0.02
    assert np.allclose(where[0], [700.0, 650.0], atol=15.0)
    # The kick points up the image.
    assert feats[0, FEATURES.index("kick_v")] < -0.95


def test_a_smooth_path_with_an_outlier_and_a_short_gap_stays_one_piece():
    t = np.arange(0.0, 1.5, 0.02)
    uv = np.column_stack([300 + 400 * t, 200 + 300 * t + 150 * t**2])
    uv[30] += (60.0, -40.0)  # one wild report
    uv[50:54] = np.nan  # four frames lost
    assert len(track_pieces(t, uv, 1080.0, CFG)) == 1
    assert len(candidate_events(t, uv, 1080.0, 1920.0, JOINS)[0]) == 0


def test_a_piece_with_nothing_before_it_starts_a_one_sided_candidate():
    t, uv = _kinked()
    uv[40:60] = np.nan  # the ball hidden for 0.4 s around the kink: nothing to join
    uv[:40] = np.nan
    times, _, feats = candidate_events(t, uv, 1080.0, 1920.0, ONSETS)
    assert len(times) == 1 and feats[0, FEATURES.index("one_sided")] == 1.0
    assert times[0] == pytest.approx(t[60] - 0.02)
    assert feats[0, FEATURES.index("v_before_v")] == 0.0
    assert feats[0, FEATURES.index("v_after_v")] == pytest.approx(
        (450 - 900 + 300 * 0.2) / 1080, abs=0.02
    )
    assert len(candidate_events(t, uv, 1080.0, 1920.0, JOINS)[0]) == 0


def test_features_do_not_depend_on_resolution_or_frame_rate():
    t, uv = _kinked()
    _, _, f = candidate_events(t, uv, 1080.0, 1920.0, JOINS)
    _, _, f_small = candidate_events(t, uv * (720 / 1080), 720.0, 1280.0, JOINS)
    assert np.allclose(f, f_small, atol=1e-6)
    t25, uv25 = _kinked(fps=25.0)
    _, _, f25 = candidate_events(t25, uv25, 1080.0, 1920.0, JOINS)
    for name in ("v_before_v", "v_after_v", "kick_v", "dv"):
        k = FEATURES.index(name)
        assert f25[0, k] == pytest.approx(f[0, k], rel=0.1, abs=0.05)


def test_bad_tracks_are_rejected():
    with pytest.raises(ValueError, match="increasing"):
        track_pieces(np.array([0.0, 0.0, 1.0]), np.zeros((3, 2)), 720.0, CFG)
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        candidate_events(np.arange(3.0), np.zeros((3, 3)), 720.0, 1280.0, CFG)


def test_label_candidates_takes_the_nearest_event_within_the_window():
    events = pd.DataFrame({"kind": ["hit", "bounce", "hit"], "t": [1.0, 1.5, 3.0]})
    labels = label_candidates(np.array([0.95, 1.3, 1.52, 2.0, 3.07]), events, 0.08)
    assert [CLASSES[k] for k in labels] == ["hit", "none", "bounce", "none", "hit"]
    assert (label_candidates(np.array([1.0]), events.iloc[:0], 0.08) == 0).all()


def test_f1_of_counts():
    assert f1_of(8, 2, 2) == pytest.approx({"precision": 0.8, "recall": 0.8, "f1": 0.8})
    assert f1_of(0, 0, 0)["f1"] == 1.0


# -- simulated tracks ------------------------------------------------------------------------


def test_simulated_tracks_are_deterministic_and_labelled():
    a = simulate_event_track(60.0, 25.0, 3)
    b = simulate_event_track(60.0, 25.0, 3)
    assert np.array_equal(a.uv, b.uv, equal_nan=True) and a.events.equals(b.events)
    assert a.uv.shape == (1500, 2) and (a.width, a.height) == (1280, 720)
    assert set(a.events["kind"]) <= {"hit", "bounce"} and (a.events["kind"] == "hit").any()
    seen = np.isfinite(a.uv).all(axis=1)
    assert ((a.uv[seen] >= 0) & (a.uv[seen] < [1280, 720])).all()
    clean = simulate_event_track(60.0, 25.0, 3, noise=TrackerNoise.none())
    assert np.isfinite(clean.uv).all(axis=1).sum() > seen.sum()  # the noise loses frames


def test_spoil_hides_the_ball_beside_a_body():
    uv = np.column_stack([np.arange(100.0), np.full(100, 300.0)])
    beside = np.zeros(100, bool)
    beside[40:60] = True
    noise = TrackerNoise(
        occlusion=(1.0, 1.0),
        dropout=(0.0, 0.0),
        burst_rate_hz=(0.0, 0.0),
        outlier=(0.0, 0.0),
        sigma_px=(0.0, 0.0),
        blur=(0.0, 0.0),
    )
    out = spoil(uv, beside, 720, 25.0, noise, np.random.default_rng(0))
    assert np.isnan(out[40:60]).all() and np.array_equal(out[~beside], uv[~beside])


def test_spoil_can_lose_a_serves_toss():
    uv = np.column_stack([np.arange(100.0), np.full(100, 300.0)])
    clean = TrackerNoise.none()
    lose = TrackerNoise(**{**clean.__dict__, "toss_lost": (1.0, 1.0)})
    out = spoil(uv, np.zeros(100, bool), 720, 25.0, lose, np.random.default_rng(0), [(10, 30)])
    assert np.isnan(out[10:30]).all() and np.isfinite(out[:10]).all()
    kept = spoil(uv, np.zeros(100, bool), 720, 25.0, clean, np.random.default_rng(0), [(10, 30)])
    assert np.array_equal(kept, uv)


@pytest.mark.parametrize(
    "field, value",
    [("dropout", (0.5, 0.2)), ("burst_frames", (0, 3)), ("body_m", 0.0), ("toss_lost", (0, 2))],
)
def test_tracker_noise_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        TrackerNoise(**{field: value})


# -- the classifier --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trained():
    tracks = [simulate_event_track(240.0, (25.0, 50.0)[k % 2], 500 + k) for k in range(10)]
    return fit_ball_events(tracks, seed=0, validation_every=0)


def test_training_sees_every_class(trained):
    model, info = trained
    assert info["tracks"] == 10 and set(info["candidates_per_class"]) == set(CLASSES)
    assert min(info["candidates_per_class"].values()) > 20


def test_finds_hits_in_held_out_simulated_tracks(trained):
    model, _ = trained
    totals = {"hit": [0, 0, 0], "bounce": [0, 0, 0]}
    for k in range(2):
        track = simulate_event_track(180.0, (30.0, 60.0)[k], 9100 + k)
        found = model.find_events(track.t, track.uv, track.height, track.width)
        assert list(found.columns) == ["t", "kind", "u", "v", "p_hit", "p_bounce"]
        assert found["t"].is_monotonic_increasing
        for kind, counts in score_events(found, track.events, CFG.match_s).items():
            totals[kind] = [a + b for a, b in zip(totals[kind], counts, strict=True)]
    hits = f1_of(*totals["hit"])
    # Measured P 0.71 / R 0.60 with this small model (the 48-track default: 0.90 / 0.66 on
    # eight 10-minute tracks), bounces F1 0.77.
    assert hits["precision"] >= 0.6 and hits["recall"] >= 0.45, totals
    assert f1_of(*totals["bounce"])["f1"] >= 0.6, totals


def test_hits_keep_their_distance(trained):
    model, _ = trained
    track = simulate_event_track(180.0, 50.0, 9200)
    hits = model.find_events(track.t, track.uv, track.height, track.width)
    hit_t = hits.loc[hits["kind"] == "hit", "t"].to_numpy()
    assert (np.diff(hit_t) >= CFG.min_hit_gap_s).all()


def test_no_ball_no_events(trained):
    model, _ = trained
    found = model.find_events(np.arange(100) / 25.0, np.full((100, 2), np.nan), 720, 1280)
    assert found.empty and list(found.columns) == ["t", "kind", "u", "v", "p_hit", "p_bounce"]


def test_model_round_trip(trained, tmp_path):
    model, _ = trained
    path = model.save(tmp_path / "new" / "events.safetensors")
    again = BallEventModel.load(path)
    feats = np.random.default_rng(0).normal(size=(5, len(FEATURES)))
    assert np.allclose(again.probabilities(feats), model.probabilities(feats))
    assert again.config == model.config


def test_fit_needs_every_class():
    with pytest.raises(ValueError, match="every class"):
        BallEventModel.fit(np.zeros((10, len(FEATURES))), np.zeros(10, dtype=int))


def test_load_errors_name_the_file(tmp_path, trained):
    with pytest.raises(UserError, match="no such"):
        BallEventModel.load(tmp_path / "missing.safetensors")
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a model")
    with pytest.raises(UserError, match="junk.safetensors: not a ball event model"):
        BallEventModel.load(junk)
    from safetensors.numpy import save_file

    other = tmp_path / "other.safetensors"
    save_file({"x": np.zeros(2)}, str(other), metadata={"format": "courtnav-hit-detector"})
    with pytest.raises(UserError, match="not a ball event model"):
        BallEventModel.load(other)


# -- labelled tracks in the per-frame JSON layout ----------------------------------------------


def test_read_action_track(tmp_path):
    path = tmp_path / "point.json"
    data = {
        "10": {"x": 100, "y": 200, "visible": True, "action": "air"},
        "11": {"x": 104.5, "y": 199.25, "visible": True, "action": "hit"},
        "13": {"x": None, "y": None, "visible": False, "action": "air"},
        "14": {"x": 120, "y": 190, "visible": True, "action": "bounce"},
    }
    path.write_text(json.dumps(data))
    frames, uv, actions = read_action_track(path)
    assert frames.tolist() == [10, 11, 12, 13, 14]
    assert actions.tolist() == ["air", "hit", "air", "air", "bounce"]
    assert uv[0].tolist() == [100.0, 200.0] and uv[4].tolist() == [120.0, 190.0]
    assert np.isnan(uv[1:4]).all()  # interpolated by the labeller, missing, not visible


@pytest.mark.parametrize(
    "text, message",
    [
        ("{not json", "not a ball action track"),
        ("{}", "no frames"),
        ('{"1": {"x": 1, "y": 2, "visible": true, "action": "serve"}}', "unknown action"),
    ],
)
def test_read_action_track_errors(tmp_path, text, message):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(UserError, match=message):
        read_action_track(path)


# -- the command line --------------------------------------------------------------------------


def test_cli_events_train_and_find(tmp_path, trained):
    runner = CliRunner()
    model = tmp_path / "ev.safetensors"
    r = runner.invoke(
        app,
        ["ball", "events-train", "--out", str(model), "--tracks", "3", "--minutes", "1", "--json"],
    )
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output.strip().splitlines()[-1])
    assert summary["tracks"] == 3 and model.is_file()
    track = simulate_event_track(120.0, 25.0, 9300)
    csv = tmp_path / "track.csv"
    seen = np.isfinite(track.uv).all(axis=1)
    pd.DataFrame(
        {
            "frame": np.arange(len(track.t)),
            "t": track.t,
            "ball_u": track.uv[:, 0],
            "ball_v": track.uv[:, 1],
            "ball_visible": seen,
        }
    ).to_csv(csv, index=False)
    trained[0].save(tmp_path / "good.safetensors")
    r = runner.invoke(
        app,
        [
            "ball",
            "events",
            str(csv),
            "--model",
            str(tmp_path / "good.safetensors"),
            "--height",
            "720",
            "--json",
            "--out",
            str(tmp_path / "ev.csv"),
        ],
    )
    assert r.exit_code == 0, r.output
    found = json.loads(r.output)
    expected = trained[0].find_events(track.t, np.where(seen[:, None], track.uv, np.nan), 720, 1280)
    assert found["hits"] == expected.loc[expected["kind"] == "hit", "t"].round(3).tolist()
    assert len(found["hits"]) > 0
    assert len(pd.read_csv(tmp_path / "ev.csv")) == len(expected)


def test_cli_events_rejects_a_bad_csv(tmp_path, trained):
    model = trained[0].save(tmp_path / "m.safetensors")
    csv = tmp_path / "bad.csv"
    csv.write_text("frame,t,u,v\n0,0.0,1,2\n")
    r = CliRunner().invoke(
        app, ["ball", "events", str(csv), "--model", str(model), "--height", "720"]
    )
    assert r.exit_code != 0 and isinstance(r.exception, UserError)
    assert "bad.csv: missing column(s)" in str(r.exception)


# -- real labelled points ----------------------------------------------------------------------


@pytest.mark.real
def test_real_points_hits_found(real, trained):
    """Roland-Garros points (an automatic tracker's ball pixels with hand-labelled hits), at 50
    fps: the small simulated-track model finds real hits within a rally."""
    model, _ = trained
    files = sorted((real / "tennis" / "rg2025_points").glob("*.json"))[:60]
    totals = [0, 0, 0]
    for path in files:
        frames, uv, actions = read_action_track(path)
        t = (frames - frames[0]) / 50.0
        found = model.find_events(t, uv, 1080.0, 1920.0)
        lab = np.nonzero(actions != "air")[0]
        if not len(lab):
            continue
        rally = found[(found["t"] >= t[lab[0]] - 0.5) & (found["t"] <= t[lab[-1]] + 0.5)]
        events = pd.DataFrame({"kind": actions[lab], "t": t[lab]})
        counts = score_events(rally, events, CFG.match_s)["hit"]
        totals = [a + b for a, b in zip(totals, counts, strict=True)]
    score = f1_of(*totals)
    # Measured P 0.72, R 0.51 with this small model; the 48-track default: P 0.88, R 0.61
    # on all 313 points (docs/results.md).
    assert score["precision"] >= 0.6 and score["recall"] >= 0.4, totals
