"""Wheelchair tennis matches as ground truth: serves, rallies, scoring, breaks, changeovers.

`generate_match` plays a match between two seeded expert players (`players.py`) and returns a
`MatchScript`: every array at the video frame rate plus event and point tables. Everything
physical comes from `courtnav.physics`: each ball segment between hits (and the serve toss)
is one `simulate_ball` rollout from the contact state, and the chairs move only through
`wheelchair_step` (via `players.drive_step`).

How a point goes:

- The server tosses the ball (a simulated toss) from behind the baseline and serves into the
  diagonal service box: a target in the box, a speed (first serves 22-34 m/s, second serves
  15-22 m/s with more spin) and the launch aimed by `aim_shot` (a sweep and Newton steps on
  the launch angles through the ball physics, so the ball lands on the target), then
  execution noise. Net or outside the box is a fault; two make a double fault.
- The receiver reacts after its reaction time, plans the earliest reachable contact
  (`players.plan_intercept`: after the first bounce, before the second where it can, before
  the third otherwise) and drives there; the hitter recovers towards its home position.
- A groundstroke picks a spin (topspin, flat, slice), a speed (15-35 m/s) and a target, aims
  with `aim_shot` and adds noise that grows when the player is stretched or aggressive. The
  rally ends when a ball hits the net ("net"), first lands outside the singles court ("out")
  or on the hitter's own side ("error"), or the receiver cannot get to it before its third
  bounce: "double_bounce" when the chair got within `DOUBLE_BOUNCE_NEAR` of the ball,
  "winner" when it was never close.
- Scoring is `TennisScore` (points, deuce and advantage, games, sets with tie-breaks, best of
  three). Breaks between points last 20-25 s; after every odd game of a set the players
  change ends with a 90 s rest at the benches (120 s between sets); between points they
  drive back to their positions and the ball is NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from courtnav.geometry.court import HALF_LENGTH, LINE_WIDTH, RUNOFF, SERVICE_LINE_Y
from courtnav.geometry.court import SINGLES_HALF_WIDTH as SW
from courtnav.physics.ball import BallParams, BallTrajectory, simulate_ball, simulate_balls
from courtnav.synth.players import (
    HIT_RADIUS,
    Intercept,
    PlayerParams,
    drive_step,
    facing_heading,
    home_position,
    plan_intercept,
    side_sign,
)

__all__ = [
    "BALL_DT",
    "BALL_MAX_STEP",
    "DOUBLE_BOUNCE_NEAR",
    "SEGMENT_DURATION",
    "SIDES",
    "AimSolution",
    "MatchScript",
    "ShotPlan",
    "TennisScore",
    "aim_shot",
    "changes_ends",
    "generate_match",
    "lands_in",
    "simulate_segment",
    "spin_vector",
]

SIDES = ("near", "far")  # player_state index -> side
# Ball segments are sampled (and RK4-stepped) every BALL_DT; the physics locates bounces and
# the net within a step, so this coarse step stays within a micrometre of a 2 ms one.
BALL_DT = 0.04
BALL_MAX_STEP = 0.04
AIM_DT = 0.05  # s: step of the aiming rollouts
SEGMENT_DURATION = 3.0  # s: first rollout of a shot; extended while the ball is still alive
SEGMENT_EXTENSION = 2.5  # s
SIM_DT = 0.08  # s: control and integration step of the chairs (frames are interpolated)
DOUBLE_BOUNCE_NEAR = 2.5  # m: a chase that got this close is a double bounce, not a winner
BALL_LINGER = 1.0  # s: a dead ball stays in view this long (or until it leaves the run-off)
SWING_BEFORE = {"serve": 0.7, "stroke": 0.35}  # s of backswing before contact
SWING_AFTER = {"serve": 0.45, "stroke": 0.35}  # s of follow-through after it
CHANGEOVER_REST = 90.0
SET_BREAK_REST = 120.0
TIEBREAK_CHANGE_REST = 25.0
# Bench seats beside the net (umpire's side). Both face the court, so when the players
# change ends at the end of a rest the chair states of the two slots are unchanged: only the
# people in them swap.
BENCH = np.array([[-7.4, -1.3, 0.0], [-7.4, 1.3, 0.0]])
_BALL = BallParams()
# Aiming only needs where a ball first lands, which restitution does not change; with none
# the ball stops bouncing there, which spares the physics every later bounce.
_AIM_BALL = BallParams(restitution=0.0)


# --------------------------------------------------------------------------- scoring

_POINT_NAMES = ("0", "15", "30", "40")


@dataclass(frozen=True)
class TennisScore:
    """Score of a tennis match between players 0 and 1 (points, games, sets).

    sets: finished sets as (games of 0, games of 1); games, points: the current set and game
    (raw point counts: deuce is any equal count from 3 on, so the parity of the points played
    gives the serving side). A set is won at 6 games with a lead of two, or 7-6 by a
    tie-break at 6-6 (first to 7 points, two clear). `first_server` serves the first game;
    the server alternates every game (a tie-break counts as one), and in a tie-break after the
    first point and then every two points. Best of `best_of` sets.
    """

    sets: tuple[tuple[int, int], ...] = ()
    games: tuple[int, int] = (0, 0)
    points: tuple[int, int] = (0, 0)
    first_server: int = 0
    best_of: int = 3

    def __post_init__(self) -> None:
        for name in ("games", "points"):
            value = getattr(self, name)
            if len(value) != 2 or any((not isinstance(v, int)) or v < 0 for v in value):
                raise ValueError(f"TennisScore.{name} must be two ints >= 0, got {value!r}")
        for s in self.sets:
            if len(s) != 2 or any((not isinstance(v, int)) or v < 0 for v in s):
                raise ValueError(f"TennisScore.sets must hold pairs of ints >= 0, got {s!r}")
        if self.first_server not in (0, 1):
            raise ValueError(f"TennisScore.first_server must be 0 or 1, got {self.first_server}")
        if self.best_of < 1 or self.best_of % 2 == 0:
            raise ValueError(f"TennisScore.best_of must be odd and >= 1, got {self.best_of}")
        if max(self.games) > 7:
            raise ValueError(f"TennisScore.games out of range: {self.games}")

    @property
    def sets_won(self) -> tuple[int, int]:
        a = sum(1 for g in self.sets if g[0] > g[1])
        return a, len(self.sets) - a

    @property
    def winner(self) -> int | None:
        """Match winner, None while the match goes on."""
        need = self.best_of // 2 + 1
        won = self.sets_won
        return 0 if won[0] >= need else 1 if won[1] >= need else None

    @property
    def match_over(self) -> bool:
        return self.winner is not None

    @property
    def tiebreak(self) -> bool:
        return self.games == (6, 6)

    @property
    def games_played(self) -> int:
        return sum(a + b for a, b in self.sets) + sum(self.games)

    @property
    def server(self) -> int:
        """Who serves the next point."""
        game_server = (self.first_server + self.games_played) % 2
        if not self.tiebreak:
            return game_server
        k = sum(self.points)
        return game_server if ((k + 1) // 2) % 2 == 0 else 1 - game_server

    @property
    def serve_side(self) -> str:
        """ "deuce" (server's right) after an even number of points in the game, else "ad"."""
        return "deuce" if sum(self.points) % 2 == 0 else "ad"

    def point_won_by(self, player: int) -> TennisScore:
        """The score after `player` (0 or 1) wins the next point."""
        if player not in (0, 1):
            raise ValueError(f"player must be 0 or 1, got {player!r}")
        if self.match_over:
            raise ValueError("the match is over: no more points")
        other = 1 - player
        points = list(self.points)
        points[player] += 1
        need = 7 if self.tiebreak else 4
        if points[player] < need or points[player] - points[other] < 2:
            return TennisScore(
                self.sets, self.games, (points[0], points[1]), self.first_server, self.best_of
            )
        games = list(self.games)
        games[player] += 1
        set_won = (games[player] >= 6 and games[player] - games[other] >= 2) or (
            games[player] == 7 and games[other] == 6
        )
        if set_won:
            return TennisScore(
                self.sets + ((games[0], games[1]),), (0, 0), (0, 0), self.first_server, self.best_of
            )
        return TennisScore(self.sets, (games[0], games[1]), (0, 0), self.first_server, self.best_of)

    def point_text(self) -> str:
        a, b = self.points
        if self.tiebreak:
            return f"{a}-{b}"
        if a >= 3 and b >= 3:
            return "40-40" if a == b else ("AD-40" if a > b else "40-AD")
        return f"{_POINT_NAMES[a]}-{_POINT_NAMES[b]}"

    def text(self) -> str:
        """Scoreboard line, player 0 first: finished sets, current games, current points,
        e.g. "6-4 2-1 30-15"; a finished match shows its sets only."""
        parts = [f"{a}-{b}" for a, b in self.sets]
        if not self.match_over:
            parts += [f"{self.games[0]}-{self.games[1]}", self.point_text()]
        return " ".join(parts)


def changes_ends(before: TennisScore, after: TennisScore) -> bool:
    """Whether the players change ends after the point that took `before` to `after`:
    after each odd game of a set (counting the set's games when it ends), and every six
    points of a tie-break."""
    if len(after.sets) > len(before.sets):
        return sum(after.sets[-1]) % 2 == 1
    if after.games != before.games:
        return sum(after.games) % 2 == 1
    return after.tiebreak and sum(after.points) > 0 and sum(after.points) % 6 == 0


# --------------------------------------------------------------------------- shots


def lands_in(xy: np.ndarray, side: str, box: str | None = None) -> np.ndarray:
    """Whether bounce points `xy (N, 2)` (or `(2,)`) are in `side`'s half of the singles court.

    With `box` ("deuce" | "ad") the region is that service box of `side`'s half (for the
    serve; a player's deuce box is on its right). The court dimensions run to the outer edges
    of the lines, and the centre service line belongs to both boxes.
    """
    p = np.asarray(xy, dtype=float)
    single = p.ndim == 1
    p = np.atleast_2d(p)
    if p.shape[-1] != 2:
        raise ValueError(f"xy must have shape (N, 2), got {np.shape(xy)}")
    sign = side_sign(side)
    depth = sign * p[:, 1]
    x = p[:, 0]
    if box is None:
        ok = (np.abs(x) <= SW) & (depth > 0) & (depth <= HALF_LENGTH)
    else:
        if box not in ("deuce", "ad"):
            raise ValueError(f"box must be 'deuce', 'ad' or None, got {box!r}")
        # A player's deuce box is on its right: +x for the near player (facing +y).
        right = -sign
        lateral = right * x if box == "deuce" else -right * x
        ok = (lateral >= -LINE_WIDTH / 2) & (lateral <= SW) & (depth > 0)
        ok &= depth <= SERVICE_LINE_Y
    return ok[0] if single else ok


def spin_vector(direction_xy: np.ndarray, topspin: float, sidespin: float = 0.0) -> np.ndarray:
    """Angular velocity `(3,)` (rad/s) for a ball launched along `direction_xy (2,)`.

    `topspin` > 0 is topspin (Magnus force down), < 0 backspin (slice): the axis is
    z x d, horizontal and across the flight. `sidespin` is about +z (a positive value curves a
    ball to its left as seen by the hitter).
    """
    d = np.asarray(direction_xy, dtype=float)
    n = float(np.hypot(d[0], d[1]))
    if d.shape != (2,) or not np.isfinite(n) or n == 0:
        raise ValueError(f"direction_xy must be a non-zero (2,) vector, got {direction_xy!r}")
    d = d / n
    return np.array([-d[1] * topspin, d[0] * topspin, sidespin])


@dataclass(frozen=True)
class ShotPlan:
    """What a player tries to do with the ball.

    kind: "serve" | "topspin" | "flat" | "slice"; speed (m/s at launch); topspin (rad/s,
    negative for backspin) and sidespin (rad/s about +z); target `(2,)` landing point.
    """

    kind: str
    speed: float
    topspin: float
    sidespin: float
    target: np.ndarray


@dataclass(frozen=True)
class AimSolution:
    """A launch that lands (in the noise-free physics) at `landing`, `miss` m from target."""

    velocity: np.ndarray
    spin: np.ndarray
    landing: np.ndarray
    miss: float
    speed: float


def _launch(speed: float, elevation: np.ndarray, azimuth: np.ndarray) -> np.ndarray:
    e, a = np.asarray(elevation, dtype=float), np.asarray(azimuth, dtype=float)
    return speed * np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1)


def _first_landings(batch, target_y: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First bounce `(B, 2)`, its time `(B,)` (NaN where none) and whether the ball is clean
    (missed the net, first bounce on the target's half) for a batch rollout."""
    n = len(batch)
    xy = np.full((n, 2), np.nan)
    tb = np.full(n, np.nan)
    for b in range(n):
        if batch.bounce_times[b]:
            xy[b] = batch.bounce_positions[b][0][:2]
            tb[b] = batch.bounce_times[b][0]
    net_first = np.isfinite(batch.net_hit_t) & ~(batch.net_hit_t > tb)
    clean = np.isfinite(tb) & ~net_first & (xy[:, 1] * target_y > 0)
    return xy, tb, clean


def aim_shot(
    position: np.ndarray,
    target_xy: np.ndarray,
    speed: float,
    topspin: float = 0.0,
    sidespin: float = 0.0,
    max_tries: int = 5,
) -> AimSolution:
    """Launch velocity and spin `(3,)` from `position (3,)` that land the ball at `target_xy`.

    The low (driven) trajectory is found by a sweep of elevations at the target's azimuth,
    batched through `simulate_balls`, keeping balls that clear the net and first bounce on
    the target's half; the first crossing of the target distance is interpolated and then
    polished by Newton steps on (elevation, azimuth) with finite differences (which also take
    out the drift of sidespin) until the landing is within 5 cm. Where no driven ball at
    `speed` can both clear the net and land that short (or reach that far) the speed is
    lowered (raised) by 12 % and the solve repeated, up to `max_tries` times; the best found
    is returned either way (`miss` says how good it is).
    """
    p = np.asarray(position, dtype=float)
    target = np.asarray(target_xy, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)) or p[2] < _BALL.radius:
        raise ValueError(f"position must be a finite (3,) point above the court, got {position}")
    if target.shape != (2,) or not np.all(np.isfinite(target)):
        raise ValueError(f"target_xy must be a finite (2,), got {target_xy}")
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be > 0, got {speed}")
    offset = target - p[:2]
    distance = float(np.hypot(*offset))
    if distance < 1.0:
        raise ValueError(f"target_xy must be at least 1 m away horizontally, got {distance:.2f}")
    azimuth = math.atan2(offset[1], offset[0])
    direction = offset / distance

    def rollout(elevations, azimuths, duration):
        n = len(elevations)
        spins = np.array(
            [spin_vector(np.array([math.cos(a), math.sin(a)]), topspin, sidespin) for a in azimuths]
        )
        batch = simulate_balls(
            np.tile(p, (n, 1)),
            _launch(speed, elevations, azimuths),
            spins,
            duration,
            dt=AIM_DT,
            max_step=AIM_DT,
            params=_AIM_BALL,
        )
        return _first_landings(batch, target[1])

    best: AimSolution | None = None
    for _ in range(max_tries):
        # Long enough for the driven ball to land (drag costs it about a third of its speed).
        duration = min(3.0, 1.25 * distance / (0.62 * speed) + 0.2)
        elevations = np.radians(np.linspace(-12.0, 36.0, 11))
        xy, tb, clean = rollout(elevations, np.full(elevations.size, azimuth), duration)
        reach = (xy - p[:2]) @ direction
        crossing = np.flatnonzero(
            clean[:-1] & clean[1:] & (reach[:-1] <= distance) & (reach[1:] > distance)
        )
        if crossing.size == 0:
            valid = np.flatnonzero(clean)
            if valid.size and reach[valid[0]] > distance:
                speed *= 0.88  # even the lowest ball over the net lands too long
            else:
                speed *= 1.12  # never gets that far
            continue
        i = int(crossing[0])
        w = (distance - reach[i]) / (reach[i + 1] - reach[i])
        e = float(elevations[i] + w * (elevations[i + 1] - elevations[i]))
        a = azimuth
        t_land = float(tb[i] + w * (tb[i + 1] - tb[i]))
        landing = xy[i] + w * (xy[i + 1] - xy[i])
        e_best, a_best = e, a
        # Without sidespin the flight stays in the vertical plane of the aim, so only the
        # elevation needs polishing; sidespin drifts it sideways and brings in the azimuth.
        lateral = sidespin != 0.0
        for _ in range(3):
            h = 2e-3
            es = np.array([e, e + h, e] if lateral else [e, e + h])
            az = np.array([a, a, a + h] if lateral else [a, a])
            lxy, ltb, lclean = rollout(es, az, min(3.5, t_land + 0.3))
            if not lclean.all():
                break
            landing, e_best, a_best = lxy[0], e, a
            error = target - lxy[0]
            if np.hypot(*error) < 0.05:
                break
            # A step far beyond the linear range would only jump to another branch.
            if lateral:
                jac = np.column_stack([(lxy[1] - lxy[0]) / h, (lxy[2] - lxy[0]) / h])
                if abs(np.linalg.det(jac)) < 1e-9:
                    break
                step = np.clip(np.linalg.solve(jac, error), -0.05, 0.05)
                e, a = e + float(step[0]), a + float(step[1])
            else:
                slope = float((lxy[1] - lxy[0]) @ direction) / h
                if abs(slope) < 1e-6:
                    break
                e += float(np.clip((error @ direction) / slope, -0.05, 0.05))
            t_land = float(ltb[0])
        solution = AimSolution(
            velocity=_launch(speed, np.array(e_best), np.array(a_best)),
            spin=spin_vector(np.array([math.cos(a_best), math.sin(a_best)]), topspin, sidespin),
            landing=np.asarray(landing, dtype=float),
            miss=float(np.hypot(*(landing - target))),
            speed=float(speed),
        )
        if best is None or solution.miss < best.miss:
            best = solution
        if solution.miss < 0.5:
            break
    if best is None:
        # Nothing bounced cleanly at any speed tried: a best effort straight at the target.
        v = _launch(speed, np.radians(8.0), np.array(azimuth))
        best = AimSolution(
            v, spin_vector(direction, topspin, sidespin), np.full(2, np.nan), math.inf, float(speed)
        )
    return best


def _perturb(
    velocity: np.ndarray,
    rng: np.random.Generator,
    sigma_elevation: float,
    sigma_azimuth: float,
    sigma_speed: float,
) -> np.ndarray:
    """Execution noise: angles in radians, speed as a fraction."""
    v = np.asarray(velocity, dtype=float)
    speed = float(np.linalg.norm(v))
    e = math.asin(v[2] / speed) + rng.normal(0.0, sigma_elevation)
    a = math.atan2(v[1], v[0]) + rng.normal(0.0, sigma_azimuth)
    speed *= 1.0 + rng.normal(0.0, sigma_speed)
    return _launch(speed, np.array(e), np.array(a))


def _choose_serve(
    rng: np.random.Generator, params: PlayerParams, receiver_side: str, box: str, serve_no: int
) -> ShotPlan:
    sign = side_sign(receiver_side)
    right = -sign  # the receiver's right, where its deuce box is
    lateral_sign = right if box == "deuce" else -right
    aggr = params.aggressiveness
    u = rng.random()
    if u < 0.3:
        lateral = rng.uniform(0.4, 1.0)  # down the T
    elif u < 0.7:
        lateral = rng.uniform(1.3, 2.3)  # at the body
    else:
        lateral = rng.uniform(2.6, SW - 0.5)  # wide
    if serve_no == 1:
        depth = rng.uniform(SERVICE_LINE_Y - 1.4, SERVICE_LINE_Y - 0.45)
        speed = min(rng.uniform(20.0, 28.0) + 5.0 * aggr, 34.0)
        topspin = rng.uniform(40.0, 120.0)
        side = params.handedness * rng.uniform(30.0, 120.0)
    else:
        depth = rng.uniform(SERVICE_LINE_Y - 2.3, SERVICE_LINE_Y - 1.0)
        lateral = min(lateral, SW - 0.8)
        speed = rng.uniform(15.0, 20.0) + 2.0 * aggr
        topspin = rng.uniform(180.0, 300.0)
        side = params.handedness * rng.uniform(40.0, 100.0)
    target = np.array([lateral_sign * lateral, sign * depth])
    return ShotPlan("serve", float(speed), float(topspin), float(side), target)


def _choose_groundstroke(
    rng: np.random.Generator,
    params: PlayerParams,
    hitter_side: str,
    contact: np.ndarray,
    opponent_xy: np.ndarray,
    intercept: Intercept,
) -> ShotPlan:
    """Spin, speed and target of a rally shot, from the player's style and situation."""
    aggr = params.aggressiveness
    sign_o = -side_sign(hitter_side)  # the target half
    defensive = intercept.bounces_before >= 2 or not intercept.prepared
    low = contact[2] < 0.6
    weights = np.array([0.6, 0.12 + 0.28 * aggr, 0.28 - 0.18 * aggr])
    if defensive or low:
        weights = weights * np.array([1.0, 0.4, 2.5])
    kind = ("topspin", "flat", "slice")[int(rng.choice(3, p=weights / weights.sum()))]
    # Spin as a spin parameter S = r w / v, so that faster balls spin faster as in real
    # strokes (S about 0.1-0.3 for topspin drives, a few hundredths for flat ones).
    if kind == "topspin":
        speed = rng.uniform(18.0, 26.0) + 4.0 * aggr
        spin_parameter = rng.uniform(0.12, 0.28)
    elif kind == "flat":
        speed = rng.uniform(23.0, 29.0) + 5.0 * aggr
        spin_parameter = rng.uniform(0.02, 0.06)
    else:
        speed = rng.uniform(15.0, 21.0)
        spin_parameter = -rng.uniform(0.08, 0.18)
    if defensive:
        speed *= 0.85
    speed = float(np.clip(speed, 15.0, 35.0))
    topspin = spin_parameter * speed / _BALL.radius

    depth_margin = 2.2 - 1.2 * aggr
    side_margin = 1.4 - 0.8 * aggr
    depth = rng.uniform(SERVICE_LINE_Y + 0.8, HALF_LENGTH - depth_margin)
    if not defensive and rng.random() < 0.05 + 0.1 * aggr:
        # Short angle: takes the opponent off the court sideways.
        depth = rng.uniform(4.0, 6.0)
        lateral = (1 if rng.random() < 0.5 else -1) * (SW - side_margin - 0.3)
        speed = min(speed, 22.0)
    elif not defensive and rng.random() < 0.15 + 0.3 * aggr:
        # Away from the opponent.
        away = -np.sign(opponent_xy[0]) if abs(opponent_xy[0]) > 0.3 else rng.choice([-1.0, 1.0])
        lateral = away * rng.uniform(1.5, SW - side_margin)
    else:
        lateral = float(np.clip(rng.normal(0.0, 0.9), -2.2, 2.2))
    target = np.array([lateral, sign_o * depth])
    return ShotPlan(kind, speed, float(topspin), 0.0, target)


# --------------------------------------------------------------------------- ball segments


@dataclass
class _Segment:
    """A ball in flight from absolute time `t0` (a contact or a toss) until `t_end`."""

    t0: float
    trajectory: BallTrajectory
    t_end: float = math.inf

    @property
    def bounce_times(self) -> np.ndarray:
        return self.t0 + np.array([b[0] for b in self.trajectory.bounces], dtype=float)

    @property
    def t_last(self) -> float:
        """Absolute time of the last sample."""
        return self.t0 + float(self.trajectory.t[-1])

    @property
    def net_time(self) -> float:
        nt = self.trajectory.net_hit_t
        return math.inf if nt is None else self.t0 + nt

    def leave_time(self) -> float:
        """When the ball passes beyond the run-off fences (inf if it stays inside)."""
        pos = self.trajectory.position
        out = (
            (pos[:, 0] < RUNOFF[0])
            | (pos[:, 0] > RUNOFF[1])
            | (pos[:, 1] < RUNOFF[2])
            | (pos[:, 1] > RUNOFF[3])
        )
        idx = np.flatnonzero(out)
        return math.inf if idx.size == 0 else self.t0 + float(self.trajectory.t[idx[0]])

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity `(M, 3)` at absolute times `t (M,)` inside the segment.

        Cubic Hermite between samples; linear to the event point through an interval that
        holds a bounce or the net (the velocity jumps there).
        """
        traj = self.trajectory
        tau = np.asarray(t, dtype=float) - self.t0
        dt = float(traj.t[1] - traj.t[0])
        n = traj.t.size
        i = np.clip(np.floor(tau / dt + 1e-9).astype(int), 0, n - 2)
        u = np.clip((tau - traj.t[i]) / dt, 0.0, 1.0)[:, None]
        p0, p1 = traj.position[i], traj.position[i + 1]
        v0, v1 = traj.velocity[i], traj.velocity[i + 1]
        h00 = 2 * u**3 - 3 * u**2 + 1
        h10 = u**3 - 2 * u**2 + u
        h01 = -2 * u**3 + 3 * u**2
        h11 = u**3 - u**2
        pos = h00 * p0 + h10 * dt * v0 + h01 * p1 + h11 * dt * v1
        vel = v0 + u * (v1 - v0)
        knots = [(float(bt), np.asarray(bp, dtype=float)) for bt, bp in traj.bounces]
        if traj.net_hit_t is not None:
            k = min(int(traj.net_hit_t / dt), n - 1)
            at = traj.position[k] + traj.velocity[k] * (traj.net_hit_t - traj.t[k])
            at[1] = math.copysign(_BALL.radius, traj.position[k, 1])
            knots.append((float(traj.net_hit_t), at))
        for t_event, p_event in knots:
            k = min(int(t_event / dt + 1e-9), n - 2)
            rows = np.flatnonzero(i == k)
            if rows.size == 0:
                continue
            ta, tb = traj.t[k], traj.t[k + 1]
            for r in rows:
                if tau[r] < t_event:
                    w = (tau[r] - ta) / max(t_event - ta, 1e-12)
                    pos[r] = traj.position[k] + w * (p_event - traj.position[k])
                    vel[r] = traj.velocity[k]
                else:
                    w = (tau[r] - t_event) / max(tb - t_event, 1e-12)
                    pos[r] = p_event + w * (traj.position[k + 1] - p_event)
                    vel[r] = traj.velocity[k + 1]
        return pos, vel


def _inside_runoff(position: np.ndarray) -> bool:
    x, y = position[0], position[1]
    return RUNOFF[0] <= x <= RUNOFF[1] and RUNOFF[2] <= y <= RUNOFF[3]


def simulate_segment(position, velocity, spin) -> BallTrajectory:
    """A shot's ball from its contact state: `simulate_ball` for `SEGMENT_DURATION`, continued
    from its last state in `SEGMENT_EXTENSION` pieces while the ball has bounced fewer than
    three times and is still inside the run-off (a continuation is the same rollout: the
    RK4 grid is the sample grid)."""
    traj = simulate_ball(
        position, velocity, spin, SEGMENT_DURATION, dt=BALL_DT, max_step=BALL_MAX_STEP
    )
    while (
        len(traj.bounces) < 3
        and _inside_runoff(traj.position[-1])
        and traj.t[-1] < SEGMENT_DURATION + 3 * SEGMENT_EXTENSION
    ):
        more = simulate_ball(
            traj.position[-1],
            traj.velocity[-1],
            traj.spin[-1],
            SEGMENT_EXTENSION,
            dt=BALL_DT,
            max_step=BALL_MAX_STEP,
        )
        t0 = float(traj.t[-1])
        net = traj.net_hit_t
        if net is None and more.net_hit_t is not None:
            net = t0 + more.net_hit_t
        traj = BallTrajectory(
            t=np.concatenate([traj.t, t0 + more.t[1:]]),
            position=np.concatenate([traj.position, more.position[1:]]),
            velocity=np.concatenate([traj.velocity, more.velocity[1:]]),
            spin=np.concatenate([traj.spin, more.spin[1:]]),
            bounces=traj.bounces + [(t0 + bt, bp) for bt, bp in more.bounces],
            net_hit_t=net,
        )
    return traj


# --------------------------------------------------------------------------- the match


@dataclass
class MatchScript:
    """A whole match at the video frame rate (see docs/api-contract.md, synth/).

    Arrays (F frames): `t` = arange(F) / fps; `ball_position`, `ball_velocity (F, 3)` NaN when
    no ball is in view (between points; a ball is shown from the toss until a second after
    the point is decided); `player_state (F, 2, 5)` (x, y, heading, v, omega), index 0 the near
    player; `swing (F, 2)` racket phase in [0, 1] (0.5 at contact); `point_id (F,)` (-1
    between points); `in_play (F,)` ball live; `score_text (F,)`.
    `players`: the params of the near and far player at the start; after each changeover (at
    its `t_end`) the two swap ends, so index 0 is always whoever is on the near side.
    `events`: kind, t, frame, player, x, y, z, speed, shot, point_id, plus for hits the launch
    state vx, vy, vz, spin_x, spin_y, spin_z (NaN on other rows) and bounces_before (how
    often the ball had bounced since the previous hit; -1 on other rows).
    `points`: point_id, t_start, t_end, server, winner, reason, score, plus server_player and
    winner_player (0/1: `players` order), shots (hits in the deciding rally, serve
    included), t_decision (when the point was decided) and complete (ended within the
    script).
    """

    fps: float
    t: np.ndarray
    ball_position: np.ndarray
    ball_velocity: np.ndarray
    player_state: np.ndarray
    swing: np.ndarray
    players: tuple[PlayerParams, PlayerParams]
    point_id: np.ndarray
    in_play: np.ndarray
    events: pd.DataFrame
    points: pd.DataFrame
    score_text: np.ndarray
    changeovers: list[tuple[float, float]]

    def __post_init__(self) -> None:
        n = self.t.shape[0]
        shapes = {
            "ball_position": (n, 3),
            "ball_velocity": (n, 3),
            "player_state": (n, 2, 5),
            "swing": (n, 2),
            "point_id": (n,),
            "in_play": (n,),
            "score_text": (n,),
        }
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {getattr(self, name).shape}")
        if len(self.players) != 2:
            raise ValueError("players must hold two PlayerParams")

    def swapped(self, t: np.ndarray | float) -> np.ndarray:
        """Whether the players have changed ends an odd number of times by time(s) `t`."""
        ends = np.sort(np.array([c[1] for c in self.changeovers], dtype=float))
        return np.searchsorted(ends, np.asarray(t, dtype=float), side="right") % 2 == 1

    def players_at(self, t: float) -> tuple[PlayerParams, PlayerParams]:
        """(near, far) params at time `t`, following the changeovers."""
        a, b = self.players
        return (b, a) if bool(self.swapped(t)) else (a, b)


@dataclass
class _Result:
    winner: int  # slot
    reason: str
    t_decision: float
    t_dead: float
    shots: int
    fault: bool = False


class _Match:
    """Time-stepped simulation of two chairs plus the event-driven ball and rally logic."""

    def __init__(self, fps: float, rng: np.random.Generator, people: tuple[PlayerParams, ...]):
        self.fps = fps
        self.dt = SIM_DT
        self.rng = rng
        self.people = people
        self.slot_person = [0, 1]
        self.goals = np.zeros((2, 3))
        self.settled = [False, False]
        self.steps: list[np.ndarray] = []
        self.segments: list[_Segment] = []
        self.events: list[dict] = []
        self.hits: list[tuple[float, int, str]] = []  # (t, slot, "serve" | "stroke")
        self.live: list[tuple[float, float]] = []
        self.point_rows: list[dict] = []
        self.score_marks: list[tuple[float, str]] = []
        self.changeovers: list[tuple[float, float]] = []

    # -- chairs
    @property
    def t(self) -> float:
        return (len(self.steps) - 1) * self.dt

    def params(self, slot: int) -> PlayerParams:
        return self.people[self.slot_person[slot]]

    def set_goal(self, slot: int, goal: np.ndarray) -> None:
        self.goals[slot] = goal
        self.settled[slot] = False

    def advance_to(self, t: float) -> None:
        """Step both chairs until the clock is at or just past `t`."""
        k_target = math.ceil(t / self.dt - 1e-9)
        while len(self.steps) - 1 < k_target:
            current = self.steps[-1]
            if all(self.settled):
                self.steps.extend([current] * (k_target - len(self.steps) + 1))
                break
            new = current.copy()
            for slot in (0, 1):
                if self.settled[slot]:
                    continue
                new[slot] = drive_step(current[slot], self.goals[slot], self.params(slot), self.dt)
                self.settled[slot] = bool(np.array_equal(new[slot], current[slot]))
            self.steps.append(new)

    def wait_until_settled(self, t_min: float, patience: float = 30.0) -> None:
        """Advance to `t_min`, then on until both chairs stand still at their goals."""
        self.advance_to(t_min)
        limit = t_min + patience
        while not all(self.settled) and self.t < limit:
            self.advance_to(self.t + self.dt)

    def state_at(self, t: float, slot: int) -> np.ndarray:
        """Chair `slot`'s state `(5,)` at time `t` (linear between steps)."""
        self.advance_to(t)
        u = t / self.dt
        k = min(int(math.floor(u + 1e-12)), len(self.steps) - 2)
        w = u - k
        a, b = self.steps[k][slot], self.steps[k + 1][slot]
        out = a + w * (b - a)
        out[2] = a[2] + w * math.remainder(b[2] - a[2], 2 * math.pi)
        return out

    # -- positions
    def serve_positions(self, server: int, box: str) -> np.ndarray:
        """Goals `(2, 3)` per slot for the server and the receiver of the next point."""
        goals = np.zeros((2, 3))
        receiver = 1 - server
        s_side, r_side = SIDES[server], SIDES[receiver]
        s_sign, r_sign = side_sign(s_side), side_sign(r_side)
        s_right, r_right = -s_sign, -r_sign
        lateral = self.rng.uniform(0.6, 1.4)
        goals[server] = [
            (s_right if box == "deuce" else -s_right) * lateral,
            s_sign * (HALF_LENGTH + 0.35),
            facing_heading(s_side),
        ]
        params_r = self.params(receiver)
        goals[receiver] = [
            (r_right if box == "deuce" else -r_right) * self.rng.uniform(1.6, 2.6),
            r_sign * (HALF_LENGTH + params_r.home_depth),
            facing_heading(r_side),
        ]
        return goals

    # -- ball
    def add_segment(self, t0: float, trajectory: BallTrajectory) -> _Segment:
        seg = _Segment(t0, trajectory)
        self.segments.append(seg)
        return seg

    def close_segment(self, seg: _Segment, t_end: float, point_id: int) -> None:
        """End `seg` at `t_end` and log its bounces and net touch before then."""
        seg.t_end = t_end
        traj = seg.trajectory
        for bt, bp in traj.bounces:
            t_abs = seg.t0 + bt
            if t_abs >= t_end:
                break
            k = max(int(bt / BALL_DT + 1e-9), 0)
            self.events.append(self._event("bounce", t_abs, "", bp, traj.velocity[k], point_id))
        if seg.net_time < t_end:
            k = min(int(traj.net_hit_t / BALL_DT), traj.t.size - 1)
            pos, _ = seg.sample(np.array([seg.net_time]))
            self.events.append(
                self._event("net", seg.net_time, "", pos[0], traj.velocity[k], point_id)
            )

    def _event(self, kind, t, player, pos, vel, point_id, shot="", spin=None, before=-1):
        row = {
            "kind": kind,
            "t": float(t),
            "player": player,
            "x": float(pos[0]),
            "y": float(pos[1]),
            "z": float(pos[2]),
            "speed": float(np.linalg.norm(vel)),
            "shot": shot,
            "point_id": int(point_id),
            "vx": np.nan,
            "vy": np.nan,
            "vz": np.nan,
            "spin_x": np.nan,
            "spin_y": np.nan,
            "spin_z": np.nan,
            "bounces_before": int(before),
        }
        if spin is not None:
            row.update(
                vx=vel[0], vy=vel[1], vz=vel[2], spin_x=spin[0], spin_y=spin[1], spin_z=spin[2]
            )
        return row

    def hit(self, slot, t, position, velocity, spin, shot, point_id, before) -> _Segment:
        """Log a contact and launch the ball's next segment from it."""
        traj = simulate_segment(position, velocity, spin)
        self.events.append(
            self._event("hit", t, SIDES[slot], position, velocity, point_id, shot, spin, before)
        )
        self.hits.append((t, slot, "serve" if shot == "serve" else "stroke"))
        return self.add_segment(t, traj)

    # -- a point
    def serve_and_rally(self, point_id: int, server: int, box: str, serve_no: int) -> _Result:
        rng = self.rng
        side = SIDES[server]
        params = self.params(server)
        chair = self.state_at(self.t, server)
        facing = np.array([0.0, -side_sign(side)])
        right = np.array([facing[1], -facing[0]])
        release = np.array([*(chair[:2] + 0.30 * facing + 0.22 * params.handedness * right), 1.0])
        apex, contact_z = rng.uniform(2.55, 2.85), rng.uniform(2.05, 2.35)
        vz = math.sqrt(2 * _BALL.gravity * (apex - release[2]))
        toss = simulate_ball(
            release,
            [*(0.15 * facing), vz],
            (0.0, 0.0, 0.0),
            2.0,
            dt=BALL_DT,
            max_step=BALL_MAX_STEP,
        )
        peak = int(np.argmax(toss.position[:, 2]))
        i_contact = peak + int(np.argmax(toss.position[peak:, 2] <= contact_z))
        t_toss = self.t
        t_hit = t_toss + float(toss.t[i_contact])
        self.add_segment(t_toss, toss).t_end = t_hit
        self.advance_to(t_hit)

        receiver = 1 - server
        plan = _choose_serve(rng, params, SIDES[receiver], box, serve_no)
        contact = toss.position[i_contact]
        aim = aim_shot(contact, plan.target, plan.speed, plan.topspin, plan.sidespin)
        # Serve noise (degrees): tuned for about a third of first serves and a few second
        # serves missing the box.
        k = 1.3 - 0.6 * params.skill
        sig_e, sig_a = (1.5, 2.0) if serve_no == 1 else (1.5, 1.9)
        velocity = _perturb(
            aim.velocity, rng, math.radians(sig_e * k), math.radians(sig_a * k), 0.02
        )
        seg = self.hit(server, t_hit, contact, velocity, aim.spin, "serve", point_id, 0)
        result = self.rally(point_id, server, seg, t_hit, plan.target, box)
        self.live.append((t_toss, result.t_decision))
        return result

    def rally(self, point_id, hitter, seg, t_hit, target, box) -> _Result:
        """Play on from a contact until the point (or the serve) is decided."""
        rng = self.rng
        shots = 1
        serve = True
        while True:
            receiver = 1 - hitter
            h_side, r_side = SIDES[hitter], SIDES[receiver]
            self.set_goal(hitter, home_position(h_side, self.params(hitter), -0.25 * target[0]))
            bounces = seg.bounce_times
            first_xy = seg.trajectory.bounces[0][1][:2] if bounces.size else None
            fail: tuple[str, float] | None = None
            if seg.net_time < (bounces[0] if bounces.size else math.inf):
                fail = ("net", seg.net_time)
            elif first_xy is None:
                fail = ("out", min(seg.leave_time(), seg.t_last))
            elif side_sign(h_side) * first_xy[1] > 0:
                fail = ("error", float(bounces[0]))
            elif not lands_in(first_xy, r_side, box if serve else None):
                fail = ("out", float(bounces[0]))

            params_r = self.params(receiver)
            t_react = t_hit + params_r.reaction_time
            if fail is not None and fail[1] <= t_react:
                return self._end(seg, hitter, fail, point_id, shots, serve)
            self.advance_to(t_react)
            t_now = self.t
            traj = seg.trajectory
            ball_t = seg.t0 + traj.t
            ahead = ball_t > t_now
            intercept = plan_intercept(
                self.steps[-1][receiver],
                t_now,
                ball_t[ahead],
                traj.position[ahead],
                traj.velocity[ahead],
                bounces,
                r_side,
                params_r,
                self.dt,
            )
            if intercept is not None:
                self.set_goal(receiver, intercept.stand)
            if fail is not None:
                return self._end(seg, hitter, fail, point_id, shots, serve)
            reached = False
            if intercept is not None and intercept.reachable:
                chair = self.state_at(intercept.t, receiver)
                reached = float(np.hypot(*(chair[:2] - intercept.ball[:2]))) <= HIT_RADIUS + 1e-6
            if not reached:
                return self._chase(seg, hitter, receiver, point_id, shots, serve)

            # The receiver hits.
            t_hit = intercept.t
            contact = intercept.ball
            seg.t_end = t_hit
            self.close_segment(seg, t_hit, point_id)
            opponent = self.state_at(t_hit, hitter)[:2]
            plan = _choose_groundstroke(rng, params_r, r_side, contact, opponent, intercept)
            aim = aim_shot(contact, plan.target, plan.speed, plan.topspin, plan.sidespin)
            # Execution noise on the aimed launch: what makes errors. It grows for a stretched
            # or late (second-bounce) contact, for aggressive players, and shrinks with skill.
            difficulty = (
                1.0 + 0.3 * (intercept.bounces_before >= 2) + 0.4 * (not intercept.prepared)
            )
            k = (1.35 - 0.7 * params_r.skill) * (1.0 + 0.35 * params_r.aggressiveness) * difficulty
            velocity = _perturb(
                aim.velocity, rng, math.radians(1.5 * k), math.radians(2.0 * k), 0.05 * k
            )
            seg = self.hit(
                receiver,
                t_hit,
                contact,
                velocity,
                aim.spin,
                plan.kind,
                point_id,
                intercept.bounces_before,
            )
            target = plan.target
            hitter = receiver
            shots += 1
            serve = False

    def _end(self, seg, hitter, fail, point_id, shots, serve) -> _Result:
        reason, t_decision = fail
        self.advance_to(t_decision)
        t_dead = min(t_decision + BALL_LINGER, seg.leave_time(), seg.t_last)
        self.close_segment(seg, max(t_dead, t_decision), point_id)
        return _Result(1 - hitter, reason, t_decision, max(t_dead, t_decision), shots, serve)

    def _chase(self, seg, hitter, receiver, point_id, shots, serve) -> _Result:
        """The receiver does not get there: the ball dies at its third bounce (or the fence)."""
        bounces = seg.bounce_times
        t_third = bounces[2] if bounces.size > 2 else math.inf
        t_decision = min(t_third, seg.leave_time(), seg.t_last)
        self.advance_to(t_decision)
        # Closest approach of the chair to the ball while it was playable.
        t_from = bounces[0]
        times = np.arange(math.ceil(t_from / self.dt), math.floor(t_decision / self.dt) + 1)
        times = times * self.dt
        closest = math.inf
        if times.size:
            ball, _ = seg.sample(times)
            chairs = np.array([self.steps[int(round(t / self.dt))][receiver, :2] for t in times])
            d = np.hypot(*(chairs - ball[:, :2]).T)
            playable = ball[:, 2] < 2.5
            if playable.any():
                closest = float(d[playable].min())
        reason = "double_bounce" if closest < DOUBLE_BOUNCE_NEAR else "winner"
        t_dead = min(t_decision + BALL_LINGER, seg.leave_time(), seg.t_last)
        t_dead = max(t_dead, t_decision)
        self.close_segment(seg, t_dead, point_id)
        return _Result(hitter, reason, t_decision, t_dead, shots, False)

    def play_point(self, point_id: int, score: TennisScore, goals: np.ndarray) -> dict:
        server = self.slot_person.index(score.server)
        t_start = self.t
        result = None
        for serve_no in (1, 2):
            result = self.serve_and_rally(point_id, server, score.serve_side, serve_no)
            if not (result.fault and serve_no == 1):
                break
            # A second ball after the players are back in position.
            self.advance_to(result.t_dead + self.rng.uniform(0.8, 1.8))
            for slot in (0, 1):
                self.set_goal(slot, goals[slot])
            self.wait_until_settled(result.t_decision + self.rng.uniform(5.0, 8.0))
        assert result is not None
        reason = "double_fault" if result.fault else result.reason
        return {
            "point_id": point_id,
            "t_start": t_start,
            "t_end": result.t_dead,
            "server": SIDES[server],
            "winner": SIDES[result.winner],
            "reason": reason,
            "server_player": self.slot_person[server],
            "winner_player": self.slot_person[result.winner],
            "shots": result.shots,
            "t_decision": result.t_decision,
        }

    def play(self, duration: float) -> None:
        rng = self.rng
        score = TennisScore(first_server=int(rng.integers(2)))
        goals = self.serve_positions(self.slot_person.index(score.server), score.serve_side)
        self.goals = goals.copy()
        self.steps = [np.concatenate([goals[:, :2], goals[:, 2:3], np.zeros((2, 2))], axis=1)]
        self.settled = [True, True]
        self.score_marks.append((0.0, score.text()))
        t_next = rng.uniform(2.0, 4.0)
        point_id = 0
        while True:
            self.wait_until_settled(t_next)
            if self.t >= duration or score.match_over:
                break
            row = self.play_point(point_id, score, goals)
            new = score.point_won_by(row["winner_player"])
            row["score"] = new.text()
            self.point_rows.append(row)
            self.score_marks.append((row["t_end"], new.text()))
            change = changes_ends(score, new)
            set_over = len(new.sets) > len(score.sets)
            tiebreak_change = change and new.tiebreak and score.tiebreak
            score = new
            point_id += 1
            self.advance_to(row["t_end"] + rng.uniform(0.5, 1.5))
            if score.match_over or change or set_over:
                rest = (
                    SET_BREAK_REST
                    if set_over
                    else (TIEBREAK_CHANGE_REST if tiebreak_change else CHANGEOVER_REST)
                )
                for slot in (0, 1):
                    self.set_goal(slot, BENCH[slot])
                if score.match_over:
                    self.advance_to(duration)
                    break
                self.wait_until_settled(row["t_end"] + rest)
                if change:
                    self.slot_person.reverse()
                    self.changeovers.append((row["t_end"], self.t))
                goals = self.serve_positions(self.slot_person.index(score.server), score.serve_side)
                t_next = self.t + rng.uniform(8.0, 12.0)
            else:
                goals = self.serve_positions(self.slot_person.index(score.server), score.serve_side)
                t_next = row["t_end"] + rng.uniform(20.0, 25.0)
            for slot in (0, 1):
                self.set_goal(slot, goals[slot])

    # -- output
    def chair_frames(self, t: np.ndarray) -> np.ndarray:
        """Chair states `(F, 2, 5)` at frame times `t (F,)`, linear between simulation steps
        (headings the short way round), so finite differences never exceed a step's."""
        steps = np.stack(self.steps)
        u = t / self.dt
        k = np.minimum(np.floor(u + 1e-9).astype(int), steps.shape[0] - 2)
        w = (u - k)[:, None, None]
        a, b = steps[k], steps[k + 1]
        out = a + w * (b - a)
        turn = np.remainder(b[..., 2] - a[..., 2] + np.pi, 2 * np.pi) - np.pi
        out[..., 2] = np.remainder(a[..., 2] + w[..., 0] * turn + np.pi, 2 * np.pi) - np.pi
        return out

    def script(self, duration: float) -> MatchScript:
        fps = self.fps
        n = int(round(duration * fps))
        t = np.arange(n) / fps
        self.advance_to(n / fps + self.dt)
        states = self.chair_frames(t)
        ball = np.full((n, 3), np.nan)
        ball_v = np.full((n, 3), np.nan)

        def frames(t0: float, t1: float) -> slice:
            """Frames with t0 <= t <= t1 (to a nanosecond: events sit on the frame grid)."""
            return slice(
                max(0, math.ceil(t0 * fps - 1e-6)), min(n, math.floor(t1 * fps + 1e-6) + 1)
            )

        for seg in self.segments:  # in order: where one ends at a contact the next takes over
            span = frames(seg.t0, seg.t_end)
            if span.stop > span.start:
                ball[span], ball_v[span] = seg.sample(t[span])
        swing = np.zeros((n, 2))
        for t_hit, slot, kind in self.hits:
            before, after = SWING_BEFORE[kind], SWING_AFTER[kind]
            span = frames(t_hit - before, t_hit + after)
            tt = t[span]
            phase = np.where(
                tt < t_hit, 0.5 * (tt - (t_hit - before)) / before, 0.5 + 0.5 * (tt - t_hit) / after
            )
            swing[span, slot] = np.clip(phase, 0.0, 1.0)
        point_id = np.full(n, -1, dtype=np.int64)
        for row in self.point_rows:
            point_id[frames(row["t_start"], row["t_end"])] = row["point_id"]
        in_play = np.zeros(n, dtype=bool)
        for t0, t1 in self.live:
            in_play[frames(t0, t1)] = True
        marks_t = np.array([m[0] for m in self.score_marks])
        marks = np.array([m[1] for m in self.score_marks], dtype=object)
        score_text = marks[np.searchsorted(marks_t, t, side="right") - 1].astype(str)

        columns = [
            "kind",
            "t",
            "frame",
            "player",
            "x",
            "y",
            "z",
            "speed",
            "shot",
            "point_id",
            "vx",
            "vy",
            "vz",
            "spin_x",
            "spin_y",
            "spin_z",
            "bounces_before",
        ]
        events = pd.DataFrame(self.events, columns=[c for c in columns if c != "frame"])
        events = events[events["t"] < n / fps].sort_values("t", kind="stable")
        events.insert(2, "frame", np.round(events["t"].to_numpy() * fps).astype(np.int64))
        events = events.reset_index(drop=True)
        point_cols = [
            "point_id",
            "t_start",
            "t_end",
            "server",
            "winner",
            "reason",
            "score",
            "server_player",
            "winner_player",
            "shots",
            "t_decision",
        ]
        points = pd.DataFrame(self.point_rows, columns=point_cols)
        points = points[points["t_start"] < n / fps].reset_index(drop=True)
        points["complete"] = points["t_end"] < n / fps
        return MatchScript(
            fps=float(fps),
            t=t,
            ball_position=ball,
            ball_velocity=ball_v,
            player_state=states,
            swing=swing,
            players=(self.people[0], self.people[1]),
            point_id=point_id,
            in_play=in_play,
            events=events,
            points=points,
            score_text=score_text,
            changeovers=[c for c in self.changeovers if c[0] < n / fps],
        )


def generate_match(duration_s: float, fps: float, seed: int | np.random.Generator) -> MatchScript:
    """A match between two sampled expert players covering `duration_s` seconds at `fps`.

    Deterministic per seed (a Generator is used as is and advanced). The match plays on from
    its first serve until the duration is covered; the point under way at the end is played
    out and cut, so `points` may end with one whose `complete` is False.
    """
    if not isinstance(duration_s, int | float) or not math.isfinite(duration_s) or duration_s <= 0:
        raise ValueError(f"duration_s must be a finite number > 0, got {duration_s!r}")
    if not isinstance(fps, int | float) or not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    if isinstance(seed, np.random.Generator):
        rng = seed
    elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
        rng = np.random.default_rng(int(seed))
    else:
        raise ValueError(f"seed must be an int or a numpy Generator, got {type(seed).__name__}")
    people = (PlayerParams.sample(rng), PlayerParams.sample(rng))
    match = _Match(float(fps), rng, people)
    match.play(float(duration_s))
    return match.script(float(duration_s))
