"""ITF tennis court model in the court frame of DESIGN.md.

Court frame: metres, right-handed, origin on the ground at the centre of the net, ``x`` to the
right as seen from the broadcast camera behind the near baseline, ``y`` towards the far
baseline, ``z`` up. All line coordinates are those of the line *centres* (the convention of
``shared/real/tennis/court_labels.json``), so keypoints are intersections of line centres.

Keypoint order (``KEYPOINT_NAMES``/``KEYPOINTS``, the order of ``court_labels.json``), "left"
meaning image left, ``x < 0``:

==  ==================  ===================
 0  far_left_doubles    (-5.485, +11.885)
 1  far_right_doubles   (+5.485, +11.885)
 2  near_left_doubles   (-5.485, -11.885)
 3  near_right_doubles  (+5.485, -11.885)
 4  far_left_singles    (-4.115, +11.885)
 5  far_right_singles   (+4.115, +11.885)
 6  near_left_singles   (-4.115, -11.885)
 7  near_right_singles  (+4.115, -11.885)
 8  far_service_left    (-4.115,  +6.40)
 9  far_service_right   (+4.115,  +6.40)
10  near_service_left   (-4.115,  -6.40)
11  near_service_right  (+4.115,  -6.40)
12  far_T               (0,       +6.40)
13  near_T              (0,       -6.40)
==  ==================  ===================

The net: 0.914 m high at the centre strap, 1.07 m at the posts, which stand 0.914 m outside the
doubles sidelines (``x = +-6.40``). ``NET_POINTS`` are the off-plane points a camera calibration
can use; the half-court tests and masks let the tracker keep to the near player's side.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from courtnav.geometry.homography import _as_homography, _as_points, invert_homography

__all__ = [
    "BASELINE_WIDTH",
    "CENTRE_MARK_LENGTH",
    "COURT_LINES",
    "DOUBLES_HALF_WIDTH",
    "HALF_LENGTH",
    "KEYPOINTS",
    "KEYPOINT_NAMES",
    "LINE_WIDTH",
    "LINE_WIDTHS",
    "NET_HEIGHT_CENTRE",
    "NET_HEIGHT_POST",
    "NET_POINTS",
    "NET_POINT_NAMES",
    "NET_POSTS",
    "NET_POST_X",
    "RUNOFF",
    "SERVICE_LINE_Y",
    "SINGLES_HALF_WIDTH",
    "half_court_mask",
    "half_region",
    "in_half",
    "net_top_z",
]

HALF_LENGTH = 11.885
SINGLES_HALF_WIDTH = 4.115
DOUBLES_HALF_WIDTH = 5.485
SERVICE_LINE_Y = 6.40
NET_POST_X = 6.40
NET_HEIGHT_CENTRE = 0.914
NET_HEIGHT_POST = 1.07
LINE_WIDTH = 0.05
BASELINE_WIDTH = 0.10
CENTRE_MARK_LENGTH = 0.10

Side = Literal["near", "far"]


def _frozen(a: ArrayLike) -> NDArray[np.float64]:
    arr = np.array(a, dtype=np.float64)
    arr.flags.writeable = False
    return arr


_KEYPOINT_TABLE: tuple[tuple[str, float, float], ...] = (
    ("far_left_doubles", -DOUBLES_HALF_WIDTH, HALF_LENGTH),
    ("far_right_doubles", DOUBLES_HALF_WIDTH, HALF_LENGTH),
    ("near_left_doubles", -DOUBLES_HALF_WIDTH, -HALF_LENGTH),
    ("near_right_doubles", DOUBLES_HALF_WIDTH, -HALF_LENGTH),
    ("far_left_singles", -SINGLES_HALF_WIDTH, HALF_LENGTH),
    ("far_right_singles", SINGLES_HALF_WIDTH, HALF_LENGTH),
    ("near_left_singles", -SINGLES_HALF_WIDTH, -HALF_LENGTH),
    ("near_right_singles", SINGLES_HALF_WIDTH, -HALF_LENGTH),
    ("far_service_left", -SINGLES_HALF_WIDTH, SERVICE_LINE_Y),
    ("far_service_right", SINGLES_HALF_WIDTH, SERVICE_LINE_Y),
    ("near_service_left", -SINGLES_HALF_WIDTH, -SERVICE_LINE_Y),
    ("near_service_right", SINGLES_HALF_WIDTH, -SERVICE_LINE_Y),
    ("far_T", 0.0, SERVICE_LINE_Y),
    ("near_T", 0.0, -SERVICE_LINE_Y),
)
KEYPOINT_NAMES: tuple[str, ...] = tuple(name for name, _, _ in _KEYPOINT_TABLE)
KEYPOINTS: NDArray[np.float64] = _frozen([(x, y) for _, x, y in _KEYPOINT_TABLE])

NET_POINT_NAMES: tuple[str, ...] = ("net_top_centre", "net_post_left_top", "net_post_right_top")
NET_POINTS: NDArray[np.float64] = _frozen(
    [
        (0.0, 0.0, NET_HEIGHT_CENTRE),
        (-NET_POST_X, 0.0, NET_HEIGHT_POST),
        (NET_POST_X, 0.0, NET_HEIGHT_POST),
    ]
)
NET_POSTS: NDArray[np.float64] = _frozen([(-NET_POST_X, 0.0, 0.0), (NET_POST_X, 0.0, 0.0)])

# The centre marks are painted inside the court, touching the baseline: this centre-line
# segment starts on the baseline's centre line and ends CENTRE_MARK_LENGTH past its inner edge.
_MARK_END = HALF_LENGTH - BASELINE_WIDTH / 2 - CENTRE_MARK_LENGTH
_D, _S, _L, _Y = DOUBLES_HALF_WIDTH, SINGLES_HALF_WIDTH, HALF_LENGTH, SERVICE_LINE_Y
COURT_LINES: dict[str, NDArray[np.float64]] = {
    "far_baseline": _frozen([(-_D, _L), (_D, _L)]),
    "near_baseline": _frozen([(-_D, -_L), (_D, -_L)]),
    "left_doubles_sideline": _frozen([(-_D, -_L), (-_D, _L)]),
    "right_doubles_sideline": _frozen([(_D, -_L), (_D, _L)]),
    "left_singles_sideline": _frozen([(-_S, -_L), (-_S, _L)]),
    "right_singles_sideline": _frozen([(_S, -_L), (_S, _L)]),
    "far_service_line": _frozen([(-_S, _Y), (_S, _Y)]),
    "near_service_line": _frozen([(-_S, -_Y), (_S, -_Y)]),
    "centre_service_line": _frozen([(0.0, -_Y), (0.0, _Y)]),
    "far_centre_mark": _frozen([(0.0, _L), (0.0, _MARK_END)]),
    "near_centre_mark": _frozen([(0.0, -_L), (0.0, -_MARK_END)]),
}
LINE_WIDTHS: dict[str, float] = {
    name: (BASELINE_WIDTH if name.endswith("baseline") else LINE_WIDTH) for name in COURT_LINES
}

RUNOFF: tuple[float, float, float, float] = (-9.0, 9.0, -18.0, 18.0)


def net_top_z(x: ArrayLike) -> NDArray[np.float64] | float:
    """Height (m) of the net top at lateral position ``x`` (m), scalar or any shape.

    The cable sags linearly from ``NET_HEIGHT_POST`` at the posts to ``NET_HEIGHT_CENTRE`` at
    the centre strap. Outside the posts (``|x| > NET_POST_X``) there is no net: NaN.
    """
    xs = np.asarray(x, dtype=np.float64)
    if not np.isfinite(xs).all():
        raise ValueError("x must be finite")
    ax = np.abs(xs)
    z = NET_HEIGHT_CENTRE + (NET_HEIGHT_POST - NET_HEIGHT_CENTRE) * ax / NET_POST_X
    z = np.where(ax <= NET_POST_X, z, np.nan)
    return float(z) if z.ndim == 0 else z


def _check_side(side: str) -> None:
    if side not in ("near", "far"):
        raise ValueError(f"side must be 'near' or 'far', got {side!r}")


def half_region(side: Side, margin: float = 0.0) -> tuple[float, float, float, float]:
    """Court-plane rectangle ``(xmin, xmax, ymin, ymax)`` of one half.

    The doubles half court from the net to the baseline, grown by ``margin`` (m) to both sides
    and behind the baseline (never across the net), clipped to ``RUNOFF``; ``margin=math.inf``
    gives the whole run-off of that half.
    """
    _check_side(side)
    if math.isnan(margin) or margin < 0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    xmin = max(-DOUBLES_HALF_WIDTH - margin, RUNOFF[0])
    xmax = min(DOUBLES_HALF_WIDTH + margin, RUNOFF[1])
    if side == "near":
        return xmin, xmax, max(-HALF_LENGTH - margin, RUNOFF[2]), 0.0
    return xmin, xmax, 0.0, min(HALF_LENGTH + margin, RUNOFF[3])


def _in_region(
    x: NDArray[np.float64], y: NDArray[np.float64], side: Side, margin: float
) -> NDArray[np.bool_]:
    xmin, xmax, ymin, ymax = half_region(side, margin)
    inside = (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
    # A point on the net line belongs to the near half only, so the halves never overlap.
    return inside & (y > 0) if side == "far" else inside


def in_half(xy: ArrayLike, side: Side, margin: float = 0.0) -> NDArray[np.bool_]:
    """Whether court points ``xy`` (N, 2) lie in the ``side`` half (see :func:`half_region`).

    Returns (N,) bool. Points on the net line (``y = 0``) count as near.
    """
    pts, single = _as_points(xy, "xy")
    out = _in_region(pts[:, 0], pts[:, 1], side, margin)
    return out[0] if single else out


def half_court_mask(
    H: ArrayLike, width: int, height: int, side: Side, margin: float = 3.0
) -> NDArray[np.uint8]:
    """Image mask (height, width) uint8, 255 where the pixel sees the ``side`` half.

    ``H`` is the court -> image homography (ground points in front of the camera at ``w > 0``,
    the convention of every ``H`` courtnav fits or builds). Each pixel centre is mapped to the
    court plane and tested with :func:`in_half`; pixels whose ray misses the ground in front
    of the camera (above the horizon) are 0. ``margin`` (m, default 3) adds the run-off to the
    sides and behind the baseline, where the near player mostly stands.
    """
    Hm = _as_homography(H)
    if int(width) != width or int(height) != height or width < 1 or height < 1:
        raise ValueError(f"width and height must be positive integers, got {width}, {height}")
    _check_side(side)
    Hinv = invert_homography(Hm)
    # Sign of Hinv's scale relative to H's: positive by construction, so q[2] > 0 <=> w > 0.
    u = np.arange(int(width), dtype=np.float64)
    v = np.arange(int(height), dtype=np.float64)[:, None]
    qx = Hinv[0, 0] * u + Hinv[0, 1] * v + Hinv[0, 2]
    qy = Hinv[1, 0] * u + Hinv[1, 1] * v + Hinv[1, 2]
    qw = Hinv[2, 0] * u + Hinv[2, 1] * v + Hinv[2, 2]
    front = qw > 0
    safe_w = np.where(front, qw, 1.0)
    inside = _in_region(qx / safe_w, qy / safe_w, side, margin) & front
    return inside.astype(np.uint8) * np.uint8(255)
