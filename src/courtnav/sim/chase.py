"""The chair chasing one ball in closed loop: ball physics, an intercept rule, PD control.

This is the geometric core of the simulator: a ball is launched from the far side, the chair
re-chooses an intercept point on the ball's predicted path at every control tick, the paper's
PD controller steers towards it through the safety layer, and the robot dynamics move the
chair. Success is the paper's: the chair within `success_radius` of the ball (horizontal
distance to the ball's ground track) at some moment before the ball's third bounce.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from courtnav.control import PDController, PDGains, SafetyLayer, to_robot_frame
from courtnav.geometry.court import HALF_LENGTH, RUNOFF
from courtnav.physics import WheelchairLimits, simulate_ball, wheelchair_step


@dataclass(frozen=True)
class Launch:
    """A ball launch: position (3,), velocity (3,), spin (3,) in the court frame."""

    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    spin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def speed(self) -> float:
        return float(np.linalg.norm(self.velocity))


@dataclass(frozen=True)
class ChaseConfig:
    """How the chase is run. Rates in Hz; distances in metres."""

    control_rate: float = 50.0
    physics_rate: float = 200.0
    reach: float = 0.8  # the racket meets the ball this far from the chair centre
    success_radius: float = 1.4
    hitting_band: tuple[float, float] = (0.3, 1.6)  # ball heights a seated player can hit
    start: tuple[float, float, float] = (0.0, -HALF_LENGTH - 1.5, np.pi / 2)
    gains: PDGains = field(default_factory=PDGains)
    limits: WheelchairLimits = field(default_factory=WheelchairLimits)

    def __post_init__(self) -> None:
        if self.control_rate <= 0 or self.physics_rate < self.control_rate:
            raise ValueError("need 0 < control_rate <= physics_rate")
        if self.success_radius <= 0 or self.reach < 0:
            raise ValueError("success_radius must be > 0 and reach >= 0")
        lo, hi = self.hitting_band
        if not 0 <= lo < hi:
            raise ValueError(f"hitting_band must be (low, high) with 0 <= low < high, got {lo, hi}")


@dataclass
class ChaseResult:
    """One chase. Arrays are sampled at the control rate."""

    t: np.ndarray  # (T,)
    chair: np.ndarray  # (T, 5) x, y, heading, v, omega
    ball: np.ndarray  # (T, 3)
    targets: np.ndarray  # (T, 2) intercept point chosen at each tick
    bounce_times: list[float]
    deadline: float  # third bounce, or the end of the flight
    min_distance: float  # horizontal, before the deadline
    success: bool


def _time_to_reach(distance: np.ndarray, limits: WheelchairLimits, v0: float) -> np.ndarray:
    """Rough minimum time to cover `distance` from speed v0 with trapezoidal speed profile."""
    a, vmax = limits.max_accel, limits.max_speed
    v0 = min(max(v0, 0.0), vmax)
    t_acc = (vmax - v0) / a
    d_acc = (vmax**2 - v0**2) / (2 * a)
    under = distance <= d_acc
    t_short = (-v0 + np.sqrt(v0**2 + 2 * a * np.maximum(distance, 0.0))) / a
    return np.where(under, t_short, t_acc + (distance - d_acc) / vmax)


def choose_intercept(
    now: float,
    chair: np.ndarray,
    ball_t: np.ndarray,
    ball_xyz: np.ndarray,
    first_bounce: float,
    deadline: float,
    config: ChaseConfig,
) -> np.ndarray:
    """The ball's ground-track point to drive to: the earliest hittable one the chair can reach.

    Hittable means after the first bounce, before the deadline, inside the hitting band. If
    none can be reached in time the chair heads for the last hittable point, which keeps it
    closing in rather than giving up.
    """
    lo, hi = config.hitting_band
    window = (ball_t > max(now, first_bounce)) & (ball_t <= deadline)
    window &= (ball_xyz[:, 2] >= lo) & (ball_xyz[:, 2] <= hi)
    if not np.any(window):
        window = (ball_t > now) & (ball_t <= deadline)
        if not np.any(window):
            return ball_xyz[-1, :2].copy()
    idx = np.flatnonzero(window)
    gap = np.linalg.norm(ball_xyz[idx, :2] - chair[:2], axis=1) - config.reach
    need = _time_to_reach(np.maximum(gap, 0.0), config.limits, float(chair[3]))
    ok = need <= ball_t[idx] - now
    pick = idx[np.argmax(ok)] if np.any(ok) else idx[-1]
    return ball_xyz[pick, :2].copy()


def run_chase(
    launch: Launch, config: ChaseConfig | None = None, duration: float = 4.0
) -> ChaseResult:
    """Simulate the chair chasing one launched ball until the ball's third bounce."""
    config = config or ChaseConfig()
    dt_phys = 1.0 / config.physics_rate
    traj = simulate_ball(launch.position, launch.velocity, launch.spin, duration, dt=dt_phys)
    bounce_times = [float(t) for t, _ in traj.bounces]
    deadline = bounce_times[2] if len(bounce_times) >= 3 else float(traj.t[-1])
    first_bounce = bounce_times[0] if bounce_times else 0.0

    controller = PDController(config.gains, config.limits)
    safety = SafetyLayer(config.limits, geofence=RUNOFF)
    state = np.array([*config.start, 0.0, 0.0])
    steps_per_tick = max(1, round(config.physics_rate / config.control_rate))
    dt_ctrl = steps_per_tick * dt_phys

    ts, chairs, balls, targets = [], [], [], []
    command = (0.0, 0.0)
    k = 0
    while k < len(traj.t) and traj.t[k] <= deadline:
        now = float(traj.t[k])
        target = choose_intercept(now, state, traj.t, traj.position, first_bounce, deadline, config)
        local = to_robot_frame(target, state[:3])
        command = controller.command(local, dt_ctrl)
        command = safety.filter(command, state, now, now)
        ts.append(now)
        chairs.append(state.copy())
        balls.append(traj.position[k].copy())
        targets.append(target)
        for _ in range(steps_per_tick):
            state = wheelchair_step(state, np.asarray(command), dt_phys, config.limits)
        k += steps_per_tick

    chair = np.asarray(chairs)
    ball = np.asarray(balls)
    distance = np.linalg.norm(chair[:, :2] - ball[:, :2], axis=1)
    min_distance = float(distance.min())
    return ChaseResult(
        t=np.asarray(ts),
        chair=chair,
        ball=ball,
        targets=np.asarray(targets),
        bounce_times=bounce_times,
        deadline=deadline,
        min_distance=min_distance,
        success=min_distance <= config.success_radius,
    )


def sample_launches(n: int, seed: int | np.random.Generator = 0) -> list[Launch]:
    """Groundstrokes from behind the far baseline that land in the near court.

    Speeds 18-32 m/s, elevations 3-12 degrees, topspin, flat or slice. Launches whose first
    bounce falls outside the near singles court are drawn again, so every launch is in play.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    launches: list[Launch] = []
    while len(launches) < n:
        x0 = rng.uniform(-3.5, 3.5)
        start = np.array([x0, HALF_LENGTH + rng.uniform(0.0, 2.0), rng.uniform(0.8, 1.3)])
        aim = np.array([rng.uniform(-3.8, 3.8), rng.uniform(-11.0, -4.0)])
        heading = aim - start[:2]
        heading /= np.linalg.norm(heading)
        speed = rng.uniform(18.0, 32.0)
        elevation = np.radians(rng.uniform(3.0, 12.0))
        v = speed * np.array(
            [heading[0] * np.cos(elevation), heading[1] * np.cos(elevation), np.sin(elevation)]
        )
        # Topspin's axis is the heading turned +90 degrees about z: the top of the ball moves
        # forward and omega x v points down.
        axis = np.array([-heading[1], heading[0], 0.0])
        spin_kind = rng.choice(["topspin", "flat", "slice"], p=[0.5, 0.25, 0.25])
        rate = {"topspin": 1.0, "flat": 0.15, "slice": -0.6}[spin_kind] * rng.uniform(150, 300)
        launch = Launch(tuple(start), tuple(v), tuple(axis * rate))
        traj = simulate_ball(launch.position, launch.velocity, launch.spin, 3.0)
        if not traj.bounces or traj.net_hit_t is not None:
            continue
        bx, by = traj.bounces[0][1][:2]
        if -HALF_LENGTH <= by <= 0 and abs(bx) <= 4.115:
            launches.append(launch)
    return launches
