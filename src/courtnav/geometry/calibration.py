"""Full camera calibration (``K``, ``R``, ``t``, optionally ``k1``) from court keypoints.

A homography only describes the ground plane; to place an airborne ball in the image the
extraction stage needs the full ``P``. Ground keypoints alone fix it once the principal point
is known (square pixels, principal point at the image centre, as broadcast cameras have), and
the net-top points, 0.9-1.07 m off the plane, make the focal length / distance trade-off much
better conditioned.

Method: the focal length is searched on a log grid, at each focal length OpenCV's
``solvePnP`` (SQPnP) gives the best pose; the best grid point seeds a Levenberg-Marquardt
refinement (``scipy.optimize.least_squares``) of focal length, pose and, if asked for, ``k1``,
minimising the reprojection error in the image as seen (DESIGN.md's radial model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from courtnav.geometry.camera import (
    Camera,
    _check_image_size,
    _check_k1,
    _max_radius_sq,
    distort,
    undistort,
)
from courtnav.geometry.homography import _as_points

__all__ = ["Calibration", "calibrate_camera"]

FloatArray = NDArray[np.float64]

# Horizontal fields of view (degrees) spanned by the focal-length search.
_HFOV_RANGE = (1.0, 150.0)
_N_FOCAL = 48
# Smallest singular value of the final Jacobian, relative to the largest, below which the
# camera is not determined by the points (collinear or otherwise degenerate configuration).
_JAC_RANK_TOL = 1e-9


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate_camera`.

    ``camera`` the fitted camera; ``rms_px`` the RMS of ``residuals_px``; ``residuals_px`` (N,)
    the distance in pixels between each observed point and its reprojection.
    """

    camera: Camera
    rms_px: float
    residuals_px: FloatArray

    def __post_init__(self) -> None:
        if not isinstance(self.camera, Camera):
            raise ValueError(f"Calibration.camera must be a Camera, got {type(self.camera)}")
        residuals = np.asarray(self.residuals_px, dtype=np.float64)
        if residuals.ndim != 1:
            raise ValueError(f"Calibration.residuals_px must be 1-D, got {residuals.shape}")
        if not np.isfinite(self.rms_px) or self.rms_px < 0:
            raise ValueError(f"Calibration.rms_px must be finite and >= 0, got {self.rms_px}")
        residuals = residuals.copy()
        residuals.flags.writeable = False
        object.__setattr__(self, "residuals_px", residuals)
        object.__setattr__(self, "rms_px", float(self.rms_px))


def _rank(points: FloatArray, rel_tol: float = 1e-9) -> int:
    """Affine rank of a point set: 0 all equal, 1 collinear, 2 coplanar, 3 general."""
    centred = points - points.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    if s[0] == 0:
        return 0
    return int((s > rel_tol * s[0]).sum())


def _intrinsics(f: float, width: int, height: int) -> FloatArray:
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def _pinhole(X: FloatArray, f: float, rvec: FloatArray, tvec: FloatArray, c: FloatArray):
    Xc = Rotation.from_rotvec(rvec).apply(X) + tvec
    return c + f * Xc[:, :2] / Xc[:, 2:], Xc[:, 2]


def _best_focal_pose(
    X: FloatArray, uv: FloatArray, width: int, height: int
) -> tuple[float, FloatArray, FloatArray]:
    """Grid search over focal length with the OpenCV pose at each; returns f, rvec, tvec."""
    c = np.array([(width - 1) / 2.0, (height - 1) / 2.0])
    f_lo = width / 2.0 / math.tan(math.radians(_HFOV_RANGE[1]) / 2.0)
    f_hi = width / 2.0 / math.tan(math.radians(_HFOV_RANGE[0]) / 2.0)
    best: tuple[float, float, FloatArray, FloatArray] | None = None
    for f in np.geomspace(f_lo, f_hi, _N_FOCAL):
        K = _intrinsics(f, width, height)
        for flags in (cv2.SOLVEPNP_SQPNP, cv2.SOLVEPNP_ITERATIVE):
            try:
                ok, rvec, tvec = cv2.solvePnP(X, uv, K, None, flags=flags)
            except cv2.error:
                ok = False
            if ok:
                break
        if not ok:
            continue
        rvec, tvec = rvec.ravel(), tvec.ravel()
        proj, z = _pinhole(X, f, rvec, tvec, c)
        if (z <= 0).any():
            continue
        rms = float(np.sqrt(np.mean(np.sum((proj - uv) ** 2, axis=1))))
        if best is None or rms < best[0]:
            best = (rms, float(f), rvec, tvec)
    if best is None:
        raise ValueError("no camera in front of all world_xyz points fits image_uv")
    return best[1], best[2], best[3]


def calibrate_camera(
    world_xyz: ArrayLike,
    image_uv: ArrayLike,
    width: int,
    height: int,
    k1: float | None = 0.0,
) -> Calibration:
    """Fit a camera to world points ``world_xyz`` (N, 3) seen at pixels ``image_uv`` (N, 2).

    Square pixels and the principal point at the image centre are assumed; focal length and
    pose are fitted. ``k1`` is the lens's radial term (DESIGN.md model) if known, or ``None``
    to fit it too. Ground keypoints with ``z = 0`` and the off-plane net points (``NET_POINTS``)
    can be mixed freely; at least 4 points not all on one line are needed.

    Raises ``ValueError`` for bad shapes, NaN, fewer than 4 points, collinear points, or a
    configuration that leaves the camera undetermined.
    """
    X, _ = _as_points(world_xyz, "world_xyz", 3)
    uv, _ = _as_points(image_uv, "image_uv", 2)
    _check_image_size(width, height)
    width, height = int(width), int(height)
    if len(X) != len(uv):
        raise ValueError(
            f"world_xyz and image_uv must have the same length, got {len(X)} and {len(uv)}"
        )
    if len(X) < 4:
        raise ValueError(f"need at least 4 points to calibrate a camera, got {len(X)}")
    if _rank(X) < 2:
        raise ValueError("world_xyz points are collinear (or coincide): the camera is undetermined")
    if _rank(uv) < 2:
        raise ValueError("image_uv points are collinear (or coincide): the camera is undetermined")
    fit_k1 = k1 is None
    k1_fixed = 0.0 if fit_k1 else _check_k1(k1, width, height)

    f0, rvec0, tvec0 = _best_focal_pose(X, undistort(uv, k1_fixed, width, height), width, height)

    c = np.array([(width - 1) / 2.0, (height - 1) / 2.0])

    def residuals(p: FloatArray) -> FloatArray:
        proj, _ = _pinhole(X, math.exp(p[0]), p[1:4], p[4:7], c)
        lens = p[7] if fit_k1 else k1_fixed
        seen = distort(proj, lens, width, height, allow_nan=True) if lens != 0.0 else proj
        # Points beyond the distortion fold have no seen position: a large finite penalty
        # keeps the solver away from such parameters.
        r = seen - uv
        r[~np.isfinite(r)] = 1e6
        return r.ravel()

    p0 = np.concatenate([[math.log(f0)], rvec0, tvec0])
    if fit_k1:
        # Stay inside the k1 range where the model is one-to-one over the frame.
        k1_min = -1.0 / (3.0 * _max_radius_sq(width, height)) * 0.99
        p0 = np.append(p0, 0.0)
        lower = np.full(8, -np.inf)
        upper = np.full(8, np.inf)
        lower[7], upper[7] = k1_min, 1.0
        result = least_squares(
            residuals, p0, bounds=(lower, upper), method="trf", x_scale="jac",
            ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=2000,
        )  # fmt: skip
    else:
        result = least_squares(
            residuals, p0, method="lm", x_scale="jac", ftol=1e-15, xtol=1e-15, gtol=1e-15,
            max_nfev=2000,
        )  # fmt: skip

    s = np.linalg.svd(result.jac, compute_uv=False)
    if s[-1] < _JAC_RANK_TOL * s[0]:
        raise ValueError(
            "world_xyz/image_uv do not determine the camera (degenerate configuration: "
            f"Jacobian singular values {s[0]:.3g} .. {s[-1]:.3g})"
        )

    p = result.x
    camera = Camera(
        K=_intrinsics(math.exp(p[0]), width, height),
        R=Rotation.from_rotvec(p[1:4]).as_matrix(),
        t=p[4:7],
        width=width,
        height=height,
        k1=float(p[7]) if fit_k1 else k1_fixed,
    )
    if (camera.depth(X) <= 0).any():
        raise ValueError("the best fitting camera has world_xyz points behind it")
    seen = camera.project(X)
    res = np.linalg.norm(seen - uv, axis=1)
    if not np.isfinite(res).all():
        raise ValueError("the fitted camera cannot project every world_xyz point")
    return Calibration(camera=camera, rms_px=float(np.sqrt(np.mean(res**2))), residuals_px=res)
