"""Tennis ball flight: gravity, drag, Magnus lift, spin decay, bounces and the net.

The state of a ball is 9 numbers, `(x, y, z, vx, vy, vz, wx, wy, wz)`: the centre's position
(m) and velocity (m/s) in the court frame, and the angular velocity `w` (rad/s), also in the
court frame.

Spin convention: `w` is the ordinary right-handed angular velocity vector, and the Magnus
force points along `w x v`. Topspin makes the top of the ball move forward, which gives a
downward force:

- a ball travelling +y (towards the far baseline) with topspin has `w = (-w, 0, 0)`, so
  `w x v = (-w x̂) x (v ŷ) = -w v ẑ` (down);
- a ball travelling -y (a groundstroke from the far player) with topspin has `w = (+w, 0, 0)`;
- backspin (slice) is the opposite sign and lifts the ball;
- sidespin `w = (0, 0, +w)` on a ball travelling +y pushes it towards -x.

Flight integrates `flight_derivative` with fixed-step RK4. Within a step, ground contacts and
net crossings are located on the cubic Hermite interpolant of the step (positions and
velocities at both ends; its error is O(h^4), about 1e-13 m at the default 2 ms step), and the
ball is re-integrated from the start of the step to the event, so event states carry RK4
accuracy rather than the step size's. Against scipy's DOP853 at rtol 1e-10, a 1.66 s lob
stays within a few nm and its bounce time within 1e-10 s.

Events:

- Ground: the centre reaches `z = radius` going down. The bounce (`bounce`) follows Cross's
  model: a normal coefficient of restitution, and Coulomb friction that either acts through the
  whole contact (sliding) or stops the contact point's slip first, after which the ball leaves
  rolling (grip: angular momentum about the contact point is conserved). A bounce that leaves
  the ground slower than `settle_speed` ends the bouncing: the ball then rolls on the ground
  (z held at `radius`, only air drag acts, no lift; there is no rolling resistance).
- Net: the centre crosses `y = 0` below `net_top_z(x)` with `|x| <= NET_POST_X`. Net-cord
  touches where the centre passes above the tape are not modelled. The net catches the ball:
  it loses its horizontal velocity, its spin and any upward velocity (the mesh gives and
  swallows the blow; a ball does not climb a net), keeps a downward one, and is moved to
  touch the net (`|y| = radius`) on the side it came from. It then drops straight down and
  bounces in place, never reaching the other side or rising above where it hit.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields

import numpy as np

from courtnav.geometry.court import NET_POST_X, net_top_z

__all__ = [
    "STATE_SIZE",
    "BallParams",
    "BallTrajectory",
    "BatchTrajectory",
    "bounce",
    "flight_derivative",
    "simulate_ball",
    "simulate_balls",
]

STATE_SIZE = 9
DEFAULT_DT = 0.002  # output sampling, s
DEFAULT_MAX_STEP = 0.002  # RK4 step, s: its error over a 1.5 s flight is well under 1 µm
_MAX_EVENTS_PER_STEP = 8  # a ball meets at most a net and a bounce or two in one step
_NEWTON_ITERATIONS = 6  # Hermite root: quadratic convergence from a secant start
_NO_EVENT, _GROUND, _NET = 0, 1, 2


@dataclass(frozen=True)
class BallParams:
    """Physical constants of a ball and its court.

    mass (kg), radius (m): an ITF ball is 56.0-59.4 g and 6.54-6.86 cm across.
    drag_coefficient: quadratic drag, constant (0.51-0.55 measured for tennis balls).
    air_density (kg/m^3), gravity (m/s^2).
    restitution: normal coefficient of restitution on a hard court. 0.775 is tuned so that the
        ITF drop test (bottom of the ball 2.54 m up, no spin, drag included) rebounds to 1.41 m,
        the middle of the 1.35-1.47 m window.
    friction: Coulomb coefficient between ball and court during a bounce (Cross measured
        about 0.5-0.8 on hard courts; 0.6 here).
    spin_decay: rate (1/s) of exponential spin decay in flight, dw/dt = -spin_decay * w.
        Slow: 0.1/s loses about 10 % of the spin over a 1 s flight.
    lift_a, lift_b: lift coefficient C_L(S) = S / (lift_a S + lift_b) with S = r|w_perp|/|v|.
        The defaults are Stepanek's fit for tennis balls (A. Stepanek, "The aerodynamics of
        tennis balls - The topspin lob", Am. J. Phys. 56, 138 (1988)): C_L = 1/(2.022 +
        0.981/S). lift_a = 2, lift_b = 1 gives the rounder 1/(2 + 1/S).
    inertia_factor: I / (m r^2); about 0.55 for a tennis ball's thick hollow shell (a thin
        shell would be 2/3).
    settle_speed: a bounce leaving the ground slower than this (m/s) ends the bouncing.
    """

    mass: float = 0.0577
    radius: float = 0.0335
    drag_coefficient: float = 0.55
    air_density: float = 1.21
    gravity: float = 9.81
    restitution: float = 0.775
    friction: float = 0.6
    spin_decay: float = 0.1
    lift_a: float = 2.022
    lift_b: float = 0.981
    inertia_factor: float = 0.55
    settle_speed: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ValueError(f"BallParams.{f.name} must be a finite number, got {value!r}")
        positive = ("mass", "radius", "lift_b", "inertia_factor", "settle_speed")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"BallParams.{name} must be > 0, got {getattr(self, name)}")
        non_negative = (
            "drag_coefficient",
            "air_density",
            "gravity",
            "friction",
            "spin_decay",
            "lift_a",
        )
        for name in non_negative:
            if getattr(self, name) < 0:
                raise ValueError(f"BallParams.{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.restitution <= 1.0:
            raise ValueError(f"BallParams.restitution must be in [0, 1], got {self.restitution}")
        if self.inertia_factor > 1.0:
            raise ValueError(
                f"BallParams.inertia_factor must be <= 1 (a thin shell is 2/3), "
                f"got {self.inertia_factor}"
            )

    @property
    def area(self) -> float:
        """Cross-section (m^2)."""
        return math.pi * self.radius**2

    @property
    def inertia(self) -> float:
        """Moment of inertia about a diameter (kg m^2)."""
        return self.inertia_factor * self.mass * self.radius**2

    @property
    def drag_factor(self) -> float:
        """k in a_drag = -k |v| v (1/m)."""
        return 0.5 * self.air_density * self.drag_coefficient * self.area / self.mass

    def lift_coefficient(self, spin_parameter: np.ndarray | float) -> np.ndarray:
        """C_L(S) for spin parameter S = r|w_perp|/|v| >= 0: 0 at S = 0, rising to 1/lift_a."""
        s = np.asarray(spin_parameter, dtype=float)
        if np.any(~np.isfinite(s)) or np.any(s < 0):
            raise ValueError("spin_parameter must be finite and >= 0")
        return s / (self.lift_a * s + self.lift_b)

    def energy(self, position: np.ndarray, velocity: np.ndarray, spin: np.ndarray) -> np.ndarray:
        """Kinetic + potential (from z = 0) + rotational energy (J); inputs `(..., 3)`."""
        position, velocity, spin = (np.asarray(a, dtype=float) for a in (position, velocity, spin))
        return (
            0.5 * self.mass * np.sum(velocity**2, axis=-1)
            + self.mass * self.gravity * position[..., 2]
            + 0.5 * self.inertia * np.sum(spin**2, axis=-1)
        )


@dataclass
class BallTrajectory:
    """One ball sampled at `t (N,)`: `position, velocity, spin (N, 3)`.

    `bounces` lists `(t, centre position (3,))` at each ground contact (z = radius there);
    `net_hit_t` is when the ball hit the net, None if it did not.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    bounces: list[tuple[float, np.ndarray]] = field(default_factory=list)
    net_hit_t: float | None = None


@dataclass
class BatchTrajectory:
    """B balls sampled at the shared `t (N,)`: `position, velocity, spin (B, N, 3)`.

    `bounce_times[b]` and `bounce_positions[b]` (centre at contact, `(3,)` each) list ball b's
    ground contacts in order; `net_hit_t (B,)` is NaN for balls that missed the net.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    bounce_times: list[list[float]]
    bounce_positions: list[list[np.ndarray]]
    net_hit_t: np.ndarray

    def __len__(self) -> int:
        return self.position.shape[0]

    def ball(self, index: int) -> BallTrajectory:
        """Ball `index` on its own."""
        if not -len(self) <= index < len(self):
            raise ValueError(f"index {index} out of range for {len(self)} balls")
        net_t = self.net_hit_t[index]
        return BallTrajectory(
            t=self.t,
            position=self.position[index],
            velocity=self.velocity[index],
            spin=self.spin[index],
            bounces=list(zip(self.bounce_times[index], self.bounce_positions[index], strict=True)),
            net_hit_t=None if np.isnan(net_t) else float(net_t),
        )


def _derivative_rows(
    s: np.ndarray, p: BallParams, grounded: np.ndarray | None = None
) -> np.ndarray:
    """d/dt of states laid out as rows `(9, B)` (contiguous per component, faster)."""
    vx, vy, vz = s[3], s[4], s[5]
    wx, wy, wz = s[6], s[7], s[8]
    speed2 = vx * vx + vy * vy + vz * vz
    cx = wy * vz - wz * vy
    cy = wz * vx - wx * vz
    cz = wx * vy - wy * vx
    # |w x v| = |w_perp| |v|, so S = r|w_perp|/|v| = r|w x v|/|v|^2. Writing the lift as
    # 0.5 rho A C_L |v|^2 (w x v)/|w x v| = 0.5 rho A r (w x v) / (lift_a S + lift_b) keeps it
    # smooth where the spin or the speed is zero.
    spin_parameter = p.radius * np.sqrt(cx * cx + cy * cy + cz * cz) / np.maximum(speed2, 1e-300)
    lift = (0.5 * p.air_density * p.area * p.radius / p.mass) / (
        p.lift_a * spin_parameter + p.lift_b
    )
    drag = -p.drag_factor * np.sqrt(speed2)
    out = np.empty_like(s)
    out[0:3] = s[3:6]
    if grounded is not None:
        # A rolling ball: no lift, and the court holds it up (vz is kept at 0).
        lift = np.where(grounded, 0.0, lift)
    out[3] = drag * vx + lift * cx
    out[4] = drag * vy + lift * cy
    out[5] = drag * vz + lift * cz - p.gravity
    if grounded is not None:
        out[5] = np.where(grounded, 0.0, out[5])
    out[6:9] = -p.spin_decay * s[6:9]
    return out


def flight_derivative(state: np.ndarray, params: BallParams | None = None) -> np.ndarray:
    """Time derivative `(B, 9)` of airborne ball states `(B, 9)` (or one state `(9,)`).

    Gravity, quadratic drag -k|v|v, Magnus lift 0.5 rho A C_L(S) |v|^2 along w x v, and
    exponential spin decay. See the module docstring for the spin convention.
    """
    params = BallParams() if params is None else params
    s = np.asarray(state, dtype=float)
    single = s.ndim == 1
    if single:
        s = s[None]
    if s.ndim != 2 or s.shape[1] != STATE_SIZE:
        raise ValueError(f"state must have shape (B, 9) or (9,), got {np.shape(state)}")
    if not np.all(np.isfinite(s)):
        raise ValueError("state must be finite (no NaN or inf)")
    out = _derivative_rows(s.T, params).T
    return out[0] if single else out


def bounce(
    velocity: np.ndarray, spin: np.ndarray, params: BallParams | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and spin `(B, 3)` just after ground contacts with incoming `(B, 3)`.

    Normal: vz' = -e vz. Tangential (Cross's model): the friction impulse opposes the slip of
    the contact point, v_c = v_xy + w x (-r ẑ), and is the smaller of mu times the normal
    impulse (the ball slides throughout) and the impulse that brings v_c to zero (the ball
    grips and leaves rolling; that impulse is the one that conserves angular momentum about
    the contact point). Spin about the vertical is unchanged.
    """
    p = BallParams() if params is None else params
    v = np.array(velocity, dtype=float)
    w = np.array(spin, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3 or w.shape != v.shape:
        raise ValueError(
            f"velocity and spin must both have shape (B, 3), got {v.shape} and {w.shape}"
        )
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(w))):
        raise ValueError("velocity and spin must be finite")
    if np.any(v[:, 2] > 0):
        raise ValueError("velocity: a bounce needs vz <= 0 (moving into the court)")
    normal_impulse = p.mass * (1.0 + p.restitution) * -v[:, 2]
    slip = np.stack([v[:, 0] - p.radius * w[:, 1], v[:, 1] + p.radius * w[:, 0]], axis=1)
    slip_speed = np.hypot(slip[:, 0], slip[:, 1])
    # A horizontal impulse J at the contact changes the slip by J (1/m + r^2/I).
    grip_impulse = p.mass * p.inertia_factor / (1.0 + p.inertia_factor) * slip_speed
    impulse = np.minimum(p.friction * normal_impulse, grip_impulse)
    direction = -slip / np.maximum(slip_speed, 1e-300)[:, None]
    j = impulse[:, None] * direction  # (B, 2)
    v[:, 0:2] += j / p.mass
    v[:, 2] = p.restitution * -v[:, 2]
    # Torque arm (0, 0, -r) x (jx, jy, 0) = (r jy, -r jx, 0).
    w[:, 0] += p.radius * j[:, 1] / p.inertia
    w[:, 1] -= p.radius * j[:, 0] / p.inertia
    return v, w


def _rk4(s: np.ndarray, h: np.ndarray | float, p: BallParams, grounded) -> np.ndarray:
    """One RK4 step of rows `(9, B)`; `h` a scalar or per-ball `(B,)`."""
    k1 = _derivative_rows(s, p, grounded)
    k2 = _derivative_rows(s + (0.5 * h) * k1, p, grounded)
    k3 = _derivative_rows(s + (0.5 * h) * k2, p, grounded)
    k4 = _derivative_rows(s + h * k3, p, grounded)
    return s + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def _hermite(f0, d0, f1, d1, h, u):
    """Cubic Hermite value at fraction u in [0, 1] of a step of length h."""
    return (
        f0
        + u * (h * d0)
        + u**2 * (-3 * f0 - 2 * h * d0 + 3 * f1 - h * d1)
        + u**3 * (2 * f0 + h * d0 - 2 * f1 + h * d1)
    )


def _hermite_root(f0, d0, f1, d1, h):
    """Fraction u in [0, 1] where the Hermite cubic crosses 0, given f0 >= 0 > f1 (or f1 <= 0).

    Newton from the secant estimate, kept inside the bracket (bisecting where Newton leaves it).
    """
    c1 = h * d0
    c2 = -3 * f0 - 2 * h * d0 + 3 * f1 - h * d1
    c3 = 2 * f0 + h * d0 - 2 * f1 + h * d1
    lo = np.zeros_like(f0)
    hi = np.ones_like(f0)
    u = np.clip(f0 / np.maximum(f0 - f1, 1e-300), 0.0, 1.0)
    for _ in range(_NEWTON_ITERATIONS):
        fu = f0 + u * (c1 + u * (c2 + u * c3))
        above = fu > 0
        lo = np.where(above, u, lo)
        hi = np.where(above, hi, u)
        slope = c1 + u * (2 * c2 + 3 * u * c3)
        newton = u - fu / np.where(slope == 0, -1e-300, slope)
        inside = (newton >= lo) & (newton <= hi)
        u = np.where(inside, newton, 0.5 * (lo + hi))
    return u


def _check_array(name: str, value, batch: int | None = None) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] == 0:
        raise ValueError(f"{name} must have shape (B, 3) with B >= 1, got {a.shape}")
    if batch is not None and a.shape[0] != batch:
        raise ValueError(f"{name} must have shape ({batch}, 3) like positions, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return a


class _Simulation:
    """State and event bookkeeping of one batched rollout, rows `(9, B)`."""

    def __init__(self, state: np.ndarray, params: BallParams) -> None:
        self.p = params
        self.state = state
        batch = state.shape[1]
        self.grounded = np.zeros(batch, dtype=bool)
        self.net_hit_t = np.full(batch, np.nan)
        self.bounce_times: list[list[float]] = [[] for _ in range(batch)]
        self.bounce_positions: list[list[np.ndarray]] = [[] for _ in range(batch)]

    def _candidates(self, a: np.ndarray, b: np.ndarray, balls) -> tuple[np.ndarray, np.ndarray]:
        """Masks `(ground, net)` of balls that may meet an event between rows `a` and `b`."""
        r = self.p.radius
        ground = ~self.grounded[balls] & (a[2] >= r) & (b[2] < r)
        net = np.isnan(self.net_hit_t[balls]) & (a[1] != 0) & (a[1] * b[1] <= 0)
        return ground, net

    def step(self, t0: float, h: float) -> None:
        """Advance every ball from t0 to t0 + h, handling events inside the step."""
        s0 = self.state
        s1 = _rk4(s0, h, self.p, self.grounded if self.grounded.any() else None)
        ground, net = self._candidates(s0, s1, slice(None))
        balls = np.flatnonzero(ground | net)
        if balls.size:
            s1[:, balls] = self._resolve(s0[:, balls], s1[:, balls], balls, t0, h)
        self.state = s1

    def _resolve(self, start, end, balls, t0: float, h: float) -> np.ndarray:
        """Re-integrate `balls` event by event through one step; returns their end rows.

        `start` and `end` are their rows `(9, n)` at t0 and t0 + h without events (copies).
        """
        remaining = np.full(balls.size, h)
        active = np.arange(balls.size)
        for _ in range(_MAX_EVENTS_PER_STEP):
            ground, net = self._candidates(start[:, active], end[:, active], balls[active])
            maybe = ground | net
            active, ground, net = active[maybe], ground[maybe], net[maybe]
            if not active.size:
                break
            tau, kind = self._first_event(
                start[:, active], end[:, active], remaining[active], balls[active], ground, net
            )
            found = kind != _NO_EVENT
            active, tau, kind = active[found], tau[found], kind[found]
            if not active.size:
                break
            grounded = self.grounded[balls[active]]
            at = _rk4(start[:, active], tau, self.p, grounded)
            t_event = t0 + (h - remaining[active]) + tau
            side = np.sign(start[1, active])
            self._apply_ground(at, balls[active], t_event, kind == _GROUND)
            self._apply_net(at, balls[active], t_event, kind == _NET, side)
            remaining[active] -= tau
            start[:, active] = at
            end[:, active] = _rk4(at, remaining[active], self.p, self.grounded[balls[active]])
        return end

    def _first_event(self, a, b, rem, balls, ground, net) -> tuple[np.ndarray, np.ndarray]:
        """Time into the sub-step `(n,)` and kind of each ball's first event (inf, _NO_EVENT)."""
        p, r = self.p, self.p.radius
        grounded = self.grounded[balls]
        da = _derivative_rows(a, p, grounded)
        db = _derivative_rows(b, p, grounded)
        tau = np.full(balls.size, np.inf)
        kind = np.full(balls.size, _NO_EVENT, dtype=np.int8)
        if ground.any():
            g = ground
            u = _hermite_root(a[2, g] - r, da[2, g], b[2, g] - r, db[2, g], rem[g])
            tau[g] = u * rem[g]
            kind[g] = _GROUND
        if net.any():
            n = net
            # Flip y so that every ball goes from positive to non-positive.
            sign = np.sign(a[1, n])
            u = _hermite_root(
                sign * a[1, n], sign * da[1, n], sign * b[1, n], sign * db[1, n], rem[n]
            )
            x = _hermite(a[0, n], da[0, n], b[0, n], db[0, n], rem[n], u)
            z = _hermite(a[2, n], da[2, n], b[2, n], db[2, n], rem[n], u)
            below_tape = z < np.where(np.abs(x) <= NET_POST_X, net_top_z(x), -np.inf)
            t_net = np.where(below_tape, u * rem[n], np.inf)
            first = t_net < tau[n]
            tau[n] = np.where(first, t_net, tau[n])
            kind[n] = np.where(first, _NET, kind[n])
        return tau, kind

    def _apply_ground(self, at, balls, t_event, mask) -> None:
        if not mask.any():
            return
        p = self.p
        cols = np.flatnonzero(mask)
        at[2, cols] = p.radius
        v_in = at[3:6, cols].T.copy()
        v_in[:, 2] = np.minimum(v_in[:, 2], 0.0)
        v_out, w_out = bounce(v_in, at[6:9, cols].T, p)
        settled = v_out[:, 2] <= p.settle_speed
        v_out[settled, 2] = 0.0
        at[3:6, cols] = v_out.T
        at[6:9, cols] = w_out.T
        self.grounded[balls[cols]] |= settled
        for col in cols:
            ball = balls[col]
            self.bounce_times[ball].append(float(t_event[col]))
            self.bounce_positions[ball].append(at[0:3, col].copy())

    def _apply_net(self, at, balls, t_event, mask, side) -> None:
        if not mask.any():
            return
        cols = np.flatnonzero(mask)
        # Leave the ball touching the net on its own side, so it can never cross.
        at[1, cols] = side[cols] * self.p.radius
        at[3, cols] = 0.0
        at[4, cols] = 0.0
        at[5, cols] = np.minimum(at[5, cols], 0.0)
        at[6:9, cols] = 0.0
        self.net_hit_t[balls[cols]] = t_event[cols]


def simulate_balls(
    positions: np.ndarray,
    velocities: np.ndarray,
    spins: np.ndarray | None,
    duration: float,
    dt: float | None = None,
    params: BallParams | None = None,
    *,
    max_step: float = DEFAULT_MAX_STEP,
) -> BatchTrajectory:
    """Roll out B balls from `positions, velocities, spins (B, 3)` for `duration` seconds.

    Samples at t = 0, dt, 2 dt, ... up to `duration` (dt defaults to 0.002 s); RK4 takes steps
    of at most `max_step` that land exactly on the samples. `spins` None means no spin.
    Positions are ball centres and must be at least a radius above the court.
    """
    p = BallParams() if params is None else params
    if not isinstance(p, BallParams):
        raise ValueError(f"params must be a BallParams, got {type(p).__name__}")
    pos = _check_array("positions", positions)
    vel = _check_array("velocities", velocities, pos.shape[0])
    spin = np.zeros_like(pos) if spins is None else _check_array("spins", spins, pos.shape[0])
    if np.any(pos[:, 2] < p.radius):
        raise ValueError(f"positions: ball centres must be at z >= radius ({p.radius} m)")
    dt = DEFAULT_DT if dt is None else dt
    for name, value in (("duration", duration), ("dt", dt), ("max_step", max_step)):
        if not isinstance(value, numbers.Real) or not math.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    if dt > duration:
        raise ValueError(f"dt ({dt}) must not exceed duration ({duration})")

    n_samples = int(math.floor(duration / dt + 1e-9)) + 1
    substeps = max(1, math.ceil(dt / max_step - 1e-9))
    h = dt / substeps
    sim = _Simulation(np.ascontiguousarray(np.concatenate([pos, vel, spin], axis=1).T), p)
    states = np.empty((pos.shape[0], n_samples, STATE_SIZE))
    states[:, 0] = sim.state.T
    for i in range(1, n_samples):
        for j in range(substeps):
            sim.step(((i - 1) * substeps + j) * h, h)
        states[:, i] = sim.state.T

    return BatchTrajectory(
        t=np.arange(n_samples) * dt,
        position=states[:, :, 0:3],
        velocity=states[:, :, 3:6],
        spin=states[:, :, 6:9],
        bounce_times=sim.bounce_times,
        bounce_positions=sim.bounce_positions,
        net_hit_t=sim.net_hit_t,
    )


def simulate_ball(
    position,
    velocity,
    spin=(0.0, 0.0, 0.0),
    duration: float = 2.0,
    dt: float | None = None,
    params: BallParams | None = None,
    *,
    max_step: float = DEFAULT_MAX_STEP,
) -> BallTrajectory:
    """One ball from `position, velocity, spin (3,)`; see `simulate_balls`."""
    arrays = []
    for name, value in (("position", position), ("velocity", velocity), ("spin", spin)):
        a = np.asarray(value, dtype=float)
        if a.shape != (3,):
            raise ValueError(f"{name} must have shape (3,), got {a.shape}")
        arrays.append(a[None])
    batch = simulate_balls(*arrays, duration=duration, dt=dt, params=params, max_step=max_step)
    return batch.ball(0)
