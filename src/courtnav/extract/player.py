"""Extraction step 5: the near-side player's ground point in every broadcast frame.

The paper runs an object detector every 10 frames and, in between, background subtraction
with contour detection and an extended Kalman filter. This module does that, with one twist
that makes background subtraction work under a panning camera:

1. **Court-plane view** (:class:`CourtPlaneGrid`). Each frame is resampled onto a grid of
   cells on the court plane covering the near half and the run-off behind it
   (:func:`~courtnav.geometry.half_region` with ``margin``), through the frame's ``H`` and its
   lens term ``k1`` (``cv2.remap``). A broadcast camera pans, tilts and zooms about a fixed
   centre, so every *static* point of the scene, on the ground or not, keeps its cell from
   frame to frame: the camera's motion is compensated exactly, with no image registration.
   Only moving things (players, ball) and graphics fixed to the screen change in this view;
   the latter are found (:class:`OverlayMask`, and tracks that stay put on the screen while
   the court moves) and masked out.
2. **Background subtraction**: OpenCV's MOG2 on the court-plane view. It learns everywhere but
   under the tracked player (a player waiting for the serve would be absorbed in seconds).
   Connected components of the foreground are the candidates (:func:`motion_blobs`); ghosts
   (where a learnt player left), thin streaks and shadows (MOG2's and a chromaticity test)
   are left out; when most of the view turns to "shadow" at once (the first frames after a
   cutaway, a cloud) the model no longer fits and those flags are dropped, and a part of the
   view larger than any player is never a candidate. A player standing still in the model's
   first view is learnt in until he moves (an optional search finds where he stood, off by
   default: see ``PlayerConfig``). In this view a body smears away from the camera along its
   image column, and the silhouette's point nearest the camera, below the body's median
   image column, is where the player meets the ground. Two things join a silhouette that
   are not the player, seen on the real ATP clips: the ghost of where he was learnt in (his
   shadow or a court line links it to him; tested as a whole the component is no ghost, and
   held under the track it never fades), and a court line under his shadow (not shadow-like:
   the line's white takes the light's colour). Each solid part is tested for a ghost on its
   own, and the near edge is that of the body's run of rows, not of a piece beyond a gap
   (``edge_gap_m``): real-clip medians 1.46 / 1.56 / 1.30 m -> 0.67 / 0.37 / 0.36 m on
   Paris, Miami and Vienna b, 0.76 -> 0.35 m over all seven.
3. **Foot-point rule**: that near edge is the nearest ground contact, not the foot point. The
   truth foot point of a wheelchair is the midpoint of the big wheels' contacts; the near
   wheel of a chair seen side-on and the casters of one facing the camera touch the ground up
   to 0.53 m nearer. :class:`Footprint` holds the contacts in the player's own frame, and the
   heading (the direction of travel while the chair moves, facing the net a second after it
   stops) says how far behind the near edge the foot point lies. Measured on the dev renders
   with the true heading, this rule's median error is 0.12-0.18 m; with the heading from
   the filter's velocity 0.12-0.25 m. A standing player's footprint is a 0.1 m disc.
4. **Detector** every ``detect_every`` frames (every frame while nothing is tracked, if it is
   cheap): ``"motion"`` (the plausible silhouettes anywhere in the near half), ``"hog"``
   (OpenCV's default people detector around the prediction, over the near half while
   searching) or ``"yolo"`` (ultralytics with the user's weights file; an optional extra). A
   detection starts a track, or replaces one that has gone without a measurement; a
   silhouette only if its image box is half a standing player's height or more. A still
   player in the first view (or the one after a reset) is learnt into the background and is
   invisible until he moves; meanwhile the score graphic (sliding under a small pan before
   the overlay test has seen a pan) and his racket arm were taken as the player. Measured on
   the 1-minute director-framed renders (bench/bench_player.py): indoor_grey p90 4.77 ->
   0.50 m; the first seconds of each render stay untracked.
5. **EKF** (:class:`FootEKF`): state court position and velocity of the foot point under a
   constant-velocity model with white acceleration noise; the measurement is the foot point in
   the undistorted image, ``h(x) = pi(H (x, y, 1))``, linearised with the Jacobian of the
   projection. Candidates are gated by their Mahalanobis distance in pixels.
6. **Whole video** (``finish``): a Rauch-Tung-Striebel smoother over each track; short gaps
   between tracks are bridged when the player could have covered them.

Default detector ``"motion"``, chosen by measurement (bench/bench_player.py): on rendered
matches (seated players) HOG finds the near player within 0.75 m in 9 % of frames searching
the near half (96 ms a run) and 15 % searching around him (14 ms); on the real ATP clips
(standing players) its best box is right in 37-51 % of frames, but as the tracker's detector
it locks onto line judges and ball kids (median 4.4 m there, against 0.7 m for motion).

Pixels written into the track rows are of the frame as decoded (``k1`` applied), court
positions in metres (DESIGN.md's court frame).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Protocol

import cv2
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from courtnav.errors import UserError
from courtnav.geometry import (
    apply_homography,
    distort,
    half_court_mask,
    half_region,
    in_half,
    invert_homography,
    undistort,
)

__all__ = [
    "DETECTORS",
    "FOOTPRINTS",
    "STANDING",
    "WHEELCHAIR",
    "CourtPlaneGrid",
    "Detection",
    "FootEKF",
    "Footprint",
    "FrameView",
    "HogDetector",
    "MotionDetector",
    "OverlayMask",
    "PlayerConfig",
    "PlayerDetector",
    "PlayerTracker",
    "YoloDetector",
    "draw_player",
    "evaluate_player",
    "iter_truth_frames",
    "make_detector",
    "motion_blobs",
    "rts_smooth",
    "track_frames",
]

FloatArray = NDArray[np.float64]
DetectorName = Literal["motion", "hog", "yolo"]
DETECTORS: tuple[str, ...] = ("motion", "hog", "yolo")

# Pixel sizes in the config are for a frame this tall, scaled with the frame's height.
_REFERENCE_HEIGHT = 720.0
_NAN2 = (math.nan, math.nan)
_CLOSE_KERNEL = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 7))


# --- the player's footprint ------------------------------------------------------------------


@dataclass(frozen=True)
class Footprint:
    """Where a player touches the ground, relative to the foot point.

    ``contacts`` are ``(forward, right)`` metres in the player's frame (heading = forward);
    ``radius`` (m) the size of each contact patch. ``moving_speed`` (m/s) is the speed above
    which the direction of travel is taken as the heading (a wheelchair drives along its
    heading); below it the last heading is kept for ``rest_after_s`` seconds, then the chair is
    taken to face ``rest_heading`` (rad, from +x) again, as before any motion: a near player
    at rest faces the net, ``pi / 2``.
    """

    contacts: tuple[tuple[float, float], ...]
    radius: float
    moving_speed: float = 0.5
    rest_after_s: float = 1.0
    rest_heading: float = math.pi / 2

    def __post_init__(self) -> None:
        pts = np.asarray(self.contacts, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0 or not np.isfinite(pts).all():
            raise ValueError(
                f"contacts must be a non-empty list of finite (forward, right) "
                f"pairs, got {self.contacts!r}"
            )
        if not (math.isfinite(self.radius) and self.radius >= 0):
            raise ValueError(f"radius must be finite and >= 0, got {self.radius}")
        if math.isnan(self.moving_speed) or self.moving_speed <= 0:
            raise ValueError(f"moving_speed must be > 0 (inf: never), got {self.moving_speed}")
        if math.isnan(self.rest_after_s) or self.rest_after_s < 0:
            raise ValueError(f"rest_after_s must be >= 0, got {self.rest_after_s}")
        if not math.isfinite(self.rest_heading):
            raise ValueError(f"rest_heading must be finite, got {self.rest_heading}")

    def edge_offset(self, heading: float | FloatArray) -> FloatArray:
        """How far (m, >= ``radius``) the foot point lies beyond the footprint's near edge.

        "Near" is towards the broadcast camera, which looks along +y from behind the near
        baseline: the near edge is the contact with the smallest court ``y``. ``heading`` is a
        scalar or (N,) array (rad); returns (N,) or a 0-d array.
        """
        th = np.asarray(heading, dtype=np.float64)
        if not np.isfinite(th).all():
            raise ValueError("heading must be finite")
        pts = np.asarray(self.contacts, dtype=np.float64)
        # Court y of contact (a forward, b right): a sin(th) - b cos(th).
        y = pts[:, 0] * np.sin(th)[..., None] - pts[:, 1] * np.cos(th)[..., None]
        return self.radius - y.min(axis=-1)


# A tennis wheelchair: big cambered wheels about 0.70 m apart at the ground around the foot
# point, front casters about 0.5 m ahead; thin tyres.
WHEELCHAIR = Footprint(contacts=((0.0, 0.35), (0.0, -0.35), (0.5, 0.17), (0.5, -0.17)), radius=0.02)
# A standing player: two shoes around the point between them, whatever the heading.
STANDING = Footprint(contacts=((0.0, 0.0),), radius=0.10, moving_speed=math.inf)
FOOTPRINTS: dict[str, Footprint] = {"wheelchair": WHEELCHAIR, "standing": STANDING}


# --- configuration ---------------------------------------------------------------------------


@dataclass(frozen=True)
class PlayerConfig:
    """Settings of the player stage. Pixel sizes are for a 720 px tall frame, scaled with it.

    Court-plane view: ``margin`` (m) of run-off around the near half (clipped to ``RUNOFF``),
    ``cell`` the (x, y) cell size in metres, ``node_step`` cells between the grid nodes that
    are mapped exactly (the rest interpolated).

    Background: MOG2's ``history``, ``var_threshold``, ``background_ratio`` and
    ``shadow_threshold``; it learns every ``learn_every`` frames, never where the tracked
    player is once the track is confirmed (it has moved ``confirm_m`` on the court and
    ``confirm_px`` on the screen, or started on a mature model), for at most ``max_hold_s``
    after it last moved. ``reset_fraction`` of the view in the foreground or shadow at once
    means the model no longer fits (a wrong ``H``, a lighting jump, the first frames after a
    cutaway): it restarts. A component of foreground and shadow over ``max_blob_m2`` is far
    larger than any player and his shadow: a part of the view the model fails on, never a
    candidate and never held out of learning. Extra shadow test:
    ``shadow_ratio`` (low, high) brightness and ``shadow_chroma`` / ``shadow_chroma_rel``
    colour tolerance (see ``_shadow_like``).

    Silhouettes: ``min_area_m2`` / ``max_area_m2`` of the solid part in the court plane,
    ``min_length_m`` along the court, ``min_width_m`` across it (the median row),
    ``core_half_width_m`` either side of the body's image
    column where the near edge is looked for, ``min_edge_cells`` cells a row needs to count,
    ``edge_gap_m`` the widest gap (m, along the court) within the body's rows there: a solid
    piece beyond a wider gap is a court line under the player's shadow, not his feet (see
    ``_body_edge``), ``ghost_ratio`` (see ``_is_ghost``; tested on the whole silhouette and on
    each separate solid part of it). A silhouette starts a track only if its image box is
    ``min_start_height`` of a standing player's height (1.8 m) at its near edge or taller: a
    score graphic that slides a little in the view, or the racket arm of a player whom the
    model has learnt in, is flatter than any seated player (0.6-0.8 of it on the renders).

    Still start: a player standing still in the first view after a (re)start is learnt into
    the background. Until ``still_search_s`` after that view, every ``still_every`` frames
    the view is compared with the background learnt since: where a cell's colour differs by
    ``still_diff`` (0-255 levels, Euclidean) or more, and the silhouette there is one that
    could start a track, lying ``still_left_m`` or more from where the running, confirmed
    track is now, the player stood there; ``finish`` writes that spot into the untracked
    frames between the view and the first track after it. Off by default
    (``still_search_s = 0``): on the 1-minute renders it raises the tracked share from
    0.74-0.93 to 0.93-1.00 but the median error from 0.09-0.20 m to 0.10-0.26 m (the spot
    it finds after a cutaway can be a metre short of the feet, and it holds the spot after
    the player has walked off), and on the real clips it moves the median from 0.76 to 0.81 m.

    Detector: ``detector`` (``DETECTORS``), ``detect_every`` frames, ``yolo_weights`` (a
    path, for ``"yolo"``), ``hog_threshold`` (SVM margin), ``hog_bottom`` fraction of a HOG
    box's height between its bottom and the soles (measured on the real clips' labels: 0.10
    to 0.12). Footprint: ``footprint`` (``FOOTPRINTS``).

    EKF: ``accel_sigma`` (m/s^2), ``motion_sigma_px`` / ``box_sigma_px`` the measurement
    noise of a silhouette's and of a detector box's foot point, ``gate`` (squared Mahalanobis
    distance, 2 dof), ``max_coast_s`` without a measurement before the track is dropped (its
    prediction is written meanwhile), ``replace_after_s`` without a measurement after which
    a detection elsewhere takes over. Whole video: ``smooth`` (RTS), ``max_gap_s`` and
    ``max_speed`` (m/s) for bridging gaps.
    """

    margin: float = 6.0
    cell: tuple[float, float] = (0.08, 0.04)
    node_step: int = 8
    history: int = 500
    var_threshold: float = 16.0
    background_ratio: float = 0.9
    shadow_threshold: float = 0.5
    shadow_ratio: tuple[float, float] = (0.3, 0.92)
    shadow_chroma: float = 0.04
    shadow_chroma_rel: float = 0.5
    reset_fraction: float = 0.3
    learn_every: int = 2
    min_area_m2: float = 0.5
    max_area_m2: float = 25.0
    min_length_m: float = 1.5
    min_width_m: float = 0.17
    core_half_width_m: float = 0.5
    ghost_ratio: float = 0.8
    min_edge_cells: int = 2
    edge_gap_m: float = 0.6
    min_start_height: float = 0.5
    max_blob_m2: float = 60.0
    still_search_s: float = 0.0
    still_every: int = 5
    still_diff: float = 40.0
    still_left_m: float = 1.0
    detector: DetectorName = "motion"
    detect_every: int = 10
    yolo_weights: str | None = None
    hog_threshold: float = 0.3
    hog_bottom: float = 0.11
    footprint: str = "wheelchair"
    accel_sigma: float = 4.0
    motion_sigma_px: float = 4.0
    box_sigma_px: float = 6.0
    gate: float = 25.0
    max_coast_s: float = 1.0
    replace_after_s: float = 0.4
    confirm_m: float = 0.5
    confirm_px: float = 12.0
    fixed_s: float = 1.0
    fixed_px: float = 8.0
    max_hold_s: float = 15.0
    smooth: bool = True
    max_gap_s: float = 0.6
    max_speed: float = 6.0

    def __post_init__(self) -> None:
        cell = tuple(float(c) for c in self.cell)
        if len(cell) != 2 or not all(math.isfinite(c) and 0.005 <= c <= 1.0 for c in cell):
            raise ValueError(f"cell must be two sizes in [0.005, 1] m, got {self.cell!r}")
        object.__setattr__(self, "cell", cell)
        positive = (
            "margin",
            "var_threshold",
            "min_area_m2",
            "max_area_m2",
            "accel_sigma",
            "motion_sigma_px",
            "box_sigma_px",
            "gate",
            "max_coast_s",
            "max_speed",
            "max_gap_s",
            "hog_bottom",
            "min_length_m",
            "min_width_m",
            "confirm_m",
            "confirm_px",
            "fixed_s",
            "fixed_px",
            "core_half_width_m",
            "edge_gap_m",
            "ghost_ratio",
            "max_hold_s",
            "replace_after_s",
            "min_start_height",
            "max_blob_m2",
            "still_search_s",
            "still_diff",
            "still_left_m",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        for name in (
            "var_threshold",
            "accel_sigma",
            "motion_sigma_px",
            "box_sigma_px",
            "gate",
            "max_speed",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.max_blob_m2 < self.max_area_m2:
            raise ValueError(
                f"max_blob_m2 ({self.max_blob_m2}) must be at least max_area_m2 "
                f"({self.max_area_m2})"
            )
        if self.max_area_m2 <= self.min_area_m2:
            raise ValueError(
                f"max_area_m2 ({self.max_area_m2}) must exceed min_area_m2 ({self.min_area_m2})"
            )
        for name in ("background_ratio", "shadow_threshold", "reset_fraction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 < value <= 1):
                raise ValueError(f"{name} must lie in (0, 1], got {value}")
        for name, low in (
            ("node_step", 1),
            ("history", 2),
            ("detect_every", 1),
            ("min_edge_cells", 1),
            ("learn_every", 1),
            ("still_every", 1),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if self.detector not in DETECTORS:
            raise ValueError(f"detector must be one of {DETECTORS}, got {self.detector!r}")
        if self.detector == "yolo" and not self.yolo_weights:
            raise ValueError("detector 'yolo' needs yolo_weights (a path to your weights file)")
        if self.footprint not in FOOTPRINTS:
            raise ValueError(
                f"footprint must be one of {tuple(FOOTPRINTS)}, got {self.footprint!r}"
            )
        lo, hi = (float(v) for v in self.shadow_ratio)
        if not 0 < lo < hi < 1:
            raise ValueError(
                f"shadow_ratio must be (low, high) with 0 < low < high < 1, got "
                f"{self.shadow_ratio!r}"
            )
        object.__setattr__(self, "shadow_ratio", (lo, hi))
        for name in ("shadow_chroma", "shadow_chroma_rel"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        if not math.isfinite(self.hog_threshold):
            raise ValueError(f"hog_threshold must be finite, got {self.hog_threshold}")


# --- the court-plane view --------------------------------------------------------------------


class CourtPlaneGrid:
    """The near half and its run-off as a grid of cells on the court plane.

    Row 0 is the cell row nearest the net (largest ``y``), so the grid looks like the image
    (far at the top, the camera below). ``x`` (nx,) and ``y`` (ny,) are the cell centres.
    """

    def __init__(self, margin: float, cell: tuple[float, float], node_step: int = 8) -> None:
        self.region = half_region("near", margin)
        xmin, xmax, ymin, ymax = self.region
        self.dx, self.dy = float(cell[0]), float(cell[1])
        self.nx = max(2, int(round((xmax - xmin) / self.dx)))
        self.ny = max(2, int(round((ymax - ymin) / self.dy)))
        self.x = xmin + (np.arange(self.nx) + 0.5) * self.dx
        self.y = ymax - (np.arange(self.ny) + 0.5) * self.dy
        # Nodes mapped exactly each frame; cv2.remap of the node maps interpolates the rest.
        self._cols = np.unique(np.r_[np.arange(0, self.nx, node_step), self.nx - 1])
        self._rows = np.unique(np.r_[np.arange(0, self.ny, node_step), self.ny - 1])
        gx, gy = np.meshgrid(self.x[self._cols], self.y[self._rows])
        self._nodes = np.column_stack([gx.ravel(), gy.ravel()])
        fx = np.interp(np.arange(self.nx), self._cols, np.arange(len(self._cols)))
        fy = np.interp(np.arange(self.ny), self._rows, np.arange(len(self._rows)))
        self._fx, self._fy = (a.astype(np.float32) for a in np.meshgrid(fx, fy))

    @property
    def shape(self) -> tuple[int, int]:
        return self.ny, self.nx

    def court_xy(self, rows: ArrayLikeF, cols: ArrayLikeF) -> FloatArray:
        """Court points (N, 2) of (fractional) cell indices; cell centres at integers."""
        r = np.asarray(rows, dtype=np.float64)
        c = np.asarray(cols, dtype=np.float64)
        xmin, _, _, ymax = self.region
        return np.column_stack(
            [xmin + (c.ravel() + 0.5) * self.dx, ymax - (r.ravel() + 0.5) * self.dy]
        )

    def maps(
        self, H: FloatArray, k1: float, width: int, height: int
    ) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_]]:
        """Where each cell centre is seen: ``(map_u, map_v, valid)``, each (ny, nx).

        ``map_u``/``map_v`` are pixels of the frame as decoded (``k1`` applied) for
        ``cv2.remap``; ``valid`` is False where the cell is outside the frame or not in front
        of the camera.
        """
        nodes = self._nodes
        w = nodes @ H[2, :2] + H[2, 2]
        front = w > 1e-9 * np.abs(H).max()
        uv = np.full((len(nodes), 2), np.nan)
        if front.any():
            uv[front] = apply_homography(H, nodes[front])
            uv[front] = distort(uv[front], k1, width, height, allow_nan=True)
        # Points beyond the lens model's fold or behind the camera: far outside the frame.
        uv = np.where(np.isfinite(uv), uv, -1e4).astype(np.float32)
        node_u = uv[:, 0].reshape(len(self._rows), len(self._cols))
        node_v = uv[:, 1].reshape(len(self._rows), len(self._cols))
        map_u = cv2.remap(node_u, self._fx, self._fy, cv2.INTER_LINEAR)
        map_v = cv2.remap(node_v, self._fx, self._fy, cv2.INTER_LINEAR)
        valid = (map_u >= 0) & (map_u <= width - 1) & (map_v >= 0) & (map_v <= height - 1)
        return map_u, map_v, valid


ArrayLikeF = FloatArray | list | tuple | float


class CourtPlaneBackground:
    """MOG2 on the court-plane view that learns everywhere except where it is told to hold.

    ``foreground`` classifies a view without learning; ``learn`` updates the model every
    ``learn_every`` calls (at that many times MOG2's own rate, ``1 / min(2 n, history)``), with
    the held cells replaced by the current background so that the model does not learn them.
    """

    def __init__(self, config: PlayerConfig) -> None:
        self.config = config
        self._mog = cv2.createBackgroundSubtractorMOG2(config.history, config.var_threshold, True)
        self._mog.setBackgroundRatio(config.background_ratio)
        self._mog.setShadowThreshold(config.shadow_threshold)
        self._n = 0
        self._calls = 0
        self.image: NDArray[np.uint8] | None = None  # the background, as of the last learn

    @property
    def mature(self) -> bool:
        """Whether the model has learnt over a quarter of its history."""
        return self._n * self.config.learn_every >= self.config.history // 4

    def foreground(self, view: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """MOG2's mask (ny, nx): 255 foreground, 127 shadow, 0 background."""
        if self._n == 0:
            # The first view is the background until the model has seen more.
            self._mog.apply(view, learningRate=1.0)
            self._n = 1
            return np.zeros(view.shape[:2], np.uint8)
        return self._mog.apply(view, learningRate=0.0)

    def learn(self, view: NDArray[np.uint8], hold: NDArray[np.bool_] | None) -> None:
        self._calls += 1
        if self._calls % self.config.learn_every:
            return
        self._n += 1
        rate = min(1.0, self.config.learn_every / min(2 * self._n, self.config.history))
        if hold is not None and hold.any() and self.image is not None:
            view = view.copy()
            view[hold] = self.image[hold]
        self._mog.apply(view, learningRate=rate)
        self.image = self._mog.getBackgroundImage()


class OverlayMask:
    """Graphics fixed to the screen (scoreboard, channel logo): pixels that stay put while
    the court moves under them.

    In the court-plane view such an overlay slides about whenever the camera pans and looks
    like a moving player. It is found on grey thumbnails (``scale`` of the frame): once the
    camera has moved by ``min_shift_px`` (frame pixels) since a reference thumbnail, each pixel
    is compared with the reference as it was and as the camera's motion ``H H_ref^-1`` carries
    it; a pixel that matches the first (within ``same`` grey levels: graphics do not change
    at all, a player followed by the camera does) and not the second (by over ``diff``) is
    fixed to the screen. The evidence is averaged over such comparisons (weight ``rate``) and
    kept across cuts, as a broadcast's graphics are.
    """

    def __init__(
        self,
        scale: float = 0.125,
        min_shift_px: float = 16.0,
        same: float = 4.0,
        diff: float = 12.0,
        rate: float = 0.15,
    ):
        self.scale, self.min_shift_px = float(scale), float(min_shift_px)
        self.same, self.diff, self.rate = float(same), float(diff), float(rate)
        self._ref: NDArray[np.float32] | None = None
        self._ref_H: FloatArray | None = None
        self._score: NDArray[np.float32] | None = None
        self._mask: NDArray[np.uint8] | None = None
        self._boxes: NDArray[np.uint8] | None = None  # screen-fixed tracks' boxes, for good

    def update(self, bgr: NDArray[np.uint8], H: FloatArray) -> None:
        height, width = bgr.shape[:2]
        size = (max(8, int(width * self.scale)), max(8, int(height * self.scale)))

        def thumbnail() -> NDArray[np.float32]:
            small = cv2.resize(bgr, size, interpolation=cv2.INTER_AREA)
            return cv2.cvtColor(small, cv2.COLOR_BGR2GRAY).astype(np.float32)

        if self._ref is None or self._ref.shape != size[::-1] or self._ref_H is None:
            self._ref, self._ref_H = thumbnail(), H.copy()
            if self._score is None or self._score.shape != self._ref.shape:
                self._score = np.zeros_like(self._ref)
            return
        # Only frames that the camera has moved enough since the reference are looked at
        # (a still camera costs nothing here).
        G = H @ np.linalg.inv(self._ref_H)
        centre = np.array([(width - 1) / 2, (height - 1) / 2, 1.0])
        moved = G @ centre
        shift = float(np.hypot(*(moved[:2] / moved[2] - centre[:2]))) if moved[2] > 0 else math.inf
        if shift < self.min_shift_px:
            return
        grey = thumbnail()
        if shift > 0.25 * width:  # a cut, not a pan
            self._ref, self._ref_H = grey, H.copy()
            return
        S = np.diag([size[0] / width, size[1] / height, 1.0])
        warped = cv2.warpPerspective(
            self._ref, S @ G @ np.linalg.inv(S), size, flags=cv2.INTER_LINEAR, borderValue=-1000.0
        )
        fixed = np.abs(grey - self._ref) < self.same
        # Where the reference does not reach (the side the camera turned to) says nothing.
        carried = (np.abs(grey - warped) > self.diff) & (warped > -500.0)
        evidence = (fixed & carried).astype(np.float32)
        assert self._score is not None
        # Slowly: a camera that follows a player keeps him fixed on the screen for a while
        # too, but only an overlay stays fixed through pan after pan.
        self._score = (1 - self.rate) * self._score + self.rate * evidence
        mask = (self._score > 0.5).astype(np.uint8)
        # The plain inside of a graphic's box has no edges to give evidence: graphics are
        # boxes, so each group of evidence stands for its bounding box.
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
        n, _, stats, _ = cv2.connectedComponentsWithStats(mask)
        for x, y, w, h, _ in stats[1:]:
            if w * h < 0.2 * mask.size:
                mask[y : y + h, x : x + w] = 1
        mask = cv2.dilate(mask, np.ones((3, 3), np.uint8))
        if self._boxes is not None and self._boxes.shape == mask.shape:
            mask |= self._boxes
        self._mask = mask if mask.any() else None
        self._ref, self._ref_H = grey, H.copy()

    def add_box(self, box: FloatArray, shape: tuple[int, int]) -> None:
        """Mark a frame-pixel box ``(u0, v0, u1, v1)`` of a ``shape`` (height, width) frame
        as an overlay for good (a track found fixed to the screen)."""
        size = (max(8, int(shape[1] * self.scale)), max(8, int(shape[0] * self.scale)))
        if self._boxes is None or self._boxes.shape != size[::-1]:
            self._boxes = np.zeros(size[::-1], np.uint8)
        u0, v0, u1, v1 = (np.asarray(box, dtype=np.float64) * self.scale).tolist()
        self._boxes[max(0, int(v0) - 1) : int(v1) + 2, max(0, int(u0) - 1) : int(u1) + 2] = 1
        self._mask = self._boxes.copy() if self._mask is None else self._mask | self._boxes

    def cells(
        self, map_u: NDArray[np.float32], map_v: NDArray[np.float32]
    ) -> NDArray[np.bool_] | None:
        """Court-plane cells (ny, nx) seen through an overlay, or None when none is known."""
        if self._mask is None:
            return None
        hits = cv2.remap(
            self._mask,
            map_u * self.scale,
            map_v * self.scale,
            cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        return hits > 0


# --- detections ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Detection:
    """A candidate near player in one frame.

    ``edge_xy`` (2,) court metres: the ground point at the near edge of its silhouette (the
    contact nearest the camera), before the footprint moves it to the foot point. ``box``
    (4,) ``(u0, v0, u1, v1)`` pixels of the frame as decoded. ``score``: silhouette area (m^2)
    for motion, the classifier's score otherwise. ``sigma_px``: measurement noise of its foot
    point (pixels of this frame). ``source``: which detector. ``label``: for a motion
    silhouette its component in the court-plane label image (0 otherwise).
    """

    edge_xy: FloatArray
    box: FloatArray
    score: float
    sigma_px: float
    source: str
    label: int = 0


@dataclass
class FrameView:
    """What a detector may look at in one frame.

    ``bgr`` (height, width, 3) as decoded; ``H`` (3, 3) court -> undistorted image; ``k1``;
    ``blobs`` the motion candidates of this frame; ``roi`` ``(u0, v0, u1, v1)`` decoded pixels
    to search (None: the whole near half); ``person_px`` the expected standing height in
    pixels of a player around the region searched.
    """

    bgr: NDArray[np.uint8]
    H: FloatArray
    k1: float
    blobs: list[Detection]
    roi: tuple[int, int, int, int] | None
    person_px: float


class PlayerDetector(Protocol):
    """A pluggable detector: candidates of the near player in a frame.

    It runs every ``detect_every`` frames; ``runs_while_lost`` detectors (cheap ones) run on
    every frame while nothing is tracked.
    """

    name: str
    runs_while_lost: bool

    def detect(self, view: FrameView) -> list[Detection]: ...


def _shadow_like(
    view: NDArray[np.uint8], background: NDArray[np.uint8], config: PlayerConfig
) -> NDArray[np.bool_]:
    """Cells (h, w) that look like the background darkened: a cast shadow.

    Brightness between ``shadow_ratio`` of the background's, and chromaticity (colour over
    brightness) within ``shadow_chroma`` of the background's, or within ``shadow_chroma_rel``
    of the background's own distance from grey: a shadow keeps the surface's hue (sky light
    even shifts it a little), while a dark grey object (a tyre, a shoe) pulls a saturated
    surface's colour towards grey. MOG2's own test bounds the colour distortion by the mode's
    variance, which on a smooth court is so small that video noise turns strong shadows into
    foreground.
    """
    x = view.astype(np.float32) + 1.0
    b = background.astype(np.float32) + 1.0
    sx, sb = x.sum(axis=2), b.sum(axis=2)
    ratio = sx / sb
    cb = b / sb[..., None]
    shift = np.abs(x / sx[..., None] - cb).sum(axis=2)
    saturation = np.abs(cb - 1.0 / 3.0).sum(axis=2)
    tolerance = np.maximum(config.shadow_chroma, config.shadow_chroma_rel * saturation)
    lo, hi = config.shadow_ratio
    return (ratio >= lo) & (ratio <= hi) & (shift <= tolerance)


def _is_ghost(
    view: NDArray[np.uint8],
    background: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    config: PlayerConfig,
) -> bool:
    """Whether a foreground component is a ghost: the hole a still player leaves in the
    background when he moves off after the model had learnt him.

    A real object's outline has edges in the current view; a ghost's outline has them in the
    background image (the learnt player) and hardly in the view (plain court). So a ghost's
    mean gradient along its outline is below ``ghost_ratio`` of the background's there.
    """
    outline = mask & ~cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    if outline.sum() < 8:
        return False

    def edges(img: NDArray[np.uint8]) -> float:
        grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float32)
        gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
        return float(np.hypot(gx, gy)[outline].mean())

    return edges(view) < config.ghost_ratio * edges(background)


def _ghost_parts(
    view: NDArray[np.uint8],
    background: NDArray[np.uint8],
    solid: NDArray[np.bool_],
    config: PlayerConfig,
    cell_area: float,
) -> NDArray[np.bool_]:
    """The cells (h, w) of the separate parts of a silhouette's solid cells that are ghosts.

    A ghost joins the player's own silhouette through his shadow or a shadowed court line
    once he walks off the spot where the model had learnt him (a player standing in the
    first view of a clip): tested as a whole, the component has the player's edges and is
    no ghost, and held out of learning under the track it would never fade.
    """
    n, parts = cv2.connectedComponents(solid.astype(np.uint8), connectivity=8)
    out = np.zeros(solid.shape, bool)
    if n <= 2:
        return out
    sizes = np.bincount(parts.ravel(), minlength=n)
    for j in range(1, n):
        if sizes[j] * cell_area < config.min_area_m2:
            continue  # a wheel, a hand: too small to be a learnt-in player, and faint
        part = parts == j
        if _is_ghost(view, background, part, config):
            out |= part
    return out


def _body_edge(rows: NDArray[np.intp], counts: NDArray[np.intp], gap: int) -> int:
    """The near end of the body among the core rows of a silhouette.

    ``rows`` (k,) are the sorted rows of the core with enough solid cells, ``counts`` (h,) the
    solid cells of every row. Runs of ``rows`` are split where more than ``gap`` empty rows lie
    between two of them; the body is the run with the most cells, and its largest row (the one
    nearest the camera) is returned. A player's shadow joins the court line it falls on to his
    silhouette, and the shadowed line is not shadow-like (the line's white turns the colour of
    the light): without this, the near edge would jump to the line, metres in front of him.
    """
    splits = np.nonzero(np.diff(rows) > gap + 1)[0] + 1
    runs = np.split(rows, splits)
    best = max(runs, key=lambda run: int(counts[run].sum()))
    return int(best.max())


def _column_at(row_u: NDArray[np.float32], u: float) -> float:
    """The fractional index along a grid row whose image column is ``u`` (clamped)."""
    return float(np.interp(u, row_u, np.arange(len(row_u), dtype=np.float64)))


def motion_blobs(
    fg: NDArray[np.uint8],
    valid: NDArray[np.bool_],
    view: NDArray[np.uint8],
    background: NDArray[np.uint8] | None,
    grid: CourtPlaneGrid,
    map_u: NDArray[np.float32],
    map_v: NDArray[np.float32],
    config: PlayerConfig,
    sigma_px: float,
) -> tuple[list[Detection], NDArray[np.int32]]:
    """Plausible player silhouettes in a court-plane foreground mask, largest first, and the
    component labels (ny, nx) that their ``label`` refers to.

    ``fg`` (ny, nx) is MOG2's mask (255 foreground, 127 shadow, 0 background), ``view`` the
    court-plane view (ny, nx, 3) and ``background`` MOG2's background image of it (or None).
    Shadows join a silhouette's parts into one component but are left out of its near edge
    (MOG2's and :func:`_shadow_like`'s). A silhouette
    whose near edge touches the edge of the frame is dropped: its contact may be out of view;
    one shorter than ``min_length_m`` along the court (a standing or seated body smears over
    metres away from the camera) is a patch of the ground, and one narrower than
    ``min_width_m`` a streak, not a player.
    """
    union = ((fg > 0) & valid).astype(np.uint8)
    # A player in a shirt the colour of the court breaks up into specks: closing joins them
    # (taller than wide, as a body smears along the court); lone specks fail the area test.
    union = cv2.morphologyEx(union, cv2.MORPH_CLOSE, _CLOSE_KERNEL)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(union, connectivity=8)
    cell_area = grid.dx * grid.dy
    core_cells = config.core_half_width_m / grid.dx
    out: list[Detection] = []
    areas = stats[1:, cv2.CC_STAT_AREA] * cell_area
    # Far larger than a player with his shadow: where the model fails (after a cutaway, a
    # lighting change), not a body; its near edge is wherever the failure happens to end.
    sized = (areas >= config.min_area_m2) & (areas <= config.max_blob_m2)
    for k in np.nonzero(sized)[0] + 1:
        x0, y0, w, h = (int(v) for v in stats[k, :4])
        sub = labels[y0 : y0 + h, x0 : x0 + w] == k
        crop = (slice(y0, y0 + h), slice(x0, x0 + w))
        solid = sub & (fg[crop] == 255)
        if background is not None:
            solid &= ~_shadow_like(view[crop], background[crop], config)
            ghosts = _ghost_parts(view[crop], background[crop], solid, config, cell_area)
            if ghosts.any():
                solid &= ~ghosts
                labels[crop][ghosts] = 0
        area = float(solid.sum()) * cell_area
        if not config.min_area_m2 <= area <= config.max_area_m2:
            continue
        rr, cc = np.nonzero(solid)
        if (rr.max() - rr.min() + 1) * grid.dy < config.min_length_m:
            continue
        widths = solid.sum(axis=1)
        if np.median(widths[widths > 0]) * grid.dx < config.min_width_m:
            continue  # a thin streak: a court line's edge under a drifting view, a racket
        if background is not None and _is_ghost(view[crop], background[crop], sub, config):
            continue
        us, vs = map_u[rr + y0, cc + x0], map_v[rr + y0, cc + x0]
        # A body is upright in the image, and its median image column is where the player
        # stands across the court (the bottom alone may show one wheel, or a shadow). The
        # near edge is looked for only within the chair's (or feet's) half-width of that
        # column, which leaves out shadows and rackets that stick out sideways.
        u_mid = float(np.median(us))
        edge = int(rr.max())
        for _ in range(2):
            centre = _column_at(map_u[y0 + edge, x0 : x0 + w], u_mid)
            core_x0 = max(0, int(centre - core_cells))
            core = solid[:, core_x0 : int(centre + core_cells) + 1]
            counts = core.sum(axis=1)
            rows = np.nonzero(counts >= config.min_edge_cells)[0]
            if len(rows) == 0:
                break
            edge = _body_edge(rows, counts, int(round(config.edge_gap_m / grid.dy)))
        if len(rows) == 0:
            continue
        centre = _column_at(map_u[y0 + edge, x0 : x0 + w], u_mid)
        cols = np.arange(core_x0, core_x0 + core.shape[1]) + x0
        below = min(y0 + edge + 2, grid.ny - 1)
        if not valid[below, cols].all():
            continue  # the frame's edge cuts the silhouette at its contact
        edge_xy = grid.court_xy(y0 + edge + 0.5, x0 + centre)[0]
        box = np.array([us.min(), vs.min(), us.max(), vs.max()], dtype=np.float64)
        out.append(Detection(edge_xy, box, area, sigma_px, "motion", int(k)))
    out.sort(key=lambda d: -d.score)
    return out, labels


class MotionDetector:
    """The plausible foreground silhouettes anywhere in the near half (largest first)."""

    name = "motion"
    runs_while_lost = True  # free: the silhouettes are there anyway

    def detect(self, view: FrameView) -> list[Detection]:
        return list(view.blobs)


def _roi_of(view: FrameView, H: FloatArray) -> tuple[int, int, int, int]:
    height, width = view.bgr.shape[:2]
    if view.roi is not None:
        u0, v0, u1, v1 = view.roi
    else:
        # The near half's bounding box in the image, from a coarse mask (1/8 scale).
        s = 0.125
        small_w, small_h = max(1, int(width * s)), max(1, int(height * s))
        S = np.diag([small_w / width, small_h / height, 1.0])
        mask = half_court_mask(S @ H, small_w, small_h, "near", margin=3.0)
        ys, xs = np.nonzero(mask)
        if len(xs) == 0:
            return 0, 0, 0, 0
        u0, u1 = xs.min() / s, (xs.max() + 1) / s
        v0, v1 = ys.min() / s - view.person_px, (ys.max() + 1) / s
    u0, v0 = max(0, int(u0)), max(0, int(v0))
    u1, v1 = min(width, int(math.ceil(u1))), min(height, int(math.ceil(v1)))
    return u0, v0, u1, v1


def _box_detection(
    box: FloatArray, score: float, view: FrameView, bottom: float, sigma_px: float, source: str
) -> Detection | None:
    """A detector box -> Detection: its bottom centre, less the margin below the soles."""
    height, width = view.bgr.shape[:2]
    u = 0.5 * (box[0] + box[2])
    v = box[3] - bottom * (box[3] - box[1])
    uv = undistort(np.array([u, v]), view.k1, width, height)
    edge = apply_homography(invert_homography(view.H), uv)
    if not bool(in_half(edge, "near", margin=6.0)):
        return None
    return Detection(edge, np.asarray(box, dtype=np.float64), float(score), sigma_px, source)


class HogDetector:
    """OpenCV's default HOG people detector (a 64x128 window, pedestrians about 96 px tall).

    The region searched is rescaled so that a player of the expected height fills the window;
    ``threshold`` is the SVM margin a window needs, ``bottom`` the fraction of a box's height
    between its bottom and the soles, ``min_height`` the smallest player looked for as a share
    of a standing one (a seated wheelchair player is about 0.7).
    """

    name = "hog"
    runs_while_lost = False

    def __init__(
        self,
        threshold: float = 0.3,
        bottom: float = 0.1,
        sigma_px: float = 6.0,
        min_height: float = 0.7,
    ):
        self.threshold = float(threshold)
        self.min_height = float(min_height)
        self.bottom = float(bottom)
        self.sigma_px = float(sigma_px)
        self._hog = cv2.HOGDescriptor()
        self._hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())

    def detect(self, view: FrameView) -> list[Detection]:
        u0, v0, u1, v1 = _roi_of(view, view.H)
        if u1 - u0 < 16 or v1 - v0 < 16:
            return []
        # The smallest player looked for (seated, ``min_height`` of a standing one) must fill
        # the 96 px person of the window; the pyramid shrinks the crop for taller ones.
        scale = 96.0 / max(self.min_height * view.person_px, 1.0)
        crop = view.bgr[v0:v1, u0:u1]
        if abs(scale - 1.0) > 0.05:
            crop = cv2.resize(crop, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        if crop.shape[0] < 128 or crop.shape[1] < 64:
            pad_h, pad_w = max(0, 128 - crop.shape[0]), max(0, 64 - crop.shape[1])
            crop = cv2.copyMakeBorder(crop, 0, pad_h, 0, pad_w, cv2.BORDER_REPLICATE)
        rects, weights = self._hog.detectMultiScale(
            crop, hitThreshold=self.threshold, winStride=(8, 8), padding=(16, 16), scale=1.08
        )
        sigma = self.sigma_px * view.bgr.shape[0] / _REFERENCE_HEIGHT
        out = []
        for (x, y, w, h), score in zip(rects, np.ravel(weights), strict=True):
            box = np.array([x, y, x + w, y + h], dtype=np.float64) / scale
            box += [u0, v0, u0, v0]
            det = _box_detection(box, float(score), view, self.bottom, sigma, "hog")
            if det is not None:
                out.append(det)
        out.sort(key=lambda d: -d.score)
        return out


class YoloDetector:
    """ultralytics YOLO with a weights file the user gives (class 0 = person; never downloads).

    Needs the optional extra (``pip install courtnav[yolo]``); raises ``UserError`` when
    ultralytics is missing or the weights file is not there.
    """

    name = "yolo"
    runs_while_lost = False

    def __init__(
        self, weights: str | Path, conf: float = 0.25, sigma_px: float = 4.0, bottom: float = 0.0
    ):
        path = Path(weights)
        if not path.is_file():
            raise UserError(
                f"{path}: YOLO weights file not found (give the path of your own "
                f".pt or .onnx weights; nothing is downloaded)"
            )
        try:
            from ultralytics import YOLO  # optional extra, imported only when asked for
        except ImportError as exc:
            raise UserError(
                "the YOLO detector needs ultralytics: pip install "
                "'courtnav[yolo]' (or use detector 'motion' or 'hog')"
            ) from exc
        try:
            self._model = YOLO(str(path))
        except Exception as exc:  # ultralytics raises several types for a bad file
            raise UserError(f"{path}: cannot load the YOLO weights ({exc})") from exc
        self.conf, self.sigma_px, self.bottom = float(conf), float(sigma_px), float(bottom)

    def detect(self, view: FrameView) -> list[Detection]:
        u0, v0, u1, v1 = _roi_of(view, view.H)
        if u1 - u0 < 16 or v1 - v0 < 16:
            return []
        result = self._model.predict(
            view.bgr[v0:v1, u0:u1], conf=self.conf, classes=[0], verbose=False
        )[0]
        boxes = result.boxes
        xyxy = np.asarray(boxes.xyxy.cpu().numpy(), dtype=np.float64).reshape(-1, 4)
        scores = np.asarray(boxes.conf.cpu().numpy(), dtype=np.float64).ravel()
        sigma = self.sigma_px * view.bgr.shape[0] / _REFERENCE_HEIGHT
        out = []
        for box, score in zip(xyxy + [u0, v0, u0, v0], scores, strict=True):
            det = _box_detection(box, float(score), view, self.bottom, sigma, "yolo")
            if det is not None:
                out.append(det)
        out.sort(key=lambda d: -d.score)
        return out


def make_detector(config: PlayerConfig) -> PlayerDetector:
    """The detector named by ``config.detector``."""
    if config.detector == "hog":
        return HogDetector(config.hog_threshold, config.hog_bottom, config.box_sigma_px)
    if config.detector == "yolo":
        assert config.yolo_weights is not None  # checked by PlayerConfig
        return YoloDetector(config.yolo_weights, sigma_px=config.box_sigma_px)
    return MotionDetector()


# --- the filter ------------------------------------------------------------------------------


def _projection(H: FloatArray, xy: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``pi(H (x, y, 1))`` (2,) and its Jacobian (2, 2) with respect to (x, y)."""
    q = H @ np.array([xy[0], xy[1], 1.0])
    if q[2] <= 1e-12 * np.abs(H).max():
        raise ValueError(f"court point {xy} is not in front of the camera through H")
    uv = q[:2] / q[2]
    J = (H[:2, :2] - np.outer(uv, H[2, :2])) / q[2]
    return uv, J


class FootEKF:
    """Extended Kalman filter of the foot point: state ``(x, y, vx, vy)`` on the court.

    Constant velocity with white acceleration noise ``accel_sigma`` (m/s^2); measurements are
    pixels of the undistorted image through ``H``: ``z = pi(H (x, y, 1)) + noise``.
    """

    def __init__(self, xy: FloatArray, P0: FloatArray, accel_sigma: float) -> None:
        self.x = np.array([xy[0], xy[1], 0.0, 0.0], dtype=np.float64)
        if P0.shape != (4, 4) or not np.isfinite(P0).all():
            raise ValueError(f"P0 must be a finite (4, 4) covariance, got shape {P0.shape}")
        self.P = np.array(P0, dtype=np.float64)
        self.accel_sigma = float(accel_sigma)

    @staticmethod
    def transition(dt: float) -> FloatArray:
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        return F

    def process_noise(self, dt: float) -> FloatArray:
        q = self.accel_sigma**2
        block = q * np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
        Q = np.zeros((4, 4))
        Q[np.ix_([0, 2], [0, 2])] = block
        Q[np.ix_([1, 3], [1, 3])] = block
        return Q

    def predict(self, dt: float) -> FloatArray:
        """Advance by ``dt`` seconds; returns the transition matrix used."""
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt must be finite and >= 0, got {dt}")
        F = self.transition(dt)
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + self.process_noise(dt)
        return F

    def innovation(
        self, H: FloatArray, z: FloatArray, sigma_px: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(y, S, Hx)``: the residual (2,), its covariance (2, 2), the Jacobian (2, 4)."""
        uv, J = _projection(H, self.x[:2])
        Hx = np.zeros((2, 4))
        Hx[:, :2] = J
        S = Hx @ self.P @ Hx.T + sigma_px**2 * np.eye(2)
        return np.asarray(z, dtype=np.float64) - uv, S, Hx

    def mahalanobis2(self, H: FloatArray, z: FloatArray, sigma_px: float) -> float:
        y, S, _ = self.innovation(H, z, sigma_px)
        return float(y @ np.linalg.solve(S, y))

    def update(self, H: FloatArray, z: FloatArray, sigma_px: float) -> None:
        y, S, Hx = self.innovation(H, z, sigma_px)
        K = self.P @ Hx.T @ np.linalg.inv(S)
        self.x = self.x + K @ y
        # Joseph form: stays symmetric positive definite in float64.
        IKH = np.eye(4) - K @ Hx
        self.P = IKH @ self.P @ IKH.T + sigma_px**2 * K @ K.T


def rts_smooth(
    x_filt: FloatArray,
    P_filt: FloatArray,
    x_pred: FloatArray,
    P_pred: FloatArray,
    F: FloatArray,
) -> FloatArray:
    """Rauch-Tung-Striebel smoother: filtered (N, 4), (N, 4, 4), predicted (N, 4), (N, 4, 4)
    (``x_pred[k]`` the prediction for step ``k``) and transitions ``F`` (N, 4, 4) (``F[k]``
    from step ``k - 1`` to ``k``) -> smoothed states (N, 4)."""
    n = len(x_filt)
    xs = x_filt.copy()
    Ps = P_filt.copy()
    for k in range(n - 2, -1, -1):
        C = P_filt[k] @ F[k + 1].T @ np.linalg.inv(P_pred[k + 1])
        xs[k] = x_filt[k] + C @ (xs[k + 1] - x_pred[k + 1])
        Ps[k] = P_filt[k] + C @ (Ps[k + 1] - P_pred[k + 1]) @ C.T
    return xs


# --- the stage -------------------------------------------------------------------------------


@dataclass
class _Segment:
    """One track's filter history, for the smoother."""

    frames: list[int] = field(default_factory=list)
    x_pred: list[FloatArray] = field(default_factory=list)
    P_pred: list[FloatArray] = field(default_factory=list)
    x_filt: list[FloatArray] = field(default_factory=list)
    P_filt: list[FloatArray] = field(default_factory=list)
    F: list[FloatArray] = field(default_factory=list)
    measured: list[bool] = field(default_factory=list)


@dataclass
class _StillStart:
    """The first view of a background model, kept to find a player who stood still in it.

    ``view`` (ny, nx, 3) and ``valid`` (ny, nx) the court-plane view and its cells in the
    frame, ``map_u``/``map_v`` (ny, nx) and ``H`` (3, 3) its frame's maps and homography;
    ``xy`` (2,) the foot point found there (None until found).
    """

    frame: int
    t: float
    view: NDArray[np.uint8]
    valid: NDArray[np.bool_]
    map_u: NDArray[np.float32]
    map_v: NDArray[np.float32]
    H: FloatArray
    xy: FloatArray | None = None
    found_frame: int = -1


class PlayerTracker:
    """The near-player frame stage of ``extract/pipeline.py`` (``name = "player"``).

    ``update`` writes ``player_u``, ``player_v`` (foot pixel as decoded) and ``player_x``,
    ``player_y`` (court metres) into the frame's row, from the row's ``H`` and ``k1`` (the
    court stage's); ``finish`` smooths each track over the whole video. ``stats`` counts
    ``no_court`` (frames without ``H``), ``player_lost`` (frames with ``H`` but no position),
    ``coasted`` (positions written from the prediction alone), ``tracks`` started,
    ``detector_runs``, ``background_resets`` and ``overlays`` (tracks found fixed to the
    screen, masked out from then on). ``last_blobs``, ``last_detection`` and
    ``last_measurement`` show what the last frame saw (for drawing and debugging).
    """

    name = "player"

    def __init__(
        self, config: PlayerConfig | None = None, detector: PlayerDetector | None = None
    ) -> None:
        self.config = config or PlayerConfig()
        self.detector = detector if detector is not None else make_detector(self.config)
        self.footprint = FOOTPRINTS[self.config.footprint]
        self.grid = CourtPlaneGrid(self.config.margin, self.config.cell, self.config.node_step)
        self.stats: dict[str, int] = {
            "no_court": 0,
            "player_lost": 0,
            "coasted": 0,
            "tracks": 0,
            "detector_runs": 0,
            "background_resets": 0,
            "overlays": 0,
        }
        self._background = CourtPlaneBackground(self.config)
        self._overlay = OverlayMask()
        self._maps_key: bytes | None = None
        self._maps: tuple | None = None
        self._ekf: FootEKF | None = None
        self._heading = self.footprint.rest_heading
        self._last_t = math.nan
        self._last_frame = -1
        self._measured_t = -math.inf
        self._since_detect = 10**9
        self._segments: list[_Segment] = []
        self._start_xy = np.zeros(2)
        self._start_uv = np.zeros(2)
        self._screen = []
        self._confirmed = False
        self._moved_t = -math.inf
        self._moving_t = -math.inf
        self._size = (720, 1280)
        self._stills: list[_StillStart] = []
        self._still_model: CourtPlaneBackground | None = None
        self.last_blobs: list[Detection] = []
        self.last_detection: Detection | None = None  # the detector's best, when it ran
        self.last_measurement: Detection | None = None  # what updated the filter

    # --- per frame ---

    def update(self, frame_index: int, t: float, bgr: np.ndarray, row: dict) -> None:
        if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
            raise ValueError(f"bgr must be an (H, W, 3) uint8 image, got {bgr.shape} {bgr.dtype}")
        if frame_index <= self._last_frame:
            raise ValueError(f"frame_index must increase: {frame_index} after {self._last_frame}")
        self._last_frame = frame_index
        row["player_u"], row["player_v"] = _NAN2
        row["player_x"], row["player_y"] = _NAN2
        if row.get("H") is None:
            # No court (a cutaway, or the court stage lost it): nothing to measure or write.
            # A track survives a short loss; the next prediction spans the gap.
            self.stats["no_court"] += 1
            return
        H = np.asarray(row["H"], dtype=np.float64).reshape(3, 3)
        k1 = float(row.get("k1", 0.0) or 0.0)
        height, width = bgr.shape[:2]
        self._size = (height, width)

        view, fg, valid, map_u, map_v = self._court_plane(bgr, H, k1)
        sigma = self.config.motion_sigma_px * height / _REFERENCE_HEIGHT
        blobs, labels = motion_blobs(
            fg, valid, view, self._background.image, self.grid, map_u, map_v, self.config, sigma
        )
        self.last_blobs = blobs
        F = self._predict(t)
        measurement = self._measure(t, bgr, H, k1, blobs)
        self.last_measurement = measurement
        self._correct(frame_index, t, H, measurement, F)
        self._background.learn(view, self._hold(t, labels, measurement))
        self._find_still(frame_index, t, view, valid, map_u, map_v, H)

        if self._ekf is None:
            self.stats["player_lost"] += 1
            return
        if t > self._measured_t:
            self.stats["coasted"] += 1
        xy = self._ekf.x[:2]
        uv = _to_decoded(H, k1, width, height, xy[None])[0]
        row["player_x"], row["player_y"] = float(xy[0]), float(xy[1])
        row["player_u"], row["player_v"] = float(uv[0]), float(uv[1])

    def _court_plane(self, bgr: NDArray[np.uint8], H: FloatArray, k1: float):
        """The frame's court-plane view and MOG2's mask of it (overlays and cells outside the
        frame masked out): ``(view, fg, valid, map_u, map_v)``."""
        height, width = bgr.shape[:2]
        map_u, map_v, valid = self._maps_for(H, k1, width, height)
        self._overlay.update(bgr, H)
        hidden = self._overlay.cells(map_u, map_v)
        if hidden is not None:
            valid = valid & ~hidden
        view = cv2.remap(bgr, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        fg = self._background.foreground(view)
        fg[~valid] = 0
        limit = self.config.reset_fraction * max(int(valid.sum()), 1)
        shadow = int((fg == 127).sum())
        if shadow > limit and shadow * self.grid.dx * self.grid.dy > self.config.max_blob_m2:
            # Shadow over much of the view at once (the first frames after a cutaway, a
            # cloud), far more than a player casts, is the exposure or the light: as shadow it would
            # join everything into one component. What differs in colour still stands out.
            fg[fg == 127] = 0
        if (fg == 255).sum() > limit:
            # The model no longer describes the scene (a wrong H, a lighting jump): restart.
            self.stats["background_resets"] += 1
            self._background = CourtPlaneBackground(self.config)
            self._background.foreground(view)
            fg[:] = 0
            self._drop_track()
        return view, fg, valid, map_u, map_v

    def _find_still(
        self,
        frame_index: int,
        t: float,
        view: NDArray[np.uint8],
        valid: NDArray[np.bool_],
        map_u: NDArray[np.float32],
        map_v: NDArray[np.float32],
        H: FloatArray,
    ) -> None:
        """Keep the first view of each background model and look in it for a still player.

        A player who stands still in the first view is learnt in as background and is found
        only once he moves. The background learnt after he has left shows the empty spot, so
        the first view differs from it exactly where he stood. Looked for only while a
        confirmed track (a player who has moved) runs away from that spot, so that the
        background has had him off the spot to learn it, and the spot is not the player
        standing there still.
        """
        c = self.config
        if self._background is not self._still_model:
            self._still_model = self._background
            self._stills.append(
                _StillStart(frame_index, t, view.copy(), valid.copy(), map_u, map_v, H.copy())
            )
            return
        still = self._stills[-1]
        background = self._background.image
        if (
            still.xy is not None
            or background is None
            or self._ekf is None
            or not self._confirmed
            or t - still.t > c.still_search_s
            or (frame_index - still.frame) % c.still_every
        ):
            return
        diff = still.view.astype(np.int16) - background.astype(np.int16)
        changed = np.sqrt((diff.astype(np.float32) ** 2).sum(axis=2)) >= c.still_diff
        both = still.valid & valid
        fg = np.where(changed & both, 255, 0).astype(np.uint8)
        sigma = c.motion_sigma_px * self._size[0] / _REFERENCE_HEIGHT
        blobs, _ = motion_blobs(
            fg, both, still.view, background, self.grid, still.map_u, still.map_v, c, sigma
        )
        rest = np.array([0.0, float(self.footprint.edge_offset(self.footprint.rest_heading))])
        here = self._ekf.x[:2]
        for det in blobs:
            xy = det.edge_xy + rest
            if np.linalg.norm(xy - here) >= c.still_left_m and self._plausible_start(still.H, det):
                still.xy, still.found_frame = xy, frame_index
                return

    def _predict(self, t: float) -> FloatArray:
        """Advance the filter to ``t`` (dropping a track unseen for too long); returns F."""
        dt = t - self._last_t if math.isfinite(self._last_t) else 0.0
        self._last_t = t
        if self._ekf is None:
            return np.eye(4)
        if dt <= 0 or t - self._measured_t > self.config.max_coast_s:
            self._drop_track()
            return np.eye(4)
        F = self._ekf.predict(dt)
        segment = self._segments[-1]
        segment.x_pred.append(self._ekf.x.copy())
        segment.P_pred.append(self._ekf.P.copy())
        segment.F.append(F)
        return F

    def _measure(
        self, t: float, bgr: NDArray[np.uint8], H: FloatArray, k1: float, blobs: list[Detection]
    ) -> Detection | None:
        """This frame's measurement: the gated silhouette, or what the detector says when it
        runs (every ``detect_every`` frames; every frame while lost, if it is cheap)."""
        measurement = self._associate(H, blobs)
        self._since_detect += 1
        lost = self._ekf is None and getattr(self.detector, "runs_while_lost", False)
        if self._since_detect < self.config.detect_every and not lost:
            return measurement
        self._since_detect = 0
        self.stats["detector_runs"] += 1
        height, width = bgr.shape[:2]
        pred_uv = self._predicted_pixel(H, k1, width, height)
        person_px = self._person_px(H, height / _REFERENCE_HEIGHT)
        roi = None
        if pred_uv is not None:
            u, v = pred_uv
            roi = (
                int(u - 1.2 * person_px),
                int(v - 1.4 * person_px),
                int(u + 1.2 * person_px),
                int(v + 0.4 * person_px),
            )
        dets = self.detector.detect(FrameView(bgr, H, k1, blobs, roi, person_px))
        self.last_detection = dets[0] if dets else None
        if dets:
            measurement = self._from_detections(t, H, dets, blobs, measurement)
        return measurement

    def _correct(
        self,
        frame_index: int,
        t: float,
        H: FloatArray,
        measurement: Detection | None,
        F: FloatArray,
    ) -> None:
        """Start a track on the measurement, or update the running one with it."""
        if self._ekf is None:
            if measurement is not None:
                self._start_track(frame_index, t, H, measurement)
            return
        if measurement is not None:
            self._ekf.update(H, self._foot_pixel(H, measurement), measurement.sigma_px)
            self._measured_t = t
            if self._screen_fixed(t, H, measurement):
                # A scoreboard or logo, not a player: mask it out from now on.
                self._overlay.add_box(measurement.box, self._size)
                self.stats["overlays"] += 1
                self._drop_track()
                return
        segment = self._segments[-1]
        segment.frames.append(frame_index)
        segment.x_filt.append(self._ekf.x.copy())
        segment.P_filt.append(self._ekf.P.copy())
        segment.measured.append(measurement is not None)
        self._update_heading(t)
        uv = apply_homography(H, self._ekf.x[:2])
        moved_m = np.linalg.norm(self._ekf.x[:2] - self._start_xy)
        moved_px = np.linalg.norm(uv - self._start_uv) / self._size[0] * _REFERENCE_HEIGHT
        if moved_m > self.config.confirm_m and moved_px > self.config.confirm_px:
            # A ghost (where a still player was learnt into the background and has left)
            # never moves, and a screen graphic moves on the court but not on the screen:
            # a track that has moved on both is a player.
            self._confirmed = True
            self._start_xy, self._start_uv = self._ekf.x[:2].copy(), uv
            self._moved_t = t

    def _screen_fixed(self, t: float, H: FloatArray, det: Detection) -> bool:
        """Whether the tracked thing stays put on the screen while the camera moves: over the
        last ``fixed_s``, the court under it has moved ``fixed_px`` (720p) or more on the
        screen but its own foot point a tenth of that at most."""
        uv = apply_homography(H, det.edge_xy)
        self._screen.append((t, uv, det.edge_xy, H))
        while self._screen and t - self._screen[0][0] > self.config.fixed_s:
            self._screen.pop(0)
        t0, uv0, xy0, H0 = self._screen[0]
        if t - t0 < 0.5 * self.config.fixed_s:
            return False
        scale = _REFERENCE_HEIGHT / self._size[0]
        ground = np.linalg.norm(apply_homography(H, xy0) - uv0) * scale
        own = np.linalg.norm(uv - uv0) * scale
        return bool(ground >= self.config.fixed_px and own <= 0.1 * ground)

    def _hold(
        self, t: float, labels: NDArray[np.int32], measurement: Detection | None
    ) -> NDArray[np.bool_] | None:
        """Cells the background must not learn: the tracked player's silhouette.

        MOG2 would otherwise absorb a player who waits for the serve within seconds. Only a
        confirmed track, and only for ``max_hold_s`` after it last moved, so that a wrong
        track cannot freeze a ghost into the view for good.
        """
        if (
            self._ekf is None
            or measurement is None
            or measurement.label <= 0
            or not self._confirmed
            or t - self._moved_t > self.config.max_hold_s
        ):
            return None
        silhouette = (labels == measurement.label).astype(np.uint8)
        return cv2.dilate(silhouette, np.ones((5, 5), np.uint8)).astype(bool)

    def _maps_for(self, H: FloatArray, k1: float, width: int, height: int):
        # A still camera (most frames of a static shot) keeps its maps.
        key = np.r_[H.ravel(), k1, width, height].tobytes()
        if key != self._maps_key:
            self._maps = self.grid.maps(H, k1, width, height)
            self._maps_key = key
        assert self._maps is not None
        return self._maps

    def _foot_xy(self, det: Detection) -> FloatArray:
        """The foot point of a detection: its near edge moved by the footprint."""
        offset = float(self.footprint.edge_offset(self._heading))
        return det.edge_xy + np.array([0.0, offset])

    def _foot_pixel(self, H: FloatArray, det: Detection) -> FloatArray:
        return apply_homography(H, self._foot_xy(det))

    def _associate(self, H: FloatArray, blobs: list[Detection]) -> Detection | None:
        """The silhouette nearest the prediction within the gate (squared Mahalanobis)."""
        if self._ekf is None or not blobs:
            return None
        best, best_d2 = None, self.config.gate
        for det in blobs:
            d2 = self._ekf.mahalanobis2(H, self._foot_pixel(H, det), det.sigma_px)
            if d2 < best_d2:
                best, best_d2 = det, d2
        return best

    def _from_detections(
        self,
        t: float,
        H: FloatArray,
        dets: list[Detection],
        blobs: list[Detection],
        current: Detection | None,
    ) -> Detection | None:
        """Which measurement a detector run gives: keeps the tracked silhouette unless the
        track has gone without one for ``replace_after_s``; a box detection is replaced by
        the silhouette under it, whose near edge is sharper."""
        if self._ekf is not None and (
            current is not None or t - self._measured_t < self.config.replace_after_s
        ):
            if current is None:
                gated = [
                    d
                    for d in dets
                    if self._ekf.mahalanobis2(H, self._foot_pixel(H, d), d.sigma_px)
                    < self.config.gate
                ]
                return gated[0] if gated else None
            return current
        dets = [d for d in dets if self._plausible_start(H, d)]
        if not dets:
            return current
        best = dets[0]
        if best.source != "motion":
            # A box with a moving silhouette under it is the player rather than a line judge
            # or ball kid standing still; its silhouette gives the sharper near edge.
            for det in dets:
                inside = [b for b in blobs if _box_contains(det.box, b.box)]
                if inside:
                    best = inside[0]
                    break
        if self._ekf is not None:
            self._drop_track()
        return best

    def _plausible_start(self, H: FloatArray, det: Detection) -> bool:
        """Whether a silhouette is tall enough on the screen to start a track on.

        A player whom the background model has learnt in shows only his moving racket arm,
        and a screen graphic slides about the view under a small pan: both make candidates
        whose near edge is nowhere near the ground contact of a body. A body's image box is
        ``min_start_height`` of a standing player's height there or more. Boxes of a person
        detector are taken as they are.
        """
        if det.source != "motion":
            return True
        try:
            _, J = _projection(H, det.edge_xy)
        except ValueError:
            return False
        standing_px = 1.8 * abs(J[0, 0])
        return bool(det.box[3] - det.box[1] >= self.config.min_start_height * standing_px)

    def _start_track(self, frame_index: int, t: float, H: FloatArray, det: Detection) -> None:
        c = self.config
        xy = self._foot_xy(det)
        _, J = _projection(H, xy)
        # Initial position covariance: the measurement's pixel noise mapped onto the court.
        Jinv = np.linalg.inv(J)
        P = np.zeros((4, 4))
        P[:2, :2] = det.sigma_px**2 * Jinv @ Jinv.T
        P[2:, 2:] = np.eye(2) * 2.0**2  # a player may already be moving at 2 m/s
        self._ekf = FootEKF(xy, P, c.accel_sigma)
        self._start_xy = xy.copy()
        self._start_uv = apply_homography(H, xy)
        self._screen: list[tuple[float, FloatArray, FloatArray, FloatArray]] = []
        # A still silhouette that a long-learnt model has never seen is no ghost.
        self._confirmed = self._background.mature
        self._moved_t = t
        self._measured_t = t
        self._moving_t = -math.inf
        self._heading = self.footprint.rest_heading
        self.stats["tracks"] += 1
        seg = _Segment()
        seg.frames.append(frame_index)
        seg.x_pred.append(self._ekf.x.copy())
        seg.P_pred.append(self._ekf.P.copy())
        seg.F.append(np.eye(4))
        seg.x_filt.append(self._ekf.x.copy())
        seg.P_filt.append(self._ekf.P.copy())
        seg.measured.append(True)
        self._segments.append(seg)

    def _drop_track(self) -> None:
        if self._ekf is not None and self._segments:
            seg = self._segments[-1]
            # Drop the trailing unmeasured frames: the track was already gone there.
            while seg.measured and not seg.measured[-1]:
                for lst in (
                    seg.frames,
                    seg.x_pred,
                    seg.P_pred,
                    seg.x_filt,
                    seg.P_filt,
                    seg.F,
                    seg.measured,
                ):
                    lst.pop()
            # A prediction without filtered state (dropped between predict and update).
            n = len(seg.frames)
            for lst in (seg.x_pred, seg.P_pred, seg.F):
                del lst[n:]
        self._ekf = None
        self._heading = self.footprint.rest_heading

    def _update_heading(self, t: float) -> None:
        assert self._ekf is not None
        vx, vy = self._ekf.x[2:]
        if math.hypot(vx, vy) > self.footprint.moving_speed:
            self._heading = math.atan2(vy, vx)
            self._moving_t = t
        elif t - self._moving_t > self.footprint.rest_after_s:
            self._heading = self.footprint.rest_heading

    def _predicted_pixel(self, H: FloatArray, k1: float, width: int, height: int):
        if self._ekf is None:
            return None
        return _to_decoded(H, k1, width, height, self._ekf.x[None, :2])[0]

    def _person_px(self, H: FloatArray, scale_px: float) -> float:
        """Expected standing height (px) of a player at the prediction or the baseline centre:
        1.8 m at the court's horizontal scale there."""
        xy = self._ekf.x[:2] if self._ekf is not None else np.array([0.0, -12.5])
        try:
            _, J = _projection(H, xy)
        except ValueError:
            return 130.0 * scale_px
        return float(1.8 * abs(J[0, 0]))

    # --- whole video ---

    def finish(self, tracks: pd.DataFrame) -> pd.DataFrame:
        """Smooth each track (RTS), bridge short gaps, and rewrite the player columns."""
        if self._ekf is not None:
            self._drop_track()
        out = tracks.copy()
        if len(out) == 0:
            return out
        frame_pos = pd.Series(np.arange(len(out)), index=out["frame"].to_numpy())
        xy = out[["player_x", "player_y"]].to_numpy(dtype=np.float64).copy()
        if self.config.smooth:
            for seg in self._segments:
                if len(seg.frames) < 2:
                    continue
                xs = rts_smooth(
                    np.array(seg.x_filt),
                    np.array(seg.P_filt),
                    np.array(seg.x_pred),
                    np.array(seg.P_pred),
                    np.array(seg.F),
                )
                pos = frame_pos.reindex(seg.frames).to_numpy()
                ok = np.isfinite(pos)
                xy[pos[ok].astype(int)] = xs[ok, :2]
        self._fill_stills(out, xy)
        xy = self._bridge_gaps(out, xy)
        has_h = out["H"].notna().to_numpy()
        xy[~has_h] = np.nan
        out["player_x"], out["player_y"] = xy[:, 0], xy[:, 1]
        uv = np.full_like(xy, np.nan)
        height, width = self._size
        for i in np.nonzero(np.isfinite(xy).all(axis=1))[0]:
            H = np.asarray(out["H"].iat[i], dtype=np.float64).reshape(3, 3)
            k1 = float(out["k1"].iat[i]) if "k1" in out else 0.0
            uv[i] = _to_decoded(H, k1, width, height, xy[i][None])[0]
        out["player_u"], out["player_v"] = uv[:, 0], uv[:, 1]
        self.stats["player_lost"] = int((has_h & ~np.isfinite(xy).all(axis=1)).sum())
        return out

    def _fill_stills(self, tracks: pd.DataFrame, xy: FloatArray) -> None:
        """Write each still spot found into its frames (in place, ``xy`` (N, 2)): from its
        model's first view up to the first track that starts within ``still_left_m`` of it
        (the player walking off), or, with none such, into the untracked frames up to the
        first track. Tracks before the one that walks off are what the model showed of a
        player it had learnt in: an arm, a racket, a shadow."""
        frames = tracks["frame"].to_numpy()
        untracked = ~np.isfinite(xy).all(axis=1)
        segments = sorted((seg for seg in self._segments if seg.frames), key=lambda g: g.frames[0])
        for still in self._stills:
            if still.xy is None:
                continue
            later = [seg for seg in segments if seg.frames[0] >= still.frame]
            near = [
                seg
                for seg in later
                if np.linalg.norm(seg.x_filt[0][:2] - still.xy) <= self.config.still_left_m
            ]
            if near:
                rows = (frames >= still.frame) & (frames < near[0].frames[0])
            else:
                end = later[0].frames[0] if later else still.found_frame
                rows = (frames >= still.frame) & (frames < end) & untracked
            xy[rows] = still.xy

    def _bridge_gaps(self, tracks: pd.DataFrame, xy: FloatArray) -> FloatArray:
        """Linear interpolation over gaps of at most ``max_gap_s`` between two positions the
        player could have covered at ``max_speed``, where every frame between has an ``H``."""
        t = tracks["t"].to_numpy(dtype=np.float64)
        has_h = tracks["H"].notna().to_numpy()
        known = np.isfinite(xy).all(axis=1)
        idx = np.nonzero(known)[0]
        out = xy.copy()
        for a, b in zip(idx[:-1], idx[1:], strict=True):
            if b - a < 2:
                continue
            gap_t = t[b] - t[a]
            if gap_t > self.config.max_gap_s or not has_h[a : b + 1].all():
                continue
            if np.linalg.norm(xy[b] - xy[a]) > self.config.max_speed * gap_t:
                continue
            w = ((t[a + 1 : b] - t[a]) / gap_t)[:, None]
            out[a + 1 : b] = (1 - w) * xy[a] + w * xy[b]
        return out


def _box_contains(outer: FloatArray, inner: FloatArray) -> bool:
    """Whether ``inner``'s bottom centre lies inside ``outer`` grown by a fifth of its size."""
    w, h = outer[2] - outer[0], outer[3] - outer[1]
    u, v = 0.5 * (inner[0] + inner[2]), inner[3]
    return bool(
        outer[0] - 0.2 * w <= u <= outer[2] + 0.2 * w and outer[1] <= v <= outer[3] + 0.2 * h
    )


def _to_decoded(H: FloatArray, k1: float, width: int, height: int, xy: FloatArray) -> FloatArray:
    """Court points (N, 2) -> pixels of the frame as decoded (N, 2)."""
    return distort(apply_homography(H, xy), k1, width, height, allow_nan=True)


# --- running and measuring -------------------------------------------------------------------


def track_frames(
    frames: Iterable[tuple[int, float, np.ndarray, FloatArray | None, float]],
    config: PlayerConfig | None = None,
    detector: PlayerDetector | None = None,
) -> tuple[pd.DataFrame, PlayerTracker]:
    """Run the stage over ``(frame_index, t, bgr, H or None, k1)`` tuples and ``finish``.

    Returns the tracks (``frame``, ``t``, ``H``, ``k1`` and the player columns) and the
    tracker (for its ``stats``). For tests, benchmarks and evaluation with known ``H``.
    """
    tracker = PlayerTracker(config, detector)
    rows = []
    for frame_index, t, bgr, H, k1 in frames:
        row = {
            "frame": int(frame_index),
            "t": float(t),
            "H": None if H is None else np.asarray(H, dtype=np.float64).ravel().tolist(),
            "k1": float(k1),
        }
        tracker.update(int(frame_index), float(t), bgr, row)
        rows.append(row)
    tracks = pd.DataFrame(
        rows, columns=["frame", "t", "H", "k1", "player_u", "player_v", "player_x", "player_y"]
    )
    return tracker.finish(tracks), tracker


def evaluate_player(pred_xy: ArrayLikeF, truth_xy: ArrayLikeF) -> dict[str, float]:
    """Court-position error of a track against the truth, frame by frame.

    ``pred_xy`` and ``truth_xy`` are (N, 2) metres, NaN where there is no position. Frames
    without a truth position are left out; ``tracked_fraction`` is the share of the rest with
    a prediction, and ``median_error_m`` / ``p90_error_m`` are over the frames with both
    (NaN when there are none).
    """
    pred = np.asarray(pred_xy, dtype=np.float64)
    truth = np.asarray(truth_xy, dtype=np.float64)
    for name, arr in (("pred_xy", pred), ("truth_xy", truth)):
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise ValueError(f"{name} must have shape (N, 2), got {arr.shape}")
        if np.isinf(arr).any():
            raise ValueError(f"{name} contains infinite values")
    if pred.shape != truth.shape:
        raise ValueError(f"pred_xy {pred.shape} and truth_xy {truth.shape} differ in shape")
    has_truth = np.isfinite(truth).all(axis=1)
    if not has_truth.any():
        raise ValueError("truth_xy has no finite rows to evaluate against")
    both = has_truth & np.isfinite(pred).all(axis=1)
    err = np.linalg.norm(pred[both] - truth[both], axis=1)
    return {
        "median_error_m": float(np.median(err)) if len(err) else math.nan,
        "p90_error_m": float(np.percentile(err, 90)) if len(err) else math.nan,
        "tracked_fraction": float(both.sum() / has_truth.sum()),
    }


def draw_player(
    bgr: np.ndarray, row: dict, box: FloatArray | None = None, label: str = ""
) -> np.ndarray:
    """A copy of ``bgr`` with the player's box, foot point and court position drawn."""
    out = bgr.copy()
    scale = out.shape[0] / _REFERENCE_HEIGHT
    thick = max(1, int(round(2 * scale)))
    if box is not None and np.isfinite(box).all():
        p0 = (int(box[0]), int(box[1]))
        p1 = (int(box[2]), int(box[3]))
        cv2.rectangle(out, p0, p1, (0, 255, 255), thick)
    u, v = row.get("player_u", math.nan), row.get("player_v", math.nan)
    if math.isfinite(u) and math.isfinite(v):
        cv2.circle(out, (int(round(u)), int(round(v))), max(3, int(5 * scale)), (0, 0, 255), -1)
        text = f"({row['player_x']:+.2f}, {row['player_y']:+.2f}) m {label}".strip()
        cv2.putText(
            out,
            text,
            (int(u) + 8, int(v) + int(20 * scale)),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.6 * scale,
            (0, 0, 0),
            thick + 2,
            cv2.LINE_AA,
        )
        cv2.putText(
            out,
            text,
            (int(u) + 8, int(v) + int(20 * scale)),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.6 * scale,
            (255, 255, 255),
            thick,
            cv2.LINE_AA,
        )
    else:
        cv2.putText(
            out,
            f"player lost {label}".strip(),
            (20, int(40 * scale)),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.8 * scale,
            (0, 0, 255),
            thick,
            cv2.LINE_AA,
        )
    return out


def iter_truth_frames(
    match_dir: Path,
) -> Iterator[tuple[int, float, np.ndarray, FloatArray | None, float]]:
    """A synthetic match's frames with the truth ``H`` (``P[:, [0, 1, 3]]``) on its main-camera
    matchplay frames and None elsewhere, for :func:`track_frames`."""
    from courtnav.extract.media import iter_frames

    truth = pd.read_parquet(Path(match_dir) / "truth.parquet").set_index("frame")
    for frame_index, t, bgr in iter_frames(Path(match_dir) / "match.mp4"):
        H = None
        if frame_index in truth.index:
            r = truth.loc[frame_index]
            if r["scene"] == "matchplay" and r["P"] is not None:
                P = np.asarray(r["P"], dtype=np.float64).reshape(3, 4)
                H = P[:, [0, 1, 3]] / P[2, 3]
        k1 = float(truth.loc[frame_index, "k1"]) if frame_index in truth.index else 0.0
        yield frame_index, t, bgr, H, k1
