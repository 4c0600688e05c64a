"""The paper's PD waypoint controller.

With the desired point ``(x, y)`` in the robot frame (x forward, y left) the law is

    v     = k1p * d + k1d * d_dot,        d = x cos(theta) + y sin(theta) = x   (theta = 0)
    omega = k2p * e + k2d * e_dot,        e = wrap(atan2(y, x) - theta) = atan2(y, x)

where ``d`` is how far ahead the target lies and ``e`` the heading error, wrapped to
(-pi, pi] so a target just behind the left shoulder turns left and one just behind the right
turns right. Both derivatives are finite differences between successive calls.

Sign of the derivative terms: they differentiate the *errors*, not the robot's motion. For a
still target ``d_dot ~ -v`` and ``e_dot ~ -omega``, so positive ``k1d`` and ``k2d`` damp (they
take speed off as the chair closes in). Implementations that feed the robot's own speed or
yaw rate instead need negative gains for the same effect.

Default gains (``PDGains()``): k1p = 1.0 1/s, k1d = 0.5, k2p = 2.5 1/s, k2d = 0.15. Driven
through ``SafetyLayer`` and ``wheelchair_step`` at 50 Hz from rest, the chair comes within 1 m
of a target 5 m ahead after 3.4 s and within 0.2 m after 5.7 s, and does not pass it; targets
2, 10 and 20 m ahead are not overshot either. The linear law cannot be both quicker and safe
at range: with k1d = 0 or k1p above about 1.1 the chair arrives from a long run faster than
its 1.60 m/s^2 of braking can shed, and passes the target by 0.1-1.4 m. The turning gains
bring a half-turn on the spot to within 0.05 rad in 1.8 s without overshoot; k2p = 4 overshoots
by up to 1 rad because the yaw-acceleration limit (8 rad/s^2) cannot stop the spin in time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from courtnav.physics.wheelchair import WheelchairLimits, limit_twist, wrap_angle

__all__ = ["PDController", "PDGains", "to_robot_frame"]


@dataclass(frozen=True)
class PDGains:
    """Gains of the paper's PD law (see the module doc for the sign convention).

    ``turn_fade_radius`` (metres, >= 0) fades the turning term in linearly inside that distance
    of the target: right at a point the bearing atan2(y, x) is ill defined, and without the
    fade a chair that stops a few centimetres off spins on the spot.
    """

    k1p: float = 1.0
    k1d: float = 0.5
    k2p: float = 2.5
    k2d: float = 0.15
    turn_fade_radius: float = 0.25

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ValueError(f"PDGains.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"PDGains.{f.name} must be finite and >= 0, got {value}")


def _finite(name: str, value: object, last: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != last:
        raise ValueError(f"{name} must have shape (..., {last}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def to_robot_frame(point_xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Court point ``[..., 2]`` -> robot frame (x forward, y left) of ``pose [..., 3]``
    (x, y, heading). Leading dimensions broadcast. Returns ``[..., 2]``."""
    point_xy = _finite("point_xy", point_xy, 2)
    pose = _finite("pose", pose, 3)
    dx = point_xy[..., 0] - pose[..., 0]
    dy = point_xy[..., 1] - pose[..., 1]
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


class PDController:
    """Stateful PD law; ``command`` once per control tick, ``reset`` when the target jumps to a
    new episode (otherwise the derivative sees the jump as a huge error rate)."""

    def __init__(self, gains: PDGains | None = None, limits: WheelchairLimits | None = None):
        self.gains = gains or PDGains()
        self.limits = limits or WheelchairLimits()
        self._previous: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        """Forget the previous errors; the next call has zero derivative terms."""
        self._previous = None

    def command(self, target_robot: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Twist towards a target given in the robot frame.

        Args:
            target_robot: ``[2]`` (or batched ``[..., 2]``) desired point, robot frame.
            dt: seconds since the previous call, > 0.

        Returns:
            ``(v, omega)`` saturated to the limits (``limit_twist``: the pair is scaled
            together, keeping the curvature); scalars for a ``[2]`` target, else ``[...]``.
        """
        target = _finite("target_robot", target_robot, 2)
        if (
            not isinstance(dt, int | float | np.integer | np.floating)
            or not math.isfinite(dt)
            or dt <= 0
        ):
            raise ValueError(f"dt must be a finite positive number of seconds, got {dt!r}")
        x, y = target[..., 0], target[..., 1]
        distance_ahead = x
        heading_error = wrap_angle(np.arctan2(y, x))

        if self._previous is None or self._previous[0].shape != x.shape:
            d_rate = np.zeros_like(x)
            e_rate = np.zeros_like(x)
        else:
            d_rate = (distance_ahead - self._previous[0]) / dt
            # A target crossing straight behind flips e from +pi to -pi; the rate must not.
            e_rate = wrap_angle(heading_error - self._previous[1]) / dt
        self._previous = (distance_ahead, heading_error)

        g = self.gains
        v = g.k1p * distance_ahead + g.k1d * d_rate
        omega = g.k2p * heading_error + g.k2d * e_rate
        if g.turn_fade_radius > 0.0:
            omega = omega * np.minimum(1.0, np.hypot(x, y) / g.turn_fade_radius)
        v, omega = limit_twist(v, omega, self.limits)
        if v.ndim == 0:
            return np.float64(v), np.float64(omega)
        return v, omega
