"""courtnav.eval: trajectory metrics (RMSE, DTW, ICP, jerk) in metres on the court."""

from courtnav.eval.metrics import (
    dtw,
    dtw_distances,
    icp_distance,
    icp_distances,
    rigid_align,
    rms_jerk,
    rmse,
    to_court,
    trajectory_metrics,
)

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
