"""Trajectory metrics of planned against demonstrated chair paths (the paper's Table I).

Every metric is in metres on the court. Plans in the canonical image space are given with the
canonical ``H`` (court -> canonical pixels), and are mapped to the court through ``H^-1``
(:func:`courtnav.transfer.image_to_court`) before anything is measured; without ``H`` the
trajectories are court metres already (task-space plans).

Trajectories are ``(N, T, 2)`` (or one ``(T, 2)``). ``mask (N, T)`` marks the steps that count
(e.g. a window's ``target_mask``); a step left out of the mask is left out of both
trajectories of its pair, so the metrics compare the steps that were really demonstrated.

- :func:`rmse`: root of the mean squared point distance over every counted step.
- :func:`dtw`: mean over pairs of the cumulative dynamic-time-warping distance. By default
  this is the **sum of Euclidean point distances** along the warping path that minimises that
  sum (what ``dtaidistance.dtw_ndim.distance(..., inner_dist="euclidean")`` computes);
  ``root_sum_squares=True`` gives instead the square root of the sum of squared distances
  along the path minimising that (``dtaidistance``'s default, ``inner_dist="squared
  euclidean"``).
- :func:`icp_distance`: mean over pairs of the mean closest-point distance from the plan to the
  demonstration after rigidly aligning the plan (2D rotation + translation) by iterative
  closest point, so it measures shape alone.
- :func:`rms_jerk`: root mean square of the jerk magnitude (m/s³), from the third finite
  difference at the frame rate, over every run of four consecutive counted steps.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
from numpy.typing import ArrayLike, NDArray

from courtnav.transfer import image_to_court

__all__ = [
    "dtw",
    "dtw_distances",
    "icp_distance",
    "icp_distances",
    "rigid_align",
    "rms_jerk",
    "rmse",
    "to_court",
    "trajectory_metrics",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


# --- inputs ----------------------------------------------------------------------------------


def _trajectories(name: str, traj: ArrayLike) -> FloatArray:
    arr = np.asarray(traj, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[2] != 2 or arr.shape[1] < 1:
        raise ValueError(f"{name} must have shape (N, T, 2) or (T, 2), got {np.shape(traj)}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} holds NaN or infinite values")
    return arr


def to_court(traj: ArrayLike, H: ArrayLike | None) -> FloatArray:
    """``traj (N, T, 2)`` (or ``(T, 2)``) in canonical pixels mapped to court metres through
    ``H^-1``; returned as ``(N, T, 2)``. With ``H=None`` the input is returned (checked)."""
    arr = _trajectories("traj", traj)
    if H is None:
        return arr
    return image_to_court(np.asarray(H, dtype=np.float64), arr.reshape(-1, 2)).reshape(arr.shape)


def _mask(mask: ArrayLike | None, shape: tuple[int, int]) -> BoolArray:
    if mask is None:
        return np.ones(shape, dtype=bool)
    m = np.asarray(mask)
    if m.ndim == 1:
        m = m[None]
    if m.shape != shape:
        raise ValueError(f"mask must have shape {shape}, got {np.shape(mask)}")
    return m.astype(bool)


def _pair(
    pred: ArrayLike, truth: ArrayLike, mask: ArrayLike | None, H: ArrayLike | None
) -> tuple[FloatArray, FloatArray, BoolArray]:
    p, t = _trajectories("pred", pred), _trajectories("truth", truth)
    if p.shape != t.shape:
        raise ValueError(f"pred and truth must have the same shape, got {p.shape}, {t.shape}")
    return to_court(p, H), to_court(t, H), _mask(mask, p.shape[:2])


def _by_mask_pattern(mask: BoolArray) -> Iterator[tuple[NDArray[np.intp], BoolArray]]:
    """Groups of rows sharing one mask pattern: (row indices, the pattern (T,)); patterns
    with no counted step are skipped. Masks are mostly all-True, so one group does the bulk
    of the work vectorised."""
    patterns, inverse = np.unique(mask, axis=0, return_inverse=True)
    for k, pattern in enumerate(patterns):
        if pattern.any():
            yield np.flatnonzero(inverse.reshape(-1) == k), pattern


def _per_pair(
    fn: Callable[[FloatArray, FloatArray], FloatArray],
    p: FloatArray,
    t: FloatArray,
    mask: BoolArray,
) -> FloatArray:
    """``fn`` over each pair's counted steps, batched by mask pattern; NaN for pairs with
    none."""
    out = np.full(len(p), np.nan)
    for rows, pattern in _by_mask_pattern(mask):
        out[rows] = fn(p[rows][:, pattern], t[rows][:, pattern])
    return out


def _mean(values: FloatArray, name: str) -> float:
    ok = np.isfinite(values)
    if not ok.any():
        raise ValueError(f"{name}: no trajectory has a step left in the mask")
    return float(values[ok].mean())


# --- RMSE ------------------------------------------------------------------------------------


def rmse(
    pred: ArrayLike, truth: ArrayLike, mask: ArrayLike | None = None, H: ArrayLike | None = None
) -> float:
    """Root mean squared point distance (m) between ``pred`` and ``truth`` ``(N, T, 2)`` over
    the counted steps. With ``H`` both are canonical pixels, mapped to the court first."""
    p, t, m = _pair(pred, truth, mask, H)
    if not m.any():
        raise ValueError("rmse: the mask leaves no step")
    sq = np.square(p - t).sum(axis=2)
    return float(np.sqrt(sq[m].mean()))


# --- DTW -------------------------------------------------------------------------------------


def _dtw_batch(a: FloatArray, b: FloatArray, root_sum_squares: bool) -> FloatArray:
    """Cumulative DTW of pairs ``a``, ``b`` ``(N, T, 2)``, vectorised over N: the classic
    recursion D[i, j] = c(i, j) + min(D[i-1, j], D[i, j-1], D[i-1, j-1])."""
    d2 = np.square(a[:, :, None, :] - b[:, None, :, :]).sum(axis=3)  # (N, T, T)
    cost = d2 if root_sum_squares else np.sqrt(d2)
    n, ta, tb = cost.shape
    D = np.full((n, ta + 1, tb + 1), np.inf)
    D[:, 0, 0] = 0.0
    for i in range(1, ta + 1):
        for j in range(1, tb + 1):
            best = np.minimum(np.minimum(D[:, i - 1, j], D[:, i, j - 1]), D[:, i - 1, j - 1])
            D[:, i, j] = cost[:, i - 1, j - 1] + best
    total = D[:, ta, tb]
    return np.sqrt(total) if root_sum_squares else total


def dtw_distances(
    pred: ArrayLike,
    truth: ArrayLike,
    mask: ArrayLike | None = None,
    H: ArrayLike | None = None,
    *,
    root_sum_squares: bool = False,
) -> FloatArray:
    """Cumulative DTW distance of each pair ``(N,)`` (see the module docstring); NaN for a
    pair without counted steps."""
    p, t, m = _pair(pred, truth, mask, H)
    return _per_pair(lambda a, b: _dtw_batch(a, b, root_sum_squares), p, t, m)


def dtw(
    pred: ArrayLike,
    truth: ArrayLike,
    mask: ArrayLike | None = None,
    H: ArrayLike | None = None,
    *,
    root_sum_squares: bool = False,
) -> float:
    """Mean cumulative DTW distance over the pairs (default: sum of metres along the path)."""
    return _mean(dtw_distances(pred, truth, mask, H, root_sum_squares=root_sum_squares), "dtw")


# --- ICP -------------------------------------------------------------------------------------


def rigid_align(src: ArrayLike, dst: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Least-squares rotation ``R (N, 2, 2)`` and translation ``t (N, 2)`` taking the points
    ``src`` onto their correspondences ``dst`` ``(N, K, 2)`` (Kabsch, reflections excluded):
    ``dst ≈ src @ R.T + t``."""
    s = np.asarray(src, dtype=np.float64)
    d = np.asarray(dst, dtype=np.float64)
    if s.ndim != 3 or s.shape != d.shape or s.shape[2] != 2:
        raise ValueError(f"src and dst must both have shape (N, K, 2), got {s.shape}, {d.shape}")
    cs, cd = s.mean(axis=1), d.mean(axis=1)
    cov = np.einsum("nki,nkj->nij", d - cd[:, None], s - cs[:, None])
    U, _, Vt = np.linalg.svd(cov)
    # A reflection would mirror the plan; flip the weakest axis instead (proper rotation).
    sign = np.sign(np.linalg.det(U @ Vt))
    sign[sign == 0] = 1.0
    U[:, :, 1] *= sign[:, None]
    R = U @ Vt
    t = cd - np.einsum("nij,nj->ni", R, cs)
    return R, t


def _nearest(src: FloatArray, dst: FloatArray) -> tuple[FloatArray, NDArray[np.intp]]:
    """Distance from each ``src`` point to its closest ``dst`` point, and that point's index."""
    d = np.sqrt(np.square(src[:, :, None, :] - dst[:, None, :, :]).sum(axis=3))
    idx = d.argmin(axis=2)
    return np.take_along_axis(d, idx[:, :, None], axis=2)[:, :, 0], idx


def _icp_batch(src: FloatArray, dst: FloatArray, max_iter: int, tol: float) -> FloatArray:
    """Mean closest-point distance after ICP, started from the rigid fit of step i onto
    step i: both paths are sampled at the same times, so that start is usually close to the
    answer, and, unlike starting from the identity, it moves with the plan, which keeps the
    result independent of where the plan lies. The best distance of any iterate is kept."""
    R, t = rigid_align(src, dst)
    moved = np.einsum("nij,nkj->nki", R, src) + t[:, None]
    dist, idx = _nearest(moved, dst)
    best = dist.mean(axis=1)
    for _ in range(max_iter):
        match = np.take_along_axis(dst, idx[:, :, None], axis=1)
        R, t = rigid_align(src, match)
        moved = np.einsum("nij,nkj->nki", R, src) + t[:, None]
        dist, idx = _nearest(moved, dst)
        error = dist.mean(axis=1)
        improved = best - error
        best = np.minimum(best, error)
        if np.all(improved <= tol):
            break
    return best


def icp_distances(
    pred: ArrayLike,
    truth: ArrayLike,
    mask: ArrayLike | None = None,
    H: ArrayLike | None = None,
    *,
    max_iter: int = 50,
    tol: float = 1e-9,
) -> FloatArray:
    """ICP distance (m) of each pair ``(N,)``: ``pred`` rigidly aligned onto ``truth``, then
    the mean distance of its points to their closest ``truth`` points."""
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
    p, t, m = _pair(pred, truth, mask, H)
    return _per_pair(lambda a, b: _icp_batch(a, b, max_iter, tol), p, t, m)


def icp_distance(
    pred: ArrayLike,
    truth: ArrayLike,
    mask: ArrayLike | None = None,
    H: ArrayLike | None = None,
    *,
    max_iter: int = 50,
    tol: float = 1e-9,
) -> float:
    """Mean ICP distance (m) over the pairs."""
    values = icp_distances(pred, truth, mask, H, max_iter=max_iter, tol=tol)
    return _mean(values, "icp_distance")


# --- jerk ------------------------------------------------------------------------------------


def rms_jerk(
    traj: ArrayLike, fps: float, mask: ArrayLike | None = None, H: ArrayLike | None = None
) -> float:
    """RMS jerk magnitude (m/s³) of ``traj (N, T, 2)`` sampled at ``fps``: the third finite
    difference times ``fps³``, over every window of four consecutive counted steps (T >= 4)."""
    fps = float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    x = to_court(traj, H)
    if x.shape[1] < 4:
        raise ValueError(f"rms_jerk needs at least 4 steps per trajectory, got {x.shape[1]}")
    m = _mask(mask, x.shape[:2])
    jerk = np.diff(x, n=3, axis=1) * fps**3  # (N, T - 3, 2)
    ok = m[:, :-3] & m[:, 1:-2] & m[:, 2:-1] & m[:, 3:]
    if not ok.any():
        raise ValueError("rms_jerk: the mask leaves no four consecutive steps")
    return float(np.sqrt(np.square(jerk).sum(axis=2)[ok].mean()))


def trajectory_metrics(
    pred: ArrayLike,
    truth: ArrayLike,
    fps: float,
    mask: ArrayLike | None = None,
    H: ArrayLike | None = None,
) -> dict[str, float]:
    """Table I's four numbers for a set of plans: ``rmse``, ``dtw``, ``icp`` (m) and
    ``jerk`` (m/s³, of the plans over all their steps: a plan is whole even where the
    demonstration it is compared with was padded)."""
    p, t, m = _pair(pred, truth, mask, H)
    return {
        "rmse": rmse(p, t, m),
        "dtw": dtw(p, t, m),
        "icp": icp_distance(p, t, m),
        "jerk": rms_jerk(p, fps),
    }
