"""An annotated video of an extraction: what the stages found, drawn on the decoded frames.

Built like `supervision`'s annotators: each annotator draws one thing with
``annotate(frame, row) -> frame``, where ``frame`` is a decoded ``(H, W, 3)`` uint8 BGR image
(drawn on in place and returned) and ``row`` that frame's track row (a mapping with the
columns of ``tracks.parquet``: ``frame``, ``t``, ``matchplay``, ``H``, ``k1``, ball and player
columns, ``hit``; plus ``episode_id``, ``episode_status`` and ``episode_flags`` where the frame
lies in an episode). An annotator whose data the row lacks (no ``H``, no ball, no player)
leaves the frame as it is.

Pixels in tracks are of the frame as decoded, while ``H`` maps the court to the undistorted
(pinhole) image and ``k1`` is the lens's radial term (DESIGN.md), so the court model goes
through ``H`` and then through the lens (:func:`courtnav.geometry.distort`) onto the frame,
and a pixel comes back to the court through the inverse lens then ``H^-1``.

:func:`write_annotated_video` decodes a video a second time and writes every frame, annotated
where the tracks have a row for it, as H.264 at the input's frame rate with the input's sound
in sync (its packets copied where the container takes the codec, else re-encoded as AAC), to a
temporary file renamed into place when complete, optionally with a few annotated PNG frames.
:func:`annotate_dataset` does that for the videos of a dataset written by ``courtnav extract``.
"""

from __future__ import annotations

import io
import math
import os
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from itertools import islice
from pathlib import Path
from typing import Any, Protocol

import av
import cv2
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from courtnav.errors import UserError
from courtnav.extract.media import iter_frames, probe, time_origin
from courtnav.geometry import COURT_LINES, KEYPOINTS, NET_POST_X, RUNOFF, distort, undistort

__all__ = [
    "VIDEO_SUFFIXES",
    "AnnotateConfig",
    "AnnotatedVideo",
    "Annotator",
    "BallAnnotator",
    "CourtAnnotator",
    "HitAnnotator",
    "LabelAnnotator",
    "MinimapAnnotator",
    "PlayerAnnotator",
    "annotate_dataset",
    "annotate_frame",
    "annotated_paths",
    "check_annotate_path",
    "default_annotators",
    "frames_dir",
    "ground_point",
    "project_ground",
    "write_annotated_video",
]

FloatArray = NDArray[np.float64]
Row = Mapping[str, Any]

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")
# BGR colours, chosen to stand out on blue, green and clay courts alike.
COURT_COLOUR = (255, 0, 255)
BALL_COLOUR = (0, 230, 255)
PLAYER_COLOUR = (60, 230, 60)
HIT_COLOUR = (40, 40, 255)
MATCHPLAY_COLOUR = (60, 230, 60)
CUTAWAY_COLOUR = (170, 170, 170)
TEXT_COLOUR = (255, 255, 255)
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_SHIFT = 4  # fixed-point bits for sub-pixel drawing with OpenCV
_LINE_SAMPLES = 33  # points per court line, enough to show the lens's bend


# --- what a row holds ------------------------------------------------------------------------


def _check_frame(frame: np.ndarray) -> np.ndarray:
    if (
        not isinstance(frame, np.ndarray)
        or frame.dtype != np.uint8
        or frame.ndim != 3
        or frame.shape[2] != 3
    ):
        shape = getattr(frame, "shape", None)
        dtype = getattr(frame, "dtype", type(frame).__name__)
        raise ValueError(f"frame must be an (H, W, 3) uint8 BGR image, got {shape} {dtype}")
    return frame


def _homography(row: Row) -> FloatArray | None:
    """The row's (3, 3) court -> undistorted image homography, or None without one."""
    value = row.get("H")
    if value is None or (np.isscalar(value) and pd.isna(value)):
        return None
    H = np.asarray(value, dtype=np.float64).reshape(-1)
    if H.size != 9 or not np.isfinite(H).all():
        return None
    H = H.reshape(3, 3)
    if abs(np.linalg.det(H)) <= 1e-12 * np.linalg.norm(H) ** 3:
        return None
    return H


def _k1(row: Row) -> float:
    value = row.get("k1", 0.0)
    return float(value) if value is not None and np.isfinite(value) else 0.0


def _pixel(row: Row, prefix: str) -> FloatArray | None:
    uv = np.array([row.get(f"{prefix}_u", np.nan), row.get(f"{prefix}_v", np.nan)], float)
    return uv if np.isfinite(uv).all() else None


def _court_xy(row: Row) -> FloatArray | None:
    xy = np.array([row.get("player_x", np.nan), row.get("player_y", np.nan)], float)
    return xy if np.isfinite(xy).all() else None


def _frame_index(row: Row) -> int:
    return int(row.get("frame", 0))


# --- geometry between court and decoded frame -----------------------------------------------


def project_ground(H: FloatArray, k1: float, xy: FloatArray, width: int, height: int) -> FloatArray:
    """Court ground points ``(N, 2)`` -> pixels ``(N, 2)`` of the frame as decoded.

    Through ``H`` (court -> undistorted image) and then the lens ``k1``. Points behind the
    camera, or beyond the fold of the lens model, come back NaN.
    """
    H = np.asarray(H, dtype=np.float64)
    if H.shape != (3, 3) or not np.isfinite(H).all():
        raise ValueError(f"H must be a finite (3, 3) matrix, got shape {H.shape}")
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"xy must be (N, 2) court points, got shape {xy.shape}")
    q = np.column_stack([xy, np.ones(len(xy))]) @ H.T
    # The net's centre (court origin) is in front of every broadcast camera, so a point is in
    # front when its w has the sign of the origin's w = H[2, 2].
    front = q[:, 2] * np.sign(H[2, 2]) > 1e-12 * np.abs(q).max(axis=1, initial=1.0)
    uv = np.full((len(xy), 2), np.nan)
    uv[front] = q[front, :2] / q[front, 2:]
    if k1 != 0.0:
        uv = distort(uv, k1, width, height, allow_nan=True)
    return uv


def ground_point(H: FloatArray, k1: float, uv: FloatArray, width: int, height: int) -> FloatArray:
    """The court ground point ``(2,)`` seen at decoded pixel ``uv`` ``(2,)``: NaN where that
    line of sight does not meet the ground in front of the camera (above the horizon)."""
    pin = undistort(np.asarray(uv, dtype=np.float64), k1, width, height) if k1 else uv
    g = np.linalg.solve(H, np.array([pin[0], pin[1], 1.0]))
    if abs(g[2]) < 1e-12:
        return np.full(2, np.nan)
    xy = g[:2] / g[2]
    w = H[2] @ np.array([xy[0], xy[1], 1.0])
    return xy if w * np.sign(H[2, 2]) > 0 else np.full(2, np.nan)


def _runs(uv: FloatArray) -> list[np.ndarray]:
    """The runs of consecutive finite points of a polyline ``(N, 2)``, as fixed-point int32."""
    ok = np.isfinite(uv).all(axis=1)
    runs, start = [], None
    for i, good in enumerate([*ok, False]):
        if good and start is None:
            start = i
        elif not good and start is not None:
            if i - start >= 2:
                pts = np.clip(uv[start:i], -1e5, 1e5) * (1 << _SHIFT)
                runs.append(np.round(pts).astype(np.int32))
            start = None
    return runs


def _fixed(uv: FloatArray) -> tuple[int, int]:
    return int(round(uv[0] * (1 << _SHIFT))), int(round(uv[1] * (1 << _SHIFT)))


def _thickness(frame: np.ndarray, base: float = 1.0) -> int:
    return max(1, int(round(base * frame.shape[0] / 540)))


def _blend(region: np.ndarray, colour: tuple[int, int, int], alpha: float) -> None:
    region[:] = (region * (1.0 - alpha) + np.array(colour, np.float64) * alpha).astype(np.uint8)


def _text(
    frame: np.ndarray,
    lines: Sequence[tuple[str, tuple[int, int, int]]],
    x: int,
    y: int,
    scale: float,
    anchor: str = "left",
) -> None:
    """Lines of text on a dark translucent panel whose top-left (or top-centre) is (x, y)."""
    thick = max(1, int(round(2 * scale)))
    sizes = [cv2.getTextSize(s, _FONT, scale, thick) for s, _ in lines]
    line_h = max(h + b for (_, h), b in sizes) + int(6 * scale)
    width = max(w for (w, _), _ in sizes) + int(16 * scale)
    height = line_h * len(lines) + int(8 * scale)
    if anchor == "centre":
        x -= width // 2
    H, W = frame.shape[:2]
    x0, y0 = max(0, min(x, W - width)), max(0, min(y, H - height))
    panel = frame[y0 : y0 + height, x0 : x0 + width]
    _blend(panel, (0, 0, 0), 0.55)
    for i, ((s, colour), ((_, h), _)) in enumerate(zip(lines, sizes, strict=True)):
        base = y0 + int(4 * scale) + line_h * i + h + int(3 * scale)
        cv2.putText(frame, s, (x0 + int(8 * scale), base), _FONT, scale, colour, thick, cv2.LINE_AA)


def _font_scale(frame: np.ndarray) -> float:
    return 0.45 * frame.shape[0] / 720 + 0.1


# --- annotators ------------------------------------------------------------------------------


class Annotator(Protocol):
    """Draws one thing of a frame's track row on the frame (in place) and returns the frame."""

    def annotate(self, frame: np.ndarray, row: Row) -> np.ndarray: ...


class CourtAnnotator:
    """The court model (every painted line and the 14 keypoints) through the frame's H and
    lens: where it lies on the painted lines, the court stage was right."""

    def __init__(self, colour: tuple[int, int, int] = COURT_COLOUR, keypoints: bool = True):
        self.colour = colour
        self.keypoints = keypoints
        s = np.linspace(0.0, 1.0, _LINE_SAMPLES)[None, :, None]
        ends = np.stack(list(COURT_LINES.values()))  # (L, 2, 2)
        self._lines = ends[:, :1] + s * (ends[:, 1:] - ends[:, :1])  # (L, S, 2)

    def annotate(self, frame: np.ndarray, row: Row) -> np.ndarray:
        frame = _check_frame(frame)
        H = _homography(row)
        if H is None:
            return frame
        height, width = frame.shape[:2]
        L, S, _ = self._lines.shape
        uv = project_ground(H, _k1(row), self._lines.reshape(-1, 2), width, height)
        thick = _thickness(frame)
        for line in uv.reshape(L, S, 2):
            polys = _runs(line)
            if polys:
                cv2.polylines(frame, polys, False, self.colour, thick, cv2.LINE_AA, _SHIFT)
        if self.keypoints:
            for p in project_ground(H, _k1(row), KEYPOINTS, width, height):
                if np.isfinite(p).all():
                    cv2.circle(
                        frame,
                        _fixed(p),
                        (thick + 2) << _SHIFT,
                        self.colour,
                        -1,
                        cv2.LINE_AA,
                        _SHIFT,
                    )
        return frame


class BallAnnotator:
    """A ring at the ball pixel and a trail of its last ``trail`` frames (by frame index, so a
    lost ball breaks the trail instead of joining distant points)."""

    def __init__(self, colour: tuple[int, int, int] = BALL_COLOUR, trail: int = 10):
        if isinstance(trail, bool) or not isinstance(trail, int) or trail < 0:
            raise ValueError(f"trail must be an int >= 0 frames, got {trail!r}")
        self.colour = colour
        self.trail = trail
        self._seen: deque[tuple[int, FloatArray]] = deque()

    def reset(self) -> None:
        self._seen.clear()

    def annotate(self, frame: np.ndarray, row: Row) -> np.ndarray:
        frame = _check_frame(frame)
        index = _frame_index(row)
        if self._seen and index <= self._seen[-1][0]:
            self.reset()  # a new video or a jump back
        uv = _pixel(row, "ball")
        if uv is not None:
            self._seen.append((index, uv))
        while self._seen and self._seen[0][0] < index - self.trail:
            self._seen.popleft()
        thick = _thickness(frame)
        points = list(self._seen)
        for (fa, a), (fb, b) in zip(points[:-1], points[1:], strict=False):
            if fb - fa > 2:
                continue
            age = (index - fb) / max(self.trail, 1)
            colour = tuple(int(c * (1.0 - 0.6 * age)) for c in self.colour)
            width = max(1, int(round(thick * 2 * (1.0 - age))))
            cv2.line(frame, _fixed(a), _fixed(b), colour, width, cv2.LINE_AA, _SHIFT)
        if uv is not None:
            radius = max(4, int(round(frame.shape[0] / 90)))
            seen = bool(row.get("ball_visible", True))
            cv2.circle(
                frame,
                _fixed(uv),
                radius << _SHIFT,
                self.colour,
                2 * thick if seen else thick,
                cv2.LINE_AA,
                _SHIFT,
            )
        return frame


class PlayerAnnotator:
    """The near player's foot point, a box of a seated player's size (``size_m`` width and
    height in metres) standing on it, and the court position.

    Tracks hold the foot point only, so the box is the player's size in pixels at the foot:
    its width is ``size_m[0]`` across the court projected there, its height the same pixels
    per metre (an upright object seen from a broadcast camera's shallow tilt foreshortens
    little). Without an ``H`` only the foot point is drawn.
    """

    def __init__(
        self,
        colour: tuple[int, int, int] = PLAYER_COLOUR,
        size_m: tuple[float, float] = (1.1, 1.45),
    ):
        if len(size_m) != 2 or not all(math.isfinite(s) and s > 0 for s in size_m):
            raise ValueError(f"size_m must be (width, height) > 0 metres, got {size_m!r}")
        self.colour = colour
        self.size_m = (float(size_m[0]), float(size_m[1]))

    def box(self, row: Row, width: int, height: int) -> FloatArray | None:
        """``(u0, v0, u1, v1)`` decoded pixels of the player's box, or None."""
        foot, xy, H = _pixel(row, "player"), _court_xy(row), _homography(row)
        if foot is None or xy is None or H is None:
            return None
        half = self.size_m[0] / 2
        ends = project_ground(
            H, _k1(row), xy + np.array([[-half, 0.0], [half, 0.0]]), width, height
        )
        w_px = float(np.linalg.norm(ends[1] - ends[0]))
        if not np.isfinite(w_px) or w_px <= 0:
            return None
        h_px = w_px * self.size_m[1] / self.size_m[0]
        return np.array(
            [foot[0] - w_px / 2, foot[1] - h_px, foot[0] + w_px / 2, foot[1] + 0.1 * h_px]
        )

    def annotate(self, frame: np.ndarray, row: Row) -> np.ndarray:
        frame = _check_frame(frame)
        foot = _pixel(row, "player")
        if foot is None:
            return frame
        height, width = frame.shape[:2]
        thick = _thickness(frame)
        box = self.box(row, width, height)
        if box is not None:
            cv2.rectangle(
                frame, _fixed(box[:2]), _fixed(box[2:]), self.colour, thick, cv2.LINE_AA, _SHIFT
            )
        cv2.circle(frame, _fixed(foot), (thick + 3) << _SHIFT, self.colour, -1, cv2.LINE_AA, _SHIFT)
        xy = _court_xy(row)
        if xy is not None:
            top = box[1] if box is not None else foot[1] - 0.08 * height
            scale = 0.8 * _font_scale(frame)
            label = f"({xy[0]:+.1f}, {xy[1]:+.1f}) m"
            (_, th), _ = cv2.getTextSize(label, _FONT, scale, 1)
            _text(
                frame,
                [(label, self.colour)],
                int(foot[0]),
                int(top - th - 14 * scale),
                scale,
                anchor="centre",
            )
        return frame


class HitAnnotator:
    """A red frame border and "HIT" on a hit frame, fading out over ``flash_frames``."""

    def __init__(self, colour: tuple[int, int, int] = HIT_COLOUR, flash_frames: int = 4):
        if isinstance(flash_frames, bool) or not isinstance(flash_frames, int) or flash_frames < 1:
            raise ValueError(f"flash_frames must be an int >= 1, got {flash_frames!r}")
        self.colour = colour
        self.flash_frames = flash_frames
        self._last_hit: int | None = None

    def reset(self) -> None:
        self._last_hit = None

    def annotate(self, frame: np.ndarray, row: Row) -> np.ndarray:
        frame = _check_frame(frame)
        index = _frame_index(row)
        if self._last_hit is not None and index < self._last_hit:
            self.reset()
        if bool(row.get("hit", False)):
            self._last_hit = index
        if self._last_hit is None or index - self._last_hit >= self.flash_frames:
            return frame
        alpha = 0.85 * (1.0 - (index - self._last_hit) / self.flash_frames)
        b = max(3, int(round(0.012 * frame.shape[0])))
        for strip in (frame[:b], frame[-b:], frame[b:-b, :b], frame[b:-b, -b:]):
            _blend(strip, self.colour, alpha)
        scale = 1.6 * _font_scale(frame)
        # Left, over the stands: the court and the ball's flight stay clear.
        cv2.putText(
            frame,
            "HIT",
            (2 * b, int(0.25 * frame.shape[0])),
            _FONT,
            scale,
            self.colour,
            max(2, int(round(2 * scale))),
            cv2.LINE_AA,
        )
        return frame


class LabelAnnotator:
    """A panel at the top centre: frame and time, matchplay or not, and the episode (id,
    review status and flags) when the frame lies in one."""

    def annotate(self, frame: np.ndarray, row: Row) -> np.ndarray:
        frame = _check_frame(frame)
        t = row.get("t", np.nan)
        lines = [(f"frame {_frame_index(row)}  {float(t):.2f} s", TEXT_COLOUR)]
        if bool(row.get("matchplay", False)):
            lines.append(("MATCHPLAY", MATCHPLAY_COLOUR))
        else:
            lines.append(("not matchplay", CUTAWAY_COLOUR))
        episode = row.get("episode_id")
        if isinstance(episode, str) and episode:
            text = f"episode {episode}"
            status = row.get("episode_status")
            if isinstance(status, str) and status:
                text += f" ({status})"
            lines.append((text, TEXT_COLOUR))
            flags = row.get("episode_flags")
            if isinstance(flags, str) and flags:
                lines.append((f"flags: {flags}", (80, 170, 255)))
        _text(
            frame,
            lines,
            frame.shape[1] // 2,
            int(0.01 * frame.shape[0]),
            _font_scale(frame),
            anchor="centre",
        )
        return frame


class MinimapAnnotator:
    """A top view of the court (DESIGN.md's court frame: far baseline up, x to the right) in
    the bottom-right corner, with the player's court position (green dot) and the ball's
    ground point (yellow ring: where its line of sight meets the ground through ``H^-1``, the
    ball itself where it touches the ground, beyond it while airborne).

    ``height_fraction`` of the frame's height; ``region`` (xmin, xmax, ymin, ymax) metres.
    """

    def __init__(
        self, height_fraction: float = 0.4, region: tuple[float, float, float, float] = RUNOFF
    ):
        if not (math.isfinite(height_fraction) and 0.1 <= height_fraction <= 0.9):
            raise ValueError(f"height_fraction must lie in [0.1, 0.9], got {height_fraction}")
        xmin, xmax, ymin, ymax = (float(v) for v in region)
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(
                f"region must be (xmin, xmax, ymin, ymax) with max > min, got {region}"
            )
        self.height_fraction = float(height_fraction)
        self.region = (xmin, xmax, ymin, ymax)
        self._cache: dict[tuple[int, int], tuple[np.ndarray, int, int]] = {}

    def layout(self, width: int, height: int) -> tuple[int, int, int, int]:
        """The map's ``(x0, y0, map_width, map_height)`` in a frame of that size."""
        xmin, xmax, ymin, ymax = self.region
        h = max(40, int(round(self.height_fraction * height)))
        w = max(20, int(round(h * (xmax - xmin) / (ymax - ymin))))
        margin = int(round(0.02 * height))
        return width - w - margin, height - h - margin, w, h

    def court_to_map(self, xy: FloatArray, width: int, height: int) -> FloatArray:
        """Court points ``(N, 2)`` -> frame pixels ``(N, 2)`` inside the map."""
        xmin, xmax, ymin, ymax = self.region
        x0, y0, w, h = self.layout(width, height)
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        u = x0 + (xy[:, 0] - xmin) / (xmax - xmin) * (w - 1)
        v = y0 + (ymax - xy[:, 1]) / (ymax - ymin) * (h - 1)
        return np.column_stack([u, v])

    def _background(self, width: int, height: int) -> np.ndarray:
        key = (width, height)
        if key not in self._cache:
            x0, y0, w, h = self.layout(width, height)
            tile = np.full((h, w, 3), (40, 90, 40), np.uint8)
            for ends in COURT_LINES.values():
                a, b = self.court_to_map(ends, width, height) - [x0, y0]
                cv2.line(tile, _fixed(a), _fixed(b), (255, 255, 255), 1, cv2.LINE_AA, _SHIFT)
            a, b = self.court_to_map([[-NET_POST_X, 0.0], [NET_POST_X, 0.0]], width, height)
            cv2.line(
                tile,
                _fixed(a - [x0, y0]),
                _fixed(b - [x0, y0]),
                (200, 200, 200),
                2,
                cv2.LINE_AA,
                _SHIFT,
            )
            cv2.rectangle(tile, (0, 0), (w - 1, h - 1), (255, 255, 255), 1)
            self._cache[key] = tile
        return self._cache[key]

    def annotate(self, frame: np.ndarray, row: Row) -> np.ndarray:
        frame = _check_frame(frame)
        height, width = frame.shape[:2]
        x0, y0, w, h = self.layout(width, height)
        if x0 < 0 or y0 < 0:
            return frame  # a frame too small for the map
        region = frame[y0 : y0 + h, x0 : x0 + w]
        region[:] = (0.25 * region + 0.75 * self._background(width, height)).astype(np.uint8)
        xmin, xmax, ymin, ymax = self.region
        radius = max(3, h // 60)

        def inside(p: FloatArray) -> bool:
            return bool(np.isfinite(p).all() and xmin <= p[0] <= xmax and ymin <= p[1] <= ymax)

        H, ball = _homography(row), _pixel(row, "ball")
        if H is not None and ball is not None:
            g = ground_point(H, _k1(row), ball, width, height)
            if inside(g):
                p = self.court_to_map(g, width, height)[0]
                cv2.circle(frame, _fixed(p), radius << _SHIFT, BALL_COLOUR, 2, cv2.LINE_AA, _SHIFT)
        xy = _court_xy(row)
        if xy is not None and inside(xy):
            p = self.court_to_map(xy, width, height)[0]
            cv2.circle(
                frame, _fixed(p), (radius + 1) << _SHIFT, PLAYER_COLOUR, -1, cv2.LINE_AA, _SHIFT
            )
        return frame


# --- configuration and one frame -------------------------------------------------------------


@dataclass(frozen=True)
class AnnotateConfig:
    """What the annotated video shows and how it is encoded.

    ``trail_frames`` of ball trail, ``flash_frames`` a hit's flash lasts, ``minimap`` and its
    ``minimap_height`` (fraction of the frame height), the player box's ``player_size_m``
    (width, height), and H.264's ``crf`` (0-51, lower is better) and x264 ``preset``.
    """

    trail_frames: int = 10
    flash_frames: int = 4
    minimap: bool = True
    minimap_height: float = 0.4
    player_size_m: tuple[float, float] = (1.1, 1.45)
    crf: int = 20
    preset: str = "veryfast"

    def __post_init__(self) -> None:
        for name in ("trail_frames", "flash_frames", "crf"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{name} must be an int, got {value!r}")
        if self.trail_frames < 0:
            raise ValueError(f"trail_frames must be >= 0, got {self.trail_frames}")
        if self.flash_frames < 1:
            raise ValueError(f"flash_frames must be >= 1, got {self.flash_frames}")
        if not 0 <= self.crf <= 51:
            raise ValueError(f"crf must lie in [0, 51], got {self.crf}")
        presets = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow")
        if self.preset not in presets:
            raise ValueError(f"preset must be one of {presets}, got {self.preset!r}")
        # The annotators validate the rest; build them once here so a bad value fails early.
        default_annotators(self)


def default_annotators(config: AnnotateConfig | None = None) -> list[Annotator]:
    """The annotators in drawing order: court model, labels, court map (optional), then the
    ball, the player and the hit flash on top, so a lob flying behind the label panel or a
    player under the map stays visible."""
    config = config or AnnotateConfig()
    annotators: list[Annotator] = [CourtAnnotator(), LabelAnnotator()]
    if config.minimap:
        annotators.append(MinimapAnnotator(height_fraction=config.minimap_height))
    annotators += [
        BallAnnotator(trail=config.trail_frames),
        PlayerAnnotator(size_m=config.player_size_m),
        HitAnnotator(flash_frames=config.flash_frames),
    ]
    return annotators


def annotate_frame(frame: np.ndarray, row: Row, annotators: Sequence[Annotator]) -> np.ndarray:
    """Run ``annotators`` in order over ``frame`` (H, W, 3) uint8 BGR, in place; returns it."""
    frame = _check_frame(frame)
    for annotator in annotators:
        frame = annotator.annotate(frame, row)
    return frame


# --- output paths ----------------------------------------------------------------------------


def check_annotate_path(out: Path) -> Path:
    """``out`` as a path to write a video to; UserError for one that cannot be."""
    out = Path(out)
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise UserError(
            f"{out}: the annotated video must end in one of {', '.join(VIDEO_SUFFIXES)}"
        )
    if out.is_dir():
        raise UserError(f"{out}: is a directory; give a video file name such as {out / 'out.mp4'}")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise UserError(f"{out}: {parent} is not a directory")
            if not os.access(parent, os.W_OK):
                raise UserError(f"{out}: cannot write in {parent}")
            break
    return out


def annotated_paths(out: Path, video_ids: Sequence[str]) -> dict[str, Path]:
    """Where each video's annotated video goes: ``out`` itself for one video, else
    ``<out stem>_<video_id><suffix>`` beside it."""
    out = Path(out)
    if len(video_ids) == 1:
        return {video_ids[0]: out}
    return {v: out.with_name(f"{out.stem}_{v}{out.suffix}") for v in video_ids}


def frames_dir(out: Path) -> Path:
    """The folder for the annotated PNG frames: ``<out stem>_frames`` beside ``out``."""
    out = Path(out)
    return out.with_name(f"{out.stem}_frames")


# --- the video -------------------------------------------------------------------------------


@dataclass(frozen=True)
class AnnotatedVideo:
    """One written video: ``frames`` decoded and written, ``annotated`` of them with a track
    row, its ``fps`` and size, the PNG frames written, and how the source's ``audio`` went
    into it: "copy" (its packets as they are), "aac" (re-encoded) or None (no sound)."""

    video_id: str
    path: Path
    frames: int
    annotated: int
    fps: float
    width: int
    height: int
    pngs: tuple[Path, ...]
    audio: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "video_id": self.video_id,
            "path": str(self.path),
            "frames": self.frames,
            "annotated": self.annotated,
            "fps": self.fps,
            "size": [self.width, self.height],
            "pngs": [str(p) for p in self.pngs],
            "audio": self.audio,
        }


def _rows_by_frame(tracks: pd.DataFrame, episodes: pd.DataFrame | None) -> dict[int, dict]:
    """Each frame's track row, with the episode it lies in (id, status, flags) added."""
    rows = {int(r["frame"]): r for r in tracks.to_dict("records")}
    if episodes is None or episodes.empty:
        return rows
    for ep in episodes.sort_values("start_frame").itertuples(index=False):
        for f in range(int(ep.start_frame), int(ep.end_frame) + 1):
            row = rows.get(f)
            if row is not None and "episode_id" not in row:
                row["episode_id"] = str(ep.episode_id)
                row["episode_status"] = str(getattr(ep, "status", ""))
                row["episode_flags"] = str(getattr(ep, "flags", ""))
    return rows


def _png_frames(tracks: pd.DataFrame, n: int) -> set[int]:
    """``n`` evenly spaced matchplay frames (mid-points of n equal parts, so never the cut
    into or out of a shot)."""
    frames = np.sort(tracks.loc[tracks["matchplay"].astype(bool), "frame"].to_numpy())
    if n <= 0 or len(frames) == 0:
        return set()
    picks = np.floor((np.arange(n) + 0.5) / n * len(frames)).astype(int)
    return {int(frames[i]) for i in np.unique(picks)}


def _write_png(path: Path, image: np.ndarray) -> None:
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}.png")
    try:
        if not cv2.imwrite(str(tmp), image):
            raise UserError(f"{path}: cannot write the PNG")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


# --- the sound -------------------------------------------------------------------------------

# The sample rates FFmpeg's AAC encoder takes; a source at another rate is resampled to 48 kHz.
_AAC_RATES = (96000, 88200, 64000, 48000, 44100, 32000, 24000, 22050, 16000, 12000, 11025, 8000)
_AAC_FRAME = 1024  # samples per AAC frame


class _Sound:
    """The source's first audio stream carried into the annotated video, over its frames' span.

    ``mode`` "copy" muxes the source's packets as they are (retimed); "aac" decodes them and
    encodes AAC. Times are on the output's clock: 0 is where the first frame is shown, which
    sits ``zero`` seconds after the start of the source's container (its ``iter_frames`` time).
    :meth:`feed` is called as the frames are written, so sound and picture interleave in the
    file instead of the muxer holding every frame until the sound comes.
    """

    def __init__(
        self, source: av.container.InputContainer, out: av.container.OutputContainer, mode: str
    ):
        self.mode = mode
        self._in = source.streams.audio[0]
        self._origin = time_origin(source)
        # The demuxer ends with an empty packet (no dts) that drains the decoder.
        self._packets = source.demux(self._in)
        self._zero: float | None = None
        if mode == "copy":
            self.stream = out.add_stream_from_template(self._in)
            self._pending: av.Packet | None = None
            self._preroll: av.Packet | None = None
        else:
            rate = int(self._in.codec_context.sample_rate)
            rate = rate if rate in _AAC_RATES else 48000
            # Mono stays mono; anything else is mixed to stereo, which every player takes.
            layout = "mono" if self._in.codec_context.layout.nb_channels == 1 else "stereo"
            self.stream = out.add_stream("aac", rate=rate, layout=layout)
            self._rate = rate
            self._resampler = av.AudioResampler(format="fltp", layout=layout, rate=rate)
            self._buffer = np.zeros((1 if layout == "mono" else 2, 0), np.float32)
            self._next = 0  # the output sample index of self._buffer[:, 0]
            self._started = False
            self._drained = False
            self._layout = layout

    def feed(self, out: av.container.OutputContainer, zero: float, until: float) -> None:
        """Mux the sound up to ``until`` seconds of the output (the end of the frames written
        so far); ``zero`` is the first frame's time in the source."""
        self._zero = zero
        if self.mode == "copy":
            self._copy(out, until)
        else:
            self._encode(out, until)

    def close(self, out: av.container.OutputContainer, end: float) -> None:
        """Mux the sound up to ``end``, the last frame's end, and drop what follows it."""
        if self._zero is None:
            return  # no frame was written
        if self.mode == "copy":
            self._copy(out, end)
            return
        # Decoders play a short last AAC frame's padding too, so the sound ends on the frame
        # boundary nearest ``end``: within half a frame (12 ms at 44.1 kHz) of it, as a copy.
        upto = int(round(end * self._rate / _AAC_FRAME)) * _AAC_FRAME
        self._encode(out, upto / self._rate)
        self._emit(out, self._buffer[:, : max(upto - self._next, 0)])
        out.mux(self.stream.encode(None))

    def _copy(self, out: av.container.OutputContainer, until: float) -> None:
        # Packets go whole: one goes in when its middle is inside the span, so the sound's
        # ends are within half a packet (about 12 ms of AAC) of the frames'. The last packet
        # before the span goes too, timed before 0: a decoder needs it to prime (AAC's first
        # packet is all priming). MP4 and MOV keep it from being heard with an edit list;
        # Matroska, which has none, delays every stream by it instead, so sync still holds.
        while True:
            packet = self._pending or next(self._packets, None)
            self._pending = None
            if packet is None:
                return
            if packet.dts is None:
                continue
            tb = packet.time_base
            start = float((packet.pts if packet.pts is not None else packet.dts) * tb)
            start -= self._origin + self._zero
            middle = start + float((packet.duration or 0) * tb) / 2
            if middle >= until:
                self._pending = packet
                return
            if middle < 0:
                self._preroll = packet
                continue
            for p in (self._preroll, packet):
                if p is not None:
                    self._retime(p)
                    p.stream = self.stream
                    out.mux(p)
            self._preroll = None

    def _retime(self, packet: av.Packet) -> None:
        shift = int(round((self._origin + self._zero) / packet.time_base))
        if packet.pts is not None:
            packet.pts -= shift
        packet.dts -= shift

    def _encode(self, out: av.container.OutputContainer, until: float) -> None:
        upto = int(round(until * self._rate))
        while self._next + self._buffer.shape[1] < upto and not self._drained:
            packet = next(self._packets, None)
            if packet is None:
                self._drained = True
                frames = self._resampler.resample(None)  # what resampling holds back
            else:
                frames = [f for decoded in packet.decode() for f in self._resample(decoded)]
            for f in frames:
                self._buffer = np.concatenate([self._buffer, f.to_ndarray()], axis=1)
            self._trim_front()
        whole = (min(upto, self._next + self._buffer.shape[1]) - self._next) // _AAC_FRAME
        self._emit(out, self._buffer[:, : whole * _AAC_FRAME])

    def _resample(self, frame: av.AudioFrame) -> list[av.AudioFrame]:
        if not self._started:
            # The sound may start before the first frame (cut off) or after it (silence in
            # front), as read_audio lines it up.
            self._started = True
            t = float(frame.time) - self._origin if frame.time is not None else 0.0
            self._next = int(round((t - self._zero) * self._rate))
            if self._next > 0:
                self._buffer = np.zeros((self._buffer.shape[0], self._next), np.float32)
                self._next = 0
        return self._resampler.resample(frame)

    def _trim_front(self) -> None:
        """Drop the buffered samples before the output's time 0."""
        if self._next < 0:
            drop = min(-self._next, self._buffer.shape[1])
            self._buffer, self._next = self._buffer[:, drop:], self._next + drop

    def _emit(self, out: av.container.OutputContainer, block: np.ndarray) -> None:
        """Encode ``block`` (C, N), the samples from self._next on, and drop it from the buffer."""
        for i in range(0, block.shape[1], _AAC_FRAME):
            chunk = np.ascontiguousarray(block[:, i : i + _AAC_FRAME])
            frame = av.AudioFrame.from_ndarray(chunk, format="fltp", layout=self._layout)
            frame.sample_rate, frame.pts = self._rate, self._next + i
            frame.time_base = Fraction(1, self._rate)
            out.mux(self.stream.encode(frame))
        self._buffer = self._buffer[:, block.shape[1] :]
        self._next += block.shape[1]


# The containers of VIDEO_SUFFIXES by FFmpeg name, for a trial mux into memory.
_FORMATS = {".mp4": "mp4", ".mkv": "matroska", ".mov": "mov"}
_TRIAL_PACKETS = 8


def _copies_sound(video: Path, suffix: str) -> bool:
    """Whether the container of ``suffix`` takes the sound of ``video`` as it is.

    Tried by muxing its first packets into memory, header to trailer: FFmpeg's list of the
    codecs a container takes is not the whole story (FLAC passes it for MOV and fails at the
    header, PCM without a channel order passes it for MP4 and fails at the trailer), and a
    failure found only when the annotated video is finished would waste its encoding.
    """
    with av.open(str(video)) as source:
        stream = source.streams.audio[0]
        packets = (p for p in source.demux(stream) if p.dts is not None)
        try:
            with av.open(io.BytesIO(), "w", format=_FORMATS[suffix.lower()]) as trial:
                out = trial.add_stream_from_template(stream)
                trial.start_encoding()
                for packet in islice(packets, _TRIAL_PACKETS):
                    packet.stream = out
                    trial.mux(packet)
        except (av.error.FFmpegError, ValueError):
            return False
    return True


def _open_output(
    tmp: Path,
    rate: Fraction,
    size: tuple[int, int],
    config: AnnotateConfig,
    source: av.container.InputContainer | None,
    mode: str | None,
) -> tuple[av.container.OutputContainer, av.VideoStream, _Sound | None]:
    """The output container, its header written, with its H.264 stream and (``mode`` "copy"
    or "aac") the sound of ``source``."""
    container = av.open(str(tmp), "w")
    try:
        stream = container.add_stream("libx264", rate=rate)
        stream.width, stream.height = size
        stream.pix_fmt = "yuv420p"
        stream.options = {"preset": config.preset, "crf": str(config.crf)}
        sound = _Sound(source, container, mode) if mode is not None else None
        container.start_encoding()
    except BaseException:
        container.close()
        raise
    return container, stream, sound


def write_annotated_video(
    video: Path,
    tracks: pd.DataFrame,
    out: Path,
    *,
    episodes: pd.DataFrame | None = None,
    config: AnnotateConfig | None = None,
    png_frames: int = 0,
    png_dir: Path | None = None,
    video_id: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> AnnotatedVideo:
    """Decode ``video`` again and write it annotated from its ``tracks`` to ``out``.

    ``tracks``: one video's rows of tracks.parquet (if it holds several, ``video_id`` picks
    one); ``episodes`` (optional) labels the frames inside each episode. Every decoded frame is
    written, frames without a track row unannotated. H.264 (yuv420p; an odd frame size is
    padded by one black row or column) at the input's frame rate, into a temporary file beside
    ``out`` that replaces it when complete. The first audio stream of ``video``, if it has one,
    goes along over the frames' span (starting with the first frame, ending within a frame of
    the last one's end), its packets copied where the container of ``out`` takes the codec,
    else re-encoded as AAC (``AnnotatedVideo.audio`` says which); a silent video gives a
    silent one. ``png_frames`` evenly spaced matchplay frames also
    go, annotated, to ``png_dir`` (default :func:`frames_dir` of ``out``) as
    ``<video_id>_<frame>.png``. ``progress(done, total)`` is called as frames are written.
    UserError for an unreadable video or an unwritable ``out``.
    """
    config = config or AnnotateConfig()
    if isinstance(png_frames, bool) or not isinstance(png_frames, int) or png_frames < 0:
        raise ValueError(f"png_frames must be an int >= 0, got {png_frames!r}")
    missing = [c for c in ("video_id", "frame", "t", "matchplay") if c not in tracks.columns]
    if missing:
        raise ValueError(f"tracks is missing columns {missing}")
    ids = pd.unique(tracks["video_id"].astype(str))
    if video_id is None:
        if len(ids) > 1:
            raise ValueError(f"tracks holds {len(ids)} videos; pass video_id (one of {list(ids)})")
        video_id = str(ids[0]) if len(ids) else Path(video).stem
    tracks = tracks[tracks["video_id"].astype(str) == video_id]
    if episodes is not None and "video_id" in episodes.columns:
        episodes = episodes[episodes["video_id"].astype(str) == video_id]

    out = check_annotate_path(out)
    info = probe(video)
    rows = _rows_by_frame(tracks, episodes)
    wanted = _png_frames(tracks, png_frames)
    png_dir = Path(png_dir) if png_dir is not None else frames_dir(out)
    annotators = default_annotators(config)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if wanted:
            png_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out}: cannot create its folder ({exc})") from exc

    width, height = info.width + info.width % 2, info.height + info.height % 2
    rate = Fraction(info.fps).limit_denominator(1001)
    tmp = out.with_name(f".{out.stem}.tmp-{os.getpid()}{out.suffix}")
    written, annotated, pngs, zero = 0, 0, [], 0.0
    source = None
    try:
        # The sound comes from a second reading of the file, packet by packet alongside
        # the frames, so that neither is held in memory.
        mode = None
        if info.has_audio:
            mode = "copy" if _copies_sound(video, out.suffix) else "aac"
            source = av.open(str(video))
        container, stream, sound = _open_output(tmp, rate, (width, height), config, source, mode)
        with container:
            for index, t, bgr in iter_frames(video):
                if written == 0:
                    zero = t  # the output's time 0: where the source shows its first frame
                row = rows.get(index)
                if row is not None:
                    bgr = annotate_frame(np.ascontiguousarray(bgr), row, annotators)
                    annotated += 1
                if index in wanted:
                    path = png_dir / f"{video_id}_{index:06d}.png"
                    _write_png(path, bgr)
                    pngs.append(path)
                if bgr.shape[:2] != (height, width):
                    bgr = cv2.copyMakeBorder(
                        bgr, 0, height - bgr.shape[0], 0, width - bgr.shape[1], cv2.BORDER_CONSTANT
                    )
                frame = av.VideoFrame.from_ndarray(bgr, format="bgr24")
                frame.pts = written
                for packet in stream.encode(frame):
                    container.mux(packet)
                written += 1
                if sound is not None:
                    sound.feed(container, zero, float(written / rate))
                if progress is not None:
                    progress(written, max(info.n_frames, written))
            for packet in stream.encode():
                container.mux(packet)
            if sound is not None:
                sound.close(container, float(written / rate))
        os.replace(tmp, out)
    except (OSError, av.error.FFmpegError) as exc:
        raise UserError(f"{out}: cannot write the annotated video ({exc})") from exc
    finally:
        if source is not None:
            source.close()
        tmp.unlink(missing_ok=True)
    return AnnotatedVideo(
        video_id,
        out,
        written,
        annotated,
        float(rate),
        width,
        height,
        tuple(pngs),
        sound.mode if sound is not None else None,
    )


def annotate_dataset(
    dataset: Path,
    out: Path,
    videos: Mapping[str, Path] | None = None,
    *,
    outputs: Mapping[str, Path] | None = None,
    config: AnnotateConfig | None = None,
    png_frames: int = 0,
    progress: Callable[[str, int, int], None] | None = None,
    on_error: Callable[[str, UserError], None] | None = None,
) -> list[AnnotatedVideo]:
    """Annotated videos of a finalised dataset's videos, from its tracks and episodes.

    ``videos`` maps the dataset's video ids to the files to decode (default: every source at
    the path in the manifest); ``outputs`` says where each one's annotated video goes
    (default :func:`annotated_paths` of ``out`` for those ids); the PNG frames go to
    :func:`frames_dir` of ``out``. UserError for an unreadable dataset, an id it does not
    hold, or a video whose frame size is not the one extracted; with ``on_error`` such a video
    is reported to it as ``on_error(video_id, error)`` and the others go on.
    """
    # data/ sits below extract/ in DESIGN.md's layers (it imports extract.episodes), so its
    # reader is imported here, where the extraction has finished, not at module level.
    from courtnav.data import load_dataset

    out = check_annotate_path(out)
    data = load_dataset(Path(dataset))
    sources = {s.video_id: s for s in data.manifest.sources}
    if videos is None:
        videos = {v: Path(s.path) for v, s in sources.items()}
    paths = dict(outputs) if outputs is not None else annotated_paths(out, list(videos))
    results = []
    for vid, path in videos.items():
        try:
            if vid not in sources:
                raise UserError(f"{dataset}: holds no video {vid!r} (it has {sorted(sources)})")
            if vid not in paths:
                raise ValueError(f"outputs has no path for video {vid!r}")
            info = probe(path)
            source = sources[vid]
            if (info.width, info.height) != (source.width, source.height):
                raise UserError(
                    f"{path}: is {info.width}x{info.height}, but {dataset} holds the tracks of "
                    f"a {source.width}x{source.height} video for {vid!r}"
                )
            tick = None
            if progress is not None:

                def tick(done: int, total: int, vid: str = vid) -> None:
                    progress(vid, done, total)

            results.append(
                write_annotated_video(
                    path,
                    data.tracks,
                    paths[vid],
                    episodes=data.episodes,
                    config=config,
                    png_frames=png_frames,
                    png_dir=frames_dir(out),
                    video_id=vid,
                    progress=tick,
                )
            )
        except UserError as exc:
            if on_error is None:
                raise
            on_error(vid, exc)
    return results
