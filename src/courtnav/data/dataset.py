"""The episode dataset on disk: writing it resumably, reading it back validated.

A dataset is a directory (DESIGN.md):

- ``manifest.json``: schema version, sources (path, sha256, fps, frame size, bytes), the
  extraction config, the canonical camera ``P*`` (3x4) and its image size, and counts;
- ``episodes.parquet``, ``frames.parquet``, ``tracks.parquet``: see :mod:`.schema`;
- ``review.json``: the review decisions (:mod:`.review`).

Writing goes video by video: :meth:`DatasetWriter.write_video` puts one video's tables into
``parts/<video_id>/`` (built in a hidden directory, a ``done.json`` marker written last, then
moved into place), so an interrupted extraction resumes with the videos that are not done.
:meth:`DatasetWriter.finalise` merges the parts into the top-level files. The manifest is
removed first and written last: a directory with a ``manifest.json`` holds a complete dataset.
The parts stay, so more videos can be added and finalised later.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from courtnav import __version__
from courtnav.data.review import STATUSES, Review, apply_review, read_review, write_review
from courtnav.data.schema import (
    EPISODES,
    FRAMES,
    TRACKS,
    atomic_write_json,
    merge_parquet,
    read_json,
    read_table,
    to_table,
    write_parquet,
)
from courtnav.errors import UserError
from courtnav.geometry import Camera, broadcast_camera

__all__ = [
    "MANIFEST_FILE",
    "MODES",
    "SCHEMA_VERSION",
    "Dataset",
    "DatasetWriter",
    "Manifest",
    "SourceInfo",
    "default_canonical_camera",
    "file_sha256",
    "load_dataset",
    "read_episodes",
    "read_manifest",
]

SCHEMA_VERSION = 1
MANIFEST_FILE = "manifest.json"
MODES: tuple[str, ...] = ("automatic", "semi")
_PARTS = "parts"
_BASE_FILE = "base.json"
_DONE_FILE = "done.json"
_SOURCE_FILE = "source.json"
# Video ids name directories and prefix episode ids ("<video_id>:<n>"), hence no ':' or '/'.
_VIDEO_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")


def _check_video_id(video_id: str) -> str:
    if not isinstance(video_id, str) or not _VIDEO_ID.match(video_id):
        raise ValueError(
            f"video_id must be 1-128 characters of letters, digits, '_', '.', '-' starting "
            f"with a letter or digit, got {video_id!r}"
        )
    return video_id


def default_canonical_camera() -> Camera:
    """The canonical expert view used when none is given: ``broadcast_camera(1280, 720)``."""
    return broadcast_camera(1280, 720)


def file_sha256(path: Path, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file, read in chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()


# --- manifest --------------------------------------------------------------------------------


def _positive_int(name: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class SourceInfo:
    """One source video: its id in the dataset, file path, content hash and format."""

    video_id: str
    path: str
    sha256: str
    fps: float
    width: int
    height: int
    n_frames: int
    size_bytes: int

    def __post_init__(self) -> None:
        _check_video_id(self.video_id)
        object.__setattr__(self, "path", str(self.path))
        if not re.fullmatch(r"[0-9a-f]{64}", str(self.sha256)):
            raise ValueError(f"sha256 must be 64 lowercase hex digits, got {self.sha256!r}")
        fps = float(self.fps)
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a positive number, got {self.fps!r}")
        object.__setattr__(self, "fps", fps)
        object.__setattr__(self, "width", _positive_int("width", self.width))
        object.__setattr__(self, "height", _positive_int("height", self.height))
        object.__setattr__(self, "n_frames", _positive_int("n_frames", self.n_frames, 0))
        object.__setattr__(self, "size_bytes", _positive_int("size_bytes", self.size_bytes, 0))

    @classmethod
    def from_file(
        cls, video_id: str, path: Path, fps: float, width: int, height: int, n_frames: int
    ) -> SourceInfo:
        """Describe the video file at ``path``, hashing it."""
        p = Path(path)
        return cls(video_id, str(p), file_sha256(p), fps, width, height, n_frames, p.stat().st_size)

    def to_dict(self) -> dict[str, Any]:
        return {
            "video_id": self.video_id,
            "path": self.path,
            "sha256": self.sha256,
            "fps": self.fps,
            "width": self.width,
            "height": self.height,
            "n_frames": self.n_frames,
            "size_bytes": self.size_bytes,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SourceInfo:
        """Inverse of :meth:`to_dict`; ValueError for a missing or bad field."""
        if not isinstance(data, Mapping):
            raise ValueError(f"a source must be an object, got {type(data).__name__}")
        names = [f for f in cls.__dataclass_fields__]
        missing = [n for n in names if n not in data]
        if missing:
            raise ValueError(f"source is missing {missing}")
        return cls(**{n: data[n] for n in names})


def _default_P() -> NDArray[np.float64]:
    return default_canonical_camera().P


@dataclass(frozen=True)
class Manifest:
    """What ``manifest.json`` holds.

    ``canonical_P`` (3, 4) the canonical camera ``P*`` and ``canonical_size`` its
    ``(width, height)``; ``config`` the extraction settings (JSON-ready); ``sources`` one
    :class:`SourceInfo` per video; ``counts`` the number of videos, tracks rows, episodes,
    episode frames and flagged episodes. The writer's ``manifest_base`` is a Manifest with no
    sources or counts yet.
    """

    canonical_P: NDArray[np.float64] = field(default_factory=_default_P)
    canonical_size: tuple[int, int] = (1280, 720)
    config: Mapping[str, Any] = field(default_factory=dict)
    sources: tuple[SourceInfo, ...] = ()
    counts: Mapping[str, int] = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION
    courtnav_version: str = __version__

    def __post_init__(self) -> None:
        P = np.array(self.canonical_P, dtype=np.float64)
        if P.shape != (3, 4) or not np.isfinite(P).all():
            raise ValueError(f"canonical_P must be a finite (3, 4) matrix, got shape {P.shape}")
        size = tuple(self.canonical_size)
        if len(size) != 2:
            raise ValueError(f"canonical_size must be (width, height), got {self.canonical_size}")
        size = (
            _positive_int("canonical width", size[0]),
            _positive_int("canonical height", size[1]),
        )
        Camera.from_projection(P, *size)  # raises for a P that is not a camera
        P.flags.writeable = False
        try:
            config = json.loads(json.dumps(dict(self.config), allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"config must be JSON-serialisable: {exc}") from exc
        sources = tuple(
            s if isinstance(s, SourceInfo) else SourceInfo.from_dict(s) for s in self.sources
        )
        ids = [s.video_id for s in sources]
        if len(set(ids)) != len(ids):
            raise ValueError(f"sources repeat a video_id: {ids}")
        counts = {str(k): _positive_int(f"counts[{k!r}]", v, 0) for k, v in self.counts.items()}
        version = _positive_int("schema_version", self.schema_version)
        object.__setattr__(self, "canonical_P", P)
        object.__setattr__(self, "canonical_size", size)
        object.__setattr__(self, "config", config)
        object.__setattr__(self, "sources", sources)
        object.__setattr__(self, "counts", counts)
        object.__setattr__(self, "schema_version", version)
        object.__setattr__(self, "courtnav_version", str(self.courtnav_version))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Manifest):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    @property
    def canonical_H(self) -> NDArray[np.float64]:
        """(3, 3) ground homography of the canonical camera, ``P*[:, [0, 1, 3]]``."""
        return self.canonical_P[:, [0, 1, 3]]

    @property
    def canonical_camera(self) -> Camera:
        return Camera.from_projection(self.canonical_P, *self.canonical_size)

    def base(self) -> Manifest:
        """This manifest without sources and counts: what must agree when resuming."""
        return replace(self, sources=(), counts={}, courtnav_version=__version__)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema_version": self.schema_version,
            "courtnav_version": self.courtnav_version,
            "canonical_camera": {
                "P": self.canonical_P.tolist(),
                "width": self.canonical_size[0],
                "height": self.canonical_size[1],
            },
            "config": dict(self.config),
            "sources": [s.to_dict() for s in self.sources],
            "counts": dict(self.counts),
        }

    @classmethod
    def from_dict(cls, data: Any) -> Manifest:
        """Inverse of :meth:`to_dict`; ValueError for a wrong version, missing or bad field."""
        if not isinstance(data, dict):
            raise ValueError("expected a JSON object")
        version = data.get("schema_version")
        if version != SCHEMA_VERSION:
            raise ValueError(
                f"schema version {version!r}, this courtnav reads version {SCHEMA_VERSION}"
            )
        missing = [k for k in ("canonical_camera", "config", "sources", "counts") if k not in data]
        if missing:
            raise ValueError(f"missing {', '.join(map(repr, missing))}")
        camera = data["canonical_camera"]
        if not isinstance(camera, dict) or not {"P", "width", "height"} <= camera.keys():
            raise ValueError("canonical_camera must hold 'P', 'width' and 'height'")
        if not isinstance(data["sources"], list):
            raise ValueError("sources must be a list")
        if not isinstance(data["config"], dict) or not isinstance(data["counts"], dict):
            raise ValueError("config and counts must be objects")
        return cls(
            canonical_P=np.asarray(camera["P"], dtype=np.float64),
            canonical_size=(camera["width"], camera["height"]),
            config=data["config"],
            sources=tuple(SourceInfo.from_dict(s) for s in data["sources"]),
            counts=data["counts"],
            schema_version=version,
            courtnav_version=str(data.get("courtnav_version", "")),
        )


def read_manifest(dataset_dir: Path) -> Manifest:
    """``dataset_dir/manifest.json`` validated; UserError naming the file otherwise."""
    root = Path(dataset_dir)
    if not root.is_dir():
        raise UserError(f"{root}: not a dataset directory")
    path = root / MANIFEST_FILE
    if not path.is_file():
        raise UserError(f"{path}: missing (not a finalised courtnav dataset)")
    try:
        return Manifest.from_dict(read_json(path))
    except ValueError as exc:
        raise UserError(f"{path}: {exc}") from exc


# --- writing ---------------------------------------------------------------------------------


def _flagged(episodes: pd.DataFrame) -> int:
    return int((episodes["flags"].astype(str) != "").sum())


class DatasetWriter:
    """Writes a dataset directory video by video, resumably.

    ``manifest_base`` fixes the canonical camera and extraction config; it is stored in
    ``parts/base.json`` the first time, and a later writer on the same directory must give the
    same one (or None to reuse it), so resumed parts never mix configs.
    """

    def __init__(self, path: Path, manifest_base: Manifest | None = None) -> None:
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise UserError(f"{self.path}: exists and is not a directory")
        self.parts = self.path / _PARTS
        self.parts.mkdir(parents=True, exist_ok=True)
        base_file = self.parts / _BASE_FILE
        if base_file.exists():
            try:
                stored = Manifest.from_dict(read_json(base_file)).base()
            except ValueError as exc:
                raise UserError(f"{base_file}: {exc}") from exc
            if manifest_base is not None and manifest_base.base() != stored:
                raise UserError(
                    f"{self.path}: was started with another canonical camera or extraction "
                    "config; use a new directory or remove this one"
                )
            self.base = stored
        else:
            self.base = (manifest_base or Manifest()).base()
            atomic_write_json(base_file, self.base.to_dict())

    def _part(self, video_id: str) -> Path:
        return self.parts / _check_video_id(video_id)

    def has_video(self, video_id: str) -> bool:
        """Whether ``video_id``'s part is completely written."""
        return (self._part(video_id) / _DONE_FILE).is_file()

    def videos(self) -> list[str]:
        """The ids of the videos whose parts are done, sorted."""
        return sorted(
            p.name for p in self.parts.iterdir() if p.is_dir() and (p / _DONE_FILE).is_file()
        )

    def write_video(
        self,
        video_id: str,
        source_info: SourceInfo | Mapping[str, Any],
        tracks: pd.DataFrame,
        episodes: pd.DataFrame,
        frames: pd.DataFrame,
        *,
        overwrite: bool = False,
    ) -> Path:
        """Write one video's part; returns its directory.

        Raises ValueError where the tables do not have the schema or do not belong to
        ``video_id`` (tracks and episodes of another video, episode ids not
        ``"<video_id>:..."`` or repeated, frames of unknown episodes, episodes without
        frames), and where the video is done already unless ``overwrite``.
        """
        final = self._part(video_id)
        if self.has_video(video_id) and not overwrite:
            raise ValueError(f"video {video_id!r} is written already (pass overwrite=True)")
        source = (
            source_info
            if isinstance(source_info, SourceInfo)
            else SourceInfo.from_dict({"video_id": video_id, **dict(source_info)})
        )
        if source.video_id != video_id:
            raise ValueError(f"source_info.video_id is {source.video_id!r}, expected {video_id!r}")
        tables = {
            TRACKS.name: to_table(tracks, TRACKS),
            EPISODES.name: to_table(episodes, EPISODES),
            FRAMES.name: to_table(frames, FRAMES),
        }
        _check_video_tables(video_id, tracks, episodes, frames)

        for stale in self.parts.glob(f".{video_id}.partial-*"):
            shutil.rmtree(stale, ignore_errors=True)
        partial = self.parts / f".{video_id}.partial-{os.getpid()}"
        partial.mkdir()
        try:
            for name, table in tables.items():
                write_parquet(partial / name, table)
            atomic_write_json(partial / _SOURCE_FILE, source.to_dict())
            atomic_write_json(
                partial / _DONE_FILE,
                {
                    "video_id": video_id,
                    "tracks": len(tracks),
                    "episodes": len(episodes),
                    "frames": len(frames),
                    "flagged": _flagged(episodes),
                },
            )
            if final.exists():
                shutil.rmtree(final)
            os.replace(partial, final)
        finally:
            shutil.rmtree(partial, ignore_errors=True)
        return final

    def finalise(self) -> Manifest:
        """Merge every done part into the top-level files and write the manifest last.

        Keeps an existing review.json (writes an empty one where there is none). Returns the
        manifest written.
        """
        videos = self.videos()
        sources = []
        for video in videos:
            path = self.parts / video / _SOURCE_FILE
            try:
                sources.append(SourceInfo.from_dict(read_json(path)))
            except ValueError as exc:
                raise UserError(f"{path}: {exc}") from exc
        parts = [self.parts / v for v in videos]
        ids: list[str] = []
        flagged = 0
        for part in parts:
            episodes = read_table(part / EPISODES.name, EPISODES)
            ids += episodes["episode_id"].tolist()
            flagged += _flagged(episodes)
        if len(set(ids)) != len(ids):
            dup = pd.Series(ids)[pd.Series(ids).duplicated()].iloc[0]
            raise UserError(f"{self.parts}: episode id {dup!r} appears in more than one part")

        (self.path / MANIFEST_FILE).unlink(missing_ok=True)
        counts = {"videos": len(videos), "flagged": flagged}
        for spec, key in ((TRACKS, "tracks"), (EPISODES, "episodes"), (FRAMES, "frames")):
            counts[key] = merge_parquet([p / spec.name for p in parts], self.path / spec.name, spec)
        if not (self.path / "review.json").exists():
            write_review(self.path, Review())
        manifest = replace(self.base, sources=tuple(sources), counts=counts)
        atomic_write_json(self.path / MANIFEST_FILE, manifest.to_dict())
        return manifest


def _check_video_tables(
    video_id: str, tracks: pd.DataFrame, episodes: pd.DataFrame, frames: pd.DataFrame
) -> None:
    for name, df in (("tracks", tracks), ("episodes", episodes)):
        others = set(df["video_id"].astype(str)) - {video_id}
        if others:
            raise ValueError(f"{name} holds rows of other videos {sorted(others)[:3]}")
    if tracks["frame"].duplicated().any():
        raise ValueError("tracks repeats a frame")
    ids = episodes["episode_id"].astype(str)
    if ids.duplicated().any():
        raise ValueError(f"episodes repeat episode id {ids[ids.duplicated()].iloc[0]!r}")
    foreign = [i for i in ids if not i.startswith(f"{video_id}:")]
    if foreign:
        raise ValueError(f"episode id {foreign[0]!r} does not start with '{video_id}:'")
    frame_ids = set(frames["episode_id"].astype(str))
    unknown = frame_ids - set(ids)
    if unknown:
        raise ValueError(f"frames refer to unknown episodes {sorted(unknown)[:3]}")
    empty = set(ids) - frame_ids
    if empty:
        raise ValueError(f"episodes without frames {sorted(empty)[:3]}")


# --- reading ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Dataset:
    """A loaded dataset. ``episodes.status`` follows ``review``; in ``mode == "semi"`` the
    rejected episodes and their frames are left out (``tracks`` stays whole)."""

    path: Path
    mode: str
    manifest: Manifest
    episodes: pd.DataFrame
    frames: pd.DataFrame
    tracks: pd.DataFrame
    review: Review

    @property
    def canonical_H(self) -> NDArray[np.float64]:
        return self.manifest.canonical_H

    def episode_frames(self, episode_id: str) -> pd.DataFrame:
        """The frames of one episode, in frame order."""
        rows = self.frames[self.frames["episode_id"] == episode_id]
        if rows.empty:
            raise KeyError(f"no episode {episode_id!r} in {self.path} ({self.mode})")
        return rows.sort_values("frame").reset_index(drop=True)


def _check_episodes(path: Path, episodes: pd.DataFrame, manifest: Manifest) -> None:
    ids = episodes["episode_id"]
    if ids.duplicated().any():
        raise UserError(f"{path}: episode id {ids[ids.duplicated()].iloc[0]!r} appears twice")
    videos = {s.video_id for s in manifest.sources}
    stray = sorted(set(episodes["video_id"]) - videos)
    if stray:
        raise UserError(f"{path}: video {stray[0]!r} is not among the manifest's sources")
    backwards = episodes["start_frame"] > episodes["end_frame"]
    if backwards.any():
        raise UserError(f"{path}: episode {ids[backwards].iloc[0]!r} ends before it starts")
    bad_status = ~episodes["status"].isin(STATUSES)
    if bad_status.any():
        raise UserError(
            f"{path}: status {episodes['status'][bad_status].iloc[0]!r} is not one of {STATUSES}"
        )


def read_episodes(dataset_dir: Path) -> tuple[Manifest, pd.DataFrame, Review]:
    """The manifest, the episodes (status from review.json) and the review of a dataset.

    Validates manifest.json, episodes.parquet and review.json only (cheap: for listing and
    reviewing); review decisions for ids not in the dataset are ignored here.
    """
    root = Path(dataset_dir)
    manifest = read_manifest(root)
    path = root / EPISODES.name
    episodes = read_table(path, EPISODES)
    _check_episodes(path, episodes, manifest)
    review = read_review(root)
    return manifest, apply_review(episodes, review), review


def load_dataset(path: Path, mode: str = "automatic") -> Dataset:
    """Read a finalised dataset, validating every file and the ids between them.

    ``mode``: ``"automatic"`` (every episode) or ``"semi"`` (the rejected ones left out).
    A missing or unreadable file, a missing column, a wrong dtype or schema version, counts
    that disagree with the manifest, or ids that do not match between files raise UserError
    naming the file and the problem.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    root = Path(path)
    manifest, episodes, review = read_episodes(root)
    frames_path, tracks_path = root / FRAMES.name, root / TRACKS.name
    frames = read_table(frames_path, FRAMES)
    tracks = read_table(tracks_path, TRACKS)

    ids = set(episodes["episode_id"])
    stray = sorted(set(frames["episode_id"]) - ids)
    if stray:
        raise UserError(f"{frames_path}: episode id {stray[0]!r} is not in episodes.parquet")
    empty = sorted(ids - set(frames["episode_id"]))
    if empty:
        raise UserError(f"{frames_path}: no frames for episode {empty[0]!r}")
    bounds = episodes.set_index("episode_id")[["start_frame", "end_frame"]]
    joined = bounds.reindex(frames["episode_id"]).to_numpy()
    outside = (frames["frame"].to_numpy() < joined[:, 0]) | (
        frames["frame"].to_numpy() > joined[:, 1]
    )
    if outside.any():
        row = int(np.argmax(outside))
        raise UserError(
            f"{frames_path}: frame {frames['frame'].iloc[row]} lies outside episode "
            f"{frames['episode_id'].iloc[row]!r}"
        )
    videos = {s.video_id for s in manifest.sources}
    stray = sorted(set(tracks["video_id"]) - videos)
    if stray:
        raise UserError(f"{tracks_path}: video {stray[0]!r} is not among the manifest's sources")
    actual = {
        "videos": len(manifest.sources),
        "tracks": len(tracks),
        "episodes": len(episodes),
        "frames": len(frames),
        "flagged": _flagged(episodes),
    }
    for key, value in actual.items():
        if key in manifest.counts and manifest.counts[key] != value:
            raise UserError(
                f"{root / MANIFEST_FILE}: counts say {manifest.counts[key]} {key}, the files "
                f"hold {value}"
            )
    unknown = sorted(set(review.decisions) - ids)
    if unknown:
        raise UserError(
            f"{root / 'review.json'}: decision for unknown episode id {unknown[0]!r} "
            f"(clear it with: courtnav review {root} --reset {unknown[0]})"
        )

    if mode == "semi":
        keep = episodes["status"] != "rejected"
        episodes = episodes[keep]
        frames = frames[frames["episode_id"].isin(set(episodes["episode_id"]))]
    return Dataset(
        path=root,
        mode=mode,
        manifest=manifest,
        episodes=episodes.reset_index(drop=True),
        frames=frames.reset_index(drop=True),
        tracks=tracks,
        review=review,
    )
