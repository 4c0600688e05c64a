"""Extraction step 4: the ball's pixel in every broadcast frame.

Two per-frame detectors propose *candidates* (pixel, score) and one trajectory stage picks the
ball among them using the whole video:

- **Classic** (:class:`ClassicDetector`, the default; no weights, a few milliseconds a frame):
  the grey frame is downscaled to ``work_width`` (by no more than ``max_downscale``) and
  compared with earlier frames. The comparison is *tolerant*: a pixel counts as changed only
  when it lies outside the range of the earlier frame's 3x3 neighbourhood, so the sub-pixel
  drift and slow zoom of a broadcast camera, which move every court line a little, leave no
  trace, while a ball that moved by more than its size does. The smallest change over a pair of
  earlier frames (say ``t-1`` and ``t-2``) keeps the ball where it is now and drops the ghost
  where it was; a short pair catches fast balls, a long one (``t-3``, ``t-6``) slow ones near
  the top of a lob. Larger camera pans are undone first (whole-pixel shifts from phase
  correlation). Changed blobs become candidates, scored by contrast, a compact shape no thicker
  than a ball (a motion streak is long but ball-thin), nothing else changing around them (a
  moving player's limbs are cluttered), and colour. Colour is a bonus only, and only where the
  ball's yellow-green is new at that pixel (a green court or a yellow shirt earns nothing): on
  real footage a small, blurred ball takes on the court's colour (on the 526 labelled real
  frames the bonus fires for 3 % of the balls), so it cannot be a gate.
- **Network** (``courtnav.extract.tracknet``): a TrackNet heatmap over three frames; its
  peaks become candidates in the same form.

The trajectory stage (:func:`link_tracks`) runs once the video is read. Triplets of strong
candidates in consecutive frames that move with a nearly constant velocity seed *tracklets*,
which grow frame by frame along a local quadratic fit (ballistic in image space over a few
frames), each next candidate taken inside a gate that widens with speed, through up to
``max_gap`` missed frames. A ball's flight between hits and bounces is such a tracklet; a
tracklet is kept only when its candidates score well on average, it moves at a ball's speed
*against the scene* (the detector's camera estimate taken off, so a net post's edge that a
pan carries across the frame is no ball) and it follows its fit closely (heads, wheels and
crowd flicker fail one of these); short or middling ones only where they meet a kept one
(the few frames of a ball between a hit and the player or net that hides it). At most
one tracklet holds each frame: the assignment of largest total score is found exactly by a
Viterbi pass over the tracklets alive at each frame, so one that grew a few frames past a
bounce is trimmed rather than blocking the next. Points that sit off their tracklet's local fit
are dropped as outliers, and gaps (inside a tracklet, or between two whose fits meet, such as
the top of a serve toss where the ball hangs too still to be seen moving) are filled along the
fit; a weaker tracklet that the selection put inside such a gap (a player's arm moving while
the ball hangs unseen) is dropped for the bridge. The holes left between chosen tracklets in
a rally are searched again with weak seeds: beside a player the ball's blob is too cluttered
to seed a tracklet among the whole video's blobs, but a weak flight that leads into a kept
one (into the bounce after it, out of the hit before it) is found and kept.

The ball stage also looks again where the ball should be (``RedetectConfig``): frame
differencing merges a ball that passes in front of a moving player into the player's blob
of change, leaving no candidate for a run of frames. Short online tracks of candidates are
followed back through the detector's last frames and on into each new one, and where one
finds no candidate in its gate, a ball-sized peak of change is sought there at full size
(:meth:`ClassicDetector.redetect`), against the frames on both sides where it can; such
re-detections become weak extra candidates only when the track meets a candidate of the
detector's own again after them, for the trajectory stage's hole search to take or leave.

Repeated frames (frame-rate conversion repeats every 6th frame in most real clips) are found
by their near-zero change and get the previous frame's ball; scene cuts reset the history and
break tracklets. A shot's first frames have too few earlier frames to compare with; once
enough frames follow, each is compared with the frames after it instead (``take_warmup``),
so a ball served or returned just after a cut is found from the shot's first frame. Pixels
are of the frame as decoded (distorted), origin at the centre of the top-left pixel. Pixel
sizes in the configs are for a 1280 px wide frame and scale with it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol

import cv2
import numpy as np
import pandas as pd
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

REFERENCE_WIDTH = 1280
# Candidate columns: pixel (u, v), score (>= 0, higher is more ball-like), blob area (full-res
# px), contrast (grey levels), colour score (0..1, yellow-green ball colour), fill (blob area /
# the area of the ellipse of its second moments: near 1 for a ball or a straight streak, at any
# angle; low for ragged shapes), clutter (share of changed pixels around the blob that are not
# its own, 0..1), thickness (the blob's width across its long axis, full-res px: a ball's
# diameter however long its motion streak).
CAND_COLUMNS = ("u", "v", "score", "area", "contrast", "colour", "fill", "clutter", "thickness")
N_CAND = len(CAND_COLUMNS)
STATUSES = ("ok", "warmup", "duplicate", "cut")


# --- evaluation --------------------------------------------------------------------------------


def evaluate_ball(
    pred_uv: FloatArray,
    pred_visible: NDArray[np.bool_],
    truth_uv: FloatArray,
    truth_visible: NDArray[np.bool_],
    tol_px: float = 4.0,
) -> dict[str, float]:
    """Detection scores of a ball track against the truth, frame by frame.

    ``pred_uv``/``truth_uv`` (N, 2) pixels, ``pred_visible``/``truth_visible`` (N,) bool. A
    frame is a true positive when both say visible and the pixels are within ``tol_px``.
    ``precision`` = TP / frames predicted visible, ``recall`` = TP / frames truly visible,
    ``f1`` their harmonic mean, ``median_error_px`` over the frames both call visible (NaN if
    none). Also returns the counts ``tp``, ``n_pred``, ``n_truth``. Empty sets give 0 (or 1
    for precision with no predictions and recall with no truth, so a perfect silence on an
    empty video scores 1).
    """
    pred_uv = _points(pred_uv, "pred_uv")
    truth_uv = _points(truth_uv, "truth_uv")
    n = len(pred_uv)
    pv = _flags(pred_visible, n, "pred_visible")
    tv = _flags(truth_visible, n, "truth_visible")
    if len(truth_uv) != n:
        raise ValueError(f"truth_uv has {len(truth_uv)} rows, pred_uv {n}")
    if not (math.isfinite(tol_px) and tol_px > 0):
        raise ValueError(f"tol_px must be a positive number, got {tol_px}")
    if not np.isfinite(pred_uv[pv]).all():
        raise ValueError("pred_uv must be finite where pred_visible is True")
    if not np.isfinite(truth_uv[tv]).all():
        raise ValueError("truth_uv must be finite where truth_visible is True")
    both = pv & tv
    err = np.full(n, np.inf)
    err[both] = np.hypot(*(pred_uv[both] - truth_uv[both]).T)
    tp = int((err <= tol_px).sum())
    n_pred, n_truth = int(pv.sum()), int(tv.sum())
    precision = tp / n_pred if n_pred else 1.0
    recall = tp / n_truth if n_truth else 1.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    median = float(np.median(err[both])) if both.any() else float("nan")
    return {
        "precision": precision,
        "recall": recall,
        "f1": f1,
        "median_error_px": median,
        "tp": tp,
        "n_pred": n_pred,
        "n_truth": n_truth,
    }


def _points(a: FloatArray, name: str) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {arr.shape}")
    return arr


def _flags(a: NDArray, n: int, name: str) -> NDArray[np.bool_]:
    arr = np.asarray(a)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if arr.dtype != bool:
        if not np.isin(arr, (0, 1)).all():
            raise ValueError(f"{name} must be boolean")
        arr = arr.astype(bool)
    return arr


# --- configuration ----------------------------------------------------------------------------


def _check_positive(owner: str, name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")
    if value <= 0:
        raise ValueError(f"{owner}.{name} must be positive, got {value!r}")


def _check_int(owner: str, name: str, value: int, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{owner}.{name} must be an integer >= {low}, got {value!r}")


@dataclass(frozen=True)
class DetectorConfig:
    """Settings of the classic motion detector.

    ``work_width`` the width frames are compared at, or ``1 / max_downscale`` of their own
    width where that is wider (:meth:`work_size`: on real 1920x1080 broadcasts a fast ball's
    faint streak, averaged over 3x3 pixels to reach 640, falls below the trajectory stage's
    scores, and at 960 it does not; ``inf`` keeps ``work_width`` at every size);
    ``gap_pairs`` the earlier frames (distinct
    frames back) compared in pairs: a pixel changed in every frame of a pair is kept, and the
    pairs are combined by the largest change; ``min_contrast`` grey levels of change a pixel
    needs; ``max_blob_px`` largest blob side and ``max_area_px`` largest blob area (full-res px at
    1280 wide: a motion-blurred ball is a streak); ``max_candidates`` per frame, best first;
    a frame repeats the previous one when no more than ``duplicate_pixels`` (per 640x360)
    changed by more than ``duplicate_level`` grey levels (a repeat differs only by
    compression noise; the smallest real motion, a ball, changes more pixels than that), or
    no more than ``duplicate_fraction`` of the median count over the last distinct frames with
    no more than ``duplicate_pixels`` changed by three times as much (an encoder that codes a
    repeat as a cheap predicted frame leaves a hundred weakly changed pixels where the frames
    around it change over a thousand: measured on the real badminton clips);
    ``cut_level`` mean grey change above which a frame starts a new shot; ``ball_hue_deg``,
    ``min_saturation``, ``min_value`` the colour that earns the colour bonus (HSV, hue in
    degrees, saturation and value in 0..1) and ``colour_weight`` its size (0 turns it off).
    ``redetect_frames`` how many recent distinct grey frames are kept for
    :meth:`ClassicDetector.redetect` (0 keeps none and turns the re-detection off; 30 cost
    28 MB at 1280x720).
    """

    work_width: int = 640
    max_downscale: float = 2.0
    gap_pairs: tuple[tuple[int, ...], ...] = ((1, 2), (3, 6))
    min_contrast: float = 10.0
    max_blob_px: float = 120.0
    max_area_px: float = 1600.0
    max_thickness_px: float = 12.0
    max_candidates: int = 24
    duplicate_level: float = 12.0
    duplicate_pixels: float = 8.0
    duplicate_fraction: float = 0.1
    cut_level: float = 25.0
    ball_hue_deg: tuple[float, float] = (45.0, 95.0)
    colour_weight: float = 1.0
    min_saturation: float = 0.3
    min_value: float = 0.4
    redetect_frames: int = 30

    def __post_init__(self) -> None:
        own = "DetectorConfig"
        _check_int(own, "work_width", self.work_width, 160)
        if not (isinstance(self.max_downscale, int | float) and self.max_downscale >= 1):
            raise ValueError(
                f"DetectorConfig.max_downscale must be >= 1, got {self.max_downscale!r}"
            )
        _check_int(own, "redetect_frames", self.redetect_frames, 0)
        _check_int(own, "max_candidates", self.max_candidates, 1)
        for name in (
            "min_contrast",
            "max_blob_px",
            "max_area_px",
            "max_thickness_px",
            "duplicate_level",
            "duplicate_pixels",
            "cut_level",
        ):
            _check_positive(own, name, getattr(self, name))
        pairs = tuple(tuple(p) for p in self.gap_pairs)
        if not pairs or any(not p for p in pairs):
            raise ValueError("DetectorConfig.gap_pairs must be non-empty tuples of gaps")
        for p in pairs:
            for g in p:
                _check_int(own, "gap_pairs entry", g, 1)
        object.__setattr__(self, "gap_pairs", pairs)
        lo, hi = self.ball_hue_deg
        if not (0 <= lo < hi <= 360):
            raise ValueError(
                f"DetectorConfig.ball_hue_deg must be 0 <= lo < hi <= 360, got {self.ball_hue_deg}"
            )
        if not (isinstance(self.colour_weight, int | float) and 0 <= self.colour_weight <= 1):
            raise ValueError(
                f"DetectorConfig.colour_weight must be in [0, 1], got {self.colour_weight!r}"
            )
        for name in ("min_saturation", "min_value", "duplicate_fraction"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0 <= value < 1):
                raise ValueError(f"DetectorConfig.{name} must be in [0, 1), got {value!r}")

    @property
    def max_gap(self) -> int:
        return max(max(p) for p in self.gap_pairs)

    def work_size(self, width: int) -> int:
        """The width a frame ``width`` px wide is compared at (never wider than itself)."""
        return min(width, max(self.work_width, math.ceil(width / self.max_downscale)))


@dataclass(frozen=True)
class TrackConfig:
    """Settings of the trajectory stage (pixels for a 1280 px wide frame).

    Seeds: candidates scoring at least ``min_seed_score`` in three consecutive frames, moving
    at most ``max_speed`` (fraction of the frame width per frame) and changing velocity by at
    most ``seed_accel_px`` + ``seed_accel_frac`` x speed. Growth: the next candidate within
    ``gate_px`` + ``gate_frac`` x speed of the local quadratic fit of the last ``fit_window``
    points, through up to ``max_gap`` missed frames (filled later); where the gate is empty just
    after a point that growth took, the fit without that point is tried too, and the point is
    given up when that finds a candidate (a blob a few px off the ball, merged with something
    beside it, bends the fit away from the ball slowing at the top of its arc). Acceptance:
    ``min_detections``, ``min_path_px`` (a tracklet that barely moves is a flicker),
    ``min_mean_score`` (the mean of its candidates' scores: a moving player's hand or wheel
    makes long tracklets of weak, cluttered blobs), ``min_speed_px`` (mean px per frame: heads
    and wheels crawl, a ball in play flies) and ``max_roughness_px`` (median distance of its
    points from the local fit: a ball follows its path to a few tenths of a pixel). Speed and
    path are measured against the scene (the camera's movement taken off). A tracklet too
    short for ``min_detections`` or ``min_path_px`` but with at least ``min_attached`` points
    is kept when it starts or ends within ``attach_gap`` frames of a kept one's end and
    either path, carried over the gap, lands within the growth gate of the other's end point:
    the ball just after a hit or a bounce, seen for a few frames before a player or the net
    hides it, or just before one. A rejected tracklet is judged again cut at the first point,
    going out from its seed, that leaves its fit (the junk that growth takes past a hit). A
    tracklet of fewer than ``sure_detections`` points stands alone only with a mean score of
    at least ``min_brief_score`` (a few middling blobs of crowd flicker line up by chance; a
    ball's flight is long or clear), else it too must be attached.
    Selection: a tracklet weighs the sum of its candidates' scores less ``track_cost``; one
    frame holds one tracklet at most, and moving straight from one to another costs
    ``switch_cost``. Two chosen tracklets up to ``bridge_gap_s`` seconds apart (in distinct
    frames, as for the holes below) are joined along their fits where those meet (the top of
    a lob or a serve toss, where the ball hangs too still to be seen moving), dropping shorter
    tracklets chosen in between. Holes: the frames between two chosen tracklets of a shot, at
    most ``gap_hole_s`` seconds long (a ball unseen for longer has left play; in distinct
    frames, so at the frame rate of the frames that are not repeats), are searched again with
    seeds of ``gap_seed_score`` and a mean of ``gap_mean_score``; a tracklet found there is
    kept when it has ``min_detections`` points and meets a chosen one (as ``min_attached``
    ones do); ``gap_hole_s`` 0 turns the search off. Outliers: a point farther than
    ``outlier_px`` + ``outlier_frac`` x speed from the fit of its neighbours is dropped (and
    filled from the fit), and so is a tracklet's first or last point when ``lone_gap`` or
    more missed frames part it from the rest (growth took it in its widest gate). Feet: where
    the near player's foot point is known (the pipeline's player stage; ``feet`` of
    :func:`link_tracks`), a tracklet with ``feet_share`` of its points within ``feet_px`` of
    it is no ball but a white shoe (compact, bright, moving smoothly with the player); the
    ball passes the feet in a few frames. ``feet_px`` 0 turns this off.
    """

    max_speed: float = 0.2
    seed_accel_px: float = 3.0
    seed_accel_frac: float = 0.3
    gate_px: float = 4.0
    gate_frac: float = 0.25
    fit_window: int = 7
    max_gap: int = 6
    min_detections: int = 5
    min_path_px: float = 12.0
    min_seed_score: float = 1.0
    min_mean_score: float = 1.4
    min_speed_px: float = 2.5
    max_roughness_px: float = 1.5
    track_cost: float = 2.0
    switch_cost: float = 1.0
    bridge_gap_s: float = 0.48
    min_attached: int = 4
    sure_detections: int = 8
    min_brief_score: float = 1.8
    attach_gap: int = 2
    outlier_px: float = 2.0
    outlier_frac: float = 0.1
    gap_seed_score: float = 0.3
    gap_mean_score: float = 0.5
    gap_hole_s: float = 1.0
    lone_gap: int = 2
    feet_px: float = 40.0
    feet_share: float = 0.6

    def __post_init__(self) -> None:
        own = "TrackConfig"
        for name in (
            "max_speed",
            "seed_accel_px",
            "gate_px",
            "min_path_px",
            "outlier_px",
            "min_speed_px",
            "max_roughness_px",
        ):
            _check_positive(own, name, getattr(self, name))
        for name in (
            "seed_accel_frac",
            "gate_frac",
            "outlier_frac",
            "track_cost",
            "switch_cost",
            "min_seed_score",
            "min_mean_score",
            "min_brief_score",
            "gap_seed_score",
            "gap_mean_score",
            "gap_hole_s",
            "bridge_gap_s",
            "feet_px",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{own}.{name} must be a number >= 0, got {value!r}")
        if self.max_speed > 1:
            raise ValueError(f"{own}.max_speed is a fraction of the width, got {self.max_speed}")
        _check_int(own, "fit_window", self.fit_window, 3)
        _check_int(own, "max_gap", self.max_gap, 0)
        _check_int(own, "lone_gap", self.lone_gap, 1)
        if not (isinstance(self.feet_share, int | float) and 0 < self.feet_share <= 1):
            raise ValueError(f"{own}.feet_share must be in (0, 1], got {self.feet_share!r}")
        _check_int(own, "min_detections", self.min_detections, 3)
        _check_int(own, "min_attached", self.min_attached, 3)
        _check_int(own, "attach_gap", self.attach_gap, 1)
        _check_int(own, "sure_detections", self.sure_detections, 3)


@dataclass(frozen=True)
class RedetectConfig:
    """Settings of the re-detection near the ball's predicted path (:class:`BallTracker`).

    While frames stream in, triplets of the detector's candidates in three consecutive frames
    that move with a nearly constant velocity (the seed test of :class:`TrackConfig`), each
    scoring ``seed_score`` and together ``min_track_score`` on average (most triplets of weak
    blobs are chance), start short online tracks: at most ``max_new`` a frame (best first),
    at most ``max_tracks`` followed at once (those of the best mean score). Each is followed
    back through the detector's buffered frames and on into each new frame along its local
    fit (a line while it has fewer than five points). Where no candidate lies in its growth
    gate (``TrackConfig.gate_px`` + ``gate_frac`` x speed, widened per miss as in the
    trajectory stage), :meth:`ClassicDetector.redetect` looks for a ball-sized peak of change
    inside the gate: the ball merged into a moving player's blob, too weak or too cluttered to
    be a candidate of its own. The peak's mean change must be ``min_ratio`` times that of the
    ring around it, and its largest change ``min_contrast`` grey levels and ``contrast_frac``
    times the track's median contrast (the ball keeps its contrast along a flight).
    Re-detections are held until the track meets a candidate of the detector's own again (a
    hole in the ball's path, not a path wandering off along what hides it), then added to
    their frames' candidates scoring up to ``score``: at most ``TrackConfig.gap_mean_score``,
    so they lift no tracklet of weaker blobs over the hole search's bar and seed nothing in
    the first pass. Forward re-detection starts once a track has ``min_points`` points; a
    track stops at its first miss while it has nothing beside its seed, else after
    ``max_misses`` missed frames in a row or ``max_run`` re-detections in a row (a ball
    hidden for long is not re-found on what hides it). ``enabled`` False turns it all off.
    """

    enabled: bool = True
    seed_score: float = 0.4
    min_ratio: float = 2.0
    min_contrast: float = 10.0
    contrast_frac: float = 0.5
    score: float = 0.5
    max_misses: int = 1
    min_track_score: float = 1.0
    min_points: int = 5
    max_run: int = 12
    max_tracks: int = 6
    max_new: int = 2

    def __post_init__(self) -> None:
        own = "RedetectConfig"
        if not isinstance(self.enabled, bool):
            raise ValueError(f"{own}.enabled must be a bool, got {self.enabled!r}")
        for name in ("seed_score", "min_ratio", "min_contrast", "score", "min_track_score"):
            _check_positive(own, name, getattr(self, name))
        if not (isinstance(self.contrast_frac, int | float) and 0 <= self.contrast_frac <= 1):
            raise ValueError(f"{own}.contrast_frac must be in [0, 1], got {self.contrast_frac!r}")
        if self.min_ratio < 1:
            raise ValueError(f"{own}.min_ratio must be >= 1, got {self.min_ratio!r}")
        _check_int(own, "max_misses", self.max_misses, 0)
        _check_int(own, "min_points", self.min_points, 3)
        _check_int(own, "max_run", self.max_run, 1)
        _check_int(own, "max_tracks", self.max_tracks, 1)
        _check_int(own, "max_new", self.max_new, 1)


@dataclass(frozen=True)
class BallConfig:
    """The ball stage: the classic detector's, the re-detection's and the trajectory stage's
    settings."""

    detector: DetectorConfig = field(default_factory=DetectorConfig)
    track: TrackConfig = field(default_factory=TrackConfig)
    redetect: RedetectConfig = field(default_factory=RedetectConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.detector, DetectorConfig):
            raise ValueError("BallConfig.detector must be a DetectorConfig")
        if not isinstance(self.track, TrackConfig):
            raise ValueError("BallConfig.track must be a TrackConfig")
        if not isinstance(self.redetect, RedetectConfig):
            raise ValueError("BallConfig.redetect must be a RedetectConfig")
        if self.redetect.score > self.track.gap_mean_score:
            raise ValueError(
                "BallConfig.redetect.score must not exceed track.gap_mean_score, got "
                f"{self.redetect.score} > {self.track.gap_mean_score}"
            )


# --- per-frame candidates ---------------------------------------------------------------------


@dataclass(frozen=True)
class FrameCandidates:
    """One frame's candidates ``(K, 9)`` (CAND_COLUMNS, best first) and its ``status``:
    "ok", "warmup" (too few earlier frames to compare), "duplicate" (repeats the previous
    frame) or "cut" (a new shot starts here). ``camera`` (2,) is how far the camera has moved
    the picture since the shot began (full-res px, x right, y down; zeros where the detector
    does not estimate it): a scene point at ``p`` in the shot's first frame is at
    ``p + camera`` in this one."""

    cands: FloatArray
    status: str = "ok"
    camera: FloatArray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        c = np.asarray(self.cands, dtype=np.float64).reshape(-1, N_CAND)
        if self.status not in STATUSES:
            raise ValueError(f"FrameCandidates.status must be one of {STATUSES}")
        cam = np.asarray(self.camera, dtype=np.float64)
        if cam.shape != (2,) or not np.isfinite(cam).all():
            raise ValueError(f"FrameCandidates.camera must be 2 finite numbers, got {self.camera}")
        object.__setattr__(self, "cands", c)
        object.__setattr__(self, "camera", cam)


class Detector(Protocol):
    """A per-frame candidate detector that sees every decoded frame in order."""

    def detect(self, bgr: NDArray[np.uint8]) -> FrameCandidates: ...

    def reset(self) -> None: ...


def _check_bgr(bgr: NDArray, name: str = "bgr") -> NDArray[np.uint8]:
    img = np.asarray(bgr)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(
            f"{name} must be an (H, W, 3) uint8 BGR image, got {img.dtype} {img.shape}"
        )
    if img.shape[0] < 32 or img.shape[1] < 32:
        raise ValueError(f"{name} is too small ({img.shape[1]}x{img.shape[0]})")
    return img


_KERNEL = np.ones((3, 3), np.uint8)


def colour_score(
    bgr: NDArray[np.uint8],
    uv: FloatArray,
    config: DetectorConfig,
    background: NDArray[np.uint8] | None = None,
) -> FloatArray:
    """Fraction (0..1) of the 3x3 pixels around each ``uv`` (N, 2) that have the ball's colour
    now and did not have it in ``background`` (an earlier frame, or, without one, the ring of
    pixels 4 px around): a coloured court or a player's shirt that is ball-coloured all along
    earns nothing."""
    uv = _points(uv, "uv")
    if not len(uv):
        return np.zeros(0)
    h, w = bgr.shape[:2]
    x = np.clip(np.rint(uv[:, 0]).astype(int), 4, w - 5)
    y = np.clip(np.rint(uv[:, 1]).astype(int), 4, h - 5)
    offs = np.arange(-1, 2)
    ys = (y[:, None, None] + offs[None, :, None]).repeat(3, 2).reshape(len(uv), 9)
    xs = (x[:, None, None] + offs[None, None, :]).repeat(3, 1).reshape(len(uv), 9)
    now = ball_coloured(bgr[ys, xs], config)
    if background is not None:
        before = ball_coloured(background[ys, xs], config)
    else:
        ring = np.array([(-4, -4), (-4, 0), (-4, 4), (0, -4), (0, 4), (4, -4), (4, 0), (4, 4)])
        around = ball_coloured(bgr[y[:, None] + ring[:, 0], x[:, None] + ring[:, 1]], config)
        before = np.broadcast_to(around.mean(axis=1, keepdims=True) > 0.5, now.shape)
    return (now & ~before).mean(axis=1)


def ball_coloured(pixels: NDArray[np.uint8], config: DetectorConfig) -> NDArray[np.bool_]:
    """(..., 3) BGR pixels -> (...) bool: hue in ``ball_hue_deg``, saturated and bright."""
    shape = pixels.shape[:-1]
    hsv = cv2.cvtColor(np.ascontiguousarray(pixels).reshape(-1, 1, 3), cv2.COLOR_BGR2HSV)
    hsv = hsv.reshape(*shape, 3).astype(np.float64)
    hue = hsv[..., 0] * 2.0
    lo, hi = config.ball_hue_deg
    return (
        (hue >= lo)
        & (hue <= hi)
        & (hsv[..., 1] >= 255 * config.min_saturation)
        & (hsv[..., 2] >= 255 * config.min_value)
    )


class ClassicDetector:
    """Candidates from tolerant frame differencing (see the module docstring).

    ``detect(bgr)`` takes the frames of one video in order; ``reset()`` forgets them."""

    def __init__(self, config: DetectorConfig | None = None) -> None:
        self.config = config or DetectorConfig()
        # detect() calls so far: redetect() names a frame by how many calls ago it came.
        self._calls = 0
        self.reset()

    def reset(self) -> None:
        # (call number, full-size grey, camera offset in work px) of the latest distinct frames
        # of this shot, for redetect().
        self._ring: deque[tuple[int, NDArray[np.uint8], FloatArray]] = deque(
            maxlen=max(self.config.redetect_frames, 1)
        )
        # (small grey, its 3x3 max, its 3x3 min, camera offset, the frame) of the latest
        # distinct frames.
        self._hist: deque[tuple[NDArray, NDArray, NDArray, FloatArray, NDArray]] = deque(
            maxlen=self.config.max_gap
        )
        self._offset = np.zeros(2)
        self._size: tuple[int, int] | None = None
        # Changed-pixel counts of the latest distinct frames, the scale a repeat is judged by.
        self._changed: deque[int] = deque(maxlen=25)
        # Candidates of the shot's first frames, found once enough frames follow them.
        self._warmup: list[FloatArray] | None = None
        self._warming = True

    def _small(self, grey: NDArray[np.uint8]) -> NDArray[np.uint8]:
        h, w = grey.shape[:2]
        ws = self.config.work_size(w)
        hs = max(16, int(round(h * ws / w)))
        return cv2.resize(grey, (ws, hs), interpolation=cv2.INTER_AREA) if ws < w else grey

    def _push(self, small: NDArray[np.uint8], bgr: NDArray[np.uint8], grey: NDArray) -> None:
        hi, lo = cv2.dilate(small, _KERNEL), cv2.erode(small, _KERNEL)
        self._hist.append((small, hi, lo, self._offset.copy(), bgr))
        if self.config.redetect_frames:
            self._ring.append((self._calls - 1, grey, self._offset.copy()))

    def detect(self, bgr: NDArray[np.uint8]) -> FrameCandidates:
        bgr = _check_bgr(bgr)
        cfg = self.config
        self._calls += 1
        if self._size is not None and self._size != bgr.shape[:2]:
            self.reset()
        self._size = bgr.shape[:2]
        grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
        small = self._small(grey)
        if self._hist:
            last = self._hist[-1][0]
            diff = cv2.absdiff(small, last)
            changed = cv2.countNonZero(
                cv2.threshold(diff, cfg.duplicate_level, 255, cv2.THRESH_BINARY)[1]
            )
            # A cheaply coded repeat: few changed pixels for this video, and hardly any
            # changed strongly (a ball that moved alone still changes its blob strongly).
            typical = float(np.median(self._changed)) if len(self._changed) >= 5 else 0.0
            few = cfg.duplicate_pixels * small.size / (640 * 360)
            strong = cv2.countNonZero(
                cv2.threshold(diff, 3 * cfg.duplicate_level, 255, cv2.THRESH_BINARY)[1]
            )
            if changed <= few or (changed <= cfg.duplicate_fraction * typical and strong <= few):
                return FrameCandidates(np.zeros((0, N_CAND)), "duplicate", self._camera(bgr))
            if cv2.mean(diff)[0] > cfg.cut_level:
                self.reset()
                self._size = bgr.shape[:2]
                self._push(small, bgr, grey)
                return FrameCandidates(np.zeros((0, N_CAND)), "cut", self._camera(bgr))
            self._changed.append(changed)
            self._offset = self._offset + _camera_shift(last, small)
        if len(self._hist) < cfg.max_gap:
            self._push(small, bgr, grey)
            return FrameCandidates(np.zeros((0, N_CAND)), "warmup", self._camera(bgr))
        if self._warming:
            # The first "ok" frame of the shot: its first frames can now be compared with
            # the frames after them (a ball served or returned just after a cut is no
            # less there for being early).
            self._warming = False
            self._warmup = self._warmup_candidates(small, bgr)
        change = self._change(small)
        # The colour test compares with the frame two back, where the ball was elsewhere.
        background = self._hist[-min(2, len(self._hist))][4]
        self._push(small, bgr, grey)
        cands = self._candidates(change, bgr, background)
        return FrameCandidates(cands, "ok", self._camera(bgr))

    def take_warmup(self) -> list[FloatArray] | None:
        """Once per shot, just after :meth:`detect` first returns "ok": the candidates
        ``(K, N_CAND)`` of each of the shot's first distinct frames (those it returned as
        "warmup" or "cut", in order), found by comparing each with the frames after it. None
        at any other call."""
        out, self._warmup = self._warmup, None
        return out

    def redetect(
        self,
        back: int,
        uv: FloatArray,
        radius: float,
        ball_px: float,
        min_ratio: float = 2.0,
        min_contrast: float | None = None,
    ) -> FloatArray | None:
        """A candidate row (N_CAND,) for the ball near ``uv`` (2,) (full-res px) in the frame
        of ``back`` detect() calls ago (0: the latest), or None where there is none or that
        frame is not kept (a repeat, another shot, older than ``redetect_frames``).

        Inside a moving player's blob of change the ball is still a peak of its own size: the
        change (as :meth:`detect` measures it, and where the next frame is kept also against
        the frames on both sides, which leaves less of a slow body's edges) is averaged over a
        ball-sized square (``ball_px`` wide, full-res px) and over the ring around it, and the
        square within ``radius`` (full-res px) of ``uv`` that stands out most from its ring is
        taken when its mean change is ``min_ratio`` times the ring's and its peak reaches
        ``min_contrast`` (grey levels; None: the detector's own). The candidate is its centroid
        (change above the ring's level as weights), scored 0..1 by contrast (the caller scales
        it), with colour 0 and fill 1.
        """
        cfg = self.config
        call = self._calls - 1 - int(back)
        calls = [c for c, _, _ in self._ring]
        if call not in calls or self._size is None:
            return None
        j = calls.index(call)
        _, cur_full, offset = self._ring[j]
        h, w = cur_full.shape
        # At full size, where the ball's centroid is sharper; the 3x3 tolerance of the work
        # size becomes as many full-size pixels.
        to_full = w / cfg.work_size(w)
        tol = np.ones((2 * int(round(to_full)) + 1,) * 2, np.uint8)
        t = tol.shape[0] // 2
        x, y = float(uv[0]), float(uv[1])
        if not (math.isfinite(x) and math.isfinite(y)) or not (0 <= x < w and 0 <= y < h):
            return None
        kr = int(np.clip(round(ball_px / 2), 1, 8))
        r = max(float(radius), 1.0)
        m = int(math.ceil(r)) + 3 * kr + 2
        xi, yi = int(round(x)), int(round(y))
        x0, y0, x1, y1 = max(xi - m, 0), max(yi - m, 0), min(xi + m + 1, w), min(yi + m + 1, h)
        if x1 - x0 < 3 * (2 * kr + 1) or y1 - y0 < 3 * (2 * kr + 1):
            return None
        cur = cur_full[y0:y1, x0:x1]

        def tolerant(k: int) -> NDArray[np.uint8] | None:
            if not 0 <= k < len(self._ring):
                return None
            _, ref, ref_offset = self._ring[k]
            dx, dy = np.rint((offset - ref_offset) * to_full).astype(int)
            # The reference's pixels that land on the window, and a margin for the tolerance.
            win = _crop(ref, x0 - dx - t, y0 - dy - t, x1 - dx + t, y1 - dy + t)
            keep = (slice(t, t + y1 - y0), slice(t, t + x1 - x0))
            hi, lo = cv2.dilate(win, tol)[keep], cv2.erode(win, tol)[keep]
            return cv2.max(cv2.subtract(cur, hi), cv2.subtract(lo, cur))

        # Where the next frame is kept, the frames on both sides and the shortest pair do
        # (fewer frames to compare); else the detector's own pairs.
        if j + 1 < len(self._ring):
            pairs = [(-1, 1), tuple(-g for g in cfg.gap_pairs[0])]
        else:
            pairs = [tuple(-g for g in p) for p in cfg.gap_pairs]
        change: NDArray[np.uint8] | None = None
        for pair in pairs:
            diffs = [tolerant(j + g) for g in pair]
            if any(d is None for d in diffs):
                continue
            both = diffs[0]
            for d in diffs[1:]:
                both = cv2.min(both, d)
            change = both if change is None else cv2.max(change, both)
        floor = cfg.min_contrast if min_contrast is None else min_contrast
        if change is None or float(change.max()) < floor:
            return None
        D = change.astype(np.float32)
        k = 2 * kr + 1
        inner = cv2.blur(D, (k, k), borderType=cv2.BORDER_REPLICATE)
        outer = cv2.blur(D, (3 * k, 3 * k), borderType=cv2.BORDER_REPLICATE)
        ring = (9.0 * outer - inner) / 8.0
        yy, xx = np.ogrid[y0:y1, x0:x1]
        near = (xx - x) ** 2 + (yy - y) ** 2 <= r * r
        response = np.where(near, inner - ring, -np.inf)
        py, px = np.unravel_index(int(np.argmax(response)), response.shape)
        level = float(ring[py, px])
        if not math.isfinite(response[py, px]) or inner[py, px] < min_ratio * max(level, 1.0):
            return None
        box = (slice(max(py - kr, 0), py + kr + 1), slice(max(px - kr, 0), px + kr + 1))
        contrast = float(D[box].max())
        if contrast < floor:
            return None
        wts = np.clip(D[box] - level, 0.0, None)
        total = float(wts.sum())
        if total <= 0:
            return None
        cx = float((wts * xx[:, box[1]]).sum()) / total
        cy = float((wts * yy[box[0], :]).sum()) / total
        area = float((D[box] >= cfg.min_contrast).sum())
        score = min(contrast / (3.0 * cfg.min_contrast), 1.0)
        clutter = min(level / max(float(inner[py, px]), 1e-6), 1.0)
        return np.array([cx, cy, score, area, contrast, 0.0, 1.0, clutter, float(ball_px)])

    def _camera(self, bgr: NDArray[np.uint8]) -> FloatArray:
        """The camera's movement since the shot began, in full-res px."""
        return self._offset * (bgr.shape[1] / self.config.work_size(bgr.shape[1]))

    def _change(self, small: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Per-pixel change now (uint8), ghosts of earlier ball positions removed."""
        entries = list(self._hist)
        pairs = [[entries[-g] for g in pair] for pair in self.config.gap_pairs]
        return _paired_change(small, self._offset, pairs)

    def _warmup_candidates(self, small: NDArray[np.uint8], bgr: NDArray[np.uint8]) -> list:
        """Candidates of each frame in the history, compared with the frames ``gap`` after it
        (the current one, ``small``, included), or ``gap`` before it where the shot has too
        few after; a pair with fewer than two frames to compare with is left out, as it
        would keep the ghost."""
        hi, lo = cv2.dilate(small, _KERNEL), cv2.erode(small, _KERNEL)
        entries = [*self._hist, (small, hi, lo, self._offset.copy(), bgr)]
        last = len(entries) - 1
        out = []
        for j, (small_j, _, _, offset_j, bgr_j) in enumerate(entries[:-1]):
            pairs = []
            for pair in self.config.gap_pairs:
                refs = [j + g if j + g <= last else j - g for g in pair]
                refs = sorted({r for r in refs if r >= 0})
                if len(refs) >= 2 or (len(pair) == 1 and refs):
                    pairs.append([entries[r] for r in refs])
            if not pairs:
                out.append(np.zeros((0, N_CAND)))
                continue
            change = _paired_change(small_j, offset_j, pairs)
            background = entries[min(j + 2, last)][4]
            out.append(self._candidates(change, bgr_j, background))
        return out

    def _candidates(
        self, change: NDArray[np.uint8], bgr: NDArray[np.uint8], background: NDArray[np.uint8]
    ) -> FloatArray:
        cfg = self.config
        scale = change.shape[1] / bgr.shape[1]  # work px per full px
        ref = bgr.shape[1] / REFERENCE_WIDTH  # full px per reference px
        _, mask = cv2.threshold(change, cfg.min_contrast, 255, cv2.THRESH_BINARY)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return np.zeros((0, N_CAND))
        stats = stats[1:]
        side = cfg.max_blob_px * ref * scale
        area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
        keep = (
            (stats[:, cv2.CC_STAT_WIDTH] <= side)
            & (stats[:, cv2.CC_STAT_HEIGHT] <= side)
            & (area <= cfg.max_area_px * (ref * scale) ** 2)
        )
        ids = np.nonzero(keep)[0] + 1
        if not len(ids):
            return np.zeros((0, N_CAND))
        peak, com = _blob_peaks(change, labels, n)
        peak, com = peak[ids], com[ids]
        clutter = _clutter(mask, stats[ids - 1], area[ids - 1])
        # A first cut keeps the per-candidate work bounded on a frame full of change: the blobs
        # of most contrast x sqrt(area), and as many again by the score's cheap terms
        # (contrast, nothing else changing around the blob) with the size counted only up to a
        # ball's. In a pan the edges it leaves behind are larger than the ball and packed
        # together, and crowded the ball out of the first alone (real Rome clip, frames
        # 96-111).
        size = area[ids - 1]
        k = 2 * cfg.max_candidates
        first = np.argsort(-peak * np.sqrt(size))[:k]
        ball_size = (0.5 * cfg.max_thickness_px * ref * scale) ** 2
        cheap = (
            np.minimum(peak / (3.0 * cfg.min_contrast), 2.0)
            * np.clip(1.0 - 8.0 * clutter, 0.0, 1.0)
            * np.sqrt(np.minimum(size, ball_size))
        )
        small = np.argsort(-cheap, kind="stable")[:k]
        pool = np.union1d(first, small)
        ids, peak, com, clutter = ids[pool], peak[pool], com[pool], clutter[pool]
        a = area[ids - 1]
        box = stats[ids - 1]
        fill, thick = _shape(labels, box, ids)
        thick /= scale
        # Work pixel centres -> full-res pixel centres (both origin at the first pixel centre).
        uv = (com + 0.5) / scale - 0.5
        colour = colour_score(bgr, uv, cfg, background)
        score = _score(peak, fill, clutter, colour, thick / ref, cfg)
        score *= _border_factor(box, change.shape)
        order = np.argsort(-score)[: cfg.max_candidates]
        full_area = a / scale**2
        return np.column_stack(
            [
                uv[order],
                score[order],
                full_area[order],
                peak[order],
                colour[order],
                fill[order],
                clutter[order],
                thick[order],
            ]
        )


def _paired_change(
    small: NDArray[np.uint8], offset: FloatArray, pairs: Sequence[Sequence[tuple]]
) -> NDArray[np.uint8]:
    """Tolerant change of ``small`` (a work-size grey frame whose camera offset is ``offset``)
    against each group of history entries ``(small, 3x3 max, 3x3 min, offset, bgr)``: the
    smallest change within a group, the largest over the groups."""
    out: NDArray[np.uint8] | None = None
    for group in pairs:
        both: NDArray[np.uint8] | None = None
        for _, hi, lo, ref_offset, _ in group:
            # Whole-pixel shifts are enough: the 3x3 tolerance absorbs the rest.
            dx, dy = np.rint(offset - ref_offset).astype(int)
            if abs(dx) + abs(dy) > 0:
                hi, lo = _shifted(hi, dx, dy), _shifted(lo, dx, dy)
            diff = cv2.max(cv2.subtract(small, hi), cv2.subtract(lo, small))
            both = diff if both is None else cv2.min(both, diff)
        if both is not None:
            out = both if out is None else cv2.max(out, both)
    if out is None:
        raise ValueError("pairs must hold at least one frame to compare with")
    return out


def _blob_peaks(
    values: NDArray[np.uint8], labels: NDArray[np.int32], n: int
) -> tuple[FloatArray, FloatArray]:
    """Each label's largest value (n,) and value-weighted centroid (n, 2) as (x, y), label 0
    included, from the labelled pixels only (a few thousand, not the whole frame)."""
    flat = np.flatnonzero(labels)
    lab = labels.ravel()[flat]
    val = values.ravel()[flat].astype(np.float64)
    peak = np.zeros(n)
    np.maximum.at(peak, lab, val)
    w = np.bincount(lab, val, minlength=n)
    y, x = np.divmod(flat, labels.shape[1])
    safe = np.maximum(w, 1e-9)
    com = np.column_stack(
        [
            np.bincount(lab, val * x, minlength=n) / safe,
            np.bincount(lab, val * y, minlength=n) / safe,
        ]
    )
    return peak, com


def _border_factor(box: NDArray, shape: tuple[int, int]) -> FloatArray:
    """0.5 for blobs touching the frame's edge (cut off, so their shape and surroundings say
    little: the head of a near player at the bottom edge), else 1."""
    h, w = shape
    x, y = box[:, cv2.CC_STAT_LEFT], box[:, cv2.CC_STAT_TOP]
    x1, y1 = x + box[:, cv2.CC_STAT_WIDTH], y + box[:, cv2.CC_STAT_HEIGHT]
    edge = (x <= 0) | (y <= 0) | (x1 >= w) | (y1 >= h)
    return np.where(edge, 0.5, 1.0)


def _shape(labels: NDArray[np.int32], box: NDArray, ids: NDArray) -> tuple[FloatArray, FloatArray]:
    """Each blob's fill, its area over the area of its moment ellipse (N,): ~1 for discs and
    straight streaks whatever their angle, lower for ragged or branched shapes such as a
    moving arm; and its thickness (N,), the ellipse's minor axis (px)."""
    out = np.empty(len(ids))
    thick = np.empty(len(ids))
    for k, (x, y, w, h, area) in enumerate(box):
        blob = (labels[y : y + h, x : x + w] == ids[k]).astype(np.uint8)
        m = cv2.moments(blob, binaryImage=True)
        mu20, mu02, mu11 = m["mu20"] / area, m["mu02"] / area, m["mu11"] / area
        root = math.sqrt(max(((mu20 - mu02) / 2) ** 2 + mu11**2, 0.0))
        l1, l2 = (mu20 + mu02) / 2 + root, (mu20 + mu02) / 2 - root
        # A solid ellipse with semi-axes a, b has variances a^2/4 and b^2/4; one pixel has
        # 1/12, so tiny blobs are not penalised for being square.
        ellipse = math.pi * 4.0 * math.sqrt((l1 + 1 / 12) * (l2 + 1 / 12))
        out[k] = min(area / ellipse, 1.0)
        thick[k] = 4.0 * math.sqrt(max(l2, 0.0) + 1 / 12)
    return out, thick


def _clutter(mask: NDArray[np.uint8], box: NDArray, area: FloatArray) -> FloatArray:
    """Share of the changed pixels in a margin around each blob's box (N, 5 stats) that are
    not the blob's own: high beside a moving player, near zero for a ball in flight."""
    h, w = mask.shape
    integral = cv2.integral(mask // 255)
    x, y = box[:, cv2.CC_STAT_LEFT], box[:, cv2.CC_STAT_TOP]
    bw, bh = box[:, cv2.CC_STAT_WIDTH], box[:, cv2.CC_STAT_HEIGHT]
    m = np.maximum(8, 1.5 * np.maximum(bw, bh)).astype(int)
    x0, y0 = np.clip(x - m, 0, w), np.clip(y - m, 0, h)
    x1, y1 = np.clip(x + bw + m, 0, w), np.clip(y + bh + m, 0, h)
    total = integral[y1, x1] - integral[y0, x1] - integral[y1, x0] + integral[y0, x0]
    window = np.maximum((x1 - x0) * (y1 - y0) - area, 1)
    return np.clip((total - area) / window, 0.0, 1.0)


def _score(
    peak: FloatArray,
    fill: FloatArray,
    clutter: FloatArray,
    colour: FloatArray,
    thickness: FloatArray,
    cfg: DetectorConfig,
) -> FloatArray:
    """Ball-likeness (0..3): contrast, a compact blob no thicker than a ball (``thickness`` in
    px at 1280 wide), nothing else moving around it, and (a bonus) the ball's colour."""
    contrast = np.minimum(peak / (3.0 * cfg.min_contrast), 2.0)
    compact = np.clip(fill / 0.8, 0.0, 1.0)
    thin = np.clip(2.0 - thickness / cfg.max_thickness_px, 0.0, 1.0)
    isolated = np.clip(1.0 - 8.0 * clutter, 0.0, 1.0)
    return contrast * compact * thin * isolated + cfg.colour_weight * colour


def _shifted(img: NDArray[np.uint8], dx: int, dy: int) -> NDArray[np.uint8]:
    """``img`` moved by whole pixels (dx right, dy down), the uncovered edge replicated."""
    h, w = img.shape
    dx, dy = int(np.clip(dx, -(w - 1), w - 1)), int(np.clip(dy, -(h - 1), h - 1))
    padded = cv2.copyMakeBorder(
        img, max(dy, 0), max(-dy, 0), max(dx, 0), max(-dx, 0), cv2.BORDER_REPLICATE
    )
    y0, x0 = max(-dy, 0), max(-dx, 0)
    return padded[y0 : y0 + h, x0 : x0 + w]


def _crop(img: NDArray[np.uint8], x0: int, y0: int, x1: int, y1: int) -> NDArray[np.uint8]:
    """``img[y0:y1, x0:x1]`` with the parts outside the image replicated from its edge."""
    h, w = img.shape
    if x0 >= 0 and y0 >= 0 and x1 <= w and y1 <= h:
        return img[y0:y1, x0:x1]
    ys = np.clip(np.arange(y0, y1), 0, h - 1)
    xs = np.clip(np.arange(x0, x1), 0, w - 1)
    return np.ascontiguousarray(img[np.ix_(ys, xs)])


def _camera_shift(prev: NDArray[np.uint8], cur: NDArray[np.uint8]) -> FloatArray:
    """Translation (dx, dy) in work px that carries ``prev`` onto ``cur`` (phase correlation at
    half the work size: a few tenths of a pixel, all the tolerant difference needs)."""
    a = cv2.pyrDown(prev).astype(np.float32)
    b = cv2.pyrDown(cur).astype(np.float32)
    (dx, dy), response = cv2.phaseCorrelate(a, b)
    if response < 0.1 or not (math.isfinite(dx) and math.isfinite(dy)):
        return np.zeros(2)
    return 2.0 * np.array([dx, dy])


# --- single frames ----------------------------------------------------------------------------


def detect_single(
    bgr: NDArray[np.uint8], config: DetectorConfig | None = None, max_candidates: int = 24
) -> FloatArray:
    """Ball candidates ``(K, 6)`` (CAND_COLUMNS, best first) in one frame, by appearance only.

    A ball is a small blob that stands out from its surroundings in every direction: the frame
    minus the largest of its openings by short line segments in four directions (a *line
    top-hat*) keeps blobs smaller than the segments and drops lines, edges and wide areas,
    which some segment fits inside. Bright and dark blobs are both kept (a ball can be darker
    than a white wall). Used where no earlier frames exist (single images); in video the
    motion detector is better.
    """
    cfg = config or DetectorConfig()
    bgr = _check_bgr(bgr)
    _check_int("detect_single", "max_candidates", max_candidates, 1)
    h, w = bgr.shape[:2]
    ws = cfg.work_size(w)
    scale = ws / w
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    small = cv2.resize(grey, (ws, max(16, int(round(h * scale)))), interpolation=cv2.INTER_AREA)
    ref = w / REFERENCE_WIDTH
    # Longer than a ball, shorter than any court line; a long motion streak is lost here.
    length = max(5, int(round(24 * ref * scale)) | 1)
    bright = _line_tophat(small, length)
    dark = _line_tophat(cv2.bitwise_not(small), length)
    blob = cv2.max(bright, dark)
    _, mask = cv2.threshold(blob, cfg.min_contrast, 255, cv2.THRESH_BINARY)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return np.zeros((0, N_CAND))
    stats = stats[1:]
    side = 40 * ref * scale
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    keep = (stats[:, cv2.CC_STAT_WIDTH] <= side) & (stats[:, cv2.CC_STAT_HEIGHT] <= side)
    ids = np.nonzero(keep)[0] + 1
    if not len(ids):
        return np.zeros((0, N_CAND))
    peak, com = _blob_peaks(blob, labels, n)
    peak, com = peak[ids], com[ids]
    first = np.argsort(-peak * np.sqrt(area[ids - 1]))[: 4 * max_candidates]
    ids, peak, com = ids[first], peak[first], com[first]
    uv = (com + 0.5) / scale - 0.5
    colour = colour_score(bgr, uv, cfg)
    box = stats[ids - 1]
    a = area[ids - 1]
    fill, thick = _shape(labels, box, ids)
    thick /= scale
    clutter = _clutter(mask, box, a)
    score = _score(peak, fill, clutter, colour, thick / ref, cfg) * _border_factor(box, blob.shape)
    order = np.argsort(-score)[:max_candidates]
    return np.column_stack(
        [
            uv[order],
            score[order],
            a[order] / scale**2,
            peak[order],
            colour[order],
            fill[order],
            clutter[order],
            thick[order],
        ]
    )


def _line_tophat(grey: NDArray[np.uint8], length: int) -> NDArray[np.uint8]:
    opened = None
    for kernel in _line_kernels(length):
        o = cv2.morphologyEx(grey, cv2.MORPH_OPEN, kernel)
        opened = o if opened is None else cv2.max(opened, o)
    return cv2.subtract(grey, opened)


def _line_kernels(length: int) -> list[NDArray[np.uint8]]:
    horizontal = np.ones((1, length), np.uint8)
    diagonal = np.eye(length, dtype=np.uint8)
    return [horizontal, horizontal.T.copy(), diagonal, diagonal[::-1].copy()]


# --- the trajectory stage ---------------------------------------------------------------------


@dataclass
class LinkResult:
    """Output of :func:`link_tracks` over F frames: ``uv`` (F, 2) (NaN where no ball),
    ``visible`` (F,), ``source`` (F,) int8 (0 none, 1 detected, 2 filled), and counts:
    ``tracks`` chosen pieces, ``outliers`` removed, ``filled`` frames; ``tracklets`` the chosen
    pieces themselves (frames, candidate indices, points), for inspection."""

    uv: FloatArray
    visible: NDArray[np.bool_]
    source: NDArray[np.int8]
    tracks: int
    outliers: int
    filled: int
    tracklets: list = field(default_factory=list)


@dataclass
class _Tracklet:
    frames: list[int]
    idx: list[int]
    pts: list[FloatArray]
    weight: float = 0.0
    scores: list[float] = field(default_factory=list)

    @property
    def start(self) -> int:
        return self.frames[0]

    @property
    def end(self) -> int:
        return self.frames[-1]


def _quadratic_predict(
    frames: FloatArray, pts: FloatArray, at: FloatArray, degree: int = 2
) -> FloatArray:
    """Least-squares polynomial (``degree``, or lower with few points) of pts (N, 2) over
    frames (N,), evaluated at ``at`` (M,) -> (M, 2). Frames are centred for conditioning."""
    deg = min(degree, len(frames) - 1)
    c = frames.mean()
    x = frames - c
    # Normal equations of a tiny Vandermonde system: far cheaper than a general fit.
    V = x[:, None] ** np.arange(deg + 1)
    A = V.T @ V
    A[np.diag_indices_from(A)] += 1e-9
    coef = np.linalg.solve(A, V.T @ pts)
    return (np.asarray(at, np.float64)[:, None] - c) ** np.arange(deg + 1) @ coef


def link_tracks(
    cands: list[FloatArray],
    breaks: NDArray[np.bool_],
    width: int,
    config: TrackConfig | None = None,
    camera: FloatArray | None = None,
    feet: FloatArray | None = None,
    frame_rate: float = 25.0,
) -> LinkResult:
    """Pick the ball among per-frame candidates over a whole video.

    ``cands`` F arrays (K_f, >= 3) of candidates (u, v, score, ...) in consecutive (distinct)
    frames; ``breaks`` (F,) True where a new shot starts (no tracklet spans it); ``width`` of
    the frame in px (pixel settings scale with it); ``camera`` (F, 2) the camera's movement
    since each frame's shot began (FrameCandidates.camera; None: a still camera); ``feet``
    (F, 2) the near player's foot point in px (NaN where unknown; None: not known at all; see
    ``TrackConfig.feet_px``); ``frame_rate`` the candidates' frames per second (distinct
    frames: repeats left out), which turns ``TrackConfig.gap_hole_s`` and ``bridge_gap_s``
    into frames. A tracklet's speed and path are measured against the scene (its points less
    the camera's movement), so an edge that the camera carries across the frame (a net post, a
    sponsor's board) is not a ball in flight however smoothly it moves. See the module
    docstring.
    """
    cfg = config or TrackConfig()
    F = len(cands)
    breaks = _flags(breaks, F, "breaks")
    _check_int("link_tracks", "width", width, 16)
    if camera is None:
        camera = np.zeros((F, 2))
    camera = np.asarray(camera, dtype=np.float64)
    if camera.shape != (F, 2) or not np.isfinite(camera).all():
        raise ValueError(f"camera must be finite with shape ({F}, 2), got {camera.shape}")
    if feet is not None:
        feet = np.asarray(feet, dtype=np.float64)
        if feet.shape != (F, 2):
            raise ValueError(f"feet must have shape ({F}, 2), got {feet.shape}")
    if not (isinstance(frame_rate, int | float) and math.isfinite(frame_rate) and frame_rate > 0):
        raise ValueError(f"frame_rate must be a number > 0, got {frame_rate!r}")
    cands = [np.asarray(c, dtype=np.float64) for c in cands]
    for f, c in enumerate(cands):
        if c.ndim != 2 or c.shape[1] < 3 or not np.isfinite(c[:, :3]).all():
            raise ValueError(f"cands[{f}] must be finite (K, >= 3) arrays of (u, v, score, ...)")
    ref = width / REFERENCE_WIDTH
    segment = np.cumsum(breaks) if F else np.zeros(0, int)
    claimed = [np.zeros(len(c), bool) for c in cands]
    tried = [np.zeros(len(c), bool) for c in cands]
    tracklets: list[_Tracklet] = []
    short: list[_Tracklet] = []
    for t, ia, ib, ic in _seeds(cands, segment, ref, cfg):
        # A triplet already inside grown tracklets, kept or not, seeds nothing new: the
        # tracklet through it has been followed as far as it goes. (One shared point is not
        # enough: a seed that straddles a hit grows into junk, and the ball's own triplet
        # just after the hit must still get its turn.)
        if (tried[t - 1][ia] and tried[t][ib] and tried[t + 1][ic]) or claimed[t][ib]:
            continue
        tr, verdict = _follow((t, ia, ib, ic), cands, camera, claimed, segment, ref, cfg, cfg)
        for f, i in zip(tr.frames, tr.idx, strict=True):
            tried[f][i] = True
        if verdict is None:
            continue
        if verdict == "short":
            short.append(tr)
            continue
        for f, i in zip(tr.frames, tr.idx, strict=True):
            claimed[f][i] = True
        tracklets.append(tr)
    tracklets += _attached(short, tracklets, claimed, segment, ref, cfg)
    if feet is not None and cfg.feet_px > 0:
        tracklets = [tr for tr in tracklets if not _at_feet(tr, feet, cfg.feet_px * ref, cfg)]
    chosen = _select(tracklets, F, cfg)
    hole = int(round(cfg.gap_hole_s * frame_rate))
    extra = _gap_tracklets(chosen, cands, camera, claimed, segment, ref, cfg, hole)
    if extra and feet is not None and cfg.feet_px > 0:
        extra = [tr for tr in extra if not _at_feet(tr, feet, cfg.feet_px * ref, cfg)]
    if extra:
        chosen = _select(tracklets + extra, F, cfg)
    result = _assemble(chosen, F, segment, ref, cfg, int(round(cfg.bridge_gap_s * frame_rate)))
    result.tracklets = chosen
    return result


def _at_feet(tr: _Tracklet, feet: FloatArray, radius: float, cfg: TrackConfig) -> bool:
    """Whether a tracklet keeps to a player's feet (``feet`` (F, 2) px per frame, NaN where
    unknown): ``feet_share`` of its points within ``radius`` of them. A white shoe makes a
    compact, smoothly moving blob; the ball passes the feet in a few frames, a shoe stays."""
    d = np.hypot(*(np.asarray(tr.pts) - feet[tr.frames]).T)
    return bool(np.mean(np.nan_to_num(d, nan=np.inf) <= radius) >= cfg.feet_share)


def _gap_tracklets(
    chosen: list[_Tracklet],
    cands: list[FloatArray],
    camera: FloatArray,
    claimed: list[NDArray[np.bool_]],
    segment: NDArray,
    ref: float,
    cfg: TrackConfig,
    hole: int,
) -> list[_Tracklet]:
    """Tracklets of weak candidates in the frames that no chosen tracklet spans, kept only
    where they meet a chosen one (:func:`_meet`). Beside a player (the far one's body behind
    the ball as he hits it, a bounce at his feet) the ball's blob is weakened by the clutter
    around it, too weak to seed a tracklet among the whole video's blobs, and the chosen
    flight on the other side of a bounce or hit cannot grow into it. Seeded here from
    candidates scoring ``gap_seed_score``, accepted with a mean of ``gap_mean_score``, and
    grown only inside the hole, with ``min_detections`` points at least, a flight that leads
    into (or out of) a kept one is found again while the same weak blobs elsewhere stay
    ignored."""
    F = len(cands)
    spanned = np.zeros(F, bool)
    for tr in chosen:
        spanned[tr.start : tr.end + 1] = True
    # Holes inside a rally only: between two chosen tracklets of one shot, at most ``hole``
    # frames long (a ball unseen for longer has left play).
    inside = np.zeros(F, bool)
    ends = sorted((tr.start, tr.end) for tr in chosen)
    for (_, a), (b, _) in zip(ends[:-1], ends[1:], strict=True):
        if 1 < b - a <= hole + 1 and segment[a] == segment[b]:
            inside[a + 1 : b] = True
    inside &= ~spanned
    if not inside.any():
        return []
    # Each frame outside the holes its own shot, so that growth stops at a hole's edge.
    holes = np.where(inside, segment, -1 - np.arange(F))
    seed_cfg = replace(cfg, min_seed_score=cfg.gap_seed_score)
    judge_cfg = replace(cfg, min_mean_score=cfg.gap_mean_score, min_brief_score=0.0)
    taken = [c.copy() for c in claimed]
    tried = [np.zeros(len(c), bool) for c in cands]
    out: list[_Tracklet] = []
    for t, ia, ib, ic in _seeds(cands, holes, ref, seed_cfg):
        if not inside[t] or taken[t - 1][ia] or taken[t][ib] or taken[t + 1][ic]:
            continue
        # As in the first pass: a triplet inside a tracklet already followed seeds nothing.
        if tried[t - 1][ia] and tried[t][ib] and tried[t + 1][ic]:
            continue
        seed = (t, ia, ib, ic)
        tr, verdict = _follow(seed, cands, camera, taken, holes, ref, cfg, judge_cfg)
        for f, i in zip(tr.frames, tr.idx, strict=True):
            tried[f][i] = True
        # Four points line up by chance among many weak blobs, and their smoothness cannot
        # be measured (each needs four neighbours): a hole's tracklet needs more.
        if (
            verdict is None
            or len(tr.frames) < cfg.min_detections
            or not any(
                _meet(a, b, segment, ref, cfg) for k in chosen for a, b in ((k, tr), (tr, k))
            )
        ):
            continue
        for f, i in zip(tr.frames, tr.idx, strict=True):
            taken[f][i] = True
        out.append(tr)
    return out


def _follow(
    seed: tuple[int, int, int, int],
    cands: list[FloatArray],
    camera: FloatArray,
    claimed: list[NDArray[np.bool_]],
    segment: NDArray,
    ref: float,
    cfg: TrackConfig,
    judge_cfg: TrackConfig,
) -> tuple[_Tracklet, str | None]:
    """The tracklet grown both ways from a seed triplet `(t, ia, ib, ic)` (candidates of
    frames t-1, t, t+1) through unclaimed candidates, and `_judge`'s verdict on it under
    `judge_cfg`. A rejected one is judged again after `_trim`: perhaps it was rejected only
    for the junk it grew into at an end (past a hit, into an occlusion). Kept ones stay
    whole, so the gaps that their outliers leave are filled along their fit."""
    t, ia, ib, ic = seed
    tr = _Tracklet(
        [t - 1, t, t + 1],
        [ia, ib, ic],
        [cands[t - 1][ia, :2], cands[t][ib, :2], cands[t + 1][ic, :2]],
    )
    _grow(tr, cands, claimed, segment, ref, cfg, +1)
    _grow(tr, cands, claimed, segment, ref, cfg, -1)
    verdict = _judge(tr, cands, camera, ref, judge_cfg)
    if verdict is None:
        _trim(tr, t, ref, cfg)
        verdict = _judge(tr, cands, camera, ref, judge_cfg)
    return tr, verdict


def _judge(
    tr: _Tracklet, cands: list[FloatArray], camera: FloatArray, ref: float, cfg: TrackConfig
) -> str | None:
    """A grown tracklet's acceptance (TrackConfig): "long" (kept), "short" (kept if attached
    to a kept one) or None (rejected); sets its scores and weight."""
    if len(tr.frames) < cfg.min_attached:
        return None
    pts = np.array(tr.pts)
    in_scene = pts - camera[tr.frames]
    path = float(np.hypot(*np.diff(in_scene, axis=0).T).sum())
    scores = np.array([cands[f][i, 2] for f, i in zip(tr.frames, tr.idx, strict=True)])
    speed = path / (tr.end - tr.start)
    if (
        scores.mean() < cfg.min_mean_score
        or speed < cfg.min_speed_px * ref
        or _roughness(np.asarray(tr.frames, np.float64), pts, cfg.fit_window)
        > cfg.max_roughness_px * ref
    ):
        return None
    tr.weight = float(scores.sum()) - cfg.track_cost
    tr.scores = scores.tolist()
    if len(tr.frames) < cfg.min_detections or path < cfg.min_path_px * ref:
        return "short"
    if len(tr.frames) < cfg.sure_detections and scores.mean() < cfg.min_brief_score:
        # Few points of middling blobs: as likely crowd flicker that lines up by chance.
        return "short"
    return "long"


def _attached(
    short: list[_Tracklet],
    kept: list[_Tracklet],
    claimed: list[NDArray[np.bool_]],
    segment: NDArray,
    ref: float,
    cfg: TrackConfig,
) -> list[_Tracklet]:
    """The short tracklets that meet a kept one: within ``attach_gap`` frames of its end (or
    start), in the same shot, either path carried over the gap landing within the growth
    gate of the other's end point (the ball leaving a hit or a bounce, or arriving at one),
    none of their candidates taken by another. A blob of crowd flicker that happens to line
    up elsewhere in the frame meets nothing."""
    out: list[_Tracklet] = []
    for tr in short:
        if any(claimed[f][i] for f, i in zip(tr.frames, tr.idx, strict=True)):
            continue
        if any(_meet(a, b, segment, ref, cfg) for k in kept for a, b in ((k, tr), (tr, k))):
            for f, i in zip(tr.frames, tr.idx, strict=True):
                claimed[f][i] = True
            out.append(tr)
    return out


def _meet(a: _Tracklet, b: _Tracklet, segment: NDArray, ref: float, cfg: TrackConfig) -> bool:
    """Whether tracklet ``b`` starts where ``a`` ends (see :func:`_attached`)."""
    gap = b.start - a.end
    if not (1 <= gap <= cfg.attach_gap) or segment[a.end] != segment[b.start]:
        return False
    fa, pa = (
        np.asarray(a.frames[-cfg.fit_window :], np.float64),
        np.asarray(a.pts[-cfg.fit_window :]),
    )
    fb, pb = np.asarray(b.frames[: cfg.fit_window], np.float64), np.asarray(b.pts[: cfg.fit_window])
    for frames, pts, f, p in ((fa, pa, b.start, pb[0]), (fb, pb, a.end, pa[-1])):
        if len(pts) < 2:
            # One point (what the selection left of a tracklet) has no motion to carry over.
            continue
        speed = float(np.hypot(*np.diff(pts, axis=0).T).mean())
        pred = _quadratic_predict(frames, pts, np.array([float(f)]))[0]
        if math.hypot(*(p - pred)) <= cfg.gate_px * ref + cfg.gate_frac * speed:
            return True
    return False


def _seeds(
    cands: list[FloatArray], segment: NDArray, ref: float, cfg: TrackConfig
) -> list[tuple[int, int, int, int]]:
    """Triplets (t, a, b, c) of candidates in frames t-1, t, t+1 that move with a nearly
    constant velocity, best (highest summed score, then smallest acceleration) first."""
    vmax = cfg.max_speed * REFERENCE_WIDTH * ref
    rows: list[tuple[float, float, int, int, int, int]] = []
    for t in range(1, len(cands) - 1):
        if segment[t - 1] != segment[t + 1]:
            continue
        A, B, C = (c[c[:, 2] >= cfg.min_seed_score] for c in cands[t - 1 : t + 2])
        ia, ib, ic = (np.nonzero(c[:, 2] >= cfg.min_seed_score)[0] for c in cands[t - 1 : t + 2])
        if not (len(A) and len(B) and len(C)):
            continue
        v1 = B[None, :, :2] - A[:, None, :2]  # (a, b, 2)
        v2 = C[None, :, :2] - B[:, None, :2]  # (b, c, 2)
        s1, s2 = np.hypot(v1[..., 0], v1[..., 1]), np.hypot(v2[..., 0], v2[..., 1])
        acc = np.linalg.norm(v2[None, :, :, :] - v1[:, :, None, :], axis=-1)  # (a, b, c)
        speed = np.maximum(s1[:, :, None], s2[None, :, :])
        ok = (
            (s1[:, :, None] <= vmax)
            & (s2[None, :, :] <= vmax)
            & (acc <= cfg.seed_accel_px * ref + cfg.seed_accel_frac * speed)
            & (speed >= 0.5 * ref)
        )
        for a, b, c in zip(*np.nonzero(ok), strict=True):
            score = A[a, 2] + B[b, 2] + C[c, 2]
            rows.append((-score, float(acc[a, b, c]), t, int(ia[a]), int(ib[b]), int(ic[c])))
    rows.sort()
    return [(t, a, b, c) for _, _, t, a, b, c in rows]


def _triplets(
    trio: list[FloatArray], ref: float, cfg: TrackConfig, limit: int, min_mean: float = 0.0
) -> list[tuple[int, int, int]]:
    """The best ``limit`` seed triplets (a, b, c) (by summed score, which must average
    ``min_mean``) of three consecutive frames' candidates, by the test of :func:`_seeds`;
    for one frame at a time, the score test first so that few triplets are measured."""
    idx = [np.nonzero(c[:, 2] >= cfg.min_seed_score)[0] for c in trio]
    if not all(len(i) for i in idx):
        return []
    A, B, C = (c[i] for c, i in zip(trio, idx, strict=True))
    total = A[:, 2, None, None] + B[None, :, 2, None] + C[None, None, :, 2]
    a, b, c = np.nonzero(total >= 3.0 * min_mean)
    if not len(a):
        return []
    v1, v2 = B[b, :2] - A[a, :2], C[c, :2] - B[b, :2]
    speed = np.maximum(np.hypot(v1[:, 0], v1[:, 1]), np.hypot(v2[:, 0], v2[:, 1]))
    acc = np.hypot(*(v2 - v1).T)
    ok = (
        (speed <= cfg.max_speed * REFERENCE_WIDTH * ref)
        & (acc <= cfg.seed_accel_px * ref + cfg.seed_accel_frac * speed)
        & (speed >= 0.5 * ref)
    )
    a, b, c = a[ok], b[ok], c[ok]
    best = np.argsort(-total[a, b, c], kind="stable")[:limit]
    return [(int(idx[0][a[k]]), int(idx[1][b[k]]), int(idx[2][c[k]])) for k in best]


def _grow(
    tr: _Tracklet,
    cands: list[FloatArray],
    claimed: list[NDArray[np.bool_]],
    segment: NDArray,
    ref: float,
    cfg: TrackConfig,
    step: int,
) -> None:
    """Extend a tracklet forward (step +1) or backward (-1) along its local quadratic fit."""
    F = len(cands)
    f = tr.frames[-1] if step > 0 else tr.frames[0]
    seg = segment[f]
    misses = 0
    added = 0  # points this call took (only those may be given up again)
    while True:
        f += step
        if not (0 <= f < F) or segment[f] != seg:
            return
        if step > 0:
            fr, pts = tr.frames[-cfg.fit_window :], tr.pts[-cfg.fit_window :]
        else:
            fr, pts = tr.frames[: cfg.fit_window], tr.pts[: cfg.fit_window]
        fr_a, pts_a = np.asarray(fr, np.float64), np.asarray(pts)
        pred = _quadratic_predict(fr_a, pts_a, np.array([float(f)]))[0]
        end = -1 if step > 0 else 0
        near = -2 if step > 0 else 1
        speed = float(np.hypot(*(pts_a[end] - pts_a[near]))) / abs(fr_a[end] - fr_a[near])
        gate = (cfg.gate_px * ref + cfg.gate_frac * speed) * (1.0 + 0.5 * misses)
        c = cands[f]
        found = False
        if len(c):
            d = np.hypot(c[:, 0] - pred[0], c[:, 1] - pred[1])
            d[claimed[f]] = np.inf
            j = int(np.argmin(d))
            if d[j] > gate and misses == 0 and added and len(tr.frames) > cfg.fit_window:
                # Nothing where the fit leads: perhaps the point just taken was off the ball
                # (its blob merged with something beside it) and bent the fit. Without it,
                # the fit of the points before may still find the ball; the bad point goes.
                inner = slice(-cfg.fit_window - 1, -1) if step > 0 else slice(1, cfg.fit_window + 1)
                alt = _quadratic_predict(
                    np.asarray(tr.frames[inner], np.float64),
                    np.asarray(tr.pts[inner]),
                    np.array([float(f)]),
                )[0]
                d_alt = np.hypot(c[:, 0] - alt[0], c[:, 1] - alt[1])
                d_alt[claimed[f]] = np.inf
                j_alt = int(np.argmin(d_alt))
                if d_alt[j_alt] <= gate:
                    j, d = j_alt, d_alt
                    for seq in (tr.frames, tr.idx, tr.pts):
                        seq.pop(-1 if step > 0 else 0)
                    added -= 1
            if d[j] <= gate:
                found = True
                if step > 0:
                    tr.frames.append(f)
                    tr.idx.append(j)
                    tr.pts.append(c[j, :2])
                else:
                    tr.frames.insert(0, f)
                    tr.idx.insert(0, j)
                    tr.pts.insert(0, c[j, :2])
                misses = 0
                added += 1
        if not found:
            misses += 1
            if misses > cfg.max_gap:
                return


def _trim(tr: _Tracklet, seed: int, ref: float, cfg: TrackConfig) -> None:
    """Cut a grown tracklet at the first point, going out from its seed (frames ``seed - 1``
    to ``seed + 1``), that sits off the quadratic fit of the ``fit_window`` points before it by
    more than 1.5 outlier limits (extrapolated; half as much again per missed frame). Growth
    past a hit or into an occlusion takes the nearest blob in a widening gate, and that junk
    would fail the whole tracklet's smoothness test, losing the ball's part with it."""
    frames = np.asarray(tr.frames, np.float64)
    pts = np.asarray(tr.pts)
    k0 = tr.frames.index(seed - 1)
    lo, hi = k0, k0 + 3  # the kept points, [lo, hi)
    w = cfg.fit_window
    while hi < len(frames):
        before = slice(max(lo, hi - w), hi)
        if not _fits(frames[before], pts[before], frames[hi], pts[hi], ref, cfg):
            break
        hi += 1
    while lo > 0:
        after = slice(lo, min(hi, lo + w))
        if not _fits(frames[after], pts[after], frames[lo - 1], pts[lo - 1], ref, cfg):
            break
        lo -= 1
    for seq in (tr.frames, tr.idx, tr.pts):
        seq[:] = seq[lo:hi]


def _fits(
    frames: FloatArray, pts: FloatArray, f: float, p: FloatArray, ref: float, cfg: TrackConfig
) -> bool:
    """Whether ``p`` at frame ``f`` continues the points (N, 2) at ``frames`` (N,)."""
    pred = _quadratic_predict(frames, pts, np.array([f]))[0]
    near = np.argsort(np.abs(frames - f), kind="stable")[:2]
    speed = float(np.hypot(*(pts[near[0]] - pts[near[1]]))) / max(
        abs(frames[near[0]] - frames[near[1]]), 1.0
    )
    gap = float(np.abs(frames - f).min())
    limit = 1.5 * (cfg.outlier_px * ref + cfg.outlier_frac * speed) * (1.0 + 0.5 * (gap - 1))
    return math.hypot(*(p - pred)) <= limit


def _roughness(frames: FloatArray, pts: FloatArray, window: int) -> float:
    """Median distance of a tracklet's points (N, 2) from the quadratic fit of their
    neighbours (``window`` points around each, itself left out): a ball in flight follows a
    smooth path to a few tenths of a pixel, a hand or a flicker of noise does not."""
    n, half = len(frames), window // 2
    out = []
    for i in range(n):
        idx = np.r_[max(0, i - half) : i, i + 1 : min(n, i + half + 1)]
        if len(idx) >= 4:
            pred = _quadratic_predict(frames[idx], pts[idx], frames[i : i + 1])[0]
            out.append(math.hypot(*(pts[i] - pred)))
    return float(np.median(out)) if out else 0.0


def _select(tracklets: list[_Tracklet], F: int, cfg: TrackConfig) -> list[_Tracklet]:
    """At most one tracklet per frame, the assignment of largest total score (Viterbi over the
    tracklets alive at each frame). A frame in a tracklet earns its candidate's score (0 in
    a gap); starting a tracklet costs ``track_cost``, switching straight from one to another
    ``switch_cost``. So two tracklets that overlap (one grown a few frames past a bounce) are
    both kept, the weaker one trimmed. Returns the chosen pieces, in time order."""
    good = [t for t in tracklets if t.weight > 0]
    if not good:
        return []
    alive: list[list[int]] = [[] for _ in range(F)]
    for k, t in enumerate(good):
        for f in range(t.start, t.end + 1):
            alive[f].append(k)
    gain = [dict(zip(t.frames, t.scores, strict=True)) for t in good]
    prev: dict[int, float] = {-1: 0.0}
    back: list[dict[int, int]] = []
    for f in range(F):
        ranked = sorted(prev.items(), key=lambda kv: -kv[1])
        cur = {-1: ranked[0][1]}
        bp = {-1: ranked[0][0]}
        for k in alive[f]:
            options = [(prev.get(-1, -np.inf) - cfg.track_cost, -1)]
            if k in prev:
                options.append((prev[k], k))
            for j, value in ranked[:3]:
                if j not in (-1, k):
                    options.append((value - cfg.switch_cost, j))
                    break
            value, j = max(options)
            cur[k] = value + gain[k].get(f, 0.0)
            bp[k] = j
        back.append(bp)
        prev = cur
    state = max(prev.items(), key=lambda kv: kv[1])[0]
    owner = np.full(F, -1)
    for f in range(F - 1, -1, -1):
        owner[f] = state
        state = back[f][state]
    pieces: list[_Tracklet] = []
    f = 0
    while f < F:
        k = owner[f]
        g = f
        while g + 1 < F and owner[g + 1] == k:
            g += 1
        if k >= 0:
            t = good[k]
            keep = [n for n, fr in enumerate(t.frames) if f <= fr <= g]
            if keep:
                pieces.append(
                    _Tracklet(
                        [t.frames[n] for n in keep],
                        [t.idx[n] for n in keep],
                        [t.pts[n] for n in keep],
                        t.weight,
                        [t.scores[n] for n in keep],
                    )
                )
        f = g + 1
    return pieces


def _assemble(
    chosen: list[_Tracklet], F: int, segment: NDArray, ref: float, cfg: TrackConfig, bridge: int
) -> LinkResult:
    """The chosen tracklets' inliers as one track, their gaps filled, and gaps of up to
    ``bridge`` frames between two of them bridged where their fits meet."""
    outliers = 0
    fits: list[tuple[FloatArray, FloatArray]] = []
    for tr in chosen:
        frames = np.asarray(tr.frames, np.float64)
        pts = np.asarray(tr.pts)
        keep = _inliers(frames, pts, ref, cfg)
        # A lone point at either end after a run of misses is what growth took in its widest
        # gate (often a player's blob where the ball is hidden), too weak to fill the run from.
        kept = np.nonzero(keep)[0]
        if len(kept) >= cfg.fit_window:
            if frames[kept[-1]] - frames[kept[-2]] > cfg.lone_gap:
                keep[kept[-1]] = False
            if frames[kept[1]] - frames[kept[0]] > cfg.lone_gap:
                keep[kept[0]] = False
        outliers += int((~keep).sum())
        fits.append((frames[keep], pts[keep]))
    bridges, dropped = _bridges(fits, segment, ref, cfg, bridge)
    uv = np.full((F, 2), np.nan)
    source = np.zeros(F, np.int8)
    owner = np.full(F, -1)
    for k, (frames, pts) in enumerate(fits):
        if k in dropped:
            continue
        for f, p in zip(frames.astype(int), pts, strict=True):
            if owner[f] < 0:
                uv[f], source[f], owner[f] = p, 1, k
    filled = 0
    # Gaps inside a tracklet: the local fit of the points on both sides.
    for k, (frames, pts) in enumerate(fits):
        if k in dropped:
            continue
        fi = frames.astype(int)
        for a, b in zip(fi[:-1], fi[1:], strict=True):
            if 1 < b - a <= cfg.max_gap + 1:
                gap = np.arange(a + 1, b)
                free = gap[owner[gap] < 0]
                if len(free):
                    uv[free] = _local_fit(frames, pts, free, cfg.fit_window)
                    source[free], owner[free] = 2, k
                    filled += len(free)
    # Gaps between tracklets that meet (a bounce or a hit seen from both sides, the top of a
    # toss): along the fits.
    for gap, path in bridges:
        free = gap[source[gap] == 0]
        uv[gap], source[gap] = path, 2
        filled += len(free)
    visible = source > 0
    return LinkResult(uv, visible, source, len(chosen), outliers, filled)


def _bridges(
    fits: list[tuple[FloatArray, FloatArray]],
    segment: NDArray,
    ref: float,
    cfg: TrackConfig,
    bridge: int,
) -> tuple[list[tuple[NDArray, FloatArray]], set[int]]:
    """The gaps (frames, path (G, 2)) between chosen tracklets (their inlier ``fits``, in time
    order) up to ``bridge`` frames apart whose fits meet, and the tracklets dropped because
    they lie inside such a gap: while the ball hangs unseen at the top of a toss, the selection
    fills the hole with whatever else moves (a player's arm, a flicker of crowd), but a ball
    whose flight leads in and out of the hole cannot be elsewhere in between. Only tracklets
    that weigh less than both sides (in points) are dropped this way."""
    bridges: list[tuple[NDArray, FloatArray]] = []
    dropped: set[int] = set()
    k = 0
    while k < len(fits) - 1:
        fa, pa = fits[k]
        step = 1
        for m in range(k + 1, len(fits) if len(fa) else k + 1):
            a = int(fa[-1])
            fb, pb = fits[m]
            if not len(fb):
                continue
            b = int(fb[0])
            if b - a > bridge + 1:
                break
            inner = range(k + 1, m)
            if b <= a or segment[a] != segment[b]:
                continue
            if any(
                len(fits[j][0]) >= min(len(fa), len(fb))
                or int(fits[j][0][0]) <= a
                or int(fits[j][0][-1]) >= b
                for j in inner
            ):
                break
            path = _bridge(fa, pa, fb, pb, ref, cfg)
            if path is None:
                continue
            if b - a > 1:
                bridges.append((np.arange(a + 1, b), path))
            dropped.update(inner)
            step = m - k
            break
        k += step
    return bridges, dropped


def _bridge(
    fa: FloatArray, pa: FloatArray, fb: FloatArray, pb: FloatArray, ref: float, cfg: TrackConfig
) -> FloatArray | None:
    """The path (G, 2) over the G frames between tracklet ``a`` (frames ``fa``, points ``pa``)
    and a later ``b``, or None when they do not continue each other. They do when one
    quadratic fits the points next to the hole on each side (``fit_window`` of them, or as few
    as four where more would reach back past a bounce) to within ``outlier_px``: one flight
    with a hole in it, such as the top of a toss or a lob, where the ball hangs too still to be
    seen moving and each side's own fit is too short to carry over the hole; the path is then that
    fit. Or, with a bounce or a hit in between, when the two fits come within the growth gate of
    each other somewhere in the gap (for adjacent tracklets: when either fit carried one frame
    lands within the gate of the other's end); the path is then a's fit up to the frame where
    the two come closest (the bounce or the hit) and b's after it."""
    a, b = int(fa[-1]), int(fb[0])
    w = cfg.fit_window
    speed = float(np.hypot(*(pa[-1] - pb[0]))) / (b - a)
    gate = cfg.gate_px * ref + cfg.gate_frac * speed
    gap = np.arange(a + 1, b).astype(float)
    # Shorter ends are tried too: a side's fit window may reach back past a bounce.
    for na, nb in sorted(
        ((x, y) for x in range(4, min(w, len(fa)) + 1) for y in range(4, min(w, len(fb)) + 1)),
        key=lambda ab: -sum(ab),
    ):
        both_f, both_p = np.r_[fa[-na:], fb[:nb]], np.vstack([pa[-na:], pb[:nb]])
        resid = np.hypot(*(_quadratic_predict(both_f, both_p, both_f) - both_p).T)
        if resid.max() <= cfg.outlier_px * ref:
            return _quadratic_predict(both_f, both_p, gap)
    if not len(gap):
        to_b = _quadratic_predict(fa[-w:], pa[-w:], fb[:1])[0]
        to_a = _quadratic_predict(fb[:w], pb[:w], fa[-1:])[0]
        ok = min(math.hypot(*(to_b - pb[0])), math.hypot(*(to_a - pa[-1]))) <= gate
        return np.zeros((0, 2)) if ok else None
    from_a = _quadratic_predict(fa[-w:], pa[-w:], gap)
    from_b = _quadratic_predict(fb[:w], pb[:w], gap)
    apart = np.hypot(*(from_a - from_b).T)
    if apart.min() > gate:
        return None
    # The bounce or hit is where the two paths meet: a's before it, b's after.
    turn = int(np.argmin(apart))
    return np.where((np.arange(len(gap)) <= turn)[:, None], from_a, from_b)


def _local_fit(frames: FloatArray, pts: FloatArray, at: NDArray, window: int) -> FloatArray:
    """Quadratic fits of the ``window`` points nearest in time to each frame of ``at``."""
    out = np.empty((len(at), 2))
    for n, f in enumerate(at):
        near = np.argsort(np.abs(frames - f), kind="stable")[:window]
        out[n] = _quadratic_predict(frames[near], pts[near], np.array([float(f)]))[0]
    return out


def _misfit(
    frames: FloatArray,
    pts: FloatArray,
    kept: NDArray,
    i: int,
    ref: float,
    cfg: TrackConfig,
    loose_ends: bool = True,
) -> float:
    """How far point ``i`` lies from the quadratic fit of its ``fit_window - 1`` nearest
    ``kept`` neighbours (indices, ``i`` not among them), in outlier limits: over 1 is off.
    With ``loose_ends`` the limit is doubled where the fit is extrapolated (all neighbours on
    one side), as such fits are looser than interpolated ones."""
    idx = np.sort(kept[np.argsort(np.abs(kept - i), kind="stable")[: cfg.fit_window - 1]])
    pred = _quadratic_predict(frames[idx], pts[idx], frames[i : i + 1])[0]
    near = idx[np.argsort(np.abs(idx - i), kind="stable")[:2]]
    speed = float(np.hypot(*(pts[near[0]] - pts[near[1]]))) / max(
        abs(frames[near[0]] - frames[near[1]]), 1.0
    )
    limit = cfg.outlier_px * ref + cfg.outlier_frac * speed
    if loose_ends and (idx[0] > i or idx[-1] < i):
        limit *= 2.0
    return float(np.hypot(*(pts[i] - pred))) / limit


def _inliers(frames: FloatArray, pts: FloatArray, ref: float, cfg: TrackConfig) -> NDArray:
    """Points within ``outlier_px + outlier_frac x speed`` of the quadratic fit of their
    ``fit_window - 1`` nearest neighbours in the tracklet (the point itself left out; one-sided
    at the ends, so a bad last point before a bounce is caught too). A bad point bends the
    fits of the points beside it, so each point this drops is judged again by the fit of its
    nearest kept neighbours alone, and kept when that fits it within the plain limit, not
    doubled at the ends (junk that growth took past the ball's end stays out): the last point
    before a bounce, beside a first one after it that growth took."""
    n = len(frames)
    keep = np.ones(n, bool)
    if n < cfg.fit_window:
        return keep
    order = np.arange(n)
    keep = np.array([_misfit(frames, pts, np.delete(order, i), i, ref, cfg) <= 1.0 for i in order])
    kept = order[keep]
    if len(kept) >= cfg.fit_window - 1:
        for i in order[~keep]:
            keep[i] = _misfit(frames, pts, kept, int(i), ref, cfg, loose_ends=False) <= 1.0
    return keep


# --- the pipeline stage -----------------------------------------------------------------------


@dataclass
class _Online:
    """An online track of :class:`BallTracker`: positions in the shot's distinct frames, its
    points (full-res px), the ball's size (thickness of its seed candidates, full-res px) and
    contrast (grey levels, the median over its seed's candidates), the scores of the
    detector candidates it took, missed frames and re-detections in a row, and those
    re-detections themselves (result
    index, candidate row), held until a candidate of the detector's own ends the run."""

    pos: list[int]
    pts: list[FloatArray]
    thick: float
    contrast: float = 0.0
    scores: list[float] = field(default_factory=list)
    misses: int = 0
    run: int = 0
    pending: list[tuple[int, FloatArray]] = field(default_factory=list)


class BallTracker:
    """The pipeline's ball stage (docs/api-contract.md, "Pipeline frame stages").

    ``update`` runs the detector on each frame and writes a provisional ``ball_u``, ``ball_v``,
    ``ball_visible`` (the candidate nearest the short-term prediction, or the best one). With
    a detector that can :meth:`~ClassicDetector.redetect` (the classic one), it also follows
    short online tracks (RedetectConfig) back through the detector's recent frames and on
    into each new one, and where such a track finds no candidate in its gate it asks for a
    re-detection there: the ball passing in front of a moving player, merged into the
    player's blob of change, comes back as an extra, weaker candidate of that frame for the
    trajectory stage to take or leave;
    ``finish`` links the candidates of the whole video (:func:`link_tracks`) and rewrites those
    columns, with the ball only on matchplay frames when the tracks say which those are, and
    away from the near player's shoes when they hold his foot point (``player_u``,
    ``player_v``: the pipeline's player stage).
    ``stats``: ``frames``, ``duplicate_frames``, ``cuts``, ``ball_detected`` (frames with a
    linked detection), ``ball_filled`` (gap frames filled), ``ball_outliers`` (dropped) and
    ``ball_lost`` (matchplay frames without a ball), ``redetected`` (candidates added by the
    re-detection).
    """

    name = "ball"

    def __init__(self, config: BallConfig | None = None, detector: Detector | None = None):
        self.config = config or BallConfig()
        self.detector: Detector = detector or ClassicDetector(self.config.detector)
        self.stats: dict[str, int] = {}
        self._reset()

    def _reset(self) -> None:
        self._frames: list[int] = []
        self._times: list[float] = []
        self._results: list[FrameCandidates] = []
        self._own: list[FloatArray] = []
        self._width = 0
        self._recent: deque[FloatArray] = deque(maxlen=2)
        # Result indices of this shot's distinct frames (the online tracks' time axis), and
        # the online tracks being followed.
        self._shot: list[int] = []
        self._online: list[_Online] = []
        # Result indices of the shot's first distinct frames, which the detector compares
        # with the frames after them once it has enough (``take_warmup``).
        self._warm: list[int] = []
        self._seed_cfg = replace(self.config.track, min_seed_score=self.config.redetect.seed_score)
        self.stats = dict.fromkeys(
            (
                "frames",
                "duplicate_frames",
                "cuts",
                "ball_detected",
                "ball_filled",
                "ball_outliers",
                "ball_lost",
                "redetected",
                "warmup_detected",
            ),
            0,
        )

    def update(self, frame_index: int, t: float, bgr: NDArray[np.uint8], row: dict) -> None:
        res = self.detector.detect(bgr)
        self._frames.append(int(frame_index))
        self._times.append(float(t))
        self._results.append(res)
        # The detector's own candidates, which the online tracks follow (not each other's
        # re-detections, added to the results).
        self._own.append(res.cands)
        self._take_warmup(res)
        self._width = bgr.shape[1]
        self.stats["frames"] += 1
        self.stats["duplicate_frames"] += res.status == "duplicate"
        self.stats["cuts"] += res.status == "cut"
        uv = self._provisional(res)
        if uv is None:
            row["ball_u"] = row["ball_v"] = float("nan")
            row["ball_visible"] = False
        else:
            row["ball_u"], row["ball_v"], row["ball_visible"] = float(uv[0]), float(uv[1]), True
        if self.config.redetect.enabled and hasattr(self.detector, "redetect"):
            self._follow_online(len(self._results) - 1)

    def _take_warmup(self, res: FrameCandidates) -> None:
        """Give the shot's first frames the candidates that the detector found for them once
        frames after them came (a detector without ``take_warmup`` leaves them empty)."""
        k = len(self._results) - 1
        if res.status == "cut":
            self._warm = [k]
        elif res.status == "warmup":
            self._warm.append(k)
        elif res.status == "ok" and hasattr(self.detector, "take_warmup"):
            late = self.detector.take_warmup()
            if late is not None and len(late) == len(self._warm):
                for kk, cands in zip(self._warm, late, strict=True):
                    old = self._results[kk]
                    self._results[kk] = FrameCandidates(cands, old.status, old.camera)
                    self._own[kk] = self._results[kk].cands
                self.stats["warmup_detected"] += sum(len(c) > 0 for c in late)
            self._warm = []

    def _follow_online(self, k: int) -> None:
        """Carry the online tracks into result ``k`` (the latest) and start new ones from its
        seed triplets, followed back through the buffered frames; re-detections where a
        track's gate holds no candidate are added to those frames' results."""
        res = self._results[k]
        if res.status == "duplicate":
            return
        if res.status == "cut":
            self._shot.clear()
            self._online.clear()
        self._shot.append(k)
        n = len(self._shot) - 1
        if res.status != "ok":
            return
        rcfg = self.config.redetect
        # Where the tracks were in the last two frames, ended ones included: a triplet that
        # starts with both of those points has been searched back already.
        before = [(tr.pts[-2], tr.pts[-1]) for tr in self._online if tr.pos[-2:] == [n - 2, n - 1]]
        self._online = [tr for tr in self._online if self._extend(tr, n, +1)]
        if n < 2:
            return
        trio = [self._own[self._shot[m]] for m in (n - 2, n - 1, n)]
        ref = self._width / REFERENCE_WIDTH
        seed_cfg = self._seed_cfg
        ends = [tr.pts[-1] for tr in self._online if tr.pos[-1] == n]
        slow = self.config.track.min_speed_px * ref
        started = 0
        for ia, ib, ic in _triplets(trio, ref, seed_cfg, 4 * rcfg.max_new, rcfg.min_track_score):
            if started >= rcfg.max_new:
                break
            rows = np.array([trio[m][i] for m, i in enumerate((ia, ib, ic))])
            end = rows[2, :2]
            # One track per ball: a triplet that an online track already runs through (or
            # one that a track started from this frame took) starts nothing; nor does one
            # that crawls (a player's limb, which the trajectory stage rejects anyway).
            if (
                any(math.hypot(*(end - e)) <= 1.0 for e in ends)
                or any(
                    math.hypot(*(rows[0, :2] - a)) + math.hypot(*(rows[1, :2] - b)) <= 1.0
                    for a, b in before
                )
                or np.hypot(*np.diff(rows[:, :2], axis=0).T).min() < slow
            ):
                continue
            tr = _Online(
                [n - 2, n - 1, n], [r[:2].copy() for r in rows], float(np.median(rows[:, 8]))
            )
            tr.contrast = float(np.median(rows[:, 4]))
            tr.scores = rows[:, 2].tolist()
            for m in range(n - 3, max(n - 1 - self.config.detector.redetect_frames, -1), -1):
                if not self._extend(tr, m, -1):
                    break
            self._online.append(tr)
            ends.append(end)
            started += 1
        if len(self._online) > rcfg.max_tracks:
            # The most ball-like tracks are followed on; a new one has already searched back.
            self._online.sort(key=lambda t: -float(np.mean(t.scores)))
            del self._online[rcfg.max_tracks :]

    def _add_candidate(self, k: int, row: FloatArray) -> None:
        res = self._results[k]
        c = res.cands
        if len(c) and np.hypot(c[:, 0] - row[0], c[:, 1] - row[1]).min() <= 1.0:
            return  # the detector's own candidate, or one re-detected before
        cands = np.vstack([c, row[None]])
        order = np.argsort(-cands[:, 2], kind="stable")
        self._results[k] = FrameCandidates(cands[order], res.status, res.camera)
        self.stats["redetected"] += 1

    def _extend(self, tr: _Online, m: int, step: int) -> bool:
        """Add shot frame ``m`` (just after the track for ``step`` +1, just before it for -1)
        to an online track: the candidate nearest its prediction within the growth gate, else
        a re-detection there. False when the track should stop."""
        tcfg, rcfg = self.config.track, self.config.redetect
        ref = self._width / REFERENCE_WIDTH
        w = tcfg.fit_window
        pos, pts = (tr.pos[-w:], tr.pts[-w:]) if step > 0 else (tr.pos[:w], tr.pts[:w])
        fr, p = np.asarray(pos, np.float64), np.asarray(pts)
        # A parabola through three or four noisy points swings wide a frame out of them.
        degree = 2 if len(fr) >= 5 else 1
        pred = _quadratic_predict(fr, p, np.array([float(m)]), degree)[0]
        end, near = (-1, -2) if step > 0 else (0, 1)
        speed = float(np.hypot(*(p[end] - p[near]))) / abs(fr[end] - fr[near])
        gate = (tcfg.gate_px * ref + tcfg.gate_frac * speed) * (1.0 + 0.5 * tr.misses)
        k = self._shot[m]
        res = self._results[k]
        c = self._own[k]
        found: FloatArray | None = None
        if len(c):
            d = np.hypot(c[:, 0] - pred[0], c[:, 1] - pred[1])
            j = int(np.argmin(d))
            if d[j] <= gate:
                found, tr.run = c[j, :2].copy(), 0
                tr.scores.append(float(c[j, 2]))
        # A track just seeded looks back (the ball coming out of clutter) but follows on with
        # re-detections only once it is ``min_points`` long: most fresh triplets are chance.
        if found is None and res.status == "ok" and (step < 0 or len(tr.pos) >= rcfg.min_points):
            back = len(self._results) - 1 - k
            # The ball keeps its contrast along a flight; a much fainter peak is something else.
            floor = max(rcfg.min_contrast, rcfg.contrast_frac * tr.contrast)
            row = self.detector.redetect(  # type: ignore[attr-defined]
                back, pred, gate, tr.thick, rcfg.min_ratio, floor
            )
            if row is not None:
                row[2] *= rcfg.score
                tr.pending.append((k, row))
                found, tr.run = row[:2].copy(), tr.run + 1
        if found is None:
            tr.misses += 1
            # A seed that finds nothing next to it is chance far more often than a ball.
            return tr.misses <= rcfg.max_misses and len(tr.pos) > 3
        if tr.run == 0 and tr.pending:
            # The ball found again past the re-detections: they were a hole in its track,
            # not a path wandering off along whatever hides it.
            for kk, row in tr.pending:
                self._add_candidate(kk, row)
            tr.pending.clear()
        tr.misses = 0
        if step > 0:
            tr.pos.append(m)
            tr.pts.append(found)
        else:
            tr.pos.insert(0, m)
            tr.pts.insert(0, found)
        return tr.run <= rcfg.max_run

    def _provisional(self, res: FrameCandidates) -> FloatArray | None:
        if res.status == "duplicate":
            return self._recent[-1] if self._recent else None
        if res.status == "cut":
            self._recent.clear()
        c = res.cands
        if not len(c):
            self._recent.clear()
            return None
        if len(self._recent) == 2:
            pred = 2 * self._recent[-1] - self._recent[-2]
        elif self._recent:
            pred = self._recent[-1]
        else:
            pred = None
        best = c[0, :2]
        if pred is not None:
            d = np.hypot(c[:, 0] - pred[0], c[:, 1] - pred[1])
            j = int(np.argmin(d))
            if d[j] <= self.config.track.gate_px * 4 * self._width / REFERENCE_WIDTH:
                best = c[j, :2]
        self._recent.append(best.copy())
        return best

    def finish(self, tracks: pd.DataFrame) -> pd.DataFrame:
        out = tracks.copy()
        n = len(self._frames)
        frame_col = out["frame"].to_numpy(dtype=np.int64)
        feet = None
        if {"player_u", "player_v"} <= set(out.columns):
            feet = out[["player_u", "player_v"]].to_numpy(dtype=np.float64)
        uv_all, vis_all, src_all = self.track_arrays(
            out["matchplay"].to_numpy(dtype=bool) if "matchplay" in out else None, frame_col, feet
        )
        if n:
            out["ball_u"], out["ball_v"] = uv_all[:, 0], uv_all[:, 1]
            out["ball_visible"] = vis_all
        self.stats["ball_detected"] = int((src_all == 1).sum())
        if "matchplay" in out:
            self.stats["ball_lost"] = int((out["matchplay"].to_numpy(bool) & ~vis_all).sum())
        else:
            self.stats["ball_lost"] = int((~vis_all).sum())
        return out

    def track(
        self,
        frames: Iterable[tuple[int, float, NDArray[np.uint8]]],
        progress: Callable[[int], None] | None = None,
    ) -> pd.DataFrame:
        """Every frame of ``frames`` ((index, t, bgr) in order, as `media.iter_frames` yields
        them) through :meth:`update`, then :meth:`finish`: the tracks (frame, t, ball_u,
        ball_v, ball_visible). ``progress(index)`` after each frame."""
        rows = []
        for index, t, bgr in frames:
            row = {"frame": index, "t": t}
            self.update(index, t, bgr, row)
            rows.append(row)
            if progress is not None:
                progress(index)
        if not rows:
            raise ValueError("frames holds no frame to track")
        return self.finish(pd.DataFrame(rows))

    def track_arrays(
        self,
        matchplay: NDArray[np.bool_] | None = None,
        frames: NDArray[np.int64] | None = None,
        feet: FloatArray | None = None,
    ) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.int8]]:
        """The linked track over the frames seen (or ``frames``, by index): ``uv`` (N, 2),
        ``visible`` (N,), ``source`` (N,) (0 none, 1 detected, 2 filled or repeated).
        ``matchplay`` (N,) restricts the ball to those frames and breaks tracklets at the
        others."""
        seen = np.asarray(self._frames, dtype=np.int64)
        frames = seen if frames is None else np.asarray(frames, dtype=np.int64)
        N = len(frames)
        mp = np.ones(N, bool) if matchplay is None else _flags(matchplay, N, "matchplay")
        pos = {f: k for k, f in enumerate(seen.tolist())}
        if any(f not in pos for f in frames.tolist()):
            raise ValueError("tracks has frames that the ball stage did not see")
        # Distinct matchplay frames are linked; repeats copy the frame they repeat.
        distinct: list[int] = []
        cands: list[FloatArray] = []
        breaks: list[bool] = []
        repeat_of = np.full(N, -1)
        brk = True
        for r, f in enumerate(frames.tolist()):
            res = self._results[pos[f]]
            if not mp[r]:
                brk = True
                continue
            if res.status == "duplicate" and distinct:
                repeat_of[r] = len(distinct) - 1
                continue
            distinct.append(r)
            cands.append(res.cands)
            breaks.append(brk or res.status == "cut")
            brk = False
        camera = np.array([self._results[pos[frames[r]]].camera for r in distinct]).reshape(-1, 2)
        # Distinct frames per second: a clip whose every 6th frame repeats at 60 fps has 50.
        steps = np.diff(np.array([self._times[pos[frames[r]]] for r in distinct]))
        steps = steps[steps > 0]
        if len(steps):  # the mean step, leaving out the jumps over cutaways
            rate = 1.0 / float(np.mean(steps[steps <= 3.0 * np.median(steps)]))
        else:
            rate = 25.0
        if feet is not None:
            feet = np.asarray(feet, dtype=np.float64).reshape(N, 2)[distinct]
        link = link_tracks(
            cands,
            np.asarray(breaks, bool),
            max(self._width, 16),
            self.config.track,
            camera,
            feet,
            rate,
        )
        uv = np.full((N, 2), np.nan)
        src = np.zeros(N, np.int8)
        rows = np.asarray(distinct, dtype=int)
        if len(rows):
            uv[rows], src[rows] = link.uv, link.source
        rep = np.nonzero(repeat_of >= 0)[0]
        if len(rep):
            uv[rep] = link.uv[repeat_of[rep]]
            src[rep] = np.where(link.visible[repeat_of[rep]], 2, 0)
        self.stats["ball_filled"] = link.filled
        self.stats["ball_outliers"] = link.outliers
        return uv, src > 0, src


def make_ball_tracker(model: str | None = None, config: BallConfig | None = None) -> BallTracker:
    """The ball stage: the classic detector, or the TrackNet at ``model`` (ours, .safetensors,
    or the public PyTorch TrackNet's state dict) feeding the same trajectory stage."""
    if model is None:
        return BallTracker(config)
    from courtnav.extract.tracknet import NetworkDetector, load_ball_model

    return BallTracker(config, NetworkDetector(load_ball_model(model)))
