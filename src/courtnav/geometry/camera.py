"""Pinhole camera with one radial distortion term, and camera presets for the court.

World (court frame) to camera: ``X_c = R @ X + t``; camera axes ``x`` right, ``y`` down, ``z``
forward; ``P = K [R | t]``. Pixels follow DESIGN.md: origin at the centre of the top-left pixel,
``u`` right, ``v`` down.

Lens model (DESIGN.md, the one measured on real broadcast footage): a seen (distorted) pixel
``x_d`` and its pinhole (undistorted) position ``x_u`` are related by

    x_u = c + (x_d - c) (1 + k1 r^2),   c = ((W - 1) / 2, (H - 1) / 2),   r = |x_d - c| / (W / 2)

so :func:`undistort` is closed form and :func:`distort` (used by :meth:`Camera.project`) solves
the cubic in ``r`` by Newton's method. Real broadcast lenses have ``k1`` from -0.006 to -0.037.

Presets: :func:`broadcast_camera` (main broadcast camera behind the near baseline, framing the
court as the real cameras of DESIGN.md do) and :func:`wall_cameras` (ZED2-like rigs on the
run-off walls of the robot's court).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from courtnav.geometry.court import HALF_LENGTH, RUNOFF
from courtnav.geometry.homography import _as_matrix, _as_points

__all__ = [
    "Camera",
    "broadcast_camera",
    "distort",
    "look_at",
    "undistort",
    "wall_cameras",
]

FloatArray = NDArray[np.float64]
Behind = Literal["raise", "nan"]

# Points closer than this (m) to the camera plane count as "at the camera plane".
_MIN_DEPTH = 1e-9
_ORTHONORMAL_TOL = 1e-6


def _frozen(a: ArrayLike) -> FloatArray:
    arr = np.array(a, dtype=np.float64)
    arr.flags.writeable = False
    return arr


def _check_image_size(width: int, height: int) -> None:
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or int(value) != value or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")


def _max_radius_sq(width: int, height: int) -> float:
    """Largest r^2 of the distortion model inside the image (at a corner)."""
    return ((width - 1) ** 2 + (height - 1) ** 2) / 4.0 / (width / 2.0) ** 2


def _check_k1(k1: float, width: int, height: int) -> float:
    k1 = float(k1)
    if not math.isfinite(k1):
        raise ValueError(f"k1 must be finite, got {k1}")
    # undistort must be one-to-one over the frame: d/dr [r (1 + k1 r^2)] = 1 + 3 k1 r^2 > 0.
    if 1.0 + 3.0 * k1 * _max_radius_sq(width, height) <= 0.0:
        raise ValueError(
            f"k1 = {k1} folds the image of size {width}x{height} onto itself "
            "(1 + 3 k1 r^2 <= 0 inside the frame)"
        )
    return k1


# --- lens distortion -------------------------------------------------------------------------


def undistort(
    uv: ArrayLike, k1: float, width: int, height: int, *, allow_nan: bool = False
) -> FloatArray:
    """Seen pixels (N, 2) -> pinhole pixels (N, 2), closed form (DESIGN.md radial model)."""
    _check_image_size(width, height)
    k1 = _check_k1(k1, width, height)
    pts, single = _as_points(uv, "uv", allow_nan=allow_nan)
    c = np.array([(width - 1) / 2.0, (height - 1) / 2.0])
    d = pts - c
    r2 = (d**2).sum(axis=1, keepdims=True) / (width / 2.0) ** 2
    out = c + d * (1.0 + k1 * r2)
    return out[0] if single else out


def distort(
    uv: ArrayLike, k1: float, width: int, height: int, *, allow_nan: bool = False
) -> FloatArray:
    """Pinhole pixels (N, 2) -> seen pixels (N, 2), the inverse of :func:`undistort`.

    Solves ``rho (1 + k1 rho^2) = r_u`` for the seen radius ``rho`` by Newton's method (the
    function is monotonic on the branch that holds the image). With ``k1 < 0`` pinhole points
    beyond the fold of the model, ``r_u > 2 / (3 sqrt(-3 k1))`` (at least twice the half-width
    for real lenses), have no seen position and come back NaN.
    """
    _check_image_size(width, height)
    k1 = _check_k1(k1, width, height)
    pts, single = _as_points(uv, "uv", allow_nan=allow_nan)
    c = np.array([(width - 1) / 2.0, (height - 1) / 2.0])
    half = width / 2.0
    d = (pts - c) / half
    r_u = np.sqrt((d**2).sum(axis=1))
    if k1 == 0.0:
        out = pts.copy()
        return out[0] if single else out
    rho = r_u.copy()
    r_fold = math.sqrt(-1.0 / (3.0 * k1)) if k1 < 0 else math.inf
    reachable = r_u <= (2.0 / 3.0) * r_fold if k1 < 0 else np.ones_like(r_u, dtype=bool)
    rho = np.minimum(rho, r_fold)
    for _ in range(100):
        f = rho * (1.0 + k1 * rho**2) - r_u
        fp = 1.0 + 3.0 * k1 * rho**2
        step = np.where(fp > 0, f / np.where(fp > 0, fp, 1.0), 0.0)
        rho = np.clip(rho - step, 0.0, r_fold)
        if not (np.abs(step) >= 1e-15).any():  # NaN rows never hold the loop
            break
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(r_u > 0, rho / np.where(r_u > 0, r_u, 1.0), 1.0)
    out = c + d * scale[:, None] * half
    out[~reachable] = np.nan
    return out[0] if single else out


# --- the camera ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Camera:
    """Pinhole camera ``P = K [R | t]`` of an image ``width`` x ``height`` with radial ``k1``.

    ``K`` (3, 3) upper triangular with positive focal lengths and ``K[2, 2] = 1``; ``R`` (3, 3)
    a rotation; ``t`` (3,). Arrays are stored as read-only float64 copies. Equality compares
    every field exactly.
    """

    K: FloatArray
    R: FloatArray
    t: FloatArray
    width: int
    height: int
    k1: float = 0.0

    def __post_init__(self) -> None:
        K = _as_matrix(self.K, "K", (3, 3))
        R = _as_matrix(self.R, "R", (3, 3))
        t = _as_matrix(self.t, "t", (3,))
        if K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0:
            raise ValueError(f"K must be upper triangular, got\n{K}")
        if not (K[0, 0] > 0 and K[1, 1] > 0):
            raise ValueError(f"K must have positive focal lengths, got fx={K[0, 0]}, fy={K[1, 1]}")
        if K[2, 2] != 1.0:
            raise ValueError(f"K[2, 2] must be 1, got {K[2, 2]}")
        if not np.allclose(R @ R.T, np.eye(3), atol=_ORTHONORMAL_TOL) or np.linalg.det(R) < 0:
            raise ValueError("R must be a rotation matrix (orthonormal, det +1)")
        _check_image_size(self.width, self.height)
        k1 = _check_k1(self.k1, int(self.width), int(self.height))
        object.__setattr__(self, "K", _frozen(K))
        object.__setattr__(self, "R", _frozen(R))
        object.__setattr__(self, "t", _frozen(t))
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "k1", k1)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return (
            np.array_equal(self.K, other.K)
            and np.array_equal(self.R, other.R)
            and np.array_equal(self.t, other.t)
            and (self.width, self.height, self.k1) == (other.width, other.height, other.k1)
        )

    def __hash__(self) -> int:
        return hash(
            (self.K.tobytes(), self.R.tobytes(), self.t.tobytes(), self.width, self.height, self.k1)
        )

    # -- derived matrices

    @property
    def P(self) -> FloatArray:
        """(3, 4) projection ``K [R | t]`` (pinhole, before distortion)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def centre(self) -> FloatArray:
        """(3,) camera centre in the court frame, ``-R.T @ t``."""
        return -self.R.T @ self.t

    @property
    def H(self) -> FloatArray:
        """(3, 3) ground homography court ``(x, y, 1)`` -> pinhole image, ``K [r1 r2 t]``.

        Not normalised: its ``w`` is the camera-frame depth, positive in front of the camera.
        """
        return self.K @ np.column_stack([self.R[:, 0], self.R[:, 1], self.t])

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view (degrees) of the pinhole image."""
        return math.degrees(2.0 * math.atan(self.width / 2.0 / self.K[0, 0]))

    @classmethod
    def from_projection(cls, P: ArrayLike, width: int, height: int, k1: float = 0.0) -> Camera:
        """Split a (3, 4) projection matrix into ``K``, ``R``, ``t`` (RQ decomposition)."""
        Pm = _as_matrix(P, "P", (3, 4))
        M = Pm[:, :3]
        if abs(np.linalg.det(M)) <= 1e-12 * np.linalg.norm(M) ** 3:
            raise ValueError("P has a singular left 3x3 block (camera at infinity)")
        if np.linalg.det(M) < 0:
            # P is defined up to scale; the sign that gives det(R) = +1 is the meaningful one.
            Pm, M = -Pm, -M
        K, R = scipy.linalg.rq(M)
        signs = np.diag(np.sign(np.diag(K)))
        K, R = K @ signs, signs @ R
        # P is only defined up to scale: t = K^-1 p4 holds for any scale of K, so solve first.
        t = np.linalg.solve(K, Pm[:, 3])
        K = K / K[2, 2]
        K[1, 0] = K[2, 0] = K[2, 1] = 0.0
        K[2, 2] = 1.0
        return cls(K=K, R=R, t=t, width=width, height=height, k1=k1)

    # -- projection

    def depth(self, X: ArrayLike) -> FloatArray:
        """Camera-frame ``z`` of world points ``X`` (N, 3) -> (N,), or (3,) -> scalar."""
        pts, single = _as_points(X, "X", 3)
        z = pts @ self.R[2] + self.t[2]
        return z[0] if single else z

    def project(
        self, X: ArrayLike, behind: Behind = "raise", *, allow_nan: bool = False
    ) -> FloatArray:
        """World points ``X`` (N, 3) or (3,) -> seen pixels (N, 2) or (2,), ``k1`` applied.

        Points at or behind the camera plane raise, or give NaN rows with ``behind="nan"``.
        With ``allow_nan`` NaN input rows give NaN rows.
        """
        if behind not in ("raise", "nan"):
            raise ValueError(f"behind must be 'raise' or 'nan', got {behind!r}")
        pts, single = _as_points(X, "X", 3, allow_nan=allow_nan)
        Xc = pts @ self.R.T + self.t
        z = Xc[:, 2]
        bad = z <= _MIN_DEPTH
        if bad.any() and behind == "raise":
            raise ValueError(
                f"X row {int(np.argmax(bad))} is at or behind the camera plane "
                f"(depth {z[bad][0]:.6g} m); pass behind='nan' to get NaN instead"
            )
        with np.errstate(invalid="ignore", divide="ignore"):
            q = Xc @ self.K.T
            uv = q[:, :2] / q[:, 2:]
        uv[bad] = np.nan
        if self.k1 != 0.0:
            uv = distort(uv, self.k1, self.width, self.height, allow_nan=True)
        return uv[0] if single else uv

    def ray(self, uv: ArrayLike, *, allow_nan: bool = False) -> tuple[FloatArray, FloatArray]:
        """Viewing rays of seen pixels ``uv`` (N, 2): ``(origin (3,), directions (N, 3))``.

        Directions are unit vectors in the court frame; ``k1`` is undone first.
        """
        pts, _ = _as_points(uv, "uv", allow_nan=allow_nan)
        if self.k1 != 0.0:
            pts = undistort(pts, self.k1, self.width, self.height, allow_nan=allow_nan)
        homog = np.column_stack([pts, np.ones(len(pts))])
        d_cam = np.linalg.solve(self.K, homog.T).T
        d = d_cam @ self.R  # R.T @ d_cam for every row
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return self.centre, d

    def ground_point(
        self, uv: ArrayLike, behind: Behind = "raise", *, allow_nan: bool = False
    ) -> FloatArray:
        """The court-plane point ``(x, y)`` seen at pixel ``uv``: (N, 2) -> (N, 2), (2,) -> (2,).

        Raises (or gives NaN with ``behind="nan"``) where the ray does not meet the ground in
        front of the camera, i.e. at or above the horizon.
        """
        if behind not in ("raise", "nan"):
            raise ValueError(f"behind must be 'raise' or 'nan', got {behind!r}")
        single = np.asarray(uv).ndim == 1
        origin, d = self.ray(uv, allow_nan=allow_nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = -origin[2] / d[:, 2]
        miss = ~(s > 0) & ~np.isnan(d[:, 2])
        if miss.any() and behind == "raise":
            raise ValueError(
                f"uv row {int(np.argmax(miss))} does not see the ground in front of the camera "
                "(at or above the horizon); pass behind='nan' to get NaN instead"
            )
        xy = origin[:2] + s[:, None] * d[:, :2]
        xy[miss] = np.nan
        return xy[0] if single else xy


# --- constructors and presets ----------------------------------------------------------------


def look_at(
    position: ArrayLike,
    target: ArrayLike,
    hfov_deg: float,
    width: int,
    height: int,
    k1: float = 0.0,
    roll_deg: float = 0.0,
) -> Camera:
    """Camera at ``position`` (3,) looking at ``target`` (3,), world ``z`` up.

    Square pixels, principal point at the image centre ``((W - 1) / 2, (H - 1) / 2)``, focal
    length from the horizontal field of view ``hfov_deg`` (0-180). With ``roll_deg = 0`` the
    image ``u`` axis is horizontal in the world; a positive roll turns the camera clockwise
    as seen from behind it (so the scene turns counter-clockwise in the image).
    """
    C = _as_matrix(position, "position", (3,))
    T = _as_matrix(target, "target", (3,))
    _check_image_size(width, height)
    if not (0.0 < hfov_deg < 180.0):
        raise ValueError(f"hfov_deg must be in (0, 180), got {hfov_deg}")
    if not math.isfinite(roll_deg):
        raise ValueError(f"roll_deg must be finite, got {roll_deg}")
    forward = T - C
    dist = np.linalg.norm(forward)
    if dist < 1e-9:
        raise ValueError("position and target coincide")
    forward /= dist
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("the viewing direction is vertical: 'up' is undefined, tilt it a little")
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    ca, sa = math.cos(math.radians(roll_deg)), math.sin(math.radians(roll_deg))
    right, down = ca * right + sa * down, -sa * right + ca * down
    R = np.stack([right, down, forward])
    f = width / 2.0 / math.tan(math.radians(hfov_deg) / 2.0)
    K = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
    return Camera(K=K, R=R, t=-R @ C, width=width, height=height, k1=k1)


def broadcast_camera(
    width: int = 1280,
    height: int = 720,
    distance: float = 21.0,
    height_m: float = 10.0,
    hfov_deg: float = 40.0,
    target: ArrayLike = (0.0, -4.0, 0.0),
    k1: float = 0.0,
) -> Camera:
    """Main broadcast camera on the centre line, ``distance`` m behind the near baseline.

    Defaults follow the real cameras of DESIGN.md (median about 21 m back, 8-13.5 m high):
    the near doubles baseline spans about 65 % of the width, the far one 33 %, and the far and
    near baselines sit at about 22 % and 77 % of the height, inside the measured ranges.
    """
    if not (math.isfinite(distance) and distance > 0):
        raise ValueError(f"distance must be positive, got {distance}")
    if not (math.isfinite(height_m) and height_m > 0):
        raise ValueError(f"height_m must be positive, got {height_m}")
    position = (0.0, -HALF_LENGTH - distance, height_m)
    return look_at(position, target, hfov_deg, width, height, k1=k1)


def wall_cameras(
    n: int = 6,
    width: int = 1280,
    height: int = 720,
    hfov_deg: float = 90.0,
    mount_height: float = 3.0,
) -> list[Camera]:
    """``n`` cameras on the run-off walls (``RUNOFF``), ``mount_height`` m up, facing the court.

    They are spread evenly along the wall perimeter, starting behind the near baseline's
    centre and going counter-clockwise seen from above: for ``n = 6`` one behind each baseline
    and two on each side wall at ``y = +-9``. Each aims at the ground point a quarter of the way
    from the court centre towards itself, which with the default 90 degree lens keeps every
    point of the court in view of at least four of the six.
    """
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if not (math.isfinite(mount_height) and mount_height > 0):
        raise ValueError(f"mount_height must be positive, got {mount_height}")
    xmin, xmax, ymin, ymax = RUNOFF
    w, h = xmax - xmin, ymax - ymin
    perimeter = 2.0 * (w + h)
    cameras = []
    for i in range(int(n)):
        s = (i * perimeter / n - xmin) % perimeter  # arc length from the corner (xmin, ymin)
        if s < w:
            x, y = xmin + s, ymin
        elif s < w + h:
            x, y = xmax, ymin + (s - w)
        elif s < 2 * w + h:
            x, y = xmax - (s - w - h), ymax
        else:
            x, y = xmin, ymax - (s - 2 * w - h)
        # Aiming slightly short of the centre tilts the camera down onto the court near it
        # while the far side stays in the frame.
        target = (0.25 * x, 0.25 * y, 0.0)
        cameras.append(look_at((x, y, mount_height), target, hfov_deg, width, height))
    return cameras
