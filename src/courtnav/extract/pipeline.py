"""The extraction pipeline: one broadcast video in, its tracks and episodes out.

The six stages of the paper run over one streaming decode of the video:

1. matchplay filter: every frame's small feature vector is kept while streaming and clustered
   once the video has been read;
2. audio hit detector: over the whole sound track (or, with `ExtractConfig.events_model`, hits
   found in the ball track once it is complete: `extract.ball_events`, for videos without
   usable sound; with both models, the two together: `extract.hit_fusion`);
3. court (H per frame), 4. ball and 5. near player: frame stages that see every decoded
   frame in order;
6. episodes: cut from the tracks and the hit times.

Frame stages are pluggable objects with `update(frame_index, t, bgr, row)` (writing their
columns into the frame's row) and `finish(tracks)` (whole-video smoothing such as gap filling);
each counts what it could not do in `stats`. Any of court, ball, player and hits can instead
come from a synthetic match's ground truth (`oracle`), which also serves as an ablation.

Pixels in `tracks` are of the frame as decoded (DESIGN.md); `k1` is the lens's radial term,
and episodes are cut on undistorted pixels so that they agree with the pinhole `H`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd

from courtnav.errors import UserError
from courtnav.extract.episodes import TRACK_COLUMNS, EpisodeConfig, cut_episodes
from courtnav.extract.matchplay import MatchplayConfig, fit_predict, preprocess
from courtnav.extract.media import NoAudioError, VideoInfo, iter_frames, probe, read_audio
from courtnav.geometry import undistort

ORACLE_STAGES = ("court", "ball", "player", "hits")
TRUTH_FILE = "truth.parquet"
EVENTS_FILE = "events.parquet"


class FrameStage(Protocol):
    """A stage that sees every decoded frame in order."""

    name: str
    stats: dict[str, int]

    def update(self, frame_index: int, t: float, bgr: np.ndarray, row: dict) -> None: ...

    def finish(self, tracks: pd.DataFrame) -> pd.DataFrame: ...


@dataclass(frozen=True)
class ExtractConfig:
    """Settings of one extraction run (stored in the dataset manifest)."""

    oracle: tuple[str, ...] = ()
    hits_model: str | None = None
    ball_model: str | None = None
    events_model: str | None = None
    matchplay: MatchplayConfig = field(default_factory=MatchplayConfig)
    episodes: EpisodeConfig = field(default_factory=EpisodeConfig)

    def __post_init__(self) -> None:
        unknown = sorted(set(self.oracle) - set(ORACLE_STAGES))
        if unknown:
            raise ValueError(f"unknown oracle stage(s) {unknown}; choose from {ORACLE_STAGES}")
        object.__setattr__(self, "oracle", tuple(s for s in ORACLE_STAGES if s in self.oracle))
        # The two models together are one source: the sound and the ball track fused.
        sources = ("hits" in self.oracle) + (
            self.hits_model is not None or self.events_model is not None
        )
        if sources == 0:
            raise ValueError(
                "the hit detector needs a model (--hits-model MODEL, trained with "
                "`courtnav hits train`), or hits found in the ball track (--events-model "
                "MODEL, from `courtnav ball events-train`), or hits from the truth "
                "(--oracle hits)"
            )
        if sources > 1:
            raise ValueError(
                "hits come from one source: give --hits-model and/or --events-model, or "
                "--oracle hits"
            )

    def to_dict(self) -> dict[str, Any]:
        return {
            "oracle": list(self.oracle),
            "hits_model": self.hits_model,
            "ball_model": self.ball_model,
            "events_model": self.events_model,
            "matchplay": asdict(self.matchplay),
            "episodes": self.episodes.to_dict(),
        }


@dataclass
class VideoExtraction:
    """One video's results: DESIGN.md's tracks, episodes and frames tables and a summary."""

    info: VideoInfo
    tracks: pd.DataFrame
    episodes: pd.DataFrame
    frames: pd.DataFrame
    hit_times: np.ndarray
    summary: dict[str, Any]


def parse_oracle(text: str | None) -> tuple[str, ...]:
    """'court,ball' -> ('court', 'ball'); '' or None -> ()."""
    if not text:
        return ()
    return tuple(s.strip() for s in text.split(",") if s.strip())


class _Timer:
    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def add(self, name: str, start: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start


class OracleStage:
    """Court, ball and/or player tracks taken from a synthetic match's truth.parquet."""

    name = "oracle"

    def __init__(self, truth_path: Path, stages: tuple[str, ...]) -> None:
        try:
            self.truth = pd.read_parquet(truth_path).set_index("frame")
        except Exception as exc:  # pyarrow raises several types for a bad file
            raise UserError(f"{truth_path}: cannot read the ground truth ({exc})") from exc
        self.stages = stages
        self.stats: dict[str, int] = {"frames_without_truth": 0}

    def update(self, frame_index: int, t: float, bgr: np.ndarray, row: dict) -> None:
        if frame_index not in self.truth.index:
            self.stats["frames_without_truth"] += 1
            return
        truth = self.truth.loc[frame_index]
        P = truth["P"]
        # Only the main camera's frames have a court homography; replays show another angle
        # that the court stage would find too, but truth for it is only meaningful where the
        # main camera is on air.
        main = truth["scene"] == "matchplay" and P is not None
        if "court" in self.stages and main:
            P = np.asarray(P, dtype=np.float64).reshape(3, 4)
            row["H"] = (P[:, [0, 1, 3]] / P[2, 3]).reshape(-1).tolist()
            row["k1"] = float(truth["k1"])
        if "ball" in self.stages and main and bool(truth["ball_visible"]):
            row["ball_u"], row["ball_v"] = float(truth["ball_u"]), float(truth["ball_v"])
            row["ball_visible"] = True
        if "player" in self.stages and main:
            row["player_u"], row["player_v"] = float(truth["near_u"]), float(truth["near_v"])
            row["player_x"], row["player_y"] = float(truth["near_x"]), float(truth["near_y"])

    def finish(self, tracks: pd.DataFrame) -> pd.DataFrame:
        return tracks


def _empty_row(video_id: str, frame_index: int, t: float) -> dict:
    nan = float("nan")
    return {
        "video_id": video_id,
        "frame": frame_index,
        "t": t,
        "matchplay": False,
        "H": None,
        "k1": 0.0,
        "ball_u": nan,
        "ball_v": nan,
        "ball_visible": False,
        "player_u": nan,
        "player_v": nan,
        "player_x": nan,
        "player_y": nan,
        "hit": False,
    }


def _truth_dir(video: Path, needed: bool) -> Path | None:
    if not needed:
        return None
    truth = video.parent / TRUTH_FILE
    if not truth.is_file():
        raise UserError(f"{video}: --oracle needs the synthetic match's {TRUTH_FILE} beside it")
    return video.parent


def _oracle_hits(match_dir: Path) -> np.ndarray:
    path = match_dir / EVENTS_FILE
    try:
        events = pd.read_parquet(path)
    except Exception as exc:
        raise UserError(f"{path}: cannot read the events for --oracle hits ({exc})") from exc
    return np.sort(events.loc[events["kind"] == "hit", "t"].to_numpy(dtype=np.float64))


def _matchplay_ball(tracks: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(t (N,), ball pixels (N, 2)) of ``tracks``, NaN but in matchplay frames with the ball
    seen (a replay's ball is another view)."""
    ok = tracks["ball_visible"].to_numpy(dtype=bool) & tracks["matchplay"].to_numpy(dtype=bool)
    uv = np.where(ok[:, None], tracks[["ball_u", "ball_v"]].to_numpy(dtype=np.float64), np.nan)
    return tracks["t"].to_numpy(dtype=np.float64), uv


def ball_track_hits(tracks: pd.DataFrame, model, width: int, height: int) -> np.ndarray:
    """Hit times (s) found in the ball track of one video's ``tracks`` by a
    `BallEventModel`, from matchplay frames only (a replay's ball is another view)."""
    t, uv = _matchplay_ball(tracks)
    found = model.find_events(t, uv, height, width)
    return np.sort(found.loc[found["kind"] == "hit", "t"].to_numpy(dtype=np.float64))


def fused_hits(tracks: pd.DataFrame, model, width: int, height: int, sound: tuple) -> np.ndarray:
    """Hit times (s) of the sound's candidates ``sound`` (`HitDetector.candidates`:
    times, scores, threshold) and the matchplay ball track of ``tracks`` together
    (`hit_fusion.fuse_hits`, at the detector's own threshold)."""
    from courtnav.extract.hit_fusion import FusionConfig, ball_candidates, fuse_hits

    sound_t, sound_p, threshold = sound
    t, uv = _matchplay_ball(tracks)
    events = ball_candidates(model, t, uv, height, width)
    return fuse_hits(sound_t, sound_p, events, FusionConfig(sound_threshold=threshold))


def undistorted_tracks(tracks: pd.DataFrame, width: int, height: int) -> pd.DataFrame:
    """Tracks with ball and player pixels moved to the pinhole image of each frame's H."""
    out = tracks.copy()
    for prefix in ("ball", "player"):
        uv = np.array(out[[f"{prefix}_u", f"{prefix}_v"]], dtype=np.float64)
        for k1 in np.unique(out["k1"].to_numpy(dtype=np.float64)):
            rows = (out["k1"].to_numpy() == k1) & np.isfinite(uv).all(axis=1)
            if k1 != 0.0 and rows.any():
                uv[rows] = undistort(uv[rows], k1, width, height)
        out[f"{prefix}_u"], out[f"{prefix}_v"] = uv[:, 0], uv[:, 1]
    return out


def default_frame_stages(config: ExtractConfig) -> list[FrameStage]:
    """The trackers for the stages not taken from the oracle, court first (the others read
    its H): the ball tracker is the classic one, or the TrackNet at ``config.ball_model``."""
    stages: list[FrameStage] = []
    if "court" not in config.oracle:
        from courtnav.extract.court import CourtStage

        stages.append(CourtStage())
    if "ball" not in config.oracle:
        from courtnav.extract.ball import make_ball_tracker

        stages.append(make_ball_tracker(config.ball_model))
    if "player" not in config.oracle:
        from courtnav.extract.player import PlayerTracker

        stages.append(PlayerTracker())
    return stages


def run_frame_stages(
    frames: Iterable[tuple[int, float, np.ndarray]], stages: Sequence[FrameStage]
) -> pd.DataFrame:
    """The tracks of ``stages`` (in order: court first) over ``frames`` ((index, t, bgr), as
    `media.iter_frames` yields them), every frame taken as matchplay: what `extract_video`
    does between decoding and episodes, without the matchplay filter, hits or timings. For
    checking the frame stages together on clips known to be all matchplay."""
    rows = []
    for index, t, bgr in frames:
        row: dict[str, Any] = {"frame": index, "t": t}
        for stage in stages:
            stage.update(index, t, bgr, row)
        rows.append(row)
    if not rows:
        raise ValueError("frames holds no frame")
    tracks = pd.DataFrame(rows)
    tracks["matchplay"] = True
    for stage in stages:
        tracks = stage.finish(tracks)
    return tracks


def extract_video(
    path: Path,
    video_id: str,
    config: ExtractConfig,
    canonical_H: np.ndarray,
    frame_stages: list[FrameStage] | None = None,
    progress: Callable[[str, int, int | None], None] | None = None,
) -> VideoExtraction:
    """Run the six stages over one video. `frame_stages` are the court/ball/player trackers
    that are not taken from the oracle, in order (court first: later stages read its H)."""
    path = Path(path)
    info = probe(path)
    timer = _Timer()
    match_dir = _truth_dir(path, needed=bool(config.oracle))
    stages: list[FrameStage] = (
        default_frame_stages(config) if frame_stages is None else list(frame_stages)
    )
    visual_oracle = tuple(s for s in config.oracle if s != "hits")
    if visual_oracle:
        stages.insert(0, OracleStage(match_dir / TRUTH_FILE, visual_oracle))
    missing = {"court", "ball", "player"} - set(visual_oracle) - {s.name for s in stages}
    if missing:
        raise UserError(
            f"no tracker for {sorted(missing)}: give one in frame_stages, or take them "
            f"from a synthetic match's truth with --oracle"
        )

    # Hits first: a video without sound fails before the long decode.
    start = time.perf_counter()
    events_model = None
    sound = None  # the sound's candidates, when they are fused with the ball track's
    hit_times = np.zeros(0)  # with an events model, found in the ball track below
    if "hits" in config.oracle:
        hit_times = _oracle_hits(match_dir)
    if config.events_model is not None:
        from courtnav.extract.ball_events import BallEventModel

        events_model = BallEventModel.load(config.events_model)
    if config.hits_model is not None:
        from courtnav.extract.hits import HitDetector

        detector = HitDetector.load(config.hits_model)
        try:
            samples, rate = read_audio(path, sample_rate=detector.features.sample_rate)
        except NoAudioError as exc:
            hint = (
                "leave out --hits-model to find its hits in the ball track alone"
                if events_model is not None
                else "find its hits in the ball track instead with --events-model MODEL "
                "(from `courtnav ball events-train`)"
            )
            raise UserError(f"{exc}; {hint}") from exc
        if events_model is None:
            hit_times = detector.detect(samples, rate)
        else:
            sound = detector.candidates(samples, rate)
    timer.add("hits", start)

    rows: list[dict] = []
    features: list[np.ndarray] = []
    for frame_index, t, bgr in iter_frames(path):
        row = _empty_row(video_id, frame_index, t)
        start = time.perf_counter()
        features.append(preprocess(bgr, config.matchplay))
        timer.add("matchplay", start)
        for stage in stages:
            start = time.perf_counter()
            stage.update(frame_index, t, bgr, row)
            timer.add(stage.name, start)
        rows.append(row)
        if progress is not None and frame_index % 25 == 0:
            progress("decode", frame_index + 1, info.n_frames)
    decode_frames = len(rows)
    if decode_frames == 0:
        raise UserError(f"{path}: no frames decoded")

    start = time.perf_counter()
    result = fit_predict(np.stack(features), info.fps, config.matchplay)
    timer.add("matchplay", start)
    tracks = pd.DataFrame(rows)
    tracks["matchplay"] = np.asarray(result.matchplay, dtype=bool)
    for stage in stages:
        start = time.perf_counter()
        tracks = stage.finish(tracks)
        timer.add(stage.name, start)

    if events_model is not None:
        start = time.perf_counter()
        if sound is None:
            hit_times = ball_track_hits(tracks, events_model, info.width, info.height)
        else:
            hit_times = fused_hits(tracks, events_model, info.width, info.height, sound)
        timer.add("hits", start)
    frame_of_hit = np.searchsorted(tracks["t"].to_numpy(), hit_times - 0.5 / info.fps)
    frame_of_hit = frame_of_hit[frame_of_hit < len(tracks)]
    tracks.loc[frame_of_hit, "hit"] = True

    start = time.perf_counter()
    pinhole = undistorted_tracks(tracks, info.width, info.height)
    episodes, frames = cut_episodes(
        pinhole[list(TRACK_COLUMNS)], hit_times, canonical_H, config.episodes
    )
    # Episode frames keep the pixels as decoded, like the tracks; only the canonical-view
    # columns are computed from the undistorted ones.
    decoded = tracks.set_index("frame")
    for col in ("ball_u", "ball_v", "player_u", "player_v"):
        frames[col] = decoded.loc[frames["frame"].to_numpy(), col].to_numpy()
    timer.add("episodes", start)

    kept = int(tracks["matchplay"].sum())
    summary: dict[str, Any] = {
        "video_id": video_id,
        "path": str(path),
        "frames_read": decode_frames,
        "frames_matchplay": kept,
        "frames_removed": decode_frames - kept,
        "hits": len(hit_times),
        "hits_from": "truth"
        if "hits" in config.oracle
        else "sound and ball track"
        if sound is not None
        else "ball track"
        if events_model is not None
        else "sound",
        "episodes": len(episodes),
        "episodes_flagged": int((episodes["flags"] != "").sum()) if len(episodes) else 0,
        "no_court": int(tracks.loc[tracks["matchplay"], "H"].isna().sum()),
        "ball_lost": int((~tracks.loc[tracks["matchplay"], "ball_visible"]).sum()),
        "player_lost": int(tracks.loc[tracks["matchplay"], "player_u"].isna().sum()),
        "matchplay_cluster": result.explanation,
        "stage_seconds": {k: round(v, 3) for k, v in timer.seconds.items()},
        "stage_stats": {s.name: dict(s.stats) for s in stages},
        "oracle": list(config.oracle),
    }
    return VideoExtraction(info, tracks, episodes, frames, hit_times, summary)
