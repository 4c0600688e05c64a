"""The extraction pipeline end to end on a synthetic broadcast, and `courtnav extract`."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from courtnav.cli.main import app
from courtnav.data import default_canonical_camera, load_dataset
from courtnav.errors import UserError
from courtnav.extract.pipeline import (
    ExtractConfig,
    extract_video,
    parse_oracle,
    run_frame_stages,
)
from courtnav.synth.writer import MatchSpec, write_match

ORACLE = ("court", "ball", "player", "hits")


@pytest.fixture(scope="module")
def match(tmp_path_factory):
    out = tmp_path_factory.mktemp("match")
    write_match(out, MatchSpec(duration_s=75.0, seed=11, width=640, height=360))
    return out


@pytest.fixture(scope="module")
def oracle_run(match):
    config = ExtractConfig(oracle=ORACLE)
    return extract_video(match / "match.mp4", "m11", config, default_canonical_camera().H)


def test_tracks_cover_every_frame(oracle_run, match):
    truth = pd.read_parquet(match / "truth.parquet")
    tracks = oracle_run.tracks
    assert len(tracks) == len(truth)
    np.testing.assert_array_equal(tracks["frame"], truth["frame"])
    assert oracle_run.summary["frames_read"] == len(truth)


def test_matchplay_filter_agrees_with_truth(oracle_run, match):
    truth = pd.read_parquet(match / "truth.parquet")
    accuracy = np.mean(oracle_run.tracks["matchplay"].to_numpy() == (truth["scene"] == "matchplay"))
    assert accuracy > 0.95, accuracy


def test_episodes_run_from_far_hit_to_near_return(oracle_run, match):
    events = pd.read_parquet(match / "events.parquet")
    hits = events[events["kind"] == "hit"]
    episodes = oracle_run.episodes
    assert len(episodes) >= 1
    clean = episodes[episodes["flags"] == ""]
    assert len(clean) >= 1
    for ep in clean.itertuples():
        far = hits[np.isclose(hits["t"], ep.far_hit_t)]
        near = hits[np.isclose(hits["t"], ep.near_hit_t)]
        assert far["player"].tolist() == ["far"] and near["player"].tolist() == ["near"]
    frames = oracle_run.frames
    assert set(frames["episode_id"]) == set(episodes["episode_id"])
    assert np.isfinite(frames[["ball_uc", "ball_vc"]].to_numpy()[frames["ball_visible"]]).all()


def test_canonical_player_pixels_match_the_canonical_camera(oracle_run, match):
    frames = oracle_run.frames
    xy = frames[["player_x", "player_y"]].to_numpy()
    uv = default_canonical_camera().project(np.column_stack([xy, np.zeros(len(xy))]))
    np.testing.assert_allclose(frames[["player_uc", "player_vc"]].to_numpy(), uv, atol=0.05)


def test_summary_counts_and_timings(oracle_run):
    s = oracle_run.summary
    assert s["frames_matchplay"] + s["frames_removed"] == s["frames_read"]
    assert s["episodes"] == len(oracle_run.episodes)
    assert {"matchplay", "hits", "episodes"} <= set(s["stage_seconds"])


def test_missing_stage_is_a_clear_error(match):
    with pytest.raises(UserError, match="--oracle"):
        extract_video(
            match / "match.mp4",
            "m",
            ExtractConfig(oracle=("hits",)),
            default_canonical_camera().H,
            frame_stages=[],
        )


@pytest.mark.parametrize(("text", "expected"), [("", ()), ("court, ball", ("court", "ball"))])
def test_parse_oracle(text, expected):
    assert parse_oracle(text) == expected


def test_run_frame_stages_runs_each_stage_in_order_then_finishes_them():
    class Stage:
        def __init__(self, name):
            self.name, self.seen = name, []

        def update(self, index, t, bgr, row):
            # A later stage reads what an earlier one wrote, as the player stage reads H.
            row[self.name] = row.get("first", 0) + float(bgr.mean())
            self.seen.append(index)

        def finish(self, tracks):
            assert tracks["matchplay"].all()
            return tracks.assign(**{f"{self.name}_done": True})

    frames = [(i, i / 25.0, np.full((4, 6, 3), i, np.uint8)) for i in range(5)]
    first, second = Stage("first"), Stage("second")
    tracks = run_frame_stages(iter(frames), [first, second])
    assert first.seen == second.seen == list(range(5))
    assert tracks["frame"].tolist() == list(range(5))
    assert tracks["second"].tolist() == [2.0 * i for i in range(5)]
    assert tracks["first_done"].all() and tracks["second_done"].all()
    with pytest.raises(ValueError, match="no frame"):
        run_frame_stages(iter([]), [first])


def test_bad_config():
    with pytest.raises(ValueError, match="unknown oracle"):
        ExtractConfig(oracle=("racket",))
    with pytest.raises(ValueError, match="hits-model"):
        ExtractConfig(oracle=("court",))
    with pytest.raises(ValueError, match="one source"):
        ExtractConfig(oracle=("hits",), events_model="e.safetensors")
    with pytest.raises(ValueError, match="one source"):
        ExtractConfig(oracle=("hits",), hits_model="h.safetensors")
    # The two models together are one source: the sound and the ball track fused.
    ExtractConfig(hits_model="h.safetensors", events_model="e.safetensors")


@pytest.fixture(scope="module")
def events_model(tmp_path_factory):
    from courtnav.extract.ball_events import fit_ball_events
    from courtnav.synth.event_tracks import simulate_event_track

    tracks = [simulate_event_track(150.0, 25.0, 600 + k) for k in range(3)]
    model, _ = fit_ball_events(tracks, validation_every=0)
    return model.save(tmp_path_factory.mktemp("events") / "events.safetensors")


def _mute_copy(video, out):
    """``video`` with its sound track left out (its video packets copied as they are)."""
    import av

    with av.open(str(video)) as src, av.open(str(out), "w") as dst:
        stream = dst.add_stream_from_template(src.streams.video[0])
        for packet in src.demux(src.streams.video[0]):
            if packet.dts is not None:
                packet.stream = stream
                dst.mux(packet)
    return out


def test_hits_from_the_ball_track_need_no_sound(match, events_model, tmp_path, monkeypatch):
    from types import SimpleNamespace

    from courtnav.extract import hits
    from courtnav.extract.ball_events import BallEventModel
    from courtnav.extract.pipeline import ball_track_hits

    mute = _mute_copy(match / "match.mp4", tmp_path / "mute.mp4")
    shutil.copy(match / "truth.parquet", tmp_path / "truth.parquet")
    # Any hit detector: the missing sound stops it before it listens.
    detector = SimpleNamespace(features=SimpleNamespace(sample_rate=22050))
    monkeypatch.setattr(hits.HitDetector, "load", classmethod(lambda cls, path: detector))
    with pytest.raises(UserError, match="no audio track.*--events-model"):
        extract_video(mute, "m", ExtractConfig(hits_model="any"), np.eye(3))
    config = ExtractConfig(oracle=("court", "ball", "player"), events_model=str(events_model))
    run = extract_video(mute, "m", config, default_canonical_camera().H)
    assert run.summary["hits_from"] == "ball track"
    expected = ball_track_hits(run.tracks, BallEventModel.load(events_model), 640, 360)
    assert len(expected) > 0 and np.array_equal(run.hit_times, expected)
    assert run.tracks["hit"].sum() == len(expected)
    # The truth has the hits: most found ones are real (the small model's measured share 0.8).
    events = pd.read_parquet(match / "events.parquet")
    true = events.loc[events["kind"] == "hit", "t"].to_numpy()
    near = np.abs(expected[:, None] - true[None, :]).min(axis=1) <= 0.08
    assert near.mean() >= 0.6


def test_cli_extract_resumes_and_reports_bad_files(match, tmp_path):
    video = tmp_path / "a" / "match.mp4"
    video.parent.mkdir()
    for name in ("match.mp4", "truth.parquet", "events.parquet"):
        shutil.copy(match / name, video.parent / name)
    junk = tmp_path / "junk.mp4"
    junk.write_text("not a video")
    out = tmp_path / "ds"
    runner = CliRunner()
    res = runner.invoke(
        app,
        [
            "extract",
            str(video),
            str(junk),
            "--out",
            str(out),
            "--oracle",
            ",".join(ORACLE),
            "--json",
        ],
    )
    assert res.exit_code == 1  # one video failed, the other went on
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert len(summary["videos"]) == 1 and len(summary["failed"]) == 1
    assert summary["videos"][0]["hits_from"] == "truth"
    assert "junk.mp4" in summary["failed"][0]["error"]
    dataset = load_dataset(out)
    assert len(dataset.episodes) == summary["episodes"]
    again = runner.invoke(
        app, ["extract", str(video), "--out", str(out), "--oracle", ",".join(ORACLE), "--json"]
    )
    assert again.exit_code == 0
    assert json.loads(again.stdout.strip().splitlines()[-1])["skipped_done"] == ["match"]


@pytest.fixture(scope="module")
def short_match(tmp_path_factory):
    out = tmp_path_factory.mktemp("short")
    write_match(out, MatchSpec(duration_s=25.0, seed=12, width=640, height=360))
    return out


@pytest.fixture(scope="module")
def tracker_run(short_match):
    """Every visual stage from its tracker (court, ball, near player); hits from the truth."""
    return extract_video(
        short_match / "match.mp4",
        "m12",
        ExtractConfig(oracle=("hits",)),
        default_canonical_camera().H,
    )


def test_trackers_run_as_the_default_stages(tracker_run, short_match):
    s = tracker_run.summary
    assert {"court", "ball", "player"} <= set(s["stage_stats"])
    assert {"court", "ball", "player"} <= set(s["stage_seconds"])
    truth = pd.read_parquet(short_match / "truth.parquet").set_index("frame")
    tracks = tracker_run.tracks.set_index("frame")
    mp = tracks["matchplay"].to_numpy() & (truth["scene"] == "matchplay").to_numpy()
    seen = mp & truth["ball_visible"].to_numpy(bool) & tracks["ball_visible"].to_numpy(bool)
    err = np.hypot(
        tracks["ball_u"].to_numpy() - truth["ball_u"].to_numpy(),
        tracks["ball_v"].to_numpy() - truth["ball_v"].to_numpy(),
    )[seen]
    # The ball is found, and where found it is on the truth's pixel (640x360: 2 px is 4 at 720p).
    assert seen.sum() >= 0.8 * (mp & truth["ball_visible"].to_numpy(bool)).sum()
    assert np.median(err) < 2.0
    assert s["ball_lost"] == int(
        (~tracks["ball_visible"].to_numpy(bool))[tracks["matchplay"]].sum()
    )


def test_cli_extract_rejects_a_bad_ball_model(match, tmp_path):
    bad = tmp_path / "ball.safetensors"
    bad.write_bytes(b"not a model")
    result = CliRunner().invoke(
        app,
        ["extract", str(match / "match.mp4"), "--out", str(tmp_path / "ds"), "--oracle", "hits"]
        + ["--ball-model", str(bad)],
    )
    assert result.exit_code != 0
    assert isinstance(result.exception, UserError)
    assert "ball.safetensors" in str(result.exception)


def test_cli_ball_track_writes_a_csv(short_match, tmp_path):
    out = tmp_path / "ball.csv"
    result = CliRunner().invoke(
        app, ["ball", "track", str(short_match / "match.mp4"), "--out", str(out), "--json"]
    )
    assert result.exit_code == 0, result.output
    table = pd.read_csv(out)
    assert list(table.columns) == ["frame", "t", "ball_u", "ball_v", "ball_visible"]
    assert len(table) == len(pd.read_parquet(short_match / "truth.parquet"))
    assert table["ball_visible"].any()


def test_cli_ball_track_rejects_a_non_video(tmp_path):
    bad = tmp_path / "clip.mp4"
    bad.write_text("not a video")
    result = CliRunner().invoke(app, ["ball", "track", str(bad), "--out", str(tmp_path / "b.csv")])
    assert result.exit_code != 0
    assert isinstance(result.exception, UserError)
    assert not (tmp_path / "b.csv").exists()
