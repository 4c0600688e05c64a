"""courtnav.geometry: the court, cameras, homographies and calibration.

Everything here works in the court frame of DESIGN.md (metres, origin at the centre of the
net on the ground, ``x`` right from the broadcast camera, ``y`` to the far baseline, ``z`` up)
and in image pixels with the origin at the centre of the top-left pixel.

- :mod:`.court`: ITF court lines, the 14 keypoints, net points, half-court tests and masks.
- :mod:`.camera`: pinhole ``Camera`` (``K``, ``R``, ``t``, radial ``k1``), ``look_at`` and the
  broadcast and wall camera presets.
- :mod:`.homography`: fitting (RANSAC), applying, inverting, composing homographies, and the
  mapping of a frame into the canonical expert view.
- :mod:`.calibration`: the full camera from court keypoints and net points.
"""

from courtnav.geometry.calibration import Calibration, calibrate_camera
from courtnav.geometry.camera import (
    Camera,
    broadcast_camera,
    distort,
    look_at,
    undistort,
    wall_cameras,
)
from courtnav.geometry.court import (
    BASELINE_WIDTH,
    CENTRE_MARK_LENGTH,
    COURT_LINES,
    DOUBLES_HALF_WIDTH,
    HALF_LENGTH,
    KEYPOINT_NAMES,
    KEYPOINTS,
    LINE_WIDTH,
    LINE_WIDTHS,
    NET_HEIGHT_CENTRE,
    NET_HEIGHT_POST,
    NET_POINT_NAMES,
    NET_POINTS,
    NET_POST_X,
    NET_POSTS,
    RUNOFF,
    SERVICE_LINE_Y,
    SINGLES_HALF_WIDTH,
    half_court_mask,
    half_region,
    in_half,
    net_top_z,
)
from courtnav.geometry.homography import (
    HomographyFit,
    apply_homography,
    compose,
    fit_homography,
    homography_fit,
    invert_homography,
    to_canonical,
    warp_to_canonical,
)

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
    "Calibration",
    "Camera",
    "HomographyFit",
    "apply_homography",
    "broadcast_camera",
    "calibrate_camera",
    "compose",
    "distort",
    "fit_homography",
    "half_court_mask",
    "half_region",
    "homography_fit",
    "in_half",
    "invert_homography",
    "look_at",
    "net_top_z",
    "to_canonical",
    "undistort",
    "wall_cameras",
    "warp_to_canonical",
]
