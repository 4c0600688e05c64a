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
from courtnav.extract.pipeline import ExtractConfig, extract_video, parse_oracle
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


def test_bad_config():
    with pytest.raises(ValueError, match="unknown oracle"):
        ExtractConfig(oracle=("racket",))
    with pytest.raises(ValueError, match="hits-model"):
        ExtractConfig(oracle=("court",))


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
    assert "junk.mp4" in summary["failed"][0]["error"]
    dataset = load_dataset(out)
    assert len(dataset.episodes) == summary["episodes"]
    again = runner.invoke(
        app, ["extract", str(video), "--out", str(out), "--oracle", ",".join(ORACLE), "--json"]
    )
    assert again.exit_code == 0
    assert json.loads(again.stdout.strip().splitlines()[-1])["skipped_done"] == ["match"]
