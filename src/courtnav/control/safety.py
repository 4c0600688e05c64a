"""The safety layer every drive command passes through before it reaches the motors.

In order, each call to ``SafetyLayer.filter``:

1. **Watchdog**: if no fresh target has arrived within ``watchdog_timeout`` seconds (or none
   ever did) the requested twist is replaced by a stop.
2. **Velocity limits**: ``limit_twist`` (speed, yaw rate, and each wheel's rim speed).
3. **Acceleration limits**: the output moves from the previous output at most as fast as
   ``limit_acceleration`` allows over the time since the previous call, so a watchdog stop
   ramps down at ``max_decel`` rather than slamming the brakes.
4. **Geofence**: the chair's reference point must stay inside the rectangle
   ``(xmin, xmax, ymin, ymax)`` shrunk by ``margin``. From the output speed ``u`` the chair
   needs ``u * (tau + dt) + u^2 / (2 max_decel)`` metres to stop (motor lag tau and one control
   period pass before the brakes bite). That stopping distance is checked along every
   direction the chair can face while it stops (the heading swept by the commanded yaw rate
   over the stopping time), and the speed is cut to the largest value that stops inside the
   fence. Motion that moves away from a wall, or back in from outside, is not limited.

This layer is open loop in the sense of a velocity smoother: it rate-limits its own previous
output, started from the chair's measured twist on the first call and after ``reset``.
"""

from __future__ import annotations

import math

import numpy as np

from courtnav.geometry import RUNOFF
from courtnav.physics.wheelchair import WheelchairLimits, limit_acceleration, limit_twist

__all__ = ["DEFAULT_GEOFENCE", "SafetyLayer"]

# The fence defaults to the court's run-off area, (xmin, xmax, ymin, ymax) in court metres.
DEFAULT_GEOFENCE: tuple[float, float, float, float] = RUNOFF


def _scalar(name: str, value: object) -> float:
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {out}")
    return out


def _free_distance(
    position: np.ndarray, directions: np.ndarray, box: tuple[float, float, float, float]
) -> float:
    """Shortest distance the point can travel along any of ``directions [K, 2]`` (unit
    vectors) before crossing a wall of ``box`` outwards. A wall the point is already past
    counts only against directions that go further out (distance 0), so driving back in is
    free."""
    lows = np.array([box[0], box[2]])
    highs = np.array([box[1], box[3]])
    with np.errstate(divide="ignore", invalid="ignore"):
        to_high = np.where(directions > 0.0, (highs - position) / directions, np.inf)
        to_low = np.where(directions < 0.0, (lows - position) / directions, np.inf)
    # Already past a wall and heading further out gives a negative distance: no room at all.
    return float(max(0.0, np.min(np.minimum(to_high, to_low))))


def _headings_swept(heading: float, turn: float) -> np.ndarray:
    """The ends of the heading interval [heading, heading + turn] plus every axis direction
    inside it: the free distance to a rectangle's wall is smallest at one of those."""
    turn = float(np.clip(turn, -np.pi, np.pi))
    lo, hi = sorted((heading, heading + turn))
    axes = np.arange(math.floor(lo / (np.pi / 2)), math.ceil(hi / (np.pi / 2)) + 1) * (np.pi / 2)
    return np.concatenate([[lo, hi], axes[(axes > lo) & (axes < hi)]])


class SafetyLayer:
    """Watchdog, velocity and acceleration limits, and a braking-aware geofence.

    Args:
        limits: the chair's limits (also used to predict its stopping distance).
        geofence: ``(xmin, xmax, ymin, ymax)`` in court metres; the run-off area by default.
        watchdog_timeout: seconds a target stays fresh, > 0.
        margin: metres kept between the chair's reference point and the fence, >= 0.
    """

    def __init__(
        self,
        limits: WheelchairLimits | None = None,
        geofence: tuple[float, float, float, float] = DEFAULT_GEOFENCE,
        watchdog_timeout: float = 0.3,
        margin: float = 0.05,
    ):
        self.limits = limits or WheelchairLimits()
        try:
            fence = np.asarray(geofence, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"geofence must be 4 numbers, got {geofence!r}") from None
        if fence.shape != (4,) or not np.all(np.isfinite(fence)):
            raise ValueError(f"geofence must be finite (xmin, xmax, ymin, ymax), got {geofence!r}")
        self.margin = _scalar("margin", margin)
        if self.margin < 0.0:
            raise ValueError(f"margin must be >= 0, got {margin}")
        xmin, xmax, ymin, ymax = (float(g) for g in fence)
        if not (xmax - xmin > 2.0 * self.margin and ymax - ymin > 2.0 * self.margin):
            raise ValueError(
                f"geofence must have xmin < xmax and ymin < ymax with room for the margin "
                f"{self.margin}, got {geofence!r}"
            )
        self.geofence: tuple[float, float, float, float] = (xmin, xmax, ymin, ymax)
        self._box = (xmin + self.margin, xmax - self.margin, ymin + self.margin, ymax - self.margin)
        self.watchdog_timeout = _scalar("watchdog_timeout", watchdog_timeout)
        if self.watchdog_timeout <= 0.0:
            raise ValueError(f"watchdog_timeout must be > 0, got {watchdog_timeout}")
        self.reset()

    def reset(self) -> None:
        """Forget the previous output; the next call starts from the chair's own twist."""
        self._last_t: float | None = None
        self._last_output: np.ndarray | None = None
        self.watchdog_tripped = False
        self.fence_limited = False

    def filter(
        self,
        command: tuple[float, float] | np.ndarray,
        state: np.ndarray,
        t: float,
        target_t: float | None,
    ) -> tuple[float, float]:
        """Make a command safe to send.

        Args:
            command: requested ``(v, omega)``.
            state: ``[5]`` the chair's current (x, y, heading, v, omega).
            t: now, seconds; must not go backwards between calls.
            target_t: when the latest target arrived (seconds, <= t), or None if none has.

        Returns:
            The safe ``(v, omega)`` as floats. ``watchdog_tripped`` and ``fence_limited``
            tell whether this call stopped for a stale target or cut speed at the fence.
        """
        command = np.asarray(command, dtype=np.float64)
        if command.shape != (2,) or not np.all(np.isfinite(command)):
            raise ValueError(f"command must be a finite (v, omega) pair, got {command!r}")
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (5,) or not np.all(np.isfinite(state)):
            raise ValueError(f"state must be a finite [5] (x, y, heading, v, omega), got {state!r}")
        t = _scalar("t", t)
        if self._last_t is not None and t < self._last_t:
            raise ValueError(f"t went backwards: {t} after {self._last_t}")
        if target_t is not None:
            target_t = _scalar("target_t", target_t)
            if target_t > t:
                raise ValueError(f"target_t ({target_t}) is later than t ({t})")

        self.watchdog_tripped = target_t is None or t - target_t > self.watchdog_timeout
        wanted = np.zeros(2) if self.watchdog_tripped else command
        wanted = np.array(limit_twist(wanted[0], wanted[1], self.limits))

        if self._last_output is None:
            previous = np.array(limit_twist(state[3], state[4], self.limits))
            dt = 0.0
        else:
            previous = self._last_output
            dt = t - self._last_t
        out = limit_acceleration(previous, wanted, dt, self.limits) if dt > 0.0 else previous

        v, omega = float(out[0]), float(out[1])
        allowed = self._fence_speed(state, v, omega, dt)
        self.fence_limited = abs(v) > allowed
        if self.fence_limited:
            v = math.copysign(allowed, v)

        self._last_t = t
        self._last_output = np.array([v, omega])
        return v, omega

    def _fence_speed(self, state: np.ndarray, v: float, omega: float, dt: float) -> float:
        """Largest |v| along the sign of ``v`` that can still stop inside the fence."""
        if v == 0.0:
            return 0.0
        decel = self.limits.max_decel
        lag = self.limits.motor_time_constant + dt
        stop_time = abs(v) / decel + lag
        heading = state[2] + (0.0 if v > 0.0 else np.pi)
        angles = _headings_swept(heading, omega * stop_time)
        directions = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
        room = _free_distance(state[:2], directions, self._box)
        # Largest u with u * lag + u^2 / (2 decel) <= room.
        return decel * (math.sqrt(lag * lag + 2.0 * room / decel) - lag)
