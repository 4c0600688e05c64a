"""Plane-to-plane homographies: fitting, applying, inverting, composing, canonical view.

Every homography stored in courtnav maps court ground points ``(x, y, 1)`` to image pixels
``(u, v, w)`` (DESIGN.md); its inverse maps pixels back to the court plane. A fitted ``H`` is
normalised so that ``H[2, 2] = 1``, which for a real camera also fixes the sign convention used
by the masks: ground points in front of the camera get ``w > 0`` (true whenever the court centre
is in front of the camera, as it is for broadcast and wall cameras).

Broadcast cameras pan, tilt and zoom about a fixed centre, so two frames of one camera differ by
a pure image homography and ``to_canonical(H_star, H_f) = H_star @ inv(H_f)`` carries any pixel
of frame ``f`` (airborne ball included) to the canonical expert view.

This module also holds the small input checks the other geometry modules share.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "HomographyFit",
    "apply_homography",
    "compose",
    "fit_homography",
    "homography_fit",
    "invert_homography",
    "to_canonical",
    "warp_to_canonical",
]

FloatArray = NDArray[np.float64]

# Relative size below which a homogeneous coordinate counts as zero (point at infinity).
_W_EPS = 1e-12
# Condition number above which a 3x3 matrix counts as singular.
_MAX_COND = 1e12
# Ratio of the two smallest singular values of the normalised DLT system below which the
# correspondences do not pin down a homography (collinear points, three of four on a line, ...).
_DLT_RANK_TOL = 1e-9


# --- input checks shared by the geometry modules -------------------------------------------


def _as_points(
    pts: ArrayLike, name: str, dim: int = 2, *, allow_nan: bool = False
) -> tuple[FloatArray, bool]:
    """Return ``pts`` as a float64 ``(N, dim)`` array and whether it came in as one ``(dim,)``."""
    arr = np.asarray(pts, dtype=np.float64)
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ValueError(f"{name} must have shape (N, {dim}) or ({dim},), got {arr.shape}")
    if np.isinf(arr).any():
        raise ValueError(f"{name} contains infinite values")
    if not allow_nan and np.isnan(arr).any():
        raise ValueError(f"{name} contains NaN")
    return arr, single


def _as_matrix(a: ArrayLike, name: str, shape: tuple[int, ...]) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _as_homography(H: ArrayLike, name: str = "H") -> FloatArray:
    arr = _as_matrix(H, name, (3, 3))
    if not np.any(arr) or np.linalg.cond(arr) > _MAX_COND:
        raise ValueError(f"{name} is singular (condition number above {_MAX_COND:.0e})")
    return arr


def _normalise(H: FloatArray, name: str = "H") -> FloatArray:
    """Scale ``H`` so that ``H[2, 2] = 1``."""
    if abs(H[2, 2]) <= _W_EPS * np.linalg.norm(H):
        raise ValueError(
            f"{name}[2, 2] is zero: the court origin maps to infinity, cannot normalise"
        )
    return H / H[2, 2]


def _check_dlt_rank(src: FloatArray, dst: FloatArray, name: str) -> None:
    """Raise unless the correspondences determine a unique homography.

    The homography is the null vector of the 2N x 9 DLT system; it is unique when that system
    has rank 8. Hartley normalisation first, so the test does not depend on units.
    """

    def normalise(p: FloatArray) -> FloatArray:
        centred = p - p.mean(axis=0)
        scale = np.sqrt(2.0) / max(np.sqrt((centred**2).sum(axis=1)).mean(), 1e-300)
        return centred * scale

    a, b = normalise(src), normalise(dst)
    n = len(a)
    ones, zeros = np.ones(n), np.zeros(n)
    x, y, u, v = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    rows_u = np.stack([x, y, ones, zeros, zeros, zeros, -u * x, -u * y, -u], axis=1)
    rows_v = np.stack([zeros, zeros, zeros, x, y, ones, -v * x, -v * y, -v], axis=1)
    s = np.linalg.svd(np.vstack([rows_u, rows_v]), compute_uv=False)
    if len(s) < 8 or s[7] < _DLT_RANK_TOL * s[0]:
        raise ValueError(
            f"{name}: degenerate correspondences (collinear points or fewer than 4 points in "
            "general position), the homography is not determined"
        )


# --- fitting ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class HomographyFit:
    """Result of :func:`homography_fit`.

    ``H`` (3, 3) court -> image with ``H[2, 2] = 1``; ``inliers`` (N,) bool, the points the fit
    used; ``rms_px`` the RMS of the Euclidean residuals over the inliers; ``residuals_px`` (N,)
    the residual of every point, inlier or not.
    """

    H: FloatArray
    inliers: NDArray[np.bool_]
    rms_px: float
    residuals_px: FloatArray

    def __post_init__(self) -> None:
        H = _as_homography(self.H, "HomographyFit.H")
        inliers = np.asarray(self.inliers, dtype=bool)
        residuals = np.asarray(self.residuals_px, dtype=np.float64)
        if inliers.ndim != 1 or residuals.shape != inliers.shape:
            raise ValueError(
                "HomographyFit.inliers and residuals_px must be 1-D of equal length, got "
                f"{inliers.shape} and {residuals.shape}"
            )
        if not np.isfinite(self.rms_px) or self.rms_px < 0:
            raise ValueError(f"HomographyFit.rms_px must be finite and >= 0, got {self.rms_px}")
        object.__setattr__(self, "H", H)
        object.__setattr__(self, "inliers", inliers)
        object.__setattr__(self, "residuals_px", residuals)
        object.__setattr__(self, "rms_px", float(self.rms_px))


def homography_fit(
    court_xy: ArrayLike,
    image_uv: ArrayLike,
    ransac: bool = True,
    threshold_px: float = 3.0,
) -> HomographyFit:
    """Fit the court -> image homography to point correspondences.

    ``court_xy`` (N, 2) court-plane metres, ``image_uv`` (N, 2) pixels, N >= 4. With ``ransac``
    OpenCV's RANSAC picks the inliers (reprojection error <= ``threshold_px``) and the result is
    refitted to them; without it every point is used (``cv2.findHomography(method=0)``: DLT then
    Levenberg-Marquardt on the reprojection error).
    """
    src, _ = _as_points(court_xy, "court_xy")
    dst, _ = _as_points(image_uv, "image_uv")
    if len(src) != len(dst):
        raise ValueError(
            f"court_xy and image_uv must have the same length, got {len(src)} and {len(dst)}"
        )
    if len(src) < 4:
        raise ValueError(f"need at least 4 correspondences, got {len(src)}")
    if not (np.isfinite(threshold_px) and threshold_px > 0):
        raise ValueError(f"threshold_px must be a positive number, got {threshold_px}")
    _check_dlt_rank(src, dst, "court_xy/image_uv")

    inliers = np.ones(len(src), dtype=bool)
    if ransac and len(src) > 4:
        H0, mask = cv2.findHomography(src, dst, cv2.RANSAC, float(threshold_px))
        if H0 is None:
            raise ValueError("RANSAC found no homography consistent with the correspondences")
        inliers = mask.ravel().astype(bool)
        if inliers.sum() < 4:
            raise ValueError(f"RANSAC kept only {inliers.sum()} inliers, need at least 4")
        _check_dlt_rank(src[inliers], dst[inliers], "inliers of court_xy/image_uv")

    H, _ = cv2.findHomography(src[inliers], dst[inliers], 0)
    if H is None:
        raise ValueError("cv2.findHomography failed on the correspondences")
    H = _normalise(_as_homography(H, "fitted H"), "fitted H")
    if ransac:
        # The refit can move points across the threshold; one pass settles the inlier set.
        residuals = np.linalg.norm(apply_homography(H, src) - dst, axis=1)
        refined = residuals <= threshold_px
        if refined.sum() >= 4 and not np.array_equal(refined, inliers):
            _check_dlt_rank(src[refined], dst[refined], "inliers of court_xy/image_uv")
            H_refined, _ = cv2.findHomography(src[refined], dst[refined], 0)
            if H_refined is not None:
                H = _normalise(_as_homography(H_refined, "fitted H"), "fitted H")
                inliers = refined

    residuals = np.linalg.norm(apply_homography(H, src) - dst, axis=1)
    rms = float(np.sqrt(np.mean(residuals[inliers] ** 2)))
    return HomographyFit(H=H, inliers=inliers, rms_px=rms, residuals_px=residuals)


def fit_homography(
    court_xy: ArrayLike,
    image_uv: ArrayLike,
    ransac: bool = True,
    threshold_px: float = 3.0,
) -> FloatArray:
    """The court -> image ``H`` (3, 3), ``H[2, 2] = 1``; see :func:`homography_fit`."""
    return homography_fit(court_xy, image_uv, ransac=ransac, threshold_px=threshold_px).H


# --- using homographies ----------------------------------------------------------------------


def apply_homography(H: ArrayLike, pts: ArrayLike, *, allow_nan: bool = False) -> FloatArray:
    """Map points through ``H``: (N, 2) -> (N, 2), or (2,) -> (2,).

    With ``allow_nan`` rows holding NaN (missing detections) come back NaN instead of raising.
    A point that ``H`` sends to infinity raises.
    """
    Hm = _as_homography(H)
    p, single = _as_points(pts, "pts", allow_nan=allow_nan)
    q = p @ Hm[:, :2].T + Hm[:, 2]
    w = q[:, 2]
    scale = np.linalg.norm(Hm) * (1.0 + np.abs(p).max(axis=1, initial=0.0, where=~np.isnan(p)))
    at_infinity = np.abs(w) <= _W_EPS * scale
    if at_infinity.any():
        raise ValueError(f"pts row {int(np.argmax(at_infinity))} maps to infinity through H")
    out = q[:, :2] / w[:, None]
    return out[0] if single else out


def invert_homography(H: ArrayLike) -> FloatArray:
    """Inverse of ``H`` (3, 3), scaled by a positive factor so that ``|H_inv[2, 2]| = 1``.

    The scale is positive so the sign convention (``w > 0`` in front of the camera) survives.
    """
    Hinv = np.linalg.inv(_as_homography(H))
    corner = abs(Hinv[2, 2])
    return Hinv / (corner if corner > _W_EPS * np.linalg.norm(Hinv) else np.linalg.norm(Hinv))


def compose(*Hs: ArrayLike) -> FloatArray:
    """Plain matrix product ``Hs[0] @ Hs[1] @ ...``: the last one is applied first."""
    if not Hs:
        raise ValueError("compose needs at least one homography")
    out = np.eye(3)
    for i, H in enumerate(Hs):
        out = out @ _as_homography(H, f"Hs[{i}]")
    return out


def to_canonical(H_star: ArrayLike, H_frame: ArrayLike) -> FloatArray:
    """``H_star @ inv(H_frame)`` (3, 3): frame pixels -> canonical-view pixels.

    ``H_star`` and ``H_frame`` are the court -> image homographies of the canonical view and of
    the frame. Exact for every point, airborne ones included, when both views share a camera
    centre (pan, tilt, zoom); for ground points it is exact whatever the cameras.
    """
    Hs = _as_homography(H_star, "H_star")
    Hf = _as_homography(H_frame, "H_frame")
    M = Hs @ invert_homography(Hf)
    return M / np.abs(M[2, 2]) if abs(M[2, 2]) > _W_EPS * np.linalg.norm(M) else M


def warp_to_canonical(
    frame: NDArray, H_star: ArrayLike, H_frame: ArrayLike, size: tuple[int, int]
) -> NDArray:
    """Warp an image (H, W) or (H, W, C) into the canonical view of ``size = (width, height)``.

    Pixel centres sit at integer coordinates, as in OpenCV. The frame should be free of lens
    distortion (the homographies are pinhole ones); pixels outside it become 0.
    """
    img = np.asarray(frame)
    if img.ndim not in (2, 3) or img.shape[0] < 1 or img.shape[1] < 1:
        raise ValueError(f"frame must be an image (H, W) or (H, W, C), got shape {img.shape}")
    if len(size) != 2 or any(int(s) != s or s < 1 for s in size):
        raise ValueError(f"size must be (width, height) positive integers, got {size}")
    M = to_canonical(H_star, H_frame)
    return cv2.warpPerspective(
        img, M, (int(size[0]), int(size[1])), flags=cv2.INTER_LINEAR, borderValue=0
    )
