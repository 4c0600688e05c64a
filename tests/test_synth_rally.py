"""Expert players and the match generator: physics-consistent rallies, limits, rules, score."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.geometry.court import HALF_LENGTH, RUNOFF
from courtnav.physics.ball import BallParams, simulate_ball
from courtnav.synth.players import (
    HIT_RADIUS,
    PlayerParams,
    home_position,
    plan_intercept,
    rollout,
    steer,
)
from courtnav.synth.rally import (
    BALL_DT,
    BALL_MAX_STEP,
    TennisScore,
    aim_shot,
    changes_ends,
    generate_match,
    lands_in,
    simulate_segment,
    spin_vector,
)

FPS = 25.0
RADIUS = BallParams().radius
REASONS = {"winner", "error", "double_bounce", "net", "out", "double_fault"}


@pytest.fixture(scope="module")
def match():
    """A 3-minute match (shared: generating it is the slow part)."""
    return generate_match(180.0, FPS, 0)


def _slot_params(script, frames: np.ndarray) -> list[tuple[PlayerParams, PlayerParams]]:
    return [script.players_at(t) for t in script.t[frames]]


def _interp_state(script, t: float, slot: int) -> np.ndarray:
    return np.array([np.interp(t, script.t, script.player_state[:, slot, k]) for k in range(2)])


# --------------------------------------------------------------------------- scoring


def _play(sequence: str, first_server: int = 0) -> TennisScore:
    score = TennisScore(first_server=first_server)
    for c in sequence:
        score = score.point_won_by(0 if c == "A" else 1)
    return score


@pytest.mark.parametrize(
    "sequence, text",
    [
        ("", "0-0 0-0"),
        ("A", "0-0 15-0"),
        ("AB", "0-0 15-15"),
        ("AAB", "0-0 30-15"),
        ("AAA", "0-0 40-0"),
        ("AAAA", "1-0 0-0"),
        ("AAABBB", "0-0 40-40"),
        ("AAABBBA", "0-0 AD-40"),
        ("AAABBBAB", "0-0 40-40"),
        ("AAABBBABB", "0-0 40-AD"),
        ("AAABBBABBB", "0-1 0-0"),
        ("AAABBBAA", "1-0 0-0"),
        ("AAAA" * 5 + "BBBB", "5-1 0-0"),
        ("AAAA" * 6, "6-0 0-0 0-0"),
        ("AAAA" * 5 + "BBBB" * 5, "5-5 0-0"),
        ("AAAA" * 5 + "BBBB" * 5 + "AAAA" * 2, "7-5 0-0 0-0"),
        ("AAAA" * 6 + "BBBB" * 6, "6-0 0-6 0-0 0-0"),
        ("AAAA" * 12, "6-0 6-0"),
    ],
)
def test_score_sequences(sequence, text):
    assert _play(sequence).text() == text


def test_tiebreak_scoring_and_serve_rotation():
    six_all = "AAAA" * 5 + "BBBB" * 6 + "AAAA"
    score = _play(six_all)
    assert score.tiebreak and score.text() == "6-6 0-0"
    game_server = score.server  # 12 games played: the first server serves the tie-break
    assert game_server == 0
    servers = []
    for c in "ABABABABABAA":
        servers.append(score.server)
        score = score.point_won_by(0 if c == "A" else 1)
    # One serve, then two each: 0, 1, 1, 0, 0, 1, 1, ...
    assert servers[:7] == [0, 1, 1, 0, 0, 1, 1]
    assert score.sets == ((7, 6),) and score.text() == "7-6 0-0 0-0"
    # The tie-break counted as a game: the receiver of its first point serves next.
    assert score.server == 1


def test_tiebreak_needs_two_clear():
    score = _play("AAAA" * 5 + "BBBB" * 6 + "AAAA" + "AB" * 6)
    assert score.text() == "6-6 6-6"
    assert score.point_won_by(0).text() == "6-6 7-6"
    assert score.point_won_by(0).point_won_by(0).text() == "7-6 0-0 0-0"


@pytest.mark.parametrize("first_server", [0, 1])
def test_server_alternates_per_game_and_sides_alternate(first_server):
    score = TennisScore(first_server=first_server)
    assert score.server == first_server and score.serve_side == "deuce"
    score = score.point_won_by(1)
    assert score.serve_side == "ad" and score.server == first_server
    for _ in range(3):
        score = score.point_won_by(1)
    assert score.games == (0, 1) and score.server == 1 - first_server
    assert score.serve_side == "deuce"


@pytest.mark.parametrize(
    "sequence, change",
    [
        ("AAA", False),  # within a game
        ("AAA" + "A", True),  # after game 1
        ("AAAA" + "BBB" + "B", False),  # after game 2
        ("AAAA" * 2 + "BBB" + "B", True),  # after game 3
        ("AAAA" * 5 + "BBB" + "B", False),  # 5-1: six games
    ],
)
def test_changes_ends_after_odd_games(sequence, change):
    before = _play(sequence[:-1])
    after = before.point_won_by(0 if sequence[-1] == "A" else 1)
    assert changes_ends(before, after) is change


def test_changes_ends_at_set_end_by_games_count():
    before = _play("AAAA" * 5 + "AAA")  # 6-0 ends the set, six games: no change
    assert not changes_ends(before, before.point_won_by(0))
    before = _play("AAAA" * 5 + "BBBB" + "AAA")  # 6-1, seven games: change
    assert changes_ends(before, before.point_won_by(0))
    tb = _play("AAAA" * 5 + "BBBB" * 6 + "AAAA" + "ABABA")
    assert changes_ends(tb, tb.point_won_by(1))  # six tie-break points


def test_score_rejects_bad_input():
    with pytest.raises(ValueError, match="player"):
        TennisScore().point_won_by(2)
    with pytest.raises(ValueError, match="over"):
        _play("AAAA" * 12).point_won_by(0)
    with pytest.raises(ValueError, match="first_server"):
        TennisScore(first_server=2)
    with pytest.raises(ValueError, match="best_of"):
        TennisScore(best_of=2)


# --------------------------------------------------------------------------- players


def test_player_params_validate():
    with pytest.raises(ValueError, match="reaction_time"):
        PlayerParams(reaction_time=0.1)
    with pytest.raises(ValueError, match="handedness"):
        PlayerParams(handedness=0)
    with pytest.raises(ValueError, match="max_accel"):
        PlayerParams(max_accel=3.0)
    with pytest.raises(ValueError, match="reach"):
        PlayerParams(reach=float("nan"))
    with pytest.raises(ValueError, match="rng"):
        PlayerParams.sample(0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_sampled_players_are_human(seed):
    p = PlayerParams.sample(np.random.default_rng(seed))
    assert 0.15 <= p.reaction_time <= 0.30
    assert 1.0 <= p.max_accel <= 2.0 and 1.0 <= p.max_decel <= 2.0
    assert 3.5 <= p.max_speed <= 4.5
    assert p.limits.max_speed == p.max_speed and p.limits.max_accel == p.max_accel


def test_steering_brakes_in_time_and_turns_first():
    p = PlayerParams()
    start = np.array([0.0, -14.0, math.pi / 2, 0.0, 0.0])
    goal = np.array([4.0, -14.0, math.pi / 2])  # straight to the right: turn, drive, turn
    states = rollout(start, goal, p, 0.04, 200)
    assert np.hypot(*(states[-1, :2] - goal[:2])) < 0.15
    assert abs(math.remainder(states[-1, 2] - goal[2], 2 * math.pi)) < 0.05
    assert np.all(states[-1, 3:] == 0.0)  # stopped exactly (snapped)
    # Never beyond the goal by more than the arrival tolerance: it braked in time.
    assert states[:, 0].max() < goal[0] + 0.15
    # Turned on the spot before driving: little progress in the first 0.2 s.
    assert states[5, 0] < 0.05
    # Smooth, not constant speed: it accelerates, peaks and brakes.
    v = states[:, 3]
    assert 1.0 < v.max() <= p.max_speed and v[np.argmax(v) :].min() == 0.0


@pytest.mark.parametrize(
    "start, goal",
    [
        ((0.0, -13.0, -math.pi / 2, 0.0, 0.0), (0.0, -25.0)),  # through the back fence
        ((0.0, -4.0, math.pi / 2, 0.0, 0.0), (0.0, 6.0)),  # under the net
        ((6.0, 10.0, 0.0, 0.0, 0.0), (14.0, 10.0)),  # through the side fence
    ],
)
def test_chair_never_drives_out_of_its_area(start, goal):
    states = rollout(np.array(start), np.array([*goal, np.nan]), PlayerParams(), 0.08, 150)
    x, y = states[:, 0], states[:, 1]
    assert np.all((x > RUNOFF[0]) & (x < RUNOFF[1]) & (y > RUNOFF[2]) & (y < RUNOFF[3]))
    assert np.all(np.sign(y) == np.sign(start[1]))
    assert np.all(states[-1, 3:] == 0.0)  # it stopped at the edge


def test_steer_checks_shapes():
    with pytest.raises(ValueError, match="state"):
        steer(np.zeros(4), np.zeros(3), PlayerParams())
    with pytest.raises(ValueError, match="goal"):
        steer(np.zeros(5), np.array([np.nan, 0.0, 0.0]), PlayerParams())


def _straight_ball(x0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[float]]:
    """A ball rolling straight down the middle towards the near baseline, bouncing at 1 s."""
    t = np.arange(0.0, 3.0, 0.02)
    y = 6.0 - 8.0 * t
    z = np.where(t < 1.0, 1.0 - 0.8 * t, 0.2 + 0.8 * np.sin(np.pi * (t - 1.0) / 1.5))
    vz = np.gradient(z, t)
    pos = np.stack([np.full_like(t, x0), y, z], axis=1)
    vel = np.stack([np.zeros_like(t), np.full_like(t, -8.0), vz], axis=1)
    return t, pos, vel, [1.0, 2.5, 2.9]


@pytest.mark.parametrize("handedness", [1, -1])
def test_intercept_stands_beside_the_ball(handedness):
    p = PlayerParams(handedness=handedness, reach=0.75)
    t, pos, vel, bounces = _straight_ball(1.0)
    chair = np.concatenate([home_position("near", p, 0.0), [0.0, 0.0]])
    ic = plan_intercept(chair, 0.2, t, pos, vel, bounces, "near", p, 0.04)
    assert ic is not None and ic.reachable and ic.bounces_before == 1
    assert ic.t > bounces[0]
    # Facing the ball (+y for the near player) the right-hander's forehand is on +x.
    offset = ic.ball[0] - ic.stand[0]
    side = 1 if ic.stroke == "forehand" else -1
    assert offset == pytest.approx(side * handedness * p.reach, abs=1e-9)
    assert abs(ic.ball[1] - ic.stand[1]) < 1e-9


def test_intercept_unreachable_is_flagged():
    p = PlayerParams()
    t, pos, vel, bounces = _straight_ball(7.8)  # far out wide, near the fence
    chair = np.array([-2.0, -14.0, math.pi / 2, 0.0, 0.0])
    ic = plan_intercept(chair, 0.2, t, pos, vel, bounces, "near", p, 0.04)
    assert ic is not None and not ic.reachable and ic.miss > HIT_RADIUS


# --------------------------------------------------------------------------- shots


@pytest.mark.parametrize(
    "position, target, speed, topspin, sidespin",
    [
        ((1.0, -13.5, 0.9), (-2.0, 9.0), 24.0, 150.0, 0.0),
        ((-2.0, -14.5, 0.5), (3.0, 10.0), 18.0, -100.0, 0.0),
        ((0.0, 14.0, 1.2), (0.5, -8.0), 28.0, 30.0, 0.0),
        ((1.0, -12.2, 2.2), (-2.0, 5.2), 24.0, 80.0, 60.0),  # a serve with sidespin
    ],
)
def test_aim_lands_on_target(position, target, speed, topspin, sidespin):
    aim = aim_shot(np.array(position), np.array(target), speed, topspin, sidespin)
    traj = simulate_ball(np.array(position), aim.velocity, aim.spin, 3.0)
    assert traj.net_hit_t is None
    landing = traj.bounces[0][1][:2]
    assert np.hypot(*(landing - np.array(target))) < 0.1
    assert aim.miss < 0.1


def test_spin_vector_topspin_dips():
    # Travelling +y with topspin the Magnus force w x v points down (physics convention).
    w = spin_vector(np.array([0.0, 1.0]), 200.0)
    assert np.cross(w, [0.0, 20.0, 0.0])[2] < 0
    assert np.cross(spin_vector(np.array([0.0, -1.0]), 200.0), [0.0, -20.0, 0.0])[2] < 0


@pytest.mark.parametrize(
    "xy, side, box, inside",
    [
        ((0.0, 5.0), "far", None, True),
        ((4.2, 5.0), "far", None, False),
        ((0.0, 12.0), "far", None, False),
        ((0.0, -5.0), "far", None, False),
        ((-2.0, 5.0), "far", "deuce", True),  # far player's right is -x
        ((2.0, 5.0), "far", "deuce", False),
        ((2.0, -5.0), "near", "deuce", True),
        ((2.0, -7.0), "near", "deuce", False),  # beyond the service line
        ((-2.0, -5.0), "near", "ad", True),
    ],
)
def test_lands_in(xy, side, box, inside):
    assert bool(lands_in(np.array(xy), side, box)) is inside


# --------------------------------------------------------------------------- the match


def test_script_shapes_and_time_axis(match):
    n = int(round(180.0 * FPS))
    assert match.t.shape == (n,) and np.allclose(match.t, np.arange(n) / FPS)
    assert match.ball_position.shape == (n, 3) and match.player_state.shape == (n, 2, 5)
    assert match.swing.shape == (n, 2) and match.score_text.shape == (n,)
    assert set(match.points["reason"]) <= REASONS
    assert set(match.events["kind"]) <= {"hit", "bounce", "net"}
    assert np.all(np.diff(match.events["t"]) >= 0)
    assert np.array_equal(match.events["frame"], np.round(match.events["t"] * FPS).astype(int))


def test_same_seed_same_script_different_seed_differs():
    a, b, c = (
        generate_match(40.0, FPS, 7),
        generate_match(40.0, FPS, 7),
        generate_match(40.0, FPS, 8),
    )
    assert np.array_equal(a.ball_position, b.ball_position, equal_nan=True)
    assert np.array_equal(a.player_state, b.player_state)
    assert a.events.equals(b.events) and a.points.equals(b.points)
    assert a.players == b.players
    assert a.players != c.players
    assert not np.array_equal(a.player_state, c.player_state)


def test_no_ball_between_points(match):
    between = match.point_id == -1
    assert between.any() and np.all(np.isnan(match.ball_position[between]))
    assert np.all(np.isfinite(match.ball_position[match.in_play]))
    assert np.all(match.point_id[match.in_play] >= 0)
    assert 0.05 < match.in_play.mean() < 0.6


def test_hits_are_within_reach_at_plausible_height(match):
    hits = match.events[match.events["kind"] == "hit"]
    assert len(hits) > 10
    distances = []
    for row in hits.itertuples():
        slot = 0 if row.player == "near" else 1
        chair = _interp_state(match, row.t, slot)
        d = float(np.hypot(chair[0] - row.x, chair[1] - row.y))
        assert d <= 1.2, f"hit at t={row.t:.2f} {d:.2f} m from the chair"
        assert 0.2 <= row.z <= 2.5
        if row.shot != "serve":
            distances.append(d)
            assert 15.0 * 0.85 - 1e-6 <= row.speed <= 36.0  # defensive balls go a bit slower
    # Beside the ball, not on top of it.
    assert 0.4 < np.median(distances) < 1.15


def test_hits_alternate_within_each_rally(match):
    hits = match.events[match.events["kind"] == "hit"]
    for _, point in hits.groupby("point_id"):
        players = list(point["player"])
        shots = list(point["shot"])
        rally: list[str] = []
        for player, shot in zip(players, shots, strict=True):
            if shot == "serve":
                rally = []
            if rally:
                assert player != rally[-1]
            rally.append(player)


def test_ball_segments_are_the_physics(match):
    """Re-simulating each shot from its hit state gives the ball at every frame."""
    ev = match.events
    hits = ev[ev["kind"] == "hit"]
    checked = 0
    for row in hits.itertuples():
        later = hits[hits["t"] > row.t]["t"]
        t_stop = float(later.iloc[0]) if len(later) else math.inf
        frames = np.flatnonzero((match.t > row.t) & (match.t < t_stop))
        if frames.size == 0:
            continue
        finite = np.isfinite(match.ball_position[frames, 0])
        # The segment runs until the ball is first taken away.
        stop = np.argmin(finite) if not finite.all() else finite.size
        frames = frames[:stop]
        if frames.size == 0:
            continue
        state = np.array([row.x, row.y, row.z])
        velocity = np.array([row.vx, row.vy, row.vz])
        spin = np.array([row.spin_x, row.spin_y, row.spin_z])
        assert np.linalg.norm(velocity) == pytest.approx(row.speed)
        duration = match.t[frames[-1]] - row.t + 0.01
        ref = simulate_ball(state, velocity, spin, duration)  # the physics' own default step
        tau = match.t[frames] - row.t
        expected = np.stack([np.interp(tau, ref.t, ref.position[:, k]) for k in range(3)], 1)
        np.testing.assert_allclose(match.ball_position[frames], expected, atol=5e-3)
        checked += 1
    assert checked > 10


def test_segment_helper_matches_one_long_rollout():
    p, v, w = np.array([0.0, -12.0, 1.0]), np.array([0.5, 9.0, 3.0]), np.array([60.0, 0, 0])
    seg = simulate_segment(p, v, w)
    ref = simulate_ball(p, v, w, float(seg.t[-1]), dt=BALL_DT, max_step=BALL_MAX_STEP)
    np.testing.assert_allclose(seg.position, ref.position, atol=1e-6)
    assert len(seg.bounces) >= 3 or not (-18 < seg.position[-1, 1] < 18)


def test_bounces_lie_on_the_ground(match):
    bounces = match.events[match.events["kind"] == "bounce"]
    assert len(bounces) > 5
    np.testing.assert_allclose(bounces["z"], RADIUS, atol=1e-6)
    assert (bounces["player"] == "").all() and (bounces["shot"] == "").all()


def test_players_stay_in_the_runoff_and_within_limits(match):
    xy = match.player_state[..., :2]
    assert xy[..., 0].min() >= RUNOFF[0] and xy[..., 0].max() <= RUNOFF[1]
    assert xy[..., 1].min() >= RUNOFF[2] and xy[..., 1].max() <= RUNOFF[3]
    assert np.all(match.player_state[:, 0, 1] < 0) and np.all(match.player_state[:, 1, 1] > 0)
    dt = 1.0 / FPS
    frames = np.arange(len(match.t) - 1)
    params = _slot_params(match, frames)
    for slot in (0, 1):
        limits = np.array(
            [
                (q[slot].max_speed, q[slot].max_accel, q[slot].max_decel, q[slot].max_yaw_rate)
                for q in params
            ]
        )
        s = match.player_state[:, slot]
        speed = np.hypot(*np.diff(s[:, :2], axis=0).T) / dt
        assert np.all(speed <= limits[:, 0] + 1e-9)
        assert np.all(np.abs(s[:, 3]) <= limits[:, 0].max() + 1e-9)
        v0, v1 = s[:-1, 3], s[1:, 3]
        assert np.all(np.abs(v1 - v0) / dt <= limits[:, 1:3].max(axis=1) + 1e-6)
        # Away from a reversal (which the chair brakes through and then speeds up from within
        # one step) speeding up is bounded by max_accel and slowing down by max_decel.
        change = (np.abs(v1) - np.abs(v0)) / dt
        clear = (v0 * v1 > 0) & (np.minimum(np.abs(v0), np.abs(v1)) > 0.2)
        growing, braking = clear & (change > 0), clear & (change < 0)
        assert growing.sum() > 50 and braking.sum() > 50
        assert np.all(change[growing] <= limits[growing, 1] + 1e-6)
        assert np.all(-change[braking] <= limits[braking, 2] + 1e-6)
        assert np.all(np.abs(s[:, 4]) <= limits[:, 3].max() + 1e-9)


def test_receiver_waits_its_reaction_time(match):
    hits = match.events[match.events["kind"] == "hit"]
    still_cases = moved = 0
    for row in hits.itertuples():
        receiver = 1 if row.player == "near" else 0
        reaction = match.players_at(row.t)[receiver].reaction_time
        before = np.flatnonzero(match.t <= row.t)[-1]
        state = match.player_state[before, receiver]
        if state[3] != 0.0 or state[4] != 0.0:
            continue  # still recovering from its own shot: nothing to compare with
        window = np.flatnonzero((match.t > row.t) & (match.t < row.t + reaction))
        np.testing.assert_array_equal(
            match.player_state[window, receiver], np.broadcast_to(state, (window.size, 5))
        )
        later = np.flatnonzero((match.t > row.t) & (match.t < row.t + reaction + 0.5))
        moved += bool(np.any(match.player_state[later, receiver, 3] != 0.0))
        still_cases += 1
    assert still_cases >= 3 and moved >= 1


def test_players_roll_back_to_position_between_points(match):
    for row in match.points.itertuples():
        frame = int(math.ceil(row.t_start * FPS))
        server = 0 if row.server == "near" else 1
        for slot in (0, 1):
            x, y, _, v, w = match.player_state[frame, slot]
            assert abs(y) > HALF_LENGTH and v == 0.0 and w == 0.0
        # The server stands near the centre mark, the receiver out towards its box.
        assert abs(match.player_state[frame, server, 0]) < 2.0


def test_score_follows_tennis_rules(match):
    points = match.points
    assert len(points) >= 3
    score = TennisScore(first_server=int(points["server_player"].iloc[0]))
    for row in points.itertuples():
        assert row.server_player == score.server
        assert row.reason in REASONS
        assert (row.winner == row.server) == (row.winner_player == row.server_player)
        before = score
        score = score.point_won_by(int(row.winner_player))
        assert row.score == score.text()
        frame = min(int(math.floor(row.t_end * FPS)) + 1, len(match.t) - 1)
        if row.complete:
            assert match.score_text[frame] == score.text()
        starts = [c for c in match.changeovers if abs(c[0] - row.t_end) < 1e-9]
        if row.complete and row.Index < len(points) - 1:
            assert bool(starts) == changes_ends(before, score)
    assert match.score_text[0] == "0-0 0-0"


def test_three_minute_match_has_a_double_bounce(match):
    assert (match.points["reason"] == "double_bounce").any()


def test_swing_peaks_at_contact(match):
    assert match.swing.min() >= 0.0 and match.swing.max() <= 1.0
    hits = match.events[match.events["kind"] == "hit"]
    for row in hits.itertuples():
        slot = 0 if row.player == "near" else 1
        phase = np.interp(row.t, match.t, match.swing[:, slot])
        assert phase == pytest.approx(0.5, abs=0.06)


def test_changeover_swaps_players():
    script = generate_match(300.0, FPS, 3)
    assert script.changeovers, "a 5-minute match plays past the first game"
    t0, t1 = script.changeovers[0]
    assert 85.0 <= t1 - t0 <= 100.0
    near_before, far_before = script.players_at(t1 - 1.0)
    near_after, far_after = script.players_at(t1 + 1.0)
    assert (near_after, far_after) == (far_before, near_before)
    # The chairs stand still at the bench while the people swap: nothing jumps.
    k = int(round(t1 * FPS))
    assert np.all(script.player_state[k - 2 : k + 2, :, 3:] == 0.0)


def test_generate_match_checks_arguments():
    with pytest.raises(ValueError, match="duration_s"):
        generate_match(0.0, FPS, 0)
    with pytest.raises(ValueError, match="fps"):
        generate_match(10.0, float("nan"), 0)
    with pytest.raises(ValueError, match="seed"):
        generate_match(10.0, FPS, "zero")
