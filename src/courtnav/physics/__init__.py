"""Ball flight and wheelchair dynamics."""

from courtnav.physics.ball import (
    BallParams,
    BallTrajectory,
    BatchTrajectory,
    bounce,
    flight_derivative,
    simulate_ball,
    simulate_balls,
)
from courtnav.physics.wheelchair import (
    WheelchairLimits,
    limit_acceleration,
    limit_twist,
    twist_to_wheels,
    wheelchair_rollout,
    wheelchair_step,
    wheels_to_twist,
    wrap_angle,
)

__all__ = [
    "BallParams",
    "BallTrajectory",
    "BatchTrajectory",
    "WheelchairLimits",
    "bounce",
    "flight_derivative",
    "limit_acceleration",
    "limit_twist",
    "simulate_ball",
    "simulate_balls",
    "twist_to_wheels",
    "wheelchair_rollout",
    "wheelchair_step",
    "wheels_to_twist",
    "wrap_angle",
]
