"""Episodes: from a far-side hit to the near-side return, cut from one video's tracks.

An episode is what the planner learns from: the ball leaves the far player's racket and the
near player drives to return it. The hit detector gives hit times (seconds); each hit gets a
side from where the ball is at that moment, and every far hit opens an episode that closes at
the next hit if that one is a near return.

Side of a hit: the ball pixel at the hit's frame (or the nearest frame within
``side_window_frames`` that has a ball and a homography) is mapped to the court plane through
that frame's ``H^-1``. The ball is in the air, so this is the ground point behind it on the
camera's ray, and that point always lies further from the broadcast camera (larger ``y``) than
the ball itself. Hence a projection with ``y <= 0`` is certainly a near-side ball and a far-side
ball always projects to ``y > 0``; only a near-side ball close to the net can project past it.
Projections in ``0 < y < net_band_m`` are therefore not trusted: such a hit takes the side
opposite to the neighbouring hit in the rally (previous, else next, within
``max_rally_gap_s``), and stays ``""`` where there is none.

Nothing is dropped silently. An episode whose data is poor is kept and flagged (``flags`` is
a comma-separated list of :data:`FLAGS`, ``""`` when clean):

- ``no_return``: the next hit is not a near one, or the matchplay segment or the video ends
  first; the episode then ends just before that hit, at the segment's last frame or at the
  video's last frame.
- ``missing_ball`` / ``missing_player``: the ball (visible with a finite pixel) or the player
  (finite pixel) is missing, or the frame has no homography, in more than
  ``max_missing_fraction`` of the episode's frames.
- ``jump_ball`` / ``jump_player``: the canonical-view pixel moves more than ``max_jump_px``
  (ball) or ``max_player_jump_px`` (player) per frame between consecutive valid samples.
- ``short`` / ``long``: fewer than ``min_frames`` or more than ``max_frames`` frames.

An episode never spans a frame outside matchplay, and a far hit heard outside matchplay opens
none. Episodes do not overlap: each ends at or before the frame of the next hit.

Pixels are taken as pinhole pixels of the frame's ``H`` (court -> image): where the lens bends
the image (``k1``), the tracker's pixels should be undistorted before they reach here, or the
side and canonical-view mapping inherit the lens error.

The column lists below are the on-disk schema of DESIGN.md's tracks, episodes and frames
files; ``courtnav.data`` imports them so both sides agree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from courtnav.geometry import to_canonical

__all__ = [
    "EPISODE_COLUMNS",
    "FLAGS",
    "FRAME_COLUMNS",
    "SIDES",
    "TRACK_COLUMNS",
    "EpisodeConfig",
    "attribute_side",
    "cut_episodes",
    "episode_id",
    "ground_projection",
    "hit_rows",
    "stack_homographies",
]

FloatArray = NDArray[np.float64]

# Column name -> kind. Kinds: "str", "int64", "float64" (NaN = missing), "bool", and "H" (9
# floats, a row-major court -> image homography, or null).
TRACK_COLUMNS: dict[str, str] = {
    "video_id": "str",
    "frame": "int64",
    "t": "float64",
    "matchplay": "bool",
    "H": "H",
    "ball_u": "float64",
    "ball_v": "float64",
    "ball_visible": "bool",
    "player_u": "float64",
    "player_v": "float64",
    "player_x": "float64",
    "player_y": "float64",
    "hit": "bool",
}
EPISODE_COLUMNS: dict[str, str] = {
    "episode_id": "str",
    "video_id": "str",
    "start_frame": "int64",
    "end_frame": "int64",
    "t_start": "float64",
    "t_end": "float64",
    "far_hit_t": "float64",
    "near_hit_t": "float64",
    "status": "str",
    "flags": "str",
}
FRAME_COLUMNS: dict[str, str] = {
    "episode_id": "str",
    "frame": "int64",
    "t": "float64",
    "ball_u": "float64",
    "ball_v": "float64",
    "ball_visible": "bool",
    "player_u": "float64",
    "player_v": "float64",
    "player_x": "float64",
    "player_y": "float64",
    "H": "H",
    "ball_uc": "float64",
    "ball_vc": "float64",
    "player_uc": "float64",
    "player_vc": "float64",
}

FLAGS: tuple[str, ...] = (
    "no_return",
    "missing_ball",
    "missing_player",
    "jump_ball",
    "jump_player",
    "short",
    "long",
)
SIDES: tuple[str, ...] = ("near", "far", "")

# A homography whose 3x3 matrix is worse conditioned than this is a broken upstream stage.
_MAX_COND = 1e12


@dataclass(frozen=True)
class EpisodeConfig:
    """How episodes are cut and when they are flagged.

    Pixel limits are in the canonical view (1280x720 by default), per frame. Measured on ball
    flights from ``physics.simulate_ball`` seen by ``broadcast_camera(1280, 720)`` at 25 fps,
    the fastest in-view ball moves about 53 px per frame (a 50 m/s serve); broadcast video
    repeats every 6th frame, which doubles one step in six, so 150 px leaves room. A chair at
    its 4.34 m/s top speed moves about 13 px per frame at the near baseline.

    - ``max_missing_fraction``: flag when ball or player is missing in more than this
      fraction of the frames (0..1).
    - ``max_jump_px`` / ``max_player_jump_px``: flag a ball / player jump above this.
    - ``min_frames`` / ``max_frames``: flag episodes outside this length.
    - ``side_window_frames``: how far from the hit's frame to look for a ball pixel.
    - ``net_band_m``: ground projections with ``0 < y < net_band_m`` are not trusted for
      the side of a hit (see the module docstring).
    - ``max_rally_gap_s``: the longest gap between two hits of one rally, for alternation.
    """

    max_missing_fraction: float = 0.2
    max_jump_px: float = 150.0
    max_player_jump_px: float = 40.0
    min_frames: int = 10
    max_frames: int = 150
    side_window_frames: int = 3
    net_band_m: float = 5.0
    max_rally_gap_s: float = 3.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.max_missing_fraction <= 1.0):
            raise ValueError(
                f"max_missing_fraction must be in [0, 1], got {self.max_missing_fraction}"
            )
        for name in ("max_jump_px", "max_player_jump_px", "max_rally_gap_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value}")
        if not (math.isfinite(self.net_band_m) and self.net_band_m >= 0):
            raise ValueError(f"net_band_m must be >= 0, got {self.net_band_m}")
        for name in ("min_frames", "max_frames", "side_window_frames"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.max_frames < max(self.min_frames, 1):
            raise ValueError(
                f"max_frames ({self.max_frames}) must be >= min_frames ({self.min_frames}) and >= 1"
            )

    def to_dict(self) -> dict[str, Any]:
        """The config as a JSON-ready dict (for the dataset manifest)."""
        return asdict(self)


def episode_id(video_id: str, n: int) -> str:
    """The id of a video's ``n``-th episode, unique across videos: ``"<video_id>:<nnnn>"``."""
    return f"{video_id}:{n:04d}"


# --- homographies and ground points ----------------------------------------------------------


def stack_homographies(values: Sequence[Any] | pd.Series) -> FloatArray:
    """A column of homographies -> ``(N, 3, 3)``, NaN matrices where one is missing.

    Each entry is 9 floats (row-major), a (3, 3) array, or None/NaN for a frame without a
    homography. Entries of another size, or with some but not all values missing, raise.
    """
    items = list(values)
    out = np.full((len(items), 3, 3), np.nan)
    for i, item in enumerate(items):
        if item is None or (np.isscalar(item) and pd.isna(item)):
            continue
        arr = np.asarray(item, dtype=np.float64).reshape(-1)
        if arr.size != 9:
            raise ValueError(f"H row {i} must hold 9 values, got {arr.size}")
        if np.isnan(arr).all():
            continue
        if not np.isfinite(arr).all():
            raise ValueError(f"H row {i} has NaN or infinite entries among finite ones")
        out[i] = arr.reshape(3, 3)
    good = np.isfinite(out).all(axis=(1, 2))
    if good.any():
        cond = np.linalg.cond(out[good])
        bad = ~(cond < _MAX_COND)
        if bad.any():
            row = int(np.flatnonzero(good)[np.argmax(bad)])
            raise ValueError(f"H row {row} is singular (condition number {cond[bad][0]:.3g})")
    return out


def ground_projection(H: ArrayLike, uv: ArrayLike) -> FloatArray:
    """Court-plane points ``(N, 2)`` seen at pixels ``uv`` ``(N, 2)`` through ``H^-1``.

    ``H`` is ``(N, 3, 3)`` (one homography per point) or ``(3, 3)``. Rows with a NaN pixel or
    homography, or whose ray meets the ground behind the camera (a point above the horizon),
    come back NaN. ``H`` needs ``w > 0`` for ground points in front of the camera at the court
    origin, true for every camera that sees the court (``H`` is rescaled by ``H[2, 2]``).
    """
    pts = np.asarray(uv, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"uv must have shape (N, 2), got {pts.shape}")
    Hs = np.asarray(H, dtype=np.float64)
    if Hs.shape == (3, 3):
        Hs = np.broadcast_to(Hs, (len(pts), 3, 3))
    if Hs.shape != (len(pts), 3, 3):
        raise ValueError(f"H must have shape (3, 3) or ({len(pts)}, 3, 3), got {Hs.shape}")
    out = np.full((len(pts), 2), np.nan)
    ok = np.isfinite(pts).all(axis=1) & np.isfinite(Hs).all(axis=(1, 2))
    if not ok.any():
        return out
    Hn = Hs[ok] / Hs[ok][:, 2:3, 2:3]
    homog = np.column_stack([pts[ok], np.ones(int(ok.sum()))])
    try:
        q = np.linalg.solve(Hn, homog[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError as exc:
        raise ValueError(f"H holds a singular homography: {exc}") from exc
    in_front = q[:, 2] > 0
    xy = np.full((len(q), 2), np.nan)
    xy[in_front] = q[in_front, :2] / q[in_front, 2:]
    out[ok] = xy
    return out


# --- input checks ----------------------------------------------------------------------------


def _check_tracks(tracks: pd.DataFrame) -> pd.DataFrame:
    """One video's tracks sorted by frame, with the required columns and unique frames."""
    if not isinstance(tracks, pd.DataFrame):
        raise ValueError(f"tracks must be a pandas DataFrame, got {type(tracks).__name__}")
    missing = [c for c in TRACK_COLUMNS if c not in tracks.columns]
    if missing:
        raise ValueError(f"tracks is missing columns {missing}")
    videos = pd.unique(tracks["video_id"])
    if len(videos) > 1:
        raise ValueError(f"tracks must hold one video, got {len(videos)}: {list(videos)[:5]}")
    out = tracks.sort_values("frame", kind="stable").reset_index(drop=True)
    frames = out["frame"].to_numpy()
    if len(frames) and (np.diff(frames) == 0).any():
        dup = frames[1:][np.diff(frames) == 0][0]
        raise ValueError(f"tracks has frame {dup} more than once")
    t = out["t"].to_numpy(dtype=np.float64)
    if not np.isfinite(t).all():
        raise ValueError("tracks column 't' has NaN or infinite times")
    if len(t) > 1 and (np.diff(t) <= 0).any():
        raise ValueError("tracks column 't' must increase with 'frame'")
    return out


def _check_hit_times(hit_times: ArrayLike) -> FloatArray:
    hits = np.asarray(hit_times, dtype=np.float64)
    if hits.ndim != 1:
        raise ValueError(f"hit_times must be 1-D, got shape {hits.shape}")
    if not np.isfinite(hits).all():
        raise ValueError("hit_times contains NaN or infinite values")
    return hits


def hit_rows(t: ArrayLike, hit_times: ArrayLike) -> NDArray[np.int64]:
    """Row of the frame nearest each hit time ``(K,)``, -1 for hits outside the video.

    ``t`` ``(N,)`` increasing frame times. A hit counts as outside when it lies more than one
    frame period (the median spacing of ``t``) before the first or after the last frame.
    """
    times = np.asarray(t, dtype=np.float64)
    hits = _check_hit_times(hit_times)
    rows = np.full(len(hits), -1, dtype=np.int64)
    if len(times) == 0:
        return rows
    period = float(np.median(np.diff(times))) if len(times) > 1 else 1.0
    right = np.clip(np.searchsorted(times, hits), 0, len(times) - 1)
    left = np.clip(right - 1, 0, len(times) - 1)
    nearest = np.where(np.abs(times[left] - hits) <= np.abs(times[right] - hits), left, right)
    inside = (hits >= times[0] - period) & (hits <= times[-1] + period)
    rows[inside] = nearest[inside]
    return rows


def _ball_ok(tr: pd.DataFrame, H_ok: NDArray[np.bool_]) -> NDArray[np.bool_]:
    uv = tr[["ball_u", "ball_v"]].to_numpy(dtype=np.float64)
    visible = tr["ball_visible"].fillna(False).to_numpy(dtype=bool)
    return visible & np.isfinite(uv).all(axis=1) & H_ok


def _player_ok(tr: pd.DataFrame, H_ok: NDArray[np.bool_]) -> NDArray[np.bool_]:
    uv = tr[["player_u", "player_v"]].to_numpy(dtype=np.float64)
    return np.isfinite(uv).all(axis=1) & H_ok


# --- side of each hit ------------------------------------------------------------------------


def _attribute_sorted(
    tr: pd.DataFrame, Hs: FloatArray, hits: FloatArray, config: EpisodeConfig
) -> list[str]:
    """Sides of time-sorted ``hits`` on checked, frame-sorted tracks."""
    rows = hit_rows(tr["t"].to_numpy(dtype=np.float64), hits)
    H_ok = np.isfinite(Hs).all(axis=(1, 2))
    ok = _ball_ok(tr, H_ok)
    n = len(tr)
    offsets = [0]
    for d in range(1, config.side_window_frames + 1):
        offsets += [-d, d]

    picked = np.full(len(hits), -1, dtype=np.int64)
    for k, r in enumerate(rows):
        if r < 0:
            continue
        for d in offsets:
            if 0 <= r + d < n and ok[r + d]:
                picked[k] = r + d
                break
    have = picked >= 0
    y = np.full(len(hits), np.nan)
    if have.any():
        uv = tr[["ball_u", "ball_v"]].to_numpy(dtype=np.float64)[picked[have]]
        y[have] = ground_projection(Hs[picked[have]], uv)[:, 1]

    # y <= 0 is certain (the projection only moves away from the camera); y >= band is a far
    # ball unless a near ball flew implausibly high near the net; the band between is unsure.
    sides: list[str | None] = [None] * len(hits)
    for k in range(len(hits)):
        if rows[k] < 0 or not np.isfinite(y[k]):
            continue
        if y[k] <= 0.0:
            sides[k] = "near"
        elif y[k] >= config.net_band_m:
            sides[k] = "far"

    other = {"near": "far", "far": "near"}
    for k in range(1, len(hits)):  # forward: opposite of the previous hit of the rally
        prev = sides[k - 1]
        if sides[k] is None and rows[k] >= 0 and prev is not None:
            if hits[k] - hits[k - 1] <= config.max_rally_gap_s:
                sides[k] = other[prev]
    for k in range(len(hits) - 2, -1, -1):  # backward: opposite of the next one
        nxt = sides[k + 1]
        if sides[k] is None and rows[k] >= 0 and nxt is not None:
            if hits[k + 1] - hits[k] <= config.max_rally_gap_s:
                sides[k] = other[nxt]
    return [s if s is not None else "" for s in sides]


def attribute_side(
    tracks: pd.DataFrame, hit_times: ArrayLike, config: EpisodeConfig | None = None
) -> list[str]:
    """The side of each hit, ``"near"``, ``"far"`` or ``""`` (unknown), in ``hit_times`` order.

    ``tracks`` holds one video (:data:`TRACK_COLUMNS`); ``hit_times`` ``(K,)`` seconds on the
    tracks' ``t`` clock. See the module docstring for the rule; hits outside the video get
    ``""``.
    """
    cfg = config if config is not None else EpisodeConfig()
    tr = _check_tracks(tracks)
    hits = _check_hit_times(hit_times)
    order = np.argsort(hits, kind="stable")
    sides_sorted = _attribute_sorted(tr, stack_homographies(tr["H"]), hits[order], cfg)
    out = [""] * len(hits)
    for pos, k in enumerate(order):
        out[int(k)] = sides_sorted[pos]
    return out


# --- cutting ---------------------------------------------------------------------------------


def _max_step(frames: NDArray[np.int64], uv: FloatArray) -> float:
    """Largest per-frame displacement between consecutive samples of ``uv`` ``(N, 2)``."""
    if len(uv) < 2:
        return 0.0
    dist = np.linalg.norm(np.diff(uv, axis=0), axis=1)
    return float((dist / np.diff(frames)).max())


def _canonical(Hstar: FloatArray, Hs: FloatArray, *uvs: FloatArray) -> tuple[FloatArray, ...]:
    """Pixels ``uv`` ``(N, 2)`` (one array per tracked object) of frames with homographies
    ``Hs`` ``(N, 3, 3)`` in the canonical view, NaN where the pixel or ``H`` is missing.

    One ``to_canonical`` per frame, shared by every object of that frame.
    """
    ok = np.isfinite(Hs).all(axis=(1, 2))
    M = np.stack([to_canonical(Hstar, H) for H in Hs[ok]]) if ok.any() else np.empty((0, 3, 3))
    out = []
    for uv in uvs:
        mapped = np.full((len(uv), 2), np.nan)
        homog = np.column_stack([uv[ok], np.ones(int(ok.sum()))])
        q = np.einsum("nij,nj->ni", M, homog)
        mapped[ok] = q[:, :2] / q[:, 2:]
        out.append(mapped)
    return tuple(out)


def _empty(columns: dict[str, str]) -> pd.DataFrame:
    dtypes = {"str": "str", "int64": "int64", "float64": "float64", "bool": "bool", "H": object}
    return pd.DataFrame({c: pd.Series(dtype=dtypes[k]) for c, k in columns.items()})


def cut_episodes(
    tracks_one_video: pd.DataFrame,
    hit_times: ArrayLike,
    canonical_H: ArrayLike,
    config: EpisodeConfig | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Cut one video's tracks into far-hit -> near-return episodes.

    ``tracks_one_video``: :data:`TRACK_COLUMNS`, one video; ``hit_times`` ``(K,)`` seconds;
    ``canonical_H`` ``(3, 3)`` the canonical camera's ground homography ``P*[:, [0, 1, 3]]``.
    Returns ``(episodes, frames)`` with :data:`EPISODE_COLUMNS` (status ``"auto"``, ids from
    :func:`episode_id`) and :data:`FRAME_COLUMNS`, the canonical-view pixels computed with
    ``to_canonical(canonical_H, H_frame)``.
    """
    cfg = config if config is not None else EpisodeConfig()
    Hstar = np.asarray(canonical_H, dtype=np.float64)
    if Hstar.shape != (3, 3) or not np.isfinite(Hstar).all():
        raise ValueError(f"canonical_H must be a finite (3, 3) matrix, got shape {Hstar.shape}")
    tr = _check_tracks(tracks_one_video)
    hits = np.sort(_check_hit_times(hit_times), kind="stable")
    if len(tr) == 0:
        return _empty(EPISODE_COLUMNS), _empty(FRAME_COLUMNS)
    video_id = str(tr["video_id"].iloc[0])
    Hs = stack_homographies(tr["H"])
    sides = _attribute_sorted(tr, Hs, hits, cfg)
    t = tr["t"].to_numpy(dtype=np.float64)
    rows = hit_rows(t, hits)
    frame_no = tr["frame"].to_numpy(dtype=np.int64)
    matchplay = tr["matchplay"].fillna(False).to_numpy(dtype=bool)
    n = len(tr)

    # First row at or after each row that is not matchplay (n where there is none).
    breaks = np.flatnonzero(~matchplay)
    next_break = np.append(breaks, n)[np.searchsorted(breaks, np.arange(n))]

    in_video = np.flatnonzero(rows >= 0)
    spans: list[tuple[int, int, float, float]] = []  # start row, end row, far t, near t
    for pos, k in enumerate(in_video):
        start = int(rows[k])
        if sides[k] != "far" or not matchplay[start]:
            continue
        near_t, end = np.nan, n - 1
        if pos + 1 < len(in_video):
            j = in_video[pos + 1]
            if sides[j] == "near":
                near_t, end = float(hits[j]), int(rows[j])
            else:
                end = int(rows[j]) - 1
        if end >= next_break[start]:
            near_t, end = np.nan, int(next_break[start]) - 1
        spans.append((start, max(end, start), float(hits[k]), near_t))

    if not spans:
        return _empty(EPISODE_COLUMNS), _empty(FRAME_COLUMNS)

    H_ok = np.isfinite(Hs).all(axis=(1, 2))
    ball_ok, player_ok = _ball_ok(tr, H_ok), _player_ok(tr, H_ok)
    ball_uv = tr[["ball_u", "ball_v"]].to_numpy(dtype=np.float64)
    player_uv = tr[["player_u", "player_v"]].to_numpy(dtype=np.float64)
    ids = [episode_id(video_id, i) for i in range(len(spans))]
    all_rows = np.concatenate([np.arange(s, e + 1) for s, e, _, _ in spans])
    ball_c, player_c = _canonical(Hstar, Hs[all_rows], ball_uv[all_rows], player_uv[all_rows])

    flags: list[str] = []
    offset = 0
    for start, end, _, near_t in spans:
        m = end - start + 1
        sl = slice(start, end + 1)
        seg = slice(offset, offset + m)
        offset += m
        raised = set()
        if math.isnan(near_t):
            raised.add("no_return")
        if 1.0 - ball_ok[sl].mean() > cfg.max_missing_fraction:
            raised.add("missing_ball")
        if 1.0 - player_ok[sl].mean() > cfg.max_missing_fraction:
            raised.add("missing_player")
        b, p = ball_ok[sl], player_ok[sl]
        if _max_step(frame_no[sl][b], ball_c[seg][b]) > cfg.max_jump_px:
            raised.add("jump_ball")
        if _max_step(frame_no[sl][p], player_c[seg][p]) > cfg.max_player_jump_px:
            raised.add("jump_player")
        if m < cfg.min_frames:
            raised.add("short")
        if m > cfg.max_frames:
            raised.add("long")
        flags.append(",".join(f for f in FLAGS if f in raised))

    starts = np.array([s for s, _, _, _ in spans], dtype=np.int64)
    ends = np.array([e for _, e, _, _ in spans], dtype=np.int64)
    episodes = pd.DataFrame(
        {
            "episode_id": pd.Series(ids, dtype="str"),
            "video_id": pd.Series([video_id] * len(spans), dtype="str"),
            "start_frame": frame_no[starts],
            "end_frame": frame_no[ends],
            "t_start": t[starts],
            "t_end": t[ends],
            "far_hit_t": np.array([f for _, _, f, _ in spans], dtype=np.float64),
            "near_hit_t": np.array([h for _, _, _, h in spans], dtype=np.float64),
            "status": pd.Series(["auto"] * len(spans), dtype="str"),
            "flags": pd.Series(flags, dtype="str"),
        }
    )
    lengths = ends - starts + 1
    H_list = [Hs[r].reshape(-1).tolist() if H_ok[r] else None for r in all_rows]
    frames = pd.DataFrame(
        {
            "episode_id": pd.Series(np.repeat(ids, lengths), dtype="str"),
            "frame": frame_no[all_rows],
            "t": t[all_rows],
            "ball_u": ball_uv[all_rows, 0],
            "ball_v": ball_uv[all_rows, 1],
            "ball_visible": tr["ball_visible"].fillna(False).to_numpy(dtype=bool)[all_rows],
            "player_u": player_uv[all_rows, 0],
            "player_v": player_uv[all_rows, 1],
            "player_x": tr["player_x"].to_numpy(dtype=np.float64)[all_rows],
            "player_y": tr["player_y"].to_numpy(dtype=np.float64)[all_rows],
            "H": pd.Series(H_list, dtype=object),
            "ball_uc": ball_c[:, 0],
            "ball_vc": ball_c[:, 1],
            "player_uc": player_c[:, 0],
            "player_vc": player_c[:, 1],
        }
    )
    return episodes, frames
