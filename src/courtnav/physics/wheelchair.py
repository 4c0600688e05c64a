"""Differential-drive wheelchair dynamics with the limits of the ESTHER robot.

State arrays are ``[..., 5] = (x, y, heading, v, omega)`` in the court frame: metres, heading
in radians from +x (kept wrapped to (-pi, pi]), forward speed v in m/s, yaw rate omega in
rad/s. A command is a twist ``[..., 2] = (v, omega)``. Everything is batched over leading
dimensions.

How the limits combine (the same rules serve the simulator and ``courtnav.control``):

1. ``limit_twist`` saturates a commanded twist: v to ``max_speed``, omega to
   ``max_yaw_rate``, then both together by one factor so that neither wheel's rim speed
   ``v -/+ omega * track_width / 2`` exceeds ``max_speed``. Scaling the pair rather than each
   part keeps the path curvature omega / v, so a saturated chair drives the arc it was asked
   for, only slower.
2. ``limit_acceleration`` bounds the change of a twist over ``dt``: ``max_accel`` while |v|
   grows, ``max_decel`` while |v| shrinks, and a reversal first brakes to zero at
   ``max_decel`` and then speeds up the other way at ``max_accel`` within the same step; omega
   changes by at most ``max_yaw_accel * dt``. Limiting v and omega separately can leave the
   pair just outside the wheel limit when both move at once; the overshoot is then taken off
   omega, never v, so braking distances stay what ``max_decel`` promises.
3. ``wheelchair_step`` puts a first-order motor lag (time constant ``motor_time_constant``)
   between the saturated command and the chair, applies ``limit_acceleration`` to the lagged
   twist, and integrates the unicycle along the exact arc of the step's mean twist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

__all__ = [
    "WheelchairLimits",
    "limit_acceleration",
    "limit_twist",
    "twist_to_wheels",
    "wheelchair_rollout",
    "wheelchair_step",
    "wheels_to_twist",
    "wrap_angle",
]


@dataclass(frozen=True)
class WheelchairLimits:
    """Drive limits and geometry of the chair (defaults: ESTHER under load, DESIGN.md).

    ``max_speed`` is both the top straight-line speed and each wheel's top rim speed, so
    ``max_wheel_speed = max_speed / wheel_radius`` rad/s. ``motor_time_constant`` may be 0
    (no lag); every other field must be positive.
    """

    max_speed: float = 4.34
    max_yaw_rate: float = 5.8
    max_accel: float = 1.42
    max_decel: float = 1.60
    max_yaw_accel: float = 8.0
    track_width: float = 0.70
    wheel_radius: float = 0.30
    motor_time_constant: float = 0.10

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ValueError(f"WheelchairLimits.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"WheelchairLimits.{f.name} must be finite, got {value}")
            if f.name == "motor_time_constant":
                if value < 0.0:
                    raise ValueError(f"WheelchairLimits.{f.name} must be >= 0, got {value}")
            elif value <= 0.0:
                raise ValueError(f"WheelchairLimits.{f.name} must be > 0, got {value}")

    @property
    def max_wheel_speed(self) -> float:
        """Top wheel angular speed in rad/s."""
        return self.max_speed / self.wheel_radius


_DEFAULT_LIMITS = WheelchairLimits()


def _finite(name: str, value: object, last: int | None = None) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if last is not None and (arr.ndim == 0 or arr.shape[-1] != last):
        raise ValueError(f"{name} must have shape (..., {last}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def _check_dt(dt: float) -> float:
    if (
        not isinstance(dt, int | float | np.integer | np.floating)
        or not math.isfinite(dt)
        or dt <= 0.0
    ):
        raise ValueError(f"dt must be a finite positive number of seconds, got {dt!r}")
    return float(dt)


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles to (-pi, pi]; shape preserved.

    The half-open side matters to a controller: a target straight behind the robot gets +pi
    (turn left) every time instead of flipping between +pi and -pi.
    """
    a = np.asarray(angle, dtype=np.float64)
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    # mod can round up to exactly 2*pi for inputs a hair below pi - 2*pi*k.
    return np.where(wrapped <= -np.pi, wrapped + 2.0 * np.pi, wrapped)


def twist_to_wheels(
    v: np.ndarray | float, omega: np.ndarray | float, limits: WheelchairLimits | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Twist ``(v, omega)`` (any broadcastable shapes) -> wheel angular speeds (left, right)
    in rad/s, positive rolling forward. No limits are applied; use ``limit_twist`` first."""
    limits = limits or _DEFAULT_LIMITS
    v = _finite("v", v)
    omega = _finite("omega", omega)
    half_track = 0.5 * limits.track_width
    left = (v - omega * half_track) / limits.wheel_radius
    right = (v + omega * half_track) / limits.wheel_radius
    return left, right


def wheels_to_twist(
    left: np.ndarray | float, right: np.ndarray | float, limits: WheelchairLimits | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel angular speeds (left, right) in rad/s -> twist ``(v, omega)``; the inverse of
    ``twist_to_wheels``."""
    limits = limits or _DEFAULT_LIMITS
    left = _finite("left", left)
    right = _finite("right", right)
    v = 0.5 * limits.wheel_radius * (left + right)
    omega = limits.wheel_radius * (right - left) / limits.track_width
    return v, omega


def limit_twist(
    v: np.ndarray | float, omega: np.ndarray | float, limits: WheelchairLimits | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Saturate a twist to the speed, yaw-rate and wheel limits (rule 1 in the module doc).

    Shapes broadcast; returns ``(v, omega)`` arrays of the broadcast shape.
    """
    limits = limits or _DEFAULT_LIMITS
    v, omega = np.broadcast_arrays(_finite("v", v), _finite("omega", omega))
    v = np.clip(v, -limits.max_speed, limits.max_speed)
    omega = np.clip(omega, -limits.max_yaw_rate, limits.max_yaw_rate)
    rim = np.abs(v) + np.abs(omega) * 0.5 * limits.track_width
    scale = np.minimum(1.0, limits.max_speed / np.maximum(rim, 1e-300))
    return v * scale, omega * scale


def _limit_speed_change(
    v0: np.ndarray, target: np.ndarray, dt: float, accel: float, decel: float
) -> np.ndarray:
    # Work in the direction of current motion (u >= 0) so "accelerate" and "brake" are just
    # u growing or shrinking; a target of the other sign lies at u < 0.
    sign = np.where(v0 != 0.0, np.sign(v0), np.sign(target))
    u0 = sign * v0
    ut = sign * target
    speeding_up = np.minimum(ut, u0 + accel * dt)
    braking = np.maximum(ut, u0 - decel * dt)
    # Time left in the step after braking to a standstill, spent speeding up in reverse.
    reverse_time = dt - u0 / decel
    reversing = np.maximum(ut, -accel * np.maximum(reverse_time, 0.0))
    u1 = np.where(
        ut >= u0, speeding_up, np.where((ut < 0.0) & (reverse_time > 0.0), reversing, braking)
    )
    return sign * u1


def limit_acceleration(
    previous: np.ndarray,
    target: np.ndarray,
    dt: float,
    limits: WheelchairLimits | None = None,
) -> np.ndarray:
    """Move twist ``previous [..., 2]`` towards ``target [..., 2]`` as far as the acceleration
    limits allow in ``dt`` seconds (rule 2 in the module doc). Returns ``[..., 2]``."""
    limits = limits or _DEFAULT_LIMITS
    dt = _check_dt(dt)
    previous = _finite("previous", previous, 2)
    target = _finite("target", target, 2)
    previous, target = np.broadcast_arrays(previous, target)
    v = _limit_speed_change(
        previous[..., 0], target[..., 0], dt, limits.max_accel, limits.max_decel
    )
    step = limits.max_yaw_accel * dt
    omega = np.clip(target[..., 1], previous[..., 1] - step, previous[..., 1] + step)
    v = np.clip(v, -limits.max_speed, limits.max_speed)
    wheel_room = 2.0 * (limits.max_speed - np.abs(v)) / limits.track_width
    omega_cap = np.minimum(wheel_room, limits.max_yaw_rate)
    omega = np.clip(omega, -omega_cap, omega_cap)
    return np.stack([v, omega], axis=-1)


def wheelchair_step(
    state: np.ndarray,
    command: np.ndarray,
    dt: float,
    limits: WheelchairLimits | None = None,
) -> np.ndarray:
    """Advance the chair ``dt`` seconds under a held command.

    Args:
        state: ``[..., 5]`` (x, y, heading, v, omega).
        command: ``[..., 2]`` commanded (v, omega); leading dimensions broadcast with state's.
        dt: step in seconds, > 0. The motor lag is discretised exactly for a held command, so
            the result does not depend on dt when no limit binds.
        limits: drive limits; ESTHER's by default.

    Returns:
        ``[..., 5]`` new state, heading wrapped to (-pi, pi].
    """
    limits = limits or _DEFAULT_LIMITS
    dt = _check_dt(dt)
    state = _finite("state", state, 5)
    command = _finite("command", command, 2)
    try:
        lead = np.broadcast_shapes(state.shape[:-1], command.shape[:-1])
    except ValueError:
        raise ValueError(
            f"state {state.shape} and command {command.shape} leading dimensions do not broadcast"
        ) from None
    state = np.broadcast_to(state, (*lead, 5))
    command = np.broadcast_to(command, (*lead, 2))

    twist0 = state[..., 3:5]
    goal = np.stack(limit_twist(command[..., 0], command[..., 1], limits), axis=-1)
    tau = limits.motor_time_constant
    blend = 1.0 if tau == 0.0 else -math.expm1(-dt / tau)
    lagged = twist0 + blend * (goal - twist0)
    twist1 = limit_acceleration(twist0, lagged, dt, limits)

    # Exact arc of the step's mean twist: with a constant acceleration that is the true
    # distance travelled, so braking distances come out right at coarse dt too.
    v_mean = 0.5 * (twist0[..., 0] + twist1[..., 0])
    turn = 0.5 * (twist0[..., 1] + twist1[..., 1]) * dt
    heading = state[..., 2]
    chord = v_mean * dt * np.sinc(turn / (2.0 * np.pi))
    mid = heading + 0.5 * turn
    out = np.empty((*lead, 5))
    out[..., 0] = state[..., 0] + chord * np.cos(mid)
    out[..., 1] = state[..., 1] + chord * np.sin(mid)
    out[..., 2] = wrap_angle(heading + turn)
    out[..., 3:5] = twist1
    return out


def wheelchair_rollout(
    state: np.ndarray,
    commands: np.ndarray,
    dt: float,
    limits: WheelchairLimits | None = None,
) -> np.ndarray:
    """Integrate at the fixed rate 1/dt, holding ``commands[k]`` during step k.

    Args:
        state: ``[..., 5]`` initial state.
        commands: ``[T, ..., 2]`` one command per step.

    Returns:
        ``[T + 1, ..., 5]`` states, the initial one first.
    """
    commands = _finite("commands", commands, 2)
    if commands.ndim < 2:
        raise ValueError(f"commands must have shape (T, ..., 2), got {commands.shape}")
    current = _finite("state", state, 5)
    try:
        lead = np.broadcast_shapes(current.shape[:-1], commands.shape[1:-1])
    except ValueError:
        raise ValueError(
            f"state {current.shape} and commands {commands.shape} leading dimensions do not "
            "broadcast"
        ) from None
    states = [np.broadcast_to(current, (*lead, 5))]
    for command in commands:
        states.append(wheelchair_step(states[-1], command, dt, limits))
    return np.stack(states)
