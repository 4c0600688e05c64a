"""Extraction step 3: the court in each broadcast frame, as a homography ``H`` and a camera.

What a frame gives (:func:`detect_court`, a full search):

1. **Line pixels** (:func:`court_line_pixels`): painted lines are thin and brighter than the
   surface on *both* sides. A pixel counts when its luminance beats the pixels ``tau`` to its
   left and right (a near-vertical line) or above and below (a near-horizontal one) by a
   threshold (a local-contrast test: wide bright things such as white shirts, boards and the
   sky fail it), and when the Hessian there is ridge-like, curved across and flat along (blobs
   such as heads and crowd speckle fail). The Hessian also gives each pixel's line direction.
2. **Line candidates**: a Hough transform in which each pixel votes only near its own
   direction (so speckle builds no lines, and it costs a few milliseconds), its peaks merged
   into lines and split into near-horizontal ones (baselines, service lines, the net tape) and
   steep ones (sidelines, centre line). Logo strokes and rackets are too short to make one.
3. **Hypotheses**: every pair of horizontal and pair of other image lines, matched in order to
   every admissible pair of model lines (far to near, left to right), gives four line
   intersections and so a homography. Implausible ones (court behind the camera, mirrored,
   far baseline wider than the near one, or no camera with square pixels and a centred
   principal point that could see the court so) go; the rest are scored, all at once, by how many
   samples along the projected model lines land on line pixels, less a penalty for those
   that land on none.
4. **Refinement** (also all that tracking does): samples along each projected model line,
   away from crossings; at each, the grey-level profile across the line is read (sub-pixel,
   ``cv2.remap``) and its ridge centre found as the midpoint of the half-maximum crossings;
   then ``H`` (8 parameters) and the lens's radial ``k1`` (DESIGN.md model) are fitted
   together by robust Gauss-Newton, minimising the distance of the undistorted ridge centres
   to the pinhole image of their model line. Two or three rounds of measure-and-fit.
5. **Acceptance**: the fit stands only when enough of the in-frame samples sit on a ridge
   within ``inlier_px`` (``support``), enough model lines are seen, and the inliers' RMS is
   small; otherwise the frame gets no ``H``, with a reason.
6. **Camera**: ``calibrate_camera`` on the 14 keypoints (square pixels, principal point at the
   centre, ``k1`` known), i.e. the full camera implied by ``H``; when tracking, the camera
   centre is held (broadcast cameras pan, tilt and zoom about it) and ``P`` follows ``H``.

Over a video (:class:`CourtTracker`) the full search runs only at shot starts (a cut: the
downscaled frame changes wholesale) or when tracking fails. Otherwise each frame is first
*measured* against the current fit: the ridge offsets at the model-line samples, which is a
cheap motion detector on the court itself (immune to the static overlays that bias image
registration, and to the players, by robust weighting). If the update they imply moves no
keypoint by more than ``carry_px`` the fit is carried forward unchanged; otherwise it is
refined from the previous ``H``. When the lines are lost (a fast pan), phase correlation of
downscaled frames gives the shift to start tracking from before falling back to a full search.

Conventions: ``H`` maps court ground points ``(x, y, 1)`` to the *pinhole* (undistorted)
image, as ``Camera.H``; ``keypoints`` are in the image as seen (distorted by ``k1``), like the
labels of ``shared/real/tennis/court_labels.json``. Pixel origin at the centre of the top-left
pixel, which is OpenCV's convention for ``remap`` and drawing (the labels' ``convention`` field
says the same).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from courtnav.errors import UserError
from courtnav.geometry import (
    COURT_LINES,
    DOUBLES_HALF_WIDTH,
    HALF_LENGTH,
    KEYPOINTS,
    SERVICE_LINE_Y,
    SINGLES_HALF_WIDTH,
    Camera,
    calibrate_camera,
    distort,
    fit_homography,
    undistort,
)
from courtnav.model_file import load_weights, read_safetensors

__all__ = [
    "CourtStage",
    "FAILURE_REASONS",
    "CourtConfig",
    "KeypointModel",
    "CourtFit",
    "CourtStats",
    "CourtTracker",
    "LinePixels",
    "court_line_pixels",
    "detect_court",
    "detect_court_verbose",
    "draw_court",
    "load_keypoint_model",
    "refine_court",
]

FloatArray = NDArray[np.float64]

# Parameters in pixels are given for this frame width and scaled with the frame's width.
_REFERENCE_WIDTH = 1280.0

FAILURE_REASONS = (
    "few_lines",  # not enough line candidates in the frame for a court
    "no_hypothesis",  # no plausible model placement among the candidates
    "low_support",  # best fit's projected lines are not on enough line pixels
    "few_model_lines",  # too few of the model's lines are seen
    "high_residual",  # the line pixels scatter too far about the fitted lines
    "degenerate",  # the fit collapsed (singular, mirrored or behind the camera)
    "waiting",  # no court lately: the full search waits for a cut or its retry interval
)

# Model lines used for fitting: the centre marks (10 cm) are too short to measure, but are
# kept as obstacles so that no baseline sample sits on one.
_FIT_LINES: tuple[str, ...] = tuple(n for n in COURT_LINES if not n.endswith("centre_mark"))
_ACROSS = frozenset({"far_baseline", "near_baseline", "far_service_line", "near_service_line"})
_SEGMENTS = np.array([COURT_LINES[n] for n in _FIT_LINES])  # (L, 2, 2) court metres
_OBSTACLES = np.array([COURT_LINES[n] for n in COURT_LINES])  # (L + 2, 2, 2)
_IS_ACROSS = np.array([n in _ACROSS for n in _FIT_LINES])
_FIT_TO_ALL = np.array([list(COURT_LINES).index(n) for n in _FIT_LINES])
# 5 cm steps along each line (court metres), for the local tangent of its seen image.
_DIRECTIONS = (
    0.05
    * (_SEGMENTS[:, 1] - _SEGMENTS[:, 0])
    / np.linalg.norm(_SEGMENTS[:, 1] - _SEGMENTS[:, 0], axis=1, keepdims=True)
)


def _homogeneous_lines(segments: FloatArray) -> FloatArray:
    a = np.column_stack([segments[:, 0], np.ones(len(segments))])
    b = np.column_stack([segments[:, 1], np.ones(len(segments))])
    return np.cross(a, b)


_MODEL_LINES = _homogeneous_lines(_SEGMENTS)  # (L, 3) court lines l . (x, y, 1) = 0

# Hypothesis vocabulary: model lines across the court, far to near, and along it, left to
# right. The centre service line only meets the service lines.
_MODEL_ACROSS_Y = np.array([HALF_LENGTH, SERVICE_LINE_Y, -SERVICE_LINE_Y, -HALF_LENGTH])
_MODEL_ALONG_X = np.array(
    [-DOUBLES_HALF_WIDTH, -SINGLES_HALF_WIDTH, 0.0, SINGLES_HALF_WIDTH, DOUBLES_HALF_WIDTH]
)
# The doubles court's corners: far left, far right, near left, near right (KEYPOINTS 0-3).
_CORNERS = np.asarray(KEYPOINTS[:4])


def _model_pairs() -> FloatArray:
    """(M, 4) admissible ``(y_far, y_near, x_left, x_right)`` model line quadruples."""
    out = []
    for i in range(4):
        for j in range(i + 1, 4):
            for k in range(5):
                for m in range(k + 1, 5):
                    xs = (_MODEL_ALONG_X[k], _MODEL_ALONG_X[m])
                    ys = (_MODEL_ACROSS_Y[i], _MODEL_ACROSS_Y[j])
                    if 0.0 in xs and not all(abs(y) == SERVICE_LINE_Y for y in ys):
                        continue
                    out.append((ys[0], ys[1], xs[0], xs[1]))
    return np.array(out)


_MODEL_PAIRS = _model_pairs()


def _scoring_samples(spacing_m: float) -> tuple[FloatArray, NDArray[np.bool_]]:
    """(S, 2) court points every ``spacing_m`` along the fitted model lines, and (S,) whether
    each lies on a line across the court."""
    pts, across = [], []
    for (a, b), is_across in zip(_SEGMENTS, _IS_ACROSS, strict=True):
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / spacing_m)) + 1)
        s = np.linspace(0.0, 1.0, n)[:, None]
        pts.append(a + s * (b - a))
        across.append(np.full(n, is_across))
    return np.vstack(pts), np.concatenate(across)


_COARSE_SAMPLES, _COARSE_ACROSS = _scoring_samples(1.0)
_FINE_SAMPLES, _FINE_ACROSS = _scoring_samples(0.3)


# --- configuration and results ---------------------------------------------------------------


@dataclass(frozen=True)
class CourtConfig:
    """Settings of the court stage. Pixel sizes are for a 1280 px wide frame and scale with it.

    Line pixels: ``ridge_tau_px`` how far each side a pixel is compared, ``ridge_threshold``
    by how many grey levels it must beat both sides. Candidates: ``work_width`` the width the
    full search runs at (wider frames are downscaled for it), ``hough_threshold`` the votes
    (line pixels) a line needs, ``max_lines`` the longest lines kept per class (horizontal,
    steep). Hypotheses: ``n_refine`` best ones refined. Refinement: ``sample_spacing_px`` between
    samples, ``search_px`` the half-width of the first profile search, ``min_contrast`` grey
    levels a ridge must stand above its surround, ``huber_px`` the robust loss's knee,
    ``k1_prior`` / ``k1_sigma`` the lens prior (DESIGN.md: real lenses -0.006 to -0.037),
    ``fit_k1`` whether to fit it at all. Acceptance: ``inlier_px``, ``min_support`` (fraction of
    in-frame samples on a ridge within ``inlier_px``), ``min_model_lines`` model lines with at
    least a third of their samples supported (two across the court and two along it at
    least), ``max_rms_px``. Tracking: ``track_search_px`` profile half-width when refining from
    the previous frame, ``carry_px`` the largest keypoint motion carried over without a refit,
    ``cut_threshold`` mean grey-level change of the downscaled frame that marks a cut,
    ``retry_interval`` frames between full searches while no court is found. ``camera``:
    recover the full camera (``calibrate_camera``) at each full search, follow it when tracking.
    """

    ridge_tau_px: float = 4.0
    ridge_threshold: float = 10.0
    work_width: int = 1280
    hough_threshold: int = 30
    max_lines: int = 8
    n_refine: int = 6
    sample_spacing_px: float = 8.0
    search_px: float = 7.0
    min_contrast: float = 8.0
    huber_px: float = 0.8
    k1_prior: float = -0.02
    k1_sigma: float = 0.02
    fit_k1: bool = True
    inlier_px: float = 1.5
    min_support: float = 0.5
    min_model_lines: int = 5
    max_rms_px: float = 0.9
    track_search_px: float = 5.0
    carry_px: float = 0.3
    cut_threshold: float = 25.0
    retry_interval: int = 10
    camera: bool = True

    def __post_init__(self) -> None:
        positive = (
            "ridge_tau_px", "ridge_threshold", "sample_spacing_px",
            "search_px", "min_contrast", "huber_px", "k1_sigma", "inlier_px", "max_rms_px",
            "track_search_px", "carry_px", "cut_threshold",
        )  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"CourtConfig.{name} must be a positive number, got {value!r}")
        for name in ("work_width", "hough_threshold", "max_lines", "n_refine", "retry_interval"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"CourtConfig.{name} must be a positive integer, got {value!r}")
        if self.work_width < 320:
            raise ValueError(f"CourtConfig.work_width must be >= 320, got {self.work_width}")
        if self.max_lines < 2:
            raise ValueError(f"CourtConfig.max_lines must be >= 2, got {self.max_lines}")
        if not (math.isfinite(self.k1_prior) and -0.2 < self.k1_prior < 0.2):
            raise ValueError(f"CourtConfig.k1_prior must be in (-0.2, 0.2), got {self.k1_prior}")
        if not 0.0 < self.min_support <= 1.0:
            raise ValueError(f"CourtConfig.min_support must be in (0, 1], got {self.min_support}")
        if not 4 <= self.min_model_lines <= len(_FIT_LINES):
            raise ValueError(
                f"CourtConfig.min_model_lines must be in [4, {len(_FIT_LINES)}], "
                f"got {self.min_model_lines}"
            )
        if self.track_search_px < self.inlier_px:
            raise ValueError("CourtConfig.track_search_px must be >= inlier_px")


@dataclass(frozen=True)
class CourtFit:
    """The court found in one frame.

    ``H`` (3, 3) court ground ``(x, y, 1)`` -> pinhole image (undistort seen pixels with ``k1``
    before using its inverse), normalised ``H[2, 2] = 1``; ``keypoints`` (14, 2) the
    ``KEYPOINTS`` in the image as seen (``k1`` applied; may lie outside the frame); ``k1`` the
    lens's radial term; ``camera`` the full camera or None; ``score`` the support (fraction of
    in-frame model-line samples on a ridge within the inlier distance); ``rms_px`` RMS of the
    inliers' distances to their lines; ``n_samples`` in-frame samples; ``lines_seen`` model
    lines with enough support; ``method`` "full", "tracked" or "carried"; ``width``/``height``
    of the frame.
    """

    H: FloatArray
    keypoints: FloatArray
    k1: float
    camera: Camera | None
    score: float
    rms_px: float
    n_samples: int
    lines_seen: int
    method: str
    width: int
    height: int

    def __post_init__(self) -> None:
        H = np.array(self.H, dtype=np.float64)
        kp = np.array(self.keypoints, dtype=np.float64)
        if H.shape != (3, 3) or not np.isfinite(H).all():
            raise ValueError(f"CourtFit.H must be a finite (3, 3) array, got shape {H.shape}")
        if kp.shape != (len(KEYPOINTS), 2):
            raise ValueError(f"CourtFit.keypoints must be (14, 2), got {kp.shape}")
        if self.method not in ("full", "tracked", "carried"):
            raise ValueError(f"CourtFit.method must be full/tracked/carried, got {self.method!r}")
        if self.camera is not None and not isinstance(self.camera, Camera):
            raise ValueError(f"CourtFit.camera must be a Camera or None, got {type(self.camera)}")
        H.flags.writeable = False
        kp.flags.writeable = False
        object.__setattr__(self, "H", H)
        object.__setattr__(self, "keypoints", kp)
        object.__setattr__(self, "k1", float(self.k1))

    def to_image(self, court_xy: FloatArray) -> FloatArray:
        """Court ground points (N, 2) -> pixels as seen (N, 2)."""
        return _project(self.H, self.k1, np.asarray(court_xy, np.float64), self.width, self.height)

    def to_court(self, uv: FloatArray) -> FloatArray:
        """Seen pixels (N, 2) -> court ground points (N, 2) (undistorted, then ``H^-1``)."""
        pts = undistort(np.asarray(uv, np.float64), self.k1, self.width, self.height)
        q = np.column_stack([pts, np.ones(len(pts))]) @ np.linalg.inv(self.H).T
        return q[:, :2] / q[:, 2:]


@dataclass
class CourtStats:
    """What a :class:`CourtTracker` did: frames seen, with a fit, and how each fit came about.

    ``fitted = full + tracked + carried``; ``failures`` counts the frames without a fit by
    reason (see ``FAILURE_REASONS``); ``full_searches`` counts every full search, failed or
    not, ``cuts`` the shot changes seen.
    """

    frames: int = 0
    fitted: int = 0
    full: int = 0
    tracked: int = 0
    carried: int = 0
    full_searches: int = 0
    cuts: int = 0
    failures: Counter = field(default_factory=Counter)

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in ("frames", "fitted", "full", "tracked", "carried")}
        out.update(full_searches=self.full_searches, cuts=self.cuts)
        out["failures"] = dict(self.failures)
        return out


# --- small geometric helpers -----------------------------------------------------------------


def _check_frame(bgr: NDArray, name: str = "bgr") -> NDArray[np.uint8]:
    img = np.asarray(bgr)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"{name} must be a BGR image (H, W, 3), got shape {img.shape}")
    if img.dtype != np.uint8:
        raise ValueError(f"{name} must be uint8, got {img.dtype}")
    if img.shape[0] < 90 or img.shape[1] < 160:
        raise ValueError(f"{name} is too small for court detection: {img.shape[1]}x{img.shape[0]}")
    return img


def _grey(bgr: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)


def _pinhole(H: FloatArray, pts: FloatArray) -> tuple[FloatArray, FloatArray]:
    q = pts @ H[:, :2].T + H[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return q[:, :2] / q[:, 2:], q[:, 2]


def _project(H: FloatArray, k1: float, pts: FloatArray, width: int, height: int) -> FloatArray:
    """Court points (N, 2) -> seen pixels (N, 2); NaN behind the camera or past the lens fold."""
    uv, w = _pinhole(H, pts)
    uv[~(w > 0)] = np.nan
    if k1 == 0.0:
        return uv
    return distort(uv, k1, width, height, allow_nan=True)


def _normaliser(width: int, height: int) -> tuple[FloatArray, FloatArray]:
    """Pixel -> centred unit coordinates (N) and back, for well-conditioned updates."""
    s = width / 2.0
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    N = np.array([[1 / s, 0, -cx / s], [0, 1 / s, -cy / s], [0, 0, 1.0]])
    Ninv = np.array([[s, 0, cx], [0, s, cy], [0, 0, 1.0]])
    return N, Ninv


def _normalise_h(H: FloatArray) -> FloatArray:
    return H / H[2, 2]


def _keypoints(H: FloatArray, k1: float, width: int, height: int) -> FloatArray:
    return _project(H, k1, np.asarray(KEYPOINTS), width, height)


def _plausible(H: FloatArray, width: int, height: int) -> bool:
    """The court in front of the camera, the right way round, seen from behind the near end."""
    uv, w = _pinhole(H, _CORNERS)
    if not (w > 0).all() or not np.isfinite(uv).all():
        return False
    far_w, near_w = uv[1, 0] - uv[0, 0], uv[3, 0] - uv[2, 0]
    far_v, near_v = uv[:2, 1].mean(), uv[2:, 1].mean()
    return bool(far_w > 0.03 * width and near_w > far_w * 1.02 and near_v > far_v + 0.03 * height)


# --- 1. line pixels --------------------------------------------------------------------------


@dataclass(frozen=True)
class LinePixels:
    """Court-line pixels of an image: ``u``, ``v`` (N,) pixel positions, ``theta`` (N,) the
    angle (radians, [0, pi)) of the line's normal, ``strength`` (N,) the ridge's curvature."""

    u: NDArray[np.int32]
    v: NDArray[np.int32]
    theta: FloatArray
    strength: FloatArray

    def masks(self, width: int, height: int) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
        """(height, width) uint8 masks of the pixels of near-horizontal lines (normal within
        45 degrees of vertical) and of the steeper ones."""
        across = np.abs(self.theta - math.pi / 2) < math.pi / 4
        out = []
        for sel in (across, ~across):
            m = np.zeros((height, width), np.uint8)
            m[self.v[sel], self.u[sel]] = 255
            out.append(m)
        return out[0], out[1]


def court_line_pixels(
    grey: NDArray[np.uint8], tau: int, threshold: float, min_curvature: float = 2.0
) -> LinePixels:
    """Thin bright line pixels of a grey image (H, W) uint8, with the direction of each line.

    Two tests, both needed: the pixel is brighter by more than ``threshold`` grey levels than
    both pixels ``tau`` to its left and right, or both ``tau`` above and below (a bright
    structure narrower than ``2 tau`` across: wide white shirts and boards fail); and the
    Hessian of the lightly blurred image is ridge-like there (strongly curved across,
    ``-lambda_min >= min_curvature``, and flat along, ``|lambda_max| < lambda_min / 2``: blobs
    such as heads, letters' dots and crowd speckle fail). The Hessian's eigenvector gives the
    line's normal.
    """
    g = np.asarray(grey)
    if g.ndim != 2 or g.dtype != np.uint8:
        raise ValueError(f"grey must be a (H, W) uint8 image, got {g.shape} {g.dtype}")
    tau = int(tau)
    if tau < 1 or 2 * tau >= min(g.shape):
        raise ValueError(f"tau must be >= 1 and smaller than half the image, got {tau}")
    if not (math.isfinite(threshold) and threshold >= 0):
        raise ValueError(f"threshold must be >= 0, got {threshold}")
    h, w = g.shape
    p = cv2.copyMakeBorder(g, tau, tau, tau, tau, cv2.BORDER_REPLICATE)
    centre = p[tau : tau + h, tau : tau + w]
    left, right = p[tau : tau + h, 0:w], p[tau : tau + h, 2 * tau :]
    up, down = p[0:h, tau : tau + w], p[2 * tau :, tau : tau + w]
    across_u = cv2.min(cv2.subtract(centre, left), cv2.subtract(centre, right))
    across_v = cv2.min(cv2.subtract(centre, up), cv2.subtract(centre, down))
    _, mask = cv2.threshold(cv2.max(across_u, across_v), float(threshold), 255, cv2.THRESH_BINARY)
    nz = cv2.findNonZero(mask)
    if nz is None:
        empty = np.zeros(0)
        return LinePixels(empty.astype(np.int32), empty.astype(np.int32), empty, empty)
    u, v = nz[:, 0, 0], nz[:, 0, 1]
    # Hessian only where the first test passed: a few per cent of the pixels.
    b = cv2.copyMakeBorder(cv2.GaussianBlur(g, (5, 5), 1.0), 1, 1, 1, 1, cv2.BORDER_REPLICATE)
    b = b.astype(np.float32)
    uu, vv = u + 1, v + 1
    c = b[vv, uu]
    ixx = b[vv, uu - 1] + b[vv, uu + 1] - 2 * c
    iyy = b[vv - 1, uu] + b[vv + 1, uu] - 2 * c
    ixy = (b[vv + 1, uu + 1] + b[vv - 1, uu - 1] - b[vv + 1, uu - 1] - b[vv - 1, uu + 1]) / 4
    half_trace = (ixx + iyy) / 2
    disc = np.sqrt(((ixx - iyy) / 2) ** 2 + ixy**2)
    lmin, lmax = half_trace - disc, half_trace + disc
    ridge = (-lmin >= min_curvature) & (np.abs(lmax) < 0.5 * -lmin)
    theta = (0.5 * np.arctan2(2 * ixy, ixx - iyy) + math.pi / 2) % math.pi
    return LinePixels(
        u[ridge].astype(np.int32),
        v[ridge].astype(np.int32),
        theta[ridge].astype(np.float64),
        (-lmin[ridge]).astype(np.float64),
    )


# --- 2. line candidates ----------------------------------------------------------------------


@dataclass(frozen=True)
class _ImageLine:
    line: FloatArray  # (3,) homogeneous, unit normal: a u + b v + c = 0
    votes: float  # pixels on it
    horizontal: bool


_THETA_STEP = math.radians(0.5)
_THETA_SPREAD = 6  # each pixel votes within +-3 degrees of its own normal


def _line_candidates(
    pix: LinePixels, width: int, height: int, config: CourtConfig, scale: float
) -> tuple[list[_ImageLine], list[_ImageLine]]:
    """Straight lines through the line pixels: a Hough transform in which each pixel votes
    only near its own direction (so speckle builds no lines), peaks merged into lines."""
    n_theta = int(round(math.pi / _THETA_STEP))
    diag = int(math.ceil(math.hypot(width, height)))
    if len(pix.u) == 0:
        return [], []
    # Centred coordinates keep rho small and its error from the angle step even.
    x = (pix.u - (width - 1) / 2.0).astype(np.float32)
    y = (pix.v - (height - 1) / 2.0).astype(np.float32)
    k0 = np.rint(pix.theta / _THETA_STEP).astype(np.int32)
    ks = (k0[:, None] + np.arange(-_THETA_SPREAD, _THETA_SPREAD + 1, dtype=np.int32)) % n_theta
    angles = np.arange(n_theta) * _THETA_STEP
    cos_t, sin_t = np.cos(angles).astype(np.float32), np.sin(angles).astype(np.float32)
    rho = x[:, None] * cos_t[ks] + y[:, None] * sin_t[ks]
    n_rho = 2 * diag + 1
    cell = ks * n_rho + (rho + (diag + 0.5)).astype(np.int32)  # rho + diag >= 0: floor = round
    acc = np.bincount(cell.ravel(), minlength=n_theta * n_rho)
    acc = acc.reshape(n_theta, n_rho).astype(np.float32)
    # Curved (distorted) and slightly wide lines spread over neighbouring bins.
    acc = cv2.GaussianBlur(acc, (5, 5), 0.8)
    peaks = (acc == cv2.dilate(acc, np.ones((9, 9), np.uint8))) & (
        acc >= config.hough_threshold * scale
    )
    kk, rr = np.nonzero(peaks)
    votes = acc[kk, rr]
    order = np.argsort(-votes)[:200]
    kept: list[tuple[float, float, float]] = []
    for i in order:
        t, r = kk[i] * _THETA_STEP, float(rr[i] - diag)
        # The same line found twice (a curved line's two halves): keep the stronger.
        if any(
            abs(math.remainder(t - t2, math.pi)) < math.radians(2.0)
            and abs(r - r2 * (1 if abs(t - t2) < math.pi / 2 else -1)) < 4.0 * scale
            for t2, r2, _ in kept
        ):
            continue
        kept.append((t, r, float(votes[i])))
    across, along = [], []
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    for t, r, vts in kept:
        a, b = math.cos(t), math.sin(t)
        line = np.array([a, b, -(r + a * cx + b * cy)])
        # Baselines and service lines stay within ~20 degrees of horizontal in a broadcast
        # view; sidelines are steeper than ~35 degrees.
        horizontal = abs(t - math.pi / 2) < math.radians(20.0)
        steep = abs(t - math.pi / 2) > math.radians(35.0)
        if horizontal or steep:
            (across if horizontal else along).append(_ImageLine(line, vts, horizontal))
    return across[: config.max_lines], along[: config.max_lines]


# --- 3. hypotheses ---------------------------------------------------------------------------


def _square_to_quad(q: FloatArray) -> FloatArray:
    """Homographies (K, 3, 3) taking the unit square's corners (0,0), (1,0), (0,1), (1,1) to
    the quadrilaterals q (K, 4, 2) given in that order (closed form)."""
    x0, y0 = q[:, 0, 0], q[:, 0, 1]
    x1, y1 = q[:, 1, 0], q[:, 1, 1]
    x2, y2 = q[:, 2, 0], q[:, 2, 1]
    x3, y3 = q[:, 3, 0], q[:, 3, 1]
    sx, sy = x0 - x1 - x2 + x3, y0 - y1 - y2 + y3
    dx1, dy1 = x1 - x3, y1 - y3
    dx2, dy2 = x2 - x3, y2 - y3
    den = dx1 * dy2 - dx2 * dy1
    with np.errstate(divide="ignore", invalid="ignore"):
        g = (sx * dy2 - dx2 * sy) / den
        h = (dx1 * sy - sx * dy1) / den
    H = np.empty((len(q), 3, 3))
    H[:, 0, 0], H[:, 0, 1], H[:, 0, 2] = x1 - x0 + g * x1, x2 - x0 + h * x2, x0
    H[:, 1, 0], H[:, 1, 1], H[:, 1, 2] = y1 - y0 + g * y1, y2 - y0 + h * y2, y0
    H[:, 2, 0], H[:, 2, 1], H[:, 2, 2] = g, h, 1.0
    return H


def _model_square_maps() -> FloatArray:
    """(M, 3, 3) court -> unit square maps of each admissible model rectangle."""
    m = _MODEL_PAIRS
    out = np.zeros((len(m), 3, 3))
    # x from x_left..x_right -> 0..1, y from y_far..y_near -> 0..1: an affine map.
    out[:, 0, 0] = 1.0 / (m[:, 3] - m[:, 2])
    out[:, 0, 2] = -m[:, 2] / (m[:, 3] - m[:, 2])
    out[:, 1, 1] = 1.0 / (m[:, 1] - m[:, 0])
    out[:, 1, 2] = -m[:, 0] / (m[:, 1] - m[:, 0])
    out[:, 2, 2] = 1.0
    return out


_MODEL_TO_SQUARE = _model_square_maps()


def _hypotheses(across: list[_ImageLine], along: list[_ImageLine], width: int, height: int):
    """All ordered line-correspondence homographies (K, 3, 3), court -> work image."""
    if len(across) < 2 or len(along) < 2:
        return np.zeros((0, 3, 3))
    la = np.array([c.line for c in across])
    lb = np.array([c.line for c in along])
    # Order across-lines top to bottom (v at the image's centre column) and along-lines left
    # to right (u at its centre row), the order of the model lines they may stand for.
    uc, vc = width / 2.0, height / 2.0
    va = -(la[:, 0] * uc + la[:, 2]) / la[:, 1]
    ub = -(lb[:, 1] * vc + lb[:, 2]) / lb[:, 0]
    la, lb = la[np.argsort(va)], lb[np.argsort(ub)]
    ia, ja = np.triu_indices(len(la), 1)
    ib, jb = np.triu_indices(len(lb), 1)

    def meet(p: FloatArray, q: FloatArray) -> FloatArray:
        x = np.cross(p, q)
        with np.errstate(divide="ignore", invalid="ignore"):
            return x[..., :2] / x[..., 2:]

    # Corners of each image quadrilateral: (far, left), (far, right), (near, left), (near, right)
    A, B = la[ia][:, None], la[ja][:, None]
    L, R = lb[ib][None], lb[jb][None]
    quad = np.stack([meet(A, L), meet(A, R), meet(B, L), meet(B, R)], axis=2)  # (Pa, Pb, 4, 2)
    quad = quad.reshape(-1, 4, 2)
    finite = np.isfinite(quad).all(axis=(1, 2))
    inside = (
        (quad[..., 0] > -1.5 * width).all(1)
        & (quad[..., 0] < 2.5 * width).all(1)
        & (quad[..., 1] > -1.5 * height).all(1)
        & (quad[..., 1] < 2.5 * height).all(1)
    )
    # The far edge above the near one, left of right at both ends.
    ordered = (quad[:, 0, 0] < quad[:, 1, 0]) & (quad[:, 2, 0] < quad[:, 3, 0])
    ordered &= (quad[:, 0, 1] < quad[:, 2, 1]) & (quad[:, 1, 1] < quad[:, 3, 1])
    quad = quad[finite & inside & ordered]
    if len(quad) == 0:
        return np.zeros((0, 3, 3))
    Q = _square_to_quad(quad)  # (P, 3, 3)
    H = Q[:, None] @ _MODEL_TO_SQUARE[None]  # (P, M, 3, 3)
    H = H.reshape(-1, 3, 3)
    return H[np.isfinite(H).all(axis=(1, 2))]


def _score(
    H: FloatArray,
    samples: FloatArray,
    across: NDArray[np.bool_],
    masks: tuple[NDArray[np.uint8], NDArray[np.uint8]],
) -> FloatArray:
    """Hits minus half the misses of projected model samples (S, 2) on the line masks:
    samples of lines across the court (``across`` (S,)) look in the first mask, the others
    in the second. (K,) scores."""
    h, w = masks[0].shape
    hom = np.column_stack([samples, np.ones(len(samples))]).T.astype(np.float32)
    q = H.astype(np.float32) @ hom  # (K, 3, S)
    z = q[:, 2]
    front = z > 1e-6
    zs = np.where(front, z, 1.0)
    u = np.rint(q[:, 0] / zs)
    v = np.rint(q[:, 1] / zs)
    inside = front & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    idx = np.where(inside, v * w + u, 0).astype(np.intp)
    hit_across = masks[0].ravel()[idx] > 0
    hit_along = masks[1].ravel()[idx] > 0
    hit = inside & np.where(across[None], hit_across, hit_along)
    return hit.sum(1) - 0.5 * (inside & ~hit).sum(1)


def _plausible_batch(H: FloatArray, width: int, height: int) -> NDArray[np.bool_]:
    q = H @ np.column_stack([_CORNERS, np.ones(4)]).T  # (K, 3, 4)
    w = q[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = q[:, 0] / w, q[:, 1] / w
    far_w, near_w = u[:, 1] - u[:, 0], u[:, 3] - u[:, 2]
    far_v, near_v = (v[:, 0] + v[:, 1]) / 2, (v[:, 2] + v[:, 3]) / 2
    ok = (w > 0).all(1) & (far_w > 0.03 * width) & (near_w > 1.02 * far_w)
    ok &= (near_v > far_v + 0.03 * height) & (near_w < 6.0 * width)
    ok &= np.isfinite(u).all(1) & np.isfinite(v).all(1)
    return ok & _metric_consistent(H, width, height)


def _metric_consistent(
    H: FloatArray, width: int, height: int, tol: float = 0.15
) -> NDArray[np.bool_]:
    """Whether each H (K, 3, 3) is a camera's view of a plane at all: with square pixels and
    the principal point at the centre, ``K^-1 H``'s first two columns must be orthogonal and
    of equal length for some focal length (in a sane range). A wrong line correspondence
    usually implies a sheared or stretched court and fails."""
    T = np.array([[1.0, 0, -(width - 1) / 2], [0, 1.0, -(height - 1) / 2], [0, 0, 1.0]])
    G = np.diag([1.0 / width, 1.0 / width, 1.0]) @ T @ H  # f comes out in units of the width
    h1, h2 = G[:, :, 0], G[:, :, 1]
    # omega = 1 / f^2 from both conditions, least squares:
    #   (h1x h2x + h1y h2y) omega + h1z h2z = 0,   (|h1xy|^2 - |h2xy|^2) omega + h1z^2 - h2z^2 = 0
    a1 = h1[:, 0] * h2[:, 0] + h1[:, 1] * h2[:, 1]
    b1 = h1[:, 2] * h2[:, 2]
    a2 = h1[:, 0] ** 2 + h1[:, 1] ** 2 - h2[:, 0] ** 2 - h2[:, 1] ** 2
    b2 = h1[:, 2] ** 2 - h2[:, 2] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        omega = -(a1 * b1 + a2 * b2) / (a1**2 + a2**2)
        # Focal length between a 90 and a 5 degree horizontal field of view.
        ok = (omega > 1.0 / (0.5 / math.tan(math.radians(2.5))) ** 2) & (omega < 4.0)
        om = np.where(ok, omega, 1.0)
        n1 = np.sqrt((h1[:, 0] ** 2 + h1[:, 1] ** 2) * om + h1[:, 2] ** 2)
        n2 = np.sqrt((h2[:, 0] ** 2 + h2[:, 1] ** 2) * om + h2[:, 2] ** 2)
        cos = (a1 * om + b1) / (n1 * n2)
        ok &= (np.abs(n1 / n2 - 1.0) < tol) & (np.abs(cos) < tol)
    return ok


# --- 4. refinement on the line pixels --------------------------------------------------------


@dataclass
class _Samples:
    court: FloatArray  # (N, 2) court points on the model lines
    line: NDArray[np.intp]  # (N,) index into _FIT_LINES


def _seg_point_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distances (N, L) of points p (N, 2) to segments a, b (L, 2)."""
    ab = b - a
    t = ((p[:, None] - a[None]) * ab[None]).sum(-1) / np.maximum((ab**2).sum(-1), 1e-12)[None]
    t = np.clip(t, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None] - closest, axis=-1)


def _make_samples(
    H: FloatArray, k1: float, width: int, height: int, spacing: float, clearance: float
) -> _Samples:
    """Samples along each projected model line, about ``spacing`` px apart, in the frame and
    at least ``clearance`` px from every other painted line (crossings spoil the profile)."""
    court_pts, line_idx = [], []
    # Line lengths in the pinhole image set the sample counts (the lens hardly changes them).
    ends, w_ends = _pinhole(H, _SEGMENTS.reshape(-1, 2))
    ends = ends.reshape(-1, 2, 2)
    front = (w_ends.reshape(-1, 2) > 0).all(1) & np.isfinite(ends).all(axis=(1, 2))
    lengths = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    for i, (a, b) in enumerate(_SEGMENTS):
        n = int(np.clip(lengths[i] / spacing, 4, 400)) if front[i] else 40
        s = (np.arange(n) + 0.5) / n
        court_pts.append(a + s[:, None] * (b - a))
        line_idx.append(np.full(n, i))
    court = np.vstack(court_pts)
    line = np.concatenate(line_idx)
    uv = _project(H, k1, court, width, height)
    margin = clearance + 2.0
    ok = np.isfinite(uv).all(1)
    ok &= (uv[:, 0] >= margin) & (uv[:, 0] <= width - 1 - margin)
    ok &= (uv[:, 1] >= margin) & (uv[:, 1] <= height - 1 - margin)
    # Distance to the other lines, in the pinhole image (close enough to the seen one here).
    pin, _ = _pinhole(H, court)
    seg_img = np.stack([_pinhole(H, _OBSTACLES[:, 0])[0], _pinhole(H, _OBSTACLES[:, 1])[0]], 1)
    own = _FIT_TO_ALL[line]
    good = ok.copy()
    if ok.any():
        dist = _seg_point_distance(pin[ok], seg_img[:, 0], seg_img[:, 1])
        dist[np.arange(len(dist)), own[ok]] = np.inf
        good[ok] = dist.min(1) > clearance
    return _Samples(court=court[good], line=line[good])


def _profiles(
    bgr: NDArray[np.uint8], uv: FloatArray, normal: FloatArray, radius: float, step: float
) -> tuple[FloatArray, FloatArray]:
    """Luminance profiles (N, M) across the lines at uv (N, 2) along normal (N, 2)."""
    s = np.arange(-radius, radius + 1e-9, step)
    pts = uv[:, None, :] + s[None, :, None] * normal[:, None, :]
    mx = pts[..., 0].astype(np.float32)
    my = pts[..., 1].astype(np.float32)
    samp = cv2.remap(bgr, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return cv2.cvtColor(samp, cv2.COLOR_BGR2GRAY).astype(np.float32), s


def _ridge_centres(
    prof: FloatArray, s: FloatArray, min_contrast: float, max_width: float
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Ridge centre offsets (N,) of profiles (N, M): midpoint of the half-maximum crossings."""
    N, M = prof.shape
    idx = np.arange(M)
    k = np.argmax(prof, axis=1)
    peak = prof[np.arange(N), k]
    left_min = np.where(idx[None] <= k[:, None], prof, np.inf).min(1)
    right_min = np.where(idx[None] >= k[:, None], prof, np.inf).min(1)
    base = np.maximum(left_min, right_min)
    half = (peak + base) / 2.0
    below = prof < half[:, None]
    li = np.where(below & (idx[None] < k[:, None]), idx[None], -1).max(1)
    ri = np.where(below & (idx[None] > k[:, None]), idx[None], M).min(1)
    valid = (li >= 0) & (ri < M) & (peak - base >= min_contrast)
    li_c, ri_c = np.clip(li, 0, M - 2), np.clip(ri, 1, M - 1)
    rows = np.arange(N)
    # Linear interpolation of each crossing between the samples that straddle it.
    f0, f1 = prof[rows, li_c], prof[rows, li_c + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        tl = li_c + (half - f0) / (f1 - f0)
        g0, g1 = prof[rows, ri_c - 1], prof[rows, ri_c]
        tr = ri_c - 1 + (half - g0) / (g1 - g0)
    step = s[1] - s[0]
    centre = s[0] + step * (tl + tr) / 2.0
    width = step * (tr - tl)
    valid &= np.isfinite(centre) & (width > 0) & (width <= max_width)
    return np.where(valid, centre, np.nan), valid


@dataclass
class _Layout:
    """Where a sample set falls in the frame for one ``H`` and ``k1``: the in-frame samples'
    seen positions ``uv`` (N, 2), unit normals (N, 2) and model lines (N,)."""

    uv: FloatArray
    normal: FloatArray
    line: NDArray[np.intp]


def _layout(samples: _Samples, H: FloatArray, k1: float, width: int, height: int) -> _Layout:
    # The local tangent of the (curved) seen line, from two nearby court points.
    n = len(samples.court)
    ahead = samples.court + _DIRECTIONS[samples.line]
    both = _project(H, k1, np.vstack([samples.court, ahead]), width, height)
    uv, tangent = both[:n], both[n:] - both[:n]
    with np.errstate(invalid="ignore", divide="ignore"):
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    inframe = np.isfinite(uv).all(1) & np.isfinite(normal).all(1)
    inframe &= (uv[:, 0] >= 1) & (uv[:, 0] <= width - 2)
    inframe &= (uv[:, 1] >= 1) & (uv[:, 1] <= height - 2)
    return _Layout(uv[inframe], normal[inframe], samples.line[inframe])


def _measure(
    bgr: NDArray[np.uint8],
    samples: _Samples | _Layout,
    H: FloatArray,
    k1: float,
    radius: float,
    config: CourtConfig,
    scale: float,
) -> tuple[FloatArray, NDArray[np.intp], NDArray[np.intp]]:
    """Ridge centres found near the projected samples: points (n, 2) and their model line
    (n,), and the model line of every sample in the frame (N,). ``samples`` may be a layout
    already computed for this ``H`` and ``k1``."""
    h, w = bgr.shape[:2]
    lay = samples if isinstance(samples, _Layout) else _layout(samples, H, k1, w, h)
    if len(lay.uv) == 0:
        return np.zeros((0, 2)), np.zeros(0, np.intp), lay.line
    prof, s = _profiles(bgr, lay.uv, lay.normal, radius, 0.5)
    offset, valid = _ridge_centres(prof, s, config.min_contrast, max_width=max(2.0 * radius, 4.0))
    pts = lay.uv[valid] + offset[valid, None] * lay.normal[valid]
    return pts, lay.line[valid], lay.line


class _Refiner:
    """Robust Gauss-Newton over ``H`` (8 parameters) and ``k1``, on point-to-line distances.

    Each step relinearises at the current ``H``: in centred unit image coordinates ``p_n``
    (``N``), ``H <- N^-1 (I + D) N H`` with ``D`` holding the 8 parameters (``D[2, 2] = 0``),
    so a model line ``m`` (in those coordinates) becomes ``(I + D)^-T m`` and its algebraic
    distance to ``p_n`` changes by ``-m^T D p_n``. The lines' normalisation (which turns that
    into pixels) is held within a step, the usual Gauss-Newton shortcut for line distances.
    """

    def __init__(self, width: int, height: int, config: CourtConfig, scale: float):
        self.width, self.height, self.config, self.scale = width, height, config, scale
        self.N, self.Ninv = _normaliser(width, height)
        self.half = width / 2.0
        self.c = np.array([(width - 1) / 2.0, (height - 1) / 2.0])
        self.k_lim = max(-1.0 / (3.0 * _max_r2(width, height)) * 0.95, -0.15)

    def _lines(self, H: FloatArray) -> FloatArray | None:
        """Model lines in centred unit coordinates (L, 3), scaled to unit normals."""
        try:
            M = np.linalg.inv(self.N @ H)
        except np.linalg.LinAlgError:
            return None
        m = _MODEL_LINES @ M
        norm = np.linalg.norm(m[:, :2], axis=1, keepdims=True)
        if not np.isfinite(m).all() or (norm <= 0).any():
            return None
        return m / norm

    def _undistorted(self, pts: FloatArray, k1: float) -> tuple[FloatArray, FloatArray]:
        """Centred unit coordinates of the undistorted points, and their derivative in k1."""
        d = (pts - self.c) / self.half
        r2 = (d**2).sum(1, keepdims=True)
        return d * (1.0 + k1 * r2), d * r2

    def residuals(
        self, H: FloatArray, k1: float, pts: FloatArray, line: NDArray[np.intp]
    ) -> FloatArray:
        """Signed distances (n,) in pixels of the undistorted points to their model line."""
        m = self._lines(H)
        if m is None:
            return np.full(len(pts), np.inf)
        pn, _ = self._undistorted(pts, k1)
        ml = m[line]
        return self.half * (ml[:, 0] * pn[:, 0] + ml[:, 1] * pn[:, 1] + ml[:, 2])

    def fit(
        self,
        H0: FloatArray,
        k1_0: float,
        pts: FloatArray,
        line: NDArray[np.intp],
        k1_prior: float,
        k1_sigma: float,
        fit_k1: bool,
        iterations: int = 8,
    ) -> tuple[FloatArray, float]:
        n_par = 9 if fit_k1 else 8
        huber = self.config.huber_px * self.scale
        # A pixel-scale weight for the prior: one sigma off costs like a half-pixel residual.
        prior_w = 0.5 * self.scale / k1_sigma
        H, k1 = _normalise_h(H0), float(k1_0)
        J = np.empty((len(pts), n_par))
        for _ in range(iterations):
            m = self._lines(H)
            if m is None:
                break
            pn, dpn = self._undistorted(pts, k1)
            ml = m[line]
            r = self.half * (ml[:, 0] * pn[:, 0] + ml[:, 1] * pn[:, 1] + ml[:, 2])
            # d r / d D[i, j] = -half * m_i * p_j with p = (pn_x, pn_y, 1)
            for i in range(3):
                for j in range(3):
                    k = 3 * i + j
                    if k == 8:
                        break
                    pj = pn[:, j] if j < 2 else 1.0
                    J[:, k] = -self.half * ml[:, i] * pj
            if fit_k1:
                J[:, 8] = self.half * (ml[:, 0] * dpn[:, 0] + ml[:, 1] * dpn[:, 1])
            a = np.abs(r)
            w = np.where(a <= huber, 1.0, huber / np.maximum(a, 1e-12))
            # Far outliers (a player on the line, a logo) get no say at all.
            w[a > 6.0 * huber] = 0.0
            Jw = J * w[:, None]
            JTJ = Jw.T @ J
            JTr = Jw.T @ r
            if fit_k1:
                JTJ[8, 8] += prior_w**2
                JTr[8] += prior_w**2 * (k1 - k1_prior)
            JTJ += np.eye(n_par) * 1e-9 * max(np.trace(JTJ), 1e-12)
            try:
                delta = np.linalg.solve(JTJ, -JTr)
            except np.linalg.LinAlgError:
                break
            D = np.eye(3)
            D.ravel()[:8] += delta[:8]
            H = _normalise_h(self.Ninv @ D @ self.N @ H)
            if fit_k1:
                k1 = float(np.clip(k1 + delta[8], self.k_lim, 0.15))
            if np.abs(delta[:8]).max() < 1e-7:
                break
        return H, k1


def _max_r2(width: int, height: int) -> float:
    """Largest r^2 of the lens model inside a frame (at its corners)."""
    return ((width - 1) ** 2 + (height - 1) ** 2) / 4.0 / (width / 2.0) ** 2


def _check_k1(k1: float, width: int, height: int, name: str = "k1") -> None:
    """A usable lens term: finite, and one-to-one over the frame (1 + 3 k1 r^2 > 0)."""
    if not (isinstance(k1, int | float) and math.isfinite(k1)):
        raise ValueError(f"{name} must be a finite number, got {k1!r}")
    if 1.0 + 3.0 * k1 * _max_r2(width, height) <= 0.0 or abs(k1) > 0.5:
        raise ValueError(f"{name} = {k1} is no lens of a {width}x{height} frame")


@dataclass
class _Outcome:
    H: FloatArray
    k1: float
    support: float
    rms: float
    n_samples: int
    lines_seen: int
    reason: str | None  # None when accepted


def _refine(
    bgr: NDArray[np.uint8],
    H0: FloatArray,
    k1_0: float,
    config: CourtConfig,
    radii: tuple[float, ...],
    k1_prior: float,
    k1_sigma: float,
    samples: _Samples | None = None,
) -> _Outcome:
    """Measure-and-fit rounds from ``H0`` (one per search radius), then the acceptance test.

    Without ``samples`` a fresh sample set is laid out for each round's projection; a given
    one (the tracker's, for a small motion) serves every round.
    """
    h, w = bgr.shape[:2]
    scale = w / _REFERENCE_WIDTH
    refiner = _Refiner(w, h, config, scale)
    H, k1 = H0, k1_0
    spacing = config.sample_spacing_px * scale
    pts = np.zeros((0, 2))
    line = np.zeros(0, np.intp)
    line_in = np.zeros(0, np.intp)
    fixed = samples is not None
    for radius_px in radii:
        radius = radius_px * scale
        if not fixed:
            samples = _make_samples(H, k1, w, h, spacing, clearance=radius + 2.0 * scale)
        assert samples is not None
        pts, line, line_in = _measure(bgr, samples, H, k1, radius, config, scale)
        if len(pts) < 12:
            return _Outcome(H, k1, 0.0, math.inf, len(line_in), 0, "low_support")
        H_new, k1_new = refiner.fit(
            H, k1, pts, line, k1_prior, k1_sigma, fit_k1=config.fit_k1 and len(pts) >= 40
        )
        if not _plausible(H_new, w, h):
            return _Outcome(H, k1, 0.0, math.inf, len(line_in), 0, "degenerate")
        H, k1 = H_new, k1_new
    return _accept_test(refiner, H, k1, pts, line, line_in, config, scale)


def _accept_test(
    refiner: _Refiner,
    H: FloatArray,
    k1: float,
    pts: FloatArray,
    line: NDArray[np.intp],
    line_in: NDArray[np.intp],
    config: CourtConfig,
    scale: float,
) -> _Outcome:
    """Support, residual and seen lines of a fit, judged against the config."""
    r = refiner.residuals(H, k1, pts, line)
    inlier = np.abs(r) <= config.inlier_px * scale
    n_in = len(line_in)
    support = float(inlier.sum()) / max(n_in, 1)
    rms = float(np.sqrt(np.mean(r[inlier] ** 2))) if inlier.any() else math.inf
    total = np.bincount(line_in, minlength=len(_FIT_LINES))
    hits = np.bincount(line[inlier], minlength=len(_FIT_LINES))
    # A model line is seen when at least a third of its in-frame samples (and 4) hold.
    seen = (hits >= 4) & (hits >= total / 3.0)
    lines_seen = int(seen.sum())
    across, along = int((seen & _IS_ACROSS).sum()), int((seen & ~_IS_ACROSS).sum())
    reason = None
    if support < config.min_support:
        reason = "low_support"
    elif lines_seen < config.min_model_lines or across < 2 or along < 2:
        reason = "few_model_lines"
    elif rms > config.max_rms_px * scale:
        reason = "high_residual"
    return _Outcome(H, k1, support, rms, n_in, lines_seen, reason)


# --- 5./6. the fit, the camera ---------------------------------------------------------------


def _camera_full(H: FloatArray, k1: float, width: int, height: int) -> Camera | None:
    """The camera implied by ``H`` (square pixels, centred principal point), or None."""
    ground = np.column_stack([KEYPOINTS, np.zeros(len(KEYPOINTS))])
    uv = _keypoints(H, k1, width, height)
    ok = np.isfinite(uv).all(1)
    if ok.sum() < 6:
        return None
    try:
        return calibrate_camera(ground[ok], uv[ok], width, height, k1=k1).camera
    except ValueError:
        return None


def _camera_follow(previous: Camera, H: FloatArray, k1: float) -> Camera | None:
    """The camera with ``previous``'s centre whose ground homography is ``H``.

    ``H ~ K R [e1 e2 -C]``, so with the centre ``C`` held, ``K R ~ H [e1 e2 -C]^-1`` and
    ``P = K R [I | -C]``: exact for a camera that pans, tilts and zooms about a fixed centre.
    """
    C = previous.centre
    M = np.column_stack([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], -C])
    try:
        KR = H @ np.linalg.inv(M)
        P = KR @ np.column_stack([np.eye(3), -C])
        return Camera.from_projection(P, previous.width, previous.height, k1=k1)
    except (ValueError, np.linalg.LinAlgError):
        return None


def _fit_from(
    out: _Outcome, method: str, camera: Camera | None, width: int, height: int
) -> CourtFit:
    return CourtFit(
        H=out.H,
        keypoints=_keypoints(out.H, out.k1, width, height),
        k1=out.k1,
        camera=camera,
        score=out.support,
        rms_px=out.rms,
        n_samples=out.n_samples,
        lines_seen=out.lines_seen,
        method=method,
        width=width,
        height=height,
    )


def _line_hypotheses(bgr: NDArray[np.uint8], config: CourtConfig) -> tuple[list[FloatArray], str]:
    """Steps 1-3: the best few distinct court placements (3, 3) in the frame's seen pixels
    (straight-line approximation), or none and the reason."""
    h, w = bgr.shape[:2]
    grey = _grey(bgr)
    work_scale = min(1.0, config.work_width / w)
    work = grey
    if work_scale < 1.0:
        size = (round(w * work_scale), round(h * work_scale))
        work = cv2.resize(grey, size, interpolation=cv2.INTER_AREA)
        work_scale = work.shape[1] / w
    wh, ww = work.shape
    s_work = ww / _REFERENCE_WIDTH
    tau = max(2, round(config.ridge_tau_px * s_work))
    pix = court_line_pixels(work, tau, config.ridge_threshold)
    across, along = _line_candidates(pix, ww, wh, config, s_work)
    if len(across) < 2 or len(along) < 2:
        return [], "few_lines"
    Hs = _hypotheses(across, along, ww, wh)
    if len(Hs) == 0:
        return [], "no_hypothesis"
    Hs = Hs * np.sign(Hs[:, 2:3, 2:3])
    Hs = Hs[_plausible_batch(Hs, ww, wh)]
    if len(Hs) == 0:
        return [], "no_hypothesis"
    kernel = np.ones((5, 5), np.uint8)
    masks = tuple(cv2.dilate(m, kernel) for m in pix.masks(ww, wh))
    coarse = _score(Hs, _COARSE_SAMPLES, _COARSE_ACROSS, masks)
    Hs = Hs[np.argsort(-coarse)[:60]]
    fine = _score(Hs, _FINE_SAMPLES, _FINE_ACROSS, masks)
    # Work pixel u is frame pixel (u + 0.5) / s - 0.5 (pixel centres at integers).
    s_inv = 1.0 / work_scale
    back = np.array([[s_inv, 0, 0.5 * s_inv - 0.5], [0, s_inv, 0.5 * s_inv - 0.5], [0, 0, 1]])
    # Distinct candidates only: two placements whose keypoints agree are the same one.
    picked: list[FloatArray] = []
    picked_kp: list[FloatArray] = []
    for i in np.argsort(-fine):
        kp, _ = _pinhole(Hs[i], np.asarray(KEYPOINTS))
        if any(np.nanmax(np.abs(kp - q)) < 4.0 * s_work for q in picked_kp):
            continue
        picked.append(back @ Hs[i])
        picked_kp.append(kp)
        if len(picked) >= config.n_refine:
            break
    return picked, "accepted"


def _full_search(
    bgr: NDArray[np.uint8],
    config: CourtConfig,
    k1_hint: float | None,
    extra: list[FloatArray] | None = None,
) -> tuple[_Outcome | None, str]:
    """Steps 1-5 on a frame; ``extra`` placements (seen pixels) are refined first."""
    h, w = bgr.shape[:2]
    picked, reason = _line_hypotheses(bgr, config)
    picked = list(extra or []) + picked
    if not picked:
        return None, reason
    k1_0 = config.k1_prior if k1_hint is None else float(k1_hint)
    # Rank the candidates on one measure-and-fit round, finish only the best two.
    first: list[_Outcome] = []
    for Hd in picked:
        H0 = _undistorted_start(Hd, k1_0, w, h)
        if H0 is None:
            continue
        out = _refine(bgr, H0, k1_0, config, (config.search_px,), config.k1_prior, config.k1_sigma)
        first.append(out)
    if not first:
        return None, "no_hypothesis"
    first.sort(key=lambda o: -o.support * o.n_samples)
    best: _Outcome | None = None
    for out0 in first[:2]:
        if out0.reason == "degenerate" or not np.isfinite(out0.rms):
            continue
        out = _refine(bgr, out0.H, out0.k1, config, (4.0, 2.5), config.k1_prior, config.k1_sigma)
        if best is None or _better(out, best):
            best = out
    if best is None:
        return None, first[0].reason or "low_support"
    return best, best.reason or "accepted"


def _better(a: _Outcome, b: _Outcome) -> bool:
    """Rank outcomes: accepted first, then by supported samples."""
    if (a.reason is None) != (b.reason is None):
        return a.reason is None
    return a.support * a.n_samples > b.support * b.n_samples


def _undistorted_start(Hd: FloatArray, k1: float, width: int, height: int) -> FloatArray | None:
    """Pinhole ``H`` whose distorted image matches ``Hd`` at the court's corners."""
    seen, w = _pinhole(Hd, _CORNERS)
    if not (w > 0).all() or not np.isfinite(seen).all():
        return None
    pin = undistort(seen, k1, width, height)
    H = cv2.getPerspectiveTransform(_CORNERS.astype(np.float32), pin.astype(np.float32))
    if H is None or not np.isfinite(H).all():
        return None
    return _normalise_h(H.astype(np.float64))


def detect_court_verbose(
    bgr: NDArray,
    config: CourtConfig | None = None,
    k1_hint: float | None = None,
    keypoint_model: KeypointModel | None = None,
) -> tuple[CourtFit | None, str]:
    """:func:`detect_court` with the reason: ``(fit, "accepted")`` or ``(None, reason)``."""
    config = config or CourtConfig()
    img = _check_frame(bgr)
    h, w = img.shape[:2]
    if k1_hint is not None:
        _check_k1(k1_hint, w, h, "k1_hint")
    extra = []
    if keypoint_model is not None:
        H_net = keypoint_model.placement(img)
        if H_net is not None:
            extra.append(H_net)
    out, reason = _full_search(img, config, k1_hint, extra)
    if out is None or out.reason is not None:
        return None, reason if out is None else str(out.reason)
    camera = _camera_full(out.H, out.k1, w, h) if config.camera else None
    return _fit_from(out, "full", camera, w, h), "accepted"


def detect_court(
    bgr: NDArray,
    config: CourtConfig | None = None,
    k1_hint: float | None = None,
    keypoint_model: KeypointModel | None = None,
) -> CourtFit | None:
    """Find the court in a BGR frame (H, W, 3) uint8 by a full search; None when none is found.

    ``k1_hint`` starts the lens term from a known value (e.g. the clip's) instead of
    ``config.k1_prior``. ``keypoint_model`` (see :func:`load_keypoint_model`) adds the
    placement its keypoints give to the candidates (the line search still runs, and the
    same refinement and acceptance test judge both).
    """
    return detect_court_verbose(bgr, config, k1_hint, keypoint_model)[0]


def refine_court(
    bgr: NDArray,
    H: FloatArray,
    k1: float,
    config: CourtConfig | None = None,
    search_px: float | None = None,
) -> tuple[CourtFit | None, str]:
    """Refine a court fit from a nearby ``H`` (3, 3) and ``k1`` (e.g. the previous frame's).

    Returns ``(fit, "accepted")`` or ``(None, reason)``; the camera is left None (the
    tracker follows it).
    """
    config = config or CourtConfig()
    img = _check_frame(bgr)
    Hm = np.asarray(H, np.float64)
    if Hm.shape != (3, 3) or not np.isfinite(Hm).all():
        raise ValueError(f"H must be a finite (3, 3) array, got shape {Hm.shape}")
    h, w = img.shape[:2]
    _check_k1(k1, w, h)
    radius = config.track_search_px if search_px is None else float(search_px)
    out = _refine(img, _normalise_h(Hm), float(k1), config, (radius, 2.5), k1, 0.004)
    if out.reason is not None:
        return None, out.reason
    return _fit_from(out, "tracked", None, w, h), "accepted"


# --- the tracker -----------------------------------------------------------------------------


def _thumbnail(bgr: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Grey image at a quarter of the size (bilinear: cheap; the aliasing is harmless for cut
    detection and coarse registration)."""
    h, w = bgr.shape[:2]
    small = cv2.resize(bgr, (w // 4, h // 4), interpolation=cv2.INTER_LINEAR)
    return cv2.cvtColor(small, cv2.COLOR_BGR2GRAY)


class CourtTracker:
    """Court fits over a video, frame by frame, searching in full only when it must.

    ``keypoint_model`` (optional) joins every full search. ``update(frame_index, bgr)``
    returns the frame's :class:`CourtFit` or None; ``stats`` (a
    :class:`CourtStats`) counts what happened; ``last_reason`` says why the last frame has the
    fit it has ("accepted", "carried", "tracked", or a failure reason).
    """

    def __init__(
        self, config: CourtConfig | None = None, keypoint_model: KeypointModel | None = None
    ) -> None:
        self.config = config or CourtConfig()
        self.keypoint_model = keypoint_model
        self.stats = CourtStats()
        self.last_reason = ""
        self._fit: CourtFit | None = None
        self._samples: _Samples | None = None
        self._samples_kp: FloatArray | None = None
        self._layout: _Layout | None = None
        self._layout_key: tuple | None = None
        self._thumb: NDArray[np.uint8] | None = None
        self._k1: float | None = None
        self._last_search = -(10**9)
        self._last_frame: int | None = None

    def reset(self) -> None:
        """Forget the current fit (e.g. at a known cut); the next frame searches in full."""
        self._fit = None
        self._samples = None

    def update(self, frame_index: int, bgr: NDArray) -> CourtFit | None:
        img = _check_frame(bgr)
        if isinstance(frame_index, bool) or int(frame_index) != frame_index:
            raise ValueError(f"frame_index must be an integer, got {frame_index!r}")
        frame_index = int(frame_index)
        if self._last_frame is not None and frame_index <= self._last_frame:
            raise ValueError(
                f"frame_index must increase, got {frame_index} after {self._last_frame}"
            )
        self._last_frame = frame_index
        self.stats.frames += 1
        thumb = _thumbnail(img)
        prev_thumb = self._thumb
        self._thumb = thumb
        cut = False
        if prev_thumb is not None and prev_thumb.shape == thumb.shape:
            change = cv2.norm(prev_thumb, thumb, cv2.NORM_L1) / thumb.size
            cut = change > self.config.cut_threshold
        elif prev_thumb is not None:
            cut = True
        if cut:
            self.stats.cuts += 1
            self.reset()
        if self._fit is not None and (self._fit.width, self._fit.height) != img.shape[1::-1]:
            self.reset()

        if self._fit is not None:
            fit = self._track(img)
            if fit is None and prev_thumb is not None:
                fit = self._track_shifted(img, prev_thumb, thumb)
            if fit is not None:
                return self._accept(fit)

        # Full search: at a cut, after losing the track, or every retry_interval frames.
        lost = self._fit is not None
        due = frame_index - self._last_search >= self.config.retry_interval
        if not (cut or lost or due):
            return self._fail("waiting")
        self._fit = None
        self._last_search = frame_index
        self.stats.full_searches += 1
        fit, reason = detect_court_verbose(img, self.config, self._k1, self.keypoint_model)
        if fit is None:
            return self._fail(reason)
        self._samples = None
        return self._accept(fit)

    # -- internals

    def _accept(self, fit: CourtFit) -> CourtFit:
        self._fit = fit
        self.stats.fitted += 1
        setattr(self.stats, fit.method, getattr(self.stats, fit.method) + 1)
        self.last_reason = "accepted" if fit.method == "full" else fit.method
        if fit.method != "carried":
            # The lens is the same all clip long: keep a slow running estimate as the prior.
            self._k1 = fit.k1 if self._k1 is None else 0.8 * self._k1 + 0.2 * fit.k1
        return fit

    def _fail(self, reason: str) -> None:
        self.stats.failures[reason] += 1
        self.last_reason = reason
        return None

    def _samples_for(self, fit: CourtFit) -> _Samples:
        """Reuse the sample set while the view has not changed much (it costs ~1 ms)."""
        kp = fit.keypoints
        if (
            self._samples is None
            or self._samples_kp is None
            or not np.isfinite(kp).all()
            or np.nanmax(np.abs(kp - self._samples_kp)) > 15.0 * fit.width / _REFERENCE_WIDTH
        ):
            scale = fit.width / _REFERENCE_WIDTH
            self._samples = _make_samples(
                fit.H,
                fit.k1,
                fit.width,
                fit.height,
                self.config.sample_spacing_px * scale,
                clearance=(self.config.track_search_px + 2.0) * scale,
            )
            self._samples_kp = kp
        return self._samples

    def _layout_for(
        self, samples: _Samples, H: FloatArray, k1: float, width: int, height: int
    ) -> _Layout:
        """The samples' layout for ``H``, reused while the fit is carried (no lens math)."""
        key = (id(samples), H.tobytes(), k1, width, height)
        if self._layout_key != key or self._layout is None:
            self._layout = _layout(samples, H, k1, width, height)
            self._layout_key = key
        return self._layout

    def _track(self, img: NDArray[np.uint8], H_start: FloatArray | None = None) -> CourtFit | None:
        """Carry the fit forward if the lines have not moved, else refine from it."""
        fit = self._fit
        assert fit is not None
        cfg = self.config
        h, w = img.shape[:2]
        scale = w / _REFERENCE_WIDTH
        samples = self._samples_for(fit)
        H0 = fit.H if H_start is None else H_start
        radius = cfg.track_search_px * scale
        layout = self._layout_for(samples, H0, fit.k1, w, h)
        pts, line, line_in = _measure(img, layout, H0, fit.k1, radius, cfg, scale)
        n_in = len(line_in)
        if n_in == 0 or len(pts) < max(12, 0.3 * n_in):
            return None
        refiner = _Refiner(w, h, cfg, scale)
        if H_start is None:
            # One robust step with the lens held estimates the motion the lines show since
            # the fit; the keypoints' pinhole displacement measures it (the lens changes it
            # by a few per cent at most).
            H1, _ = refiner.fit(H0, fit.k1, pts, line, fit.k1, 1.0, fit_k1=False, iterations=1)
            kp0, _ = _pinhole(fit.H, np.asarray(KEYPOINTS))
            kp1, _ = _pinhole(H1, np.asarray(KEYPOINTS))
            seen = fit.keypoints
            vis = np.isfinite(seen).all(1) & (seen[:, 0] >= 0) & (seen[:, 0] <= w - 1)
            vis &= (seen[:, 1] >= 0) & (seen[:, 1] <= h - 1)
            if vis.any() and np.abs(kp1[vis] - kp0[vis]).max() < cfg.carry_px * scale:
                out = _accept_test(refiner, fit.H, fit.k1, pts, line, line_in, cfg, scale)
                if out.reason is None:
                    return dataclasses.replace(fit, method="carried", score=out.support)
        # A few robust steps with the lens held: the motion the lines show since the fit.
        H1, _ = refiner.fit(H0, fit.k1, pts, line, fit.k1, 1.0, fit_k1=False, iterations=3)
        # Refit on a narrow search about the moved lines, the lens free about the clip's.
        pts, line, line_in = _measure(img, samples, H1, fit.k1, 2.5 * scale, cfg, scale)
        if len(pts) < 12:
            return None
        H2, k12 = refiner.fit(
            H1, fit.k1, pts, line, self._k1 or fit.k1, 0.004,
            fit_k1=cfg.fit_k1 and len(pts) >= 40, iterations=4,
        )  # fmt: skip
        if not _plausible(H2, w, h):
            return None
        out = _accept_test(refiner, H2, k12, pts, line, line_in, cfg, scale)
        if out.reason is not None:
            return None
        camera = None
        if cfg.camera and fit.camera is not None:
            camera = _camera_follow(fit.camera, out.H, out.k1)
        return _fit_from(out, "tracked", camera, w, h)

    def _track_shifted(
        self, img: NDArray[np.uint8], prev: NDArray[np.uint8], cur: NDArray[np.uint8]
    ) -> CourtFit | None:
        """After a fast pan: shift the previous fit by the frames' phase correlation, refine."""
        fit = self._fit
        assert fit is not None
        window = cv2.createHanningWindow(prev.shape[::-1], cv2.CV_32F)
        (dx, dy), response = cv2.phaseCorrelate(
            prev.astype(np.float32), cur.astype(np.float32), window
        )
        if response < 0.05:
            return None
        sx = img.shape[1] / cur.shape[1]
        sy = img.shape[0] / cur.shape[0]
        T = np.array([[1.0, 0.0, dx * sx], [0.0, 1.0, dy * sy], [0.0, 0.0, 1.0]])
        return self._track(img, H_start=_normalise_h(T @ fit.H))


# --- optional: a user's keypoint network ---------------------------------------------------

# The public TennisCourtDetector layout: VGG-like encoder-decoder of 3x3 conv blocks (conv,
# ReLU, batch norm), input BGR / 255 at 640x360, 15 sigmoid heatmaps at the same size.
_NET_CHANNELS = (
    (3, 64), (64, 64), "pool", (64, 128), (128, 128), "pool", (128, 256), (256, 256),
    (256, 256), "pool", (256, 512), (512, 512), (512, 512), "up", (512, 256), (256, 256),
    (256, 256), "up", (256, 128), (128, 128), "up", (128, 64), (64, 64), (64, 15),
)  # fmt: skip
_NET_INPUT = (640, 360)
# Its heatmaps come in the order: far baseline (left, right), near baseline (left, right),
# left singles sideline (far, near), right singles sideline (far, near), far service line
# (left, right), near service line (left, right), centre line (far T, near T).
_NET_TO_KEYPOINTS = np.array([0, 1, 2, 3, 4, 6, 5, 7, 8, 9, 10, 11, 12, 13])


def _build_keypoint_net(out_channels: int = 15):
    """The network (torch ``nn.Module``); parameter names match the public checkpoints."""
    import torch
    from torch import nn

    class _Block(nn.Module):
        def __init__(self, c_in: int, c_out: int) -> None:
            super().__init__()
            self.block = nn.Sequential(
                nn.Conv2d(c_in, c_out, 3, padding=1), nn.ReLU(), nn.BatchNorm2d(c_out)
            )

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.block(x)

    class _Net(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.steps: list[str] = []
            k = 0
            for spec in _NET_CHANNELS:
                if spec == "pool":
                    self.steps.append("pool")
                elif spec == "up":
                    self.steps.append("up")
                else:
                    k += 1
                    c_in, c_out = spec
                    setattr(self, f"conv{k}", _Block(c_in, out_channels if k == 18 else c_out))
                    self.steps.append(f"conv{k}")

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            for step in self.steps:
                if step == "pool":
                    x = nn.functional.max_pool2d(x, 2)
                elif step == "up":
                    x = nn.functional.interpolate(x, scale_factor=2.0, mode="nearest")
                else:
                    x = getattr(self, step)(x)
            return x

    return _Net()


def _heatmap_peaks(heatmaps: FloatArray, threshold: float) -> tuple[FloatArray, FloatArray]:
    """Sub-pixel peaks (K, 2) ``(u, v)`` of heatmaps (K, H, W) in [0, 1] and their heights
    (K,); NaN where the peak is below ``threshold``. The peak is the centroid of the values
    above half the peak height within 5 px of the maximum."""
    K, H, W = heatmaps.shape
    out = np.full((K, 2), np.nan)
    height = heatmaps.reshape(K, -1).max(1)
    for k in range(K):
        if not height[k] >= threshold:
            continue
        v, u = np.unravel_index(int(np.argmax(heatmaps[k])), (H, W))
        v0, v1, u0, u1 = max(v - 5, 0), min(v + 6, H), max(u - 5, 0), min(u + 6, W)
        patch = heatmaps[k, v0:v1, u0:u1]
        wgt = np.where(patch >= height[k] / 2, patch, 0.0)
        vv, uu = np.mgrid[v0:v1, u0:u1]
        out[k] = [(wgt * uu).sum() / wgt.sum(), (wgt * vv).sum() / wgt.sum()]
    return out, height


class KeypointModel:
    """A user's TennisCourtDetector-style court keypoint network (torch, CPU).

    ``predict(bgr)`` gives the 14 keypoints (14, 2) in the frame's pixels, in ``KEYPOINTS``
    order (NaN where a heatmap has no peak above ``threshold``) and their heatmap peaks (14,);
    ``placement(bgr)`` the court placement (3, 3, court -> seen pixels) they imply, or None.
    """

    def __init__(self, net, path: str, threshold: float = 0.67) -> None:
        self.net = net.eval()
        self.path = path
        self.threshold = float(threshold)

    def predict(self, bgr: NDArray) -> tuple[FloatArray, FloatArray]:
        import torch

        img = _check_frame(bgr)
        h, w = img.shape[:2]
        small = cv2.resize(img, _NET_INPUT, interpolation=cv2.INTER_LINEAR)
        x = torch.from_numpy(small.astype(np.float32).transpose(2, 0, 1) / 255.0)[None]
        with torch.inference_mode():
            heat = torch.sigmoid(self.net(x))[0].numpy().astype(np.float64)
        peaks, height = _heatmap_peaks(heat[:14][_NET_TO_KEYPOINTS], self.threshold)
        sx, sy = w / _NET_INPUT[0], h / _NET_INPUT[1]
        uv = np.column_stack([(peaks[:, 0] + 0.5) * sx - 0.5, (peaks[:, 1] + 0.5) * sy - 0.5])
        return uv, height

    def placement(self, bgr: NDArray) -> FloatArray | None:
        uv, _ = self.predict(bgr)
        ok = np.isfinite(uv).all(1)
        if ok.sum() < 4:
            return None
        try:
            scale = bgr.shape[1] / _REFERENCE_WIDTH
            return fit_homography(KEYPOINTS[ok], uv[ok], ransac=True, threshold_px=8.0 * scale)
        except ValueError:
            return None


def load_keypoint_model(path: str | Path, threshold: float = 0.67) -> KeypointModel:
    """Load a TennisCourtDetector-style keypoint network's weights from ``path``.

    ``.safetensors`` files are read with safetensors, anything else with
    ``torch.load(weights_only=True)`` (no code runs from the file). The state dict may be
    wrapped in ``{"state_dict": ...}`` or ``{"model": ...}`` and carry DataParallel's
    ``module.`` prefixes. Raises ``UserError`` naming the file when it is missing, unreadable
    or holds something else than this network's weights.
    """
    import torch

    file = Path(path)
    if not file.is_file():
        raise UserError(f"{file}: no such keypoint model file")
    if not (math.isfinite(threshold) and 0.0 < threshold < 1.0):
        raise ValueError(f"threshold must be in (0, 1), got {threshold}")
    if file.suffix == ".safetensors":
        state, _ = read_safetensors(file, framework="pt", what="keypoint model")
    else:
        try:
            state = torch.load(str(file), map_location="cpu", weights_only=True)
        except Exception as exc:  # any unreadable file is the user's to fix
            raise UserError(f"{file}: cannot read keypoint model weights ({exc})") from exc
    for key in ("state_dict", "model"):
        if isinstance(state, dict) and isinstance(state.get(key), dict):
            state = state[key]
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise UserError(f"{file}: not a state dict of tensors")
    state = {k.removeprefix("module."): v for k, v in state.items()}
    head = state.get("conv18.block.0.weight")
    if head is None or head.ndim != 4 or head.shape[0] not in (14, 15):
        raise UserError(
            f"{file}: not a TennisCourtDetector keypoint model (no 14/15-channel conv18 head)"
        )
    net = _build_keypoint_net(int(head.shape[0]))
    load_weights(file, net, state, what="keypoint network")
    return KeypointModel(net, str(file), threshold)


# --- drawing ---------------------------------------------------------------------------------


def draw_court(
    bgr: NDArray,
    fit: CourtFit,
    colour: tuple[int, int, int] = (0, 0, 255),
    truth: FloatArray | None = None,
) -> NDArray[np.uint8]:
    """A copy of ``bgr`` with the fitted court lines (curved by ``k1``) and keypoints drawn;
    ``truth`` (14, 2) keypoints, if given, are drawn as green crosses."""
    img = _check_frame(bgr).copy()
    h, w = img.shape[:2]
    for a, b in COURT_LINES.values():
        s = np.linspace(0.0, 1.0, 60)[:, None]
        uv = fit.to_image(a + s * (b - a))
        uv = uv[np.isfinite(uv).all(1)]
        if len(uv) >= 2:
            pts = np.rint(uv * 16).astype(np.int32)
            cv2.polylines(img, [pts], False, colour, 1, cv2.LINE_AA, 4)
    for p in fit.keypoints:
        if np.isfinite(p).all():
            cv2.circle(img, tuple(np.rint(p * 16).astype(int)), 4 * 16, colour, 1, cv2.LINE_AA, 4)
    if truth is not None:
        for p in np.asarray(truth, np.float64):
            if np.isfinite(p).all():
                q = tuple(int(round(x)) for x in p)
                cv2.drawMarker(img, q, (0, 255, 0), cv2.MARKER_CROSS, 10, 1)
    return img


class CourtStage:
    """The court tracker as a pipeline frame stage: writes each frame's ``H`` and ``k1``.

    ``H`` maps the court to the undistorted image (9 floats, row-major), or stays None where
    no court was found; ``stats`` are the tracker's counts plus ``no_court``.
    """

    name = "court"

    def __init__(
        self, config: CourtConfig | None = None, keypoint_model: KeypointModel | None = None
    ) -> None:
        self.tracker = CourtTracker(config, keypoint_model)
        self._no_court = 0

    @property
    def stats(self) -> dict:
        out = self.tracker.stats.as_dict()
        out["no_court"] = self._no_court
        return out

    def update(self, frame_index: int, t: float, bgr: NDArray, row: dict) -> None:
        fit = self.tracker.update(frame_index, bgr)
        if fit is None:
            self._no_court += 1
            return
        row["H"] = np.asarray(fit.H, dtype=np.float64).reshape(-1).tolist()
        row["k1"] = float(fit.k1)

    def finish(self, tracks):
        return tracks
