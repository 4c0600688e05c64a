"""courtnav.control: the paper's PD controller, differential drive, and the safety layer."""

from courtnav.control.diffdrive import limit_twist, twist_to_wheels, wheels_to_twist
from courtnav.control.pd import PDController, PDGains, to_robot_frame
from courtnav.control.safety import DEFAULT_GEOFENCE, SafetyLayer

__all__ = [
    "DEFAULT_GEOFENCE",
    "PDController",
    "PDGains",
    "SafetyLayer",
    "limit_twist",
    "to_robot_frame",
    "twist_to_wheels",
    "wheels_to_twist",
]
