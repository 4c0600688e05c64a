"""Algorithm 1's warps between the task space (the court) and the expert image space.

The policy plans in the canonical broadcast camera's image. At run time the ball (airborne,
3D) reaches that image through the full camera matrix P, the chair (on the ground) through the
ground homography H, and the chair's planned image trajectory comes back to the court through
H^-1. These are plain functions of arrays so that the simulator can call them batched.
"""

from __future__ import annotations

import numpy as np

from courtnav.geometry import apply_homography, invert_homography


def _points(name: str, value: np.ndarray, dim: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ValueError(f"{name} must have shape (N, {dim}), got {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _matrix(name: str, value: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def ball_to_image(P: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """Project task-space ball positions into the expert image.

    P: (3, 4) camera matrix of the expert view; xyz: (N, 3) court-frame metres.
    Returns (N, 2) pixels. A point at or behind the camera raises, since its pixel would be
    meaningless to the planner.
    """
    P = _matrix("P", P, (3, 4))
    pts = _points("xyz", xyz, 3)
    homog = np.hstack([pts, np.ones((len(pts), 1))]) @ P.T
    # det(M) fixes which sign of w is in front of the camera for any scaling of P.
    depth = homog[:, 2] * np.sign(np.linalg.det(P[:, :3]))
    if np.any(depth <= 1e-9):
        bad = int(np.argmax(depth <= 1e-9))
        raise ValueError(f"xyz[{bad}] = {pts[bad].tolist()} lies at or behind the camera")
    return homog[:, :2] / homog[:, 2:3]


def chair_to_image(H: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Map chair positions on the court plane (N, 2) into the expert image (N, 2) through H."""
    return apply_homography(_matrix("H", H, (3, 3)), _points("xy", xy, 2))


def image_to_court(H: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Map image-space chair waypoints (N, 2) back to the court plane (N, 2) through H^-1."""
    return apply_homography(invert_homography(_matrix("H", H, (3, 3))), _points("uv", uv, 2))
