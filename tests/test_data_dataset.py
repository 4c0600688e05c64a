"""The dataset directory: write, resume, finalise, load, validation errors, review state."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.data import (
    SCHEMA_VERSION,
    DatasetWriter,
    Manifest,
    Review,
    SourceInfo,
    default_canonical_camera,
    load_dataset,
    read_review,
    update_review,
    write_review,
)
from courtnav.errors import UserError
from courtnav.extract.episodes import EpisodeConfig, cut_episodes
from test_extract_episodes import CANONICAL_H, hit_times, synthetic_tracks

CONFIG = EpisodeConfig()


def video_tables(video_id: str, flag_missing: bool = False):
    tracks, _, _ = synthetic_tracks(video_id=video_id)
    if flag_missing:
        tracks.loc[15:30, "ball_visible"] = False
    tracks["ball_score"] = np.linspace(0.0, 1.0, len(tracks))  # an extra column survives
    episodes, frames = cut_episodes(tracks, hit_times(), CANONICAL_H, CONFIG)
    return tracks, episodes, frames


def source(tmp_path: Path, video_id: str) -> SourceInfo:
    path = tmp_path / f"{video_id}.mp4"
    path.write_bytes(video_id.encode() * 100)
    return SourceInfo.from_file(video_id, path, fps=25.0, width=1280, height=720, n_frames=125)


def base() -> Manifest:
    return Manifest(canonical_P=default_canonical_camera().P, config=CONFIG.to_dict())


@pytest.fixture
def dataset(tmp_path) -> Path:
    root = tmp_path / "ds"
    writer = DatasetWriter(root, base())
    for vid, flag in (("a", False), ("b", True)):
        writer.write_video(vid, source(tmp_path, vid), *video_tables(vid, flag))
    writer.finalise()
    return root


# --- round trip ------------------------------------------------------------------------------


def test_write_finalise_load_round_trip(dataset, tmp_path):
    ds = load_dataset(dataset)
    assert ds.mode == "automatic"
    assert ds.episodes["episode_id"].tolist() == ["a:0000", "a:0001", "b:0000", "b:0001"]
    assert ds.episodes["flags"].tolist() == ["", "", "missing_ball", ""]
    assert (ds.episodes["status"] == "auto").all()
    for vid, flag in (("a", False), ("b", True)):
        tracks, episodes, frames = video_tables(vid, flag)
        got = ds.tracks[ds.tracks["video_id"] == vid].reset_index(drop=True)
        pd.testing.assert_frame_equal(got.drop(columns="H"), tracks.drop(columns="H"))
        np.testing.assert_array_equal(np.stack(got["H"]), np.array(tracks["H"].tolist()))
        got = ds.frames[ds.frames["episode_id"].str.startswith(f"{vid}:")]
        got = got.reset_index(drop=True)
        pd.testing.assert_frame_equal(got.drop(columns="H"), frames.drop(columns="H"))
        got = ds.episodes[ds.episodes["video_id"] == vid].reset_index(drop=True)
        pd.testing.assert_frame_equal(got, episodes)
    m = ds.manifest
    assert m.schema_version == SCHEMA_VERSION
    np.testing.assert_array_equal(m.canonical_P, default_canonical_camera().P)
    np.testing.assert_array_equal(ds.canonical_H, CANONICAL_H)
    assert m.config == CONFIG.to_dict()
    assert [s.video_id for s in m.sources] == ["a", "b"]
    assert m.sources[0] == source(tmp_path, "a")
    assert m.counts == {"videos": 2, "tracks": 250, "episodes": 4, "frames": 124, "flagged": 1}
    assert json.loads((dataset / "review.json").read_text()) == {}
    assert len(ds.episode_frames("a:0001")) == 31
    # No temporary files are left behind.
    assert not [p for p in dataset.rglob(".*") if ".tmp" in p.name or ".partial" in p.name]


def test_manifest_dict_round_trip():
    m = Manifest(
        canonical_P=default_canonical_camera().P * 2.0,
        canonical_size=(1920, 1080),
        config={"a": [1, 2], "b": {"c": 0.5}},
        counts={"episodes": 3},
    )
    assert Manifest.from_dict(json.loads(json.dumps(m.to_dict()))) == m


@pytest.mark.parametrize(
    "kwargs",
    [{"canonical_P": np.eye(3)}, {"canonical_size": (0, 720)}, {"config": {"x": object()}}],
)
def test_bad_manifest_raises(kwargs):
    with pytest.raises(ValueError):
        Manifest(**kwargs)


# --- resume ----------------------------------------------------------------------------------


def test_resume_skips_done_videos_and_redoes_partial_ones(tmp_path):
    root = tmp_path / "ds"
    writer = DatasetWriter(root, base())
    part = writer.write_video("a", source(tmp_path, "a"), *video_tables("a"))
    before = {p.name: p.stat().st_mtime_ns for p in part.iterdir()}
    # An interrupted write of "b": its part directory exists but has no done marker.
    (root / "parts" / "b").mkdir()
    (root / "parts" / "b" / "tracks.parquet").write_bytes(b"half a file")

    again = DatasetWriter(root)  # resumes with the stored base
    assert again.has_video("a") and not again.has_video("b")
    assert again.videos() == ["a"]
    with pytest.raises(ValueError, match="written already"):
        again.write_video("a", source(tmp_path, "a"), *video_tables("a"))
    assert {p.name: p.stat().st_mtime_ns for p in part.iterdir()} == before
    again.write_video("b", source(tmp_path, "b"), *video_tables("b"))
    assert again.videos() == ["a", "b"]
    assert again.finalise().counts["episodes"] == 4
    assert len(load_dataset(root).episodes) == 4


def test_resume_with_another_config_is_refused(tmp_path):
    root = tmp_path / "ds"
    DatasetWriter(root, base())
    other = Manifest(config=EpisodeConfig(max_jump_px=10.0).to_dict())
    with pytest.raises(UserError, match="another canonical camera or extraction config"):
        DatasetWriter(root, other)


def test_write_video_checks_the_tables(tmp_path):
    writer = DatasetWriter(tmp_path / "ds")
    tracks, episodes, frames = video_tables("a")
    src = source(tmp_path, "a")
    with pytest.raises(ValueError, match="video_id"):
        writer.write_video("a:b", src, tracks, episodes, frames)
    with pytest.raises(ValueError, match="other videos"):
        writer.write_video("a", src, tracks.assign(video_id="z"), episodes, frames)
    with pytest.raises(ValueError, match="episodes without frames"):
        writer.write_video("a", src, tracks, episodes, frames.iloc[:10])
    with pytest.raises(ValueError, match="frames.parquet: missing columns"):
        writer.write_video("a", src, tracks, episodes, frames.drop(columns="ball_uc"))
    with pytest.raises(ValueError, match="'frame'"):
        writer.write_video("a", src, tracks.assign(frame=tracks["frame"] * 1.0), episodes, frames)
    assert not writer.has_video("a")


# --- validation on load ----------------------------------------------------------------------


def _truncate(root: Path) -> str:
    path = root / "episodes.parquet"
    path.write_bytes(path.read_bytes()[:100])
    return "episodes.parquet"


def _garbage(root: Path) -> str:
    (root / "tracks.parquet").write_text("not parquet at all")
    return "tracks.parquet"


def _drop_column(root: Path) -> str:
    path = root / "frames.parquet"
    pq.write_table(pq.read_table(path).drop_columns(["ball_uc"]), path)
    return "frames.parquet"


def _wrong_dtype(root: Path) -> str:
    path = root / "episodes.parquet"
    table = pq.read_table(path)
    i = table.column_names.index("start_frame")
    table = table.set_column(i, "start_frame", table.column(i).cast(pa.float64()))
    pq.write_table(table, path)
    return "episodes.parquet"


def _wrong_version(root: Path) -> str:
    path = root / "manifest.json"
    data = json.loads(path.read_text())
    data["schema_version"] = SCHEMA_VERSION + 1
    path.write_text(json.dumps(data))
    return "manifest.json"


def _no_manifest(root: Path) -> str:
    (root / "manifest.json").unlink()
    return "manifest.json"


def _stray_episode_id(root: Path) -> str:
    path = root / "frames.parquet"
    table = pq.read_table(path)
    ids = table.column("episode_id").to_pylist()
    ids[0] = "c:0000"
    pq.write_table(table.set_column(0, "episode_id", pa.array(ids)), path)
    return "frames.parquet"


def _bad_counts(root: Path) -> str:
    path = root / "manifest.json"
    data = json.loads(path.read_text())
    data["counts"]["episodes"] = 7
    path.write_text(json.dumps(data))
    return "manifest.json"


def _bad_review(root: Path) -> str:
    (root / "review.json").write_text('{"a:0000": "maybe"}')
    return "review.json"


def _unknown_review_id(root: Path) -> str:
    (root / "review.json").write_text('{"zz:0000": "rejected"}')
    return "review.json"


@pytest.mark.parametrize(
    "damage",
    [
        _truncate,
        _garbage,
        _drop_column,
        _wrong_dtype,
        _wrong_version,
        _no_manifest,
        _stray_episode_id,
        _bad_counts,
        _bad_review,
        _unknown_review_id,
    ],
)
def test_damaged_dataset_gives_one_line_user_error_naming_the_file(dataset, damage):
    name = damage(dataset)
    with pytest.raises(UserError) as info:
        load_dataset(dataset)
    message = str(info.value)
    assert name in message
    assert "\n" not in message


def test_load_rejects_an_unknown_mode_and_a_missing_directory(dataset, tmp_path):
    with pytest.raises(ValueError, match="mode"):
        load_dataset(dataset, mode="manual")
    with pytest.raises(UserError, match="not a dataset directory"):
        load_dataset(tmp_path / "nowhere")


# --- review state ----------------------------------------------------------------------------


def test_semi_leaves_out_rejected_episodes(dataset):
    update_review(
        dataset, ["a:0000", "a:0001", "b:0000", "b:0001"], accept=["a:0001"], reject=["b:0000"]
    )
    auto = load_dataset(dataset, mode="automatic")
    semi = load_dataset(dataset, mode="semi")
    status = dict(zip(auto.episodes["episode_id"], auto.episodes["status"], strict=True))
    assert status == {
        "a:0000": "auto",
        "a:0001": "accepted",
        "b:0000": "rejected",
        "b:0001": "auto",
    }
    assert semi.episodes["episode_id"].tolist() == ["a:0000", "a:0001", "b:0001"]
    assert "b:0000" not in set(semi.frames["episode_id"])
    assert len(semi.frames) == len(auto.frames) - 31
    assert len(semi.tracks) == len(auto.tracks)


def test_update_review_validates_ids(dataset):
    known = ["a:0000", "b:0000"]
    with pytest.raises(UserError, match="unknown episode ids 'x:1', 'y:2'"):
        update_review(dataset, known, accept=["a:0000", "x:1"], reject=["y:2"])
    with pytest.raises(UserError, match="both accept and reject"):
        update_review(dataset, known, accept=["a:0000"], reject=["a:0000"])
    assert read_review(dataset) == Review()  # nothing written on error
    update_review(dataset, known, reject=["a:0000"])
    assert read_review(dataset).decisions == {"a:0000": "rejected"}
    # A stale decision (its episode gone) can still be reset.
    write_review(dataset, Review({"gone:0001": "accepted"}))
    assert update_review(dataset, known, reset=["gone:0001"]) == Review()


@settings(max_examples=30, deadline=None)
@given(
    st.dictionaries(
        st.text(min_size=1, max_size=12), st.sampled_from(["accepted", "rejected"]), max_size=8
    )
)
def test_review_file_round_trip(tmp_path_factory, decisions):
    root = tmp_path_factory.mktemp("review")
    write_review(root, Review(decisions))
    assert read_review(root).decisions == decisions
    assert not [p for p in os.listdir(root) if p != "review.json"]
