"""Expert wheelchair tennis players: who they are, how they steer, where they meet the ball.

A player is a `PlayerParams` (seeded by `PlayerParams.sample`) driving a wheelchair through
`courtnav.physics.wheelchair.wheelchair_step` with human limits (`PlayerParams.limits`). On top
of the dynamics sits a steering law of its own (`steer`): heading control, a speed profile that
brakes in time to stop at the goal, slowing down while the heading is far off (a differential
drive turns on the spot rather than slides), reversing only for short hops, and a cap on the
lateral acceleration so the chair does not tip in fast turns.

`plan_intercept` is the anticipation: given the incoming ball's future (from the ball physics)
it rolls the steering law out, batched, towards every candidate contact point beside the ball
(forehand and backhand side, `reach` metres from the ball) and picks the earliest one the chair
really gets to, preferring the ball between its first and second bounce and falling back to the
window between the second and third (wheelchair rules allow two bounces).

Sides: "near" is the player at y < 0 facing +y, "far" the one at y > 0 facing -y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np

from courtnav.geometry.court import HALF_LENGTH, RUNOFF
from courtnav.physics.wheelchair import WheelchairLimits, wheelchair_step, wrap_angle

__all__ = [
    "ARRIVE_TOLERANCE",
    "EDGE_MARGIN",
    "HIT_RADIUS",
    "Intercept",
    "PlayerParams",
    "allowed_area",
    "drive_step",
    "facing_heading",
    "home_position",
    "plan_intercept",
    "rollout",
    "side_sign",
    "steer",
]

ARRIVE_TOLERANCE = 0.12  # m: inside this the chair counts as at its goal and stops
HIT_RADIUS = 1.1  # m: chair centre to ball (horizontal) at contact, racket plus arm
PREPARED_TOLERANCE = 0.35  # m: "set up" means this close to the contact point ...
PREPARATION_TIME = 0.15  # s: ... this long before the ball arrives
REVERSE_RADIUS = 1.8  # m: goals behind the chair closer than this are reached backwards
HEADING_GAIN = 5.0  # 1/s: yaw-rate command per radian of heading error
BRAKE_MARGIN = 0.85  # plan braking at this fraction of max_decel
FINAL_HEADING_DEADBAND = 0.03  # rad
SNAP_SPEED = 0.01  # m/s and rad/s: a stopped chair's leftover twist is zeroed below this
# Keep off the fences: the run-off is (-9, 9) x (-18, 18); goals stay this far inside it.
FENCE_MARGIN = 0.4
NET_MARGIN = 0.8  # m: nobody drives closer to the net than this
EDGE_MARGIN = 0.15  # m: the hard limit the speed cap keeps every chair inside


def side_sign(side: str) -> float:
    """-1 for "near" (y < 0), +1 for "far"."""
    if side == "near":
        return -1.0
    if side == "far":
        return 1.0
    raise ValueError(f"side must be 'near' or 'far', got {side!r}")


def facing_heading(side: str) -> float:
    """Heading (rad from +x) of a player of `side` facing the net."""
    return -side_sign(side) * math.pi / 2


def _uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


@dataclass(frozen=True)
class PlayerParams:
    """One expert wheelchair player.

    reaction_time: s from the opponent's contact until the chair responds (0.15-0.30).
    aggressiveness: 0 (steady, safe margins) .. 1 (fast, close to the lines, takes the ball
        early on the rise).
    home_depth: m behind the baseline where the player waits between shots (wheelchair
        players stay deep to let the ball drop).
    handedness: +1 right-handed, -1 left-handed.
    max_speed (m/s, about 4), max_accel and max_decel (m/s^2, 1-2): pushing limits.
    max_yaw_rate (rad/s), max_lateral_accel (m/s^2): how fast the chair turns on the spot
        and how hard it may corner at speed.
    reach: m from the chair centre to the ball at a comfortable contact (0.6-0.9), to the
        right or left depending on forehand/backhand and handedness.
    skill: 0..1, scales the execution noise of shots down.
    """

    reaction_time: float = 0.22
    aggressiveness: float = 0.5
    home_depth: float = 1.8
    handedness: int = 1
    max_speed: float = 4.0
    max_accel: float = 1.6
    max_decel: float = 1.8
    max_yaw_rate: float = 4.0
    max_lateral_accel: float = 4.0
    reach: float = 0.75
    skill: float = 0.6

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"PlayerParams.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"PlayerParams.{f.name} must be finite, got {value}")
        ranges = {
            "reaction_time": (0.15, 0.30),
            "aggressiveness": (0.0, 1.0),
            "home_depth": (0.0, 5.0),
            "max_speed": (2.5, 5.0),
            "max_accel": (1.0, 2.0),
            "max_decel": (1.0, 2.0),
            "max_yaw_rate": (1.0, 8.0),
            "max_lateral_accel": (1.0, 8.0),
            "reach": (0.6, 0.9),
            "skill": (0.0, 1.0),
        }
        for name, (lo, hi) in ranges.items():
            value = getattr(self, name)
            if not lo <= value <= hi:
                raise ValueError(f"PlayerParams.{name} must be in [{lo}, {hi}], got {value}")
        if self.handedness not in (1, -1):
            raise ValueError(f"PlayerParams.handedness must be +1 or -1, got {self.handedness}")

    @classmethod
    def sample(cls, rng: np.random.Generator) -> PlayerParams:
        """A random expert (reaction, style, depth, hand, pushing power) drawn from `rng`."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        return cls(
            reaction_time=_uniform(rng, 0.15, 0.30),
            aggressiveness=_uniform(rng, 0.1, 0.95),
            home_depth=_uniform(rng, 2.0, 4.0),
            handedness=1 if rng.random() < 0.85 else -1,
            max_speed=_uniform(rng, 3.6, 4.4),
            max_accel=_uniform(rng, 1.2, 2.0),
            max_decel=_uniform(rng, 1.4, 2.0),
            max_yaw_rate=_uniform(rng, 4.0, 6.0),
            max_lateral_accel=_uniform(rng, 3.5, 5.0),
            reach=_uniform(rng, 0.6, 0.9),
            skill=_uniform(rng, 0.4, 0.9),
        )

    @cached_property
    def limits(self) -> WheelchairLimits:
        """The chair's drive limits for `wheelchair_step` (a sports chair pushed by hand)."""
        return WheelchairLimits(
            max_speed=self.max_speed,
            max_yaw_rate=self.max_yaw_rate,
            max_accel=self.max_accel,
            max_decel=self.max_decel,
            max_yaw_accel=20.0,
            track_width=0.80,  # cambered sports-chair wheels sit wide
            wheel_radius=0.33,
            motor_time_constant=0.12,  # a push stroke takes a moment to bite
        )


def _check_last(name: str, value, size: int) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0 or a.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got {a.shape}")
    return a


def steer(state: np.ndarray, goal: np.ndarray, params: PlayerParams) -> np.ndarray:
    """Twist command `(..., 2)` (v, omega) taking chairs `state (..., 5)` to `goal (..., 3)`.

    `goal` is (x, y, heading); a NaN heading means "stop facing whichever way you arrive".
    Within `ARRIVE_TOLERANCE` of the goal position the chair stops and turns on the spot to
    the goal heading. Elsewhere: the speed is what still lets it stop at the goal braking at
    `BRAKE_MARGIN * max_decel` (allowing for the motor lag), times cos^2 of the heading
    error so that it turns first and drives second; goals close behind it are reached in
    reverse. The yaw rate is proportional to the heading error, capped by the lateral
    acceleration limit at the current speed.
    """
    s = _check_last("state", state, 5)
    g = _check_last("goal", goal, 3)
    if not np.all(np.isfinite(s)):
        raise ValueError("state must be finite")
    if not np.all(np.isfinite(g[..., :2])):
        raise ValueError("goal x, y must be finite")
    lead = np.broadcast_shapes(s.shape[:-1], g.shape[:-1])
    s = np.broadcast_to(s, (*lead, 5))
    g = np.broadcast_to(g, (*lead, 3))
    dx = g[..., 0] - s[..., 0]
    dy = g[..., 1] - s[..., 1]
    distance = np.hypot(dx, dy)
    heading, v = s[..., 2], s[..., 3]
    error = wrap_angle(np.arctan2(dy, dx) - heading)
    # Reverse for short hops to a goal behind, and keep reversing once started (hysteresis),
    # instead of a three-point turn.
    reverse = (distance < REVERSE_RADIUS) & (
        (np.abs(error) > 2 * np.pi / 3) | ((v < -0.05) & (np.abs(error) > np.pi / 2))
    )
    error = np.where(reverse, wrap_angle(error - np.pi), error)
    direction = np.where(reverse, -1.0, 1.0)

    tau = params.limits.motor_time_constant
    room = np.maximum(distance - ARRIVE_TOLERANCE - np.abs(v) * tau, 0.0)
    profile = np.minimum(params.max_speed, np.sqrt(2.0 * BRAKE_MARGIN * params.max_decel * room))
    align = np.clip(np.cos(error), 0.0, 1.0) ** 2
    v_cmd = direction * profile * align
    w_cmd = HEADING_GAIN * error

    arrived = distance < ARRIVE_TOLERANCE
    final_error = wrap_angle(np.where(np.isnan(g[..., 2]), heading, g[..., 2]) - heading)
    final_error = np.where(np.abs(final_error) < FINAL_HEADING_DEADBAND, 0.0, final_error)
    v_cmd = np.where(arrived, 0.0, v_cmd)
    w_cmd = np.where(arrived, HEADING_GAIN * final_error, w_cmd)

    # A goal that jumps while the chair is going fast (a new plan, the end of a point) must not
    # carry it through a fence or under the net: never drive faster than it can stop before
    # the edge of its side's area along the way it is moving.
    moving = np.where(v_cmd != 0.0, np.sign(v_cmd), np.sign(v))
    room_edge = _edge_distance(
        s[..., 0], s[..., 1], moving * np.cos(heading), moving * np.sin(heading)
    )
    room_edge = np.maximum(room_edge - np.abs(v) * tau, 0.0)
    edge_cap = np.sqrt(2.0 * BRAKE_MARGIN * params.max_decel * room_edge)
    v_cmd = np.clip(v_cmd, -edge_cap, edge_cap)

    w_cap = np.minimum(params.max_yaw_rate, params.max_lateral_accel / np.maximum(np.abs(v), 0.1))
    return np.stack([v_cmd, np.clip(w_cmd, -w_cap, w_cap)], axis=-1)


def _edge_distance(x, y, dx, dy) -> np.ndarray:
    """Distance from (x, y) along unit direction (dx, dy) to the edge of the area a chair may
    use: `EDGE_MARGIN` inside the run-off fences and short of the net on its own side."""
    xmin, xmax = RUNOFF[0] + EDGE_MARGIN, RUNOFF[1] - EDGE_MARGIN
    near = y < 0
    ymin = np.where(near, RUNOFF[2] + EDGE_MARGIN, EDGE_MARGIN)
    ymax = np.where(near, -EDGE_MARGIN, RUNOFF[3] - EDGE_MARGIN)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (xmax - x) / dx, np.where(dx < 0, (xmin - x) / dx, np.inf))
        ty = np.where(dy > 0, (ymax - y) / dy, np.where(dy < 0, (ymin - y) / dy, np.inf))
    return np.maximum(np.minimum(tx, ty), 0.0)


def drive_step(state: np.ndarray, goal: np.ndarray, params: PlayerParams, dt: float) -> np.ndarray:
    """One step `(..., 5)` of a chair under `steer` and `wheelchair_step`.

    A chair that is stopping at its goal has its leftover twist zeroed below `SNAP_SPEED`
    (the motor lag would otherwise leave it creeping forever), so a waiting player is
    exactly still.
    """
    command = steer(state, goal, params)
    out = wheelchair_step(state, command, dt, params.limits)
    idle = (command[..., 0] == 0.0) & (command[..., 1] == 0.0)
    snap = idle & (np.abs(out[..., 3]) < SNAP_SPEED) & (np.abs(out[..., 4]) < SNAP_SPEED)
    out[..., 3] = np.where(snap, 0.0, out[..., 3])
    out[..., 4] = np.where(snap, 0.0, out[..., 4])
    return out


def rollout(
    state: np.ndarray, goal: np.ndarray, params: PlayerParams, dt: float, n_steps: int
) -> np.ndarray:
    """States `(n_steps + 1, ..., 5)` of chairs driving to fixed goals, the start first.

    `state (5,)` or `(..., 5)` and `goal (..., 3)` broadcast: one chair can be rolled out
    towards many goals at once.
    """
    if n_steps < 0:
        raise ValueError(f"n_steps must be >= 0, got {n_steps}")
    s = _check_last("state", state, 5)
    g = _check_last("goal", goal, 3)
    lead = np.broadcast_shapes(s.shape[:-1], g.shape[:-1])
    current = np.broadcast_to(s, (*lead, 5)).copy()
    g = np.broadcast_to(g, (*lead, 3))
    out = np.empty((n_steps + 1, *lead, 5))
    out[0] = current
    for k in range(n_steps):
        current = drive_step(current, g, params, dt)
        out[k + 1] = current
    return out


def home_position(side: str, params: PlayerParams, x: float = 0.0) -> np.ndarray:
    """Goal `(3,)` (x, y, heading) where a player of `side` waits: `home_depth` behind its
    baseline at lateral position `x` (clipped inside the fences), facing the net."""
    sign = side_sign(side)
    x = float(np.clip(x, RUNOFF[0] + FENCE_MARGIN, RUNOFF[1] - FENCE_MARGIN))
    y = sign * min(HALF_LENGTH + params.home_depth, RUNOFF[3] - FENCE_MARGIN)
    return np.array([x, y, facing_heading(side)])


def allowed_area(side: str) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) where a player of `side` may put its chair: its own half of
    the run-off, `FENCE_MARGIN` inside the fences and `NET_MARGIN` short of the net."""
    xmin, xmax = RUNOFF[0] + FENCE_MARGIN, RUNOFF[1] - FENCE_MARGIN
    if side_sign(side) < 0:
        return xmin, xmax, RUNOFF[2] + FENCE_MARGIN, -NET_MARGIN
    return xmin, xmax, NET_MARGIN, RUNOFF[3] - FENCE_MARGIN


@dataclass(frozen=True)
class Intercept:
    """Where and when a player plans to meet the ball.

    t: contact time (s, on the caller's clock; a sample time of the ball trajectory).
    index: that sample's index in the trajectory given to `plan_intercept`.
    ball: `(3,)` ball centre at contact. stand: `(3,)` chair goal (x, y, NaN heading).
    stroke: "forehand" | "backhand". bounces_before: 1 or 2.
    reachable: the rollout gets the chair within `HIT_RADIUS` of the ball at `t`.
    prepared: and within `PREPARED_TOLERANCE` of `stand` `PREPARATION_TIME` before `t`.
    miss: predicted horizontal chair-ball distance at `t` (m).
    """

    t: float
    index: int
    ball: np.ndarray
    stand: np.ndarray
    stroke: str
    bounces_before: int
    reachable: bool
    prepared: bool
    miss: float


def _state_at(states: np.ndarray, t0: float, dt: float, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of rollout `states (N, K, 5)` (x, y only) at times `t (K,)`."""
    u = np.clip((t - t0) / dt, 0.0, states.shape[0] - 1.0)
    k0 = np.minimum(np.floor(u).astype(int), states.shape[0] - 2)
    frac = (u - k0)[:, None]
    cols = np.arange(states.shape[1])
    a = states[k0, cols, :2]
    b = states[np.minimum(k0 + 1, states.shape[0] - 1), cols, :2]
    return a + frac * (b - a)


def plan_intercept(
    state: np.ndarray,
    t_now: float,
    ball_t: np.ndarray,
    ball_position: np.ndarray,
    ball_velocity: np.ndarray,
    bounce_times: list[float] | np.ndarray,
    side: str,
    params: PlayerParams,
    dt: float,
    candidate_spacing: float = 0.04,
) -> Intercept | None:
    """The earliest contact the chair at `state (5,)` reaches, given the ball's future.

    Args:
        state: chair state at `t_now`.
        ball_t: `(N,)` times of the ball samples (same clock as `t_now`).
        ball_position, ball_velocity: `(N, 3)` the ball's predicted flight (physics rollout).
        bounce_times: the ball's ground contacts, in order.
        side: the player's half, "near" or "far".
        dt: the simulation step the chair will be driven with (the rollout must match it).
        candidate_spacing: s between candidate contact times.

    Candidates are samples after the first bounce and before the third, on the player's
    half, in the hitting band (0.30 m to `1.25 + 0.35 * aggressiveness` m after the first
    bounce, a rising ball only from `1.0 - 0.4 * aggressiveness` m; 0.22-1.5 m after the
    second), with the chair goal `reach` beside the ball on the forehand or backhand side
    inside `allowed_area`. Each is rolled out with the steering law (batched) to see where
    the chair really is at contact. Preference: set up in time before the second bounce, set
    up in time after it (a player who would be stretched waits for the second bounce),
    stretched before, stretched after; the earliest wins within each tier, forehands on ties.
    None if no candidate exists at all; otherwise an `Intercept` (with `reachable=False` for
    the closest chase when none can be reached).
    """
    s = np.asarray(state, dtype=float)
    if s.shape != (5,) or not np.all(np.isfinite(s)):
        raise ValueError(f"state must be a finite (5,) chair state, got shape {s.shape}")
    bt = np.asarray(ball_t, dtype=float)
    bp = np.asarray(ball_position, dtype=float)
    bv = np.asarray(ball_velocity, dtype=float)
    if bt.ndim != 1 or bp.shape != (bt.size, 3) or bv.shape != (bt.size, 3):
        raise ValueError(
            "ball_t, ball_position, ball_velocity must have shapes (N,), (N, 3), (N, 3); got "
            f"{bt.shape}, {bp.shape}, {bv.shape}"
        )
    if dt <= 0 or candidate_spacing <= 0:
        raise ValueError("dt and candidate_spacing must be > 0")
    bounces = np.asarray(bounce_times, dtype=float)
    if bounces.size == 0:
        return None
    sign = side_sign(side)
    t_first = bounces[0]
    t_third = bounces[2] if bounces.size > 2 else np.inf
    t_second = bounces[1] if bounces.size > 1 else np.inf

    after_second = bt > t_second
    z, vz = bp[:, 2], bv[:, 2]
    rising_min = 1.0 - 0.4 * params.aggressiveness
    # Seated, a ball above the shoulder is awkward: steady players let it come down (or
    # take it after the second bounce), aggressive ones hit it higher.
    high = 1.25 + 0.35 * params.aggressiveness
    band_one = (z >= 0.30) & (z <= high) & ((vz <= 0.0) | (z >= rising_min))
    band_two = (z >= 0.22) & (z <= 1.5)
    ok = (
        (bt > t_now + 0.05)
        & (bt > t_first)
        & (bt < t_third)
        & (sign * bp[:, 1] > 0.5)
        & np.where(after_second, band_two, band_one)
    )
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return None
    step = max(1, int(round(candidate_spacing / max(bt[1] - bt[0], 1e-9)))) if bt.size > 1 else 1
    idx = idx[::step]

    # Chair goals beside the ball: facing the incoming ball, the forehand is on the right of
    # a right-hander (ball = chair + reach * right), the backhand on the left.
    vh = bv[idx, :2]
    speed_h = np.linalg.norm(vh, axis=1)
    toward_net = np.array([0.0, -sign])
    facing = np.where(speed_h[:, None] > 0.5, -vh / np.maximum(speed_h, 1e-9)[:, None], toward_net)
    right = np.stack([facing[:, 1], -facing[:, 0]], axis=1)
    offset = params.handedness * params.reach * right
    ball_xy = bp[idx, :2]
    stands = np.concatenate([ball_xy - offset, ball_xy + offset])  # forehands, then backhands
    cand = np.concatenate([idx, idx])
    stroke_is_fore = np.repeat([True, False], idx.size)
    xmin, xmax, ymin, ymax = allowed_area(side)
    inside = (
        (stands[:, 0] >= xmin)
        & (stands[:, 0] <= xmax)
        & (stands[:, 1] >= ymin)
        & (stands[:, 1] <= ymax)
    )
    if not inside.any():
        return None
    stands, cand, stroke_is_fore = stands[inside], cand[inside], stroke_is_fore[inside]

    goals = np.concatenate([stands, np.full((stands.shape[0], 1), np.nan)], axis=1)
    t_c = bt[cand]
    n_steps = int(math.ceil((t_c.max() - t_now) / dt)) + 1
    states = rollout(s, goals, params, dt, n_steps)  # (n_steps + 1, K, 5)
    chair_at_contact = _state_at(states, t_now, dt, t_c)
    chair_prepared = _state_at(states, t_now, dt, t_c - PREPARATION_TIME)
    miss = np.linalg.norm(chair_at_contact - bp[cand, :2], axis=1)
    reachable = miss <= HIT_RADIUS
    prepared = reachable & (np.linalg.norm(chair_prepared - stands, axis=1) <= PREPARED_TOLERANCE)
    late = t_c > t_second
    # Lexicographic choice: tier, then time, then forehand first.
    tiers = [prepared & ~late, prepared & late, reachable & ~late, reachable & late]
    chosen = None
    for tier in tiers:
        if tier.any():
            options = np.flatnonzero(tier)
            order = np.lexsort((~stroke_is_fore[options], t_c[options]))
            chosen = int(options[order[0]])
            break
    if chosen is None:
        chosen = int(np.argmin(miss))
    i = int(cand[chosen])
    return Intercept(
        t=float(bt[i]),
        index=i,
        ball=bp[i].copy(),
        stand=goals[chosen].copy(),
        stroke="forehand" if stroke_is_fore[chosen] else "backhand",
        bounces_before=int(np.searchsorted(bounces, bt[i])),
        reachable=bool(reachable[chosen]),
        prepared=bool(prepared[chosen]),
        miss=float(miss[chosen]),
    )
