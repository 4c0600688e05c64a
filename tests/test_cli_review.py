"""`courtnav review`: listing flagged episodes and recording decisions, through Typer."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from courtnav.cli.review import review
from courtnav.data import DatasetWriter, SourceInfo, load_dataset, read_review
from courtnav.errors import UserError
from courtnav.extract.episodes import cut_episodes
from test_extract_episodes import CANONICAL_H, hit_times, synthetic_tracks

app = typer.Typer()
app.command()(review)
runner = CliRunner()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """Two videos; v1's first episode has no return, v2's second misses the ball."""
    root = tmp_path_factory.mktemp("cli") / "ds"
    writer = DatasetWriter(root)
    for vid in ("v1", "v2"):
        tracks, _, _ = synthetic_tracks(video_id=vid)
        hits = hit_times()
        if vid == "v1":
            hits = hits[[0, 2, 3]]
        else:
            tracks.loc[75:95, "ball_visible"] = False
        episodes, frames = cut_episodes(tracks, hits, CANONICAL_H)
        source = SourceInfo(vid, f"{vid}.mp4", "0" * 64, 25.0, 1280, 720, len(tracks), 1000)
        writer.write_video(vid, source, tracks, episodes, frames)
    writer.finalise()
    return root


@pytest.fixture
def ds(dataset, tmp_path) -> Path:
    """A fresh copy for tests that write decisions."""
    import shutil

    copy = tmp_path / "ds"
    shutil.copytree(dataset, copy)
    return copy


def invoke(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def listed(ds: Path, *extra: str) -> dict:
    res = invoke(ds, "--json", *extra)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_lists_flagged_episodes_as_a_table(dataset):
    res = invoke(dataset)
    assert res.exit_code == 0, res.output
    assert "v1:0000" in res.stdout and "v2:0001" in res.stdout
    assert "v1:0001" not in res.stdout and "v2:0000" not in res.stdout
    assert "no_return" in res.stdout and "missing_ball" in res.stdout
    assert "2 flagged episodes of 4" in res.stdout


def test_all_lists_every_episode(dataset):
    out = listed(dataset, "--all")
    assert [e["episode_id"] for e in out["episodes"]] == [
        "v1:0000",
        "v1:0001",
        "v2:0000",
        "v2:0001",
    ]
    assert out["counts"] == {
        "episodes": 4,
        "flagged": 2,
        "auto": 4,
        "accepted": 0,
        "rejected": 0,
    }
    first = out["episodes"][0]
    assert first["flags"] == ["no_return"] and first["near_hit_t"] is None
    assert first["t_start"] == 0.4 and first["start_frame"] == 10
    assert "v1:0000" in invoke(dataset, "--all").stdout


def test_accept_reject_reset_record_decisions(ds):
    out = listed(ds, "--accept", "v1:0000", "--reject", "v2:0001", "--reject", "v2:0000")
    assert out["changed"] == {
        "accepted": ["v1:0000"],
        "rejected": ["v2:0001", "v2:0000"],
        "reset": [],
    }
    assert read_review(ds).decisions == {
        "v1:0000": "accepted",
        "v2:0000": "rejected",
        "v2:0001": "rejected",
    }
    status = {e["episode_id"]: e["status"] for e in out["episodes"]}
    assert status == {"v1:0000": "accepted", "v2:0001": "rejected"}  # the flagged ones
    semi = load_dataset(ds, mode="semi")
    assert semi.episodes["episode_id"].tolist() == ["v1:0000", "v1:0001"]

    res = invoke(ds, "--reset", "v2:0001")
    assert res.exit_code == 0, res.output
    assert "reset 1: v2:0001" in res.stdout
    assert read_review(ds).decisions == {"v1:0000": "accepted", "v2:0000": "rejected"}


def test_several_ids_after_one_option(ds):
    out = listed(ds, "--reject", "v1:0000", "v1:0001", "v2:0000")
    assert out["changed"]["rejected"] == ["v1:0000", "v1:0001", "v2:0000"]
    assert out["counts"]["rejected"] == 3


def test_ids_without_exactly_one_option_are_refused(ds):
    for args in (("v1:0000",), ("--accept", "v1:0000", "--reject", "v1:0001", "v2:0000")):
        res = invoke(ds, *args)
        assert isinstance(res.exception, UserError), res.output
        assert "exactly one of --accept" in str(res.exception)
    assert read_review(ds).decisions == {}


def test_unknown_ids_are_named_and_nothing_is_written(ds):
    res = invoke(ds, "--accept", "v1:0000", "--accept", "v9:0001")
    assert isinstance(res.exception, UserError)
    assert "unknown episode id 'v9:0001'" in str(res.exception)
    assert read_review(ds).decisions == {}


def test_not_a_dataset_is_a_user_error(tmp_path):
    res = invoke(tmp_path)
    assert isinstance(res.exception, UserError)
    assert "manifest.json" in str(res.exception)
