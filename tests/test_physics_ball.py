"""Ball flight: anchored to the ITF drop test, closed forms and scipy's solve_ivp."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from courtnav.geometry.court import HALF_LENGTH, NET_POST_X, net_top_z
from courtnav.physics.ball import (
    BallParams,
    bounce,
    flight_derivative,
    simulate_ball,
    simulate_balls,
)

P = BallParams()
R = P.radius


def rebound_peak(traj, after: float) -> float:
    """Highest centre height after time `after`."""
    return float(traj.position[traj.t > after, 2].max())


def groundstroke(spin_x: float):
    """30 m/s, 7 degrees up, from the far baseline 1 m high towards the near court."""
    angle = math.radians(7.0)
    velocity = (0.0, -30.0 * math.cos(angle), 30.0 * math.sin(angle))
    return simulate_ball((0.0, HALF_LENGTH, 1.0), velocity, (spin_x, 0.0, 0.0), duration=1.5)


def test_itf_drop_test_rebounds_between_135_and_147_cm() -> None:
    # ITF: bottom of the ball dropped from 254 cm onto concrete, rebound measured to its bottom.
    traj = simulate_ball((0.0, -5.0, 2.54 + R), (0.0, 0.0, 0.0), duration=2.0, dt=0.0005)
    first_bounce = traj.bounces[0][0]
    assert 1.35 <= rebound_peak(traj, first_bounce) - R <= 1.47
    # Free fall from 2.54 m takes 0.72 s; drag makes it a little longer.
    assert 0.72 < first_bounce < 0.74


def test_drag_alone_slows_a_30_ms_ball_as_the_closed_form() -> None:
    # Without gravity or spin, dv/dt = -k v^2 gives v(t) = v0 / (1 + k v0 t).
    params = replace(P, gravity=0.0)
    traj = simulate_ball((0, -10, 1), (0, 30, 0), duration=1.0, params=params)
    speed = np.linalg.norm(traj.velocity, axis=1)
    expected = 30.0 / (1.0 + P.drag_factor * 30.0 * traj.t)
    np.testing.assert_allclose(speed, expected, rtol=1e-9)
    assert np.all(np.diff(speed) < 0)
    # About 18 m/s^2 of deceleration at 30 m/s: a third of the speed is gone within 1 s.
    assert 17.0 < P.drag_factor * 30.0**2 < 19.5
    assert speed[-1] < 20.0


@pytest.mark.parametrize(
    ("velocity", "spin", "lift_sign"),
    [
        ((0, 20, 0), (-300, 0, 0), -1),  # +y with topspin: w along -x, pushed down
        ((0, -20, 0), (300, 0, 0), -1),  # -y with topspin: w along +x, pushed down
        ((0, 20, 0), (300, 0, 0), +1),  # +y with backspin floats
        ((0, -20, 0), (-300, 0, 0), +1),  # -y with backspin floats
    ],
)
def test_spin_convention_topspin_pushes_down(velocity, spin, lift_sign) -> None:
    params = replace(P, gravity=0.0, drag_coefficient=0.0)
    state = np.concatenate([[0, 0, 1], velocity, spin]).astype(float)
    accel = flight_derivative(state, params)[3:6]
    assert np.sign(accel[2]) == lift_sign
    assert accel[0] == pytest.approx(0.0) and accel[1] == pytest.approx(0.0)
    # Magnitude: 0.5 rho A C_L(S) v^2 / m with S = r w / v.
    s = R * 300 / 20
    lift = 0.5 * P.air_density * P.area * P.lift_coefficient(s) * 20**2 / P.mass
    assert abs(accel[2]) == pytest.approx(lift, rel=1e-12)


def test_sidespin_about_plus_z_curves_a_plus_y_ball_towards_minus_x() -> None:
    params = replace(P, gravity=0.0, drag_coefficient=0.0)
    accel = flight_derivative(np.array([0, 0, 1, 0, 20, 0, 0, 0, 200.0]), params)
    assert accel[3] < 0 and accel[5] == pytest.approx(0.0)


def test_topspin_lands_sooner_and_backspin_later_than_no_spin() -> None:
    launch = np.tile([[0.0, -11.0, 1.0]], (3, 1))
    velocity = np.tile([[0.0, 25.0, 4.0]], (3, 1))
    spins = np.array([[-250.0, 0, 0], [0, 0, 0], [250.0, 0, 0]])  # top, none, back (for +y)
    batch = simulate_balls(launch, velocity, spins, duration=2.0)
    first = [times[0] for times in batch.bounce_times]
    assert first[0] < first[1] - 0.05
    assert first[2] > first[1] + 0.05


def test_lift_coefficient_is_stepaneks_fit_and_grows_with_spin_parameter() -> None:
    s = np.linspace(0.0, 2.0, 201)
    cl = P.lift_coefficient(s)
    assert cl[0] == 0.0
    np.testing.assert_allclose(cl[1:], 1.0 / (2.022 + 0.981 / s[1:]), rtol=1e-12)
    assert np.all(np.diff(cl) > 0)
    assert P.lift_coefficient(1e6) == pytest.approx(1 / 2.022, rel=1e-5)
    with pytest.raises(ValueError, match="spin_parameter"):
        P.lift_coefficient(-0.1)


def test_spin_decays_exponentially_in_flight() -> None:
    traj = simulate_ball((0, -5, 1), (0, 10, 8), (-200, 0, 50), duration=1.0)
    assert traj.bounces == []
    np.testing.assert_allclose(
        traj.spin, np.array([-200, 0, 50]) * np.exp(-P.spin_decay * traj.t)[:, None], rtol=1e-10
    )
    assert 0.85 < traj.spin[-1, 0] / -200 < 0.95  # slow: about 10 % a second


def test_matches_solve_ivp_before_and_after_a_bounce() -> None:
    """Fixed-step RK4 with located events against DOP853 at rtol 1e-10 with a ground event."""
    state0 = np.array([0.0, -11.5, 1.0, 0.5, 12.0, 9.0, -150.0, 0.0, 30.0])
    params = P

    def fun(_t, y):
        return flight_derivative(y, params)

    def ground(_t, y):
        return y[2] - params.radius

    ground.terminal = True
    ground.direction = -1
    first = solve_ivp(fun, (0, 5), state0, "DOP853", rtol=1e-10, atol=1e-12, events=ground)
    t_bounce = first.t_events[0][0]
    assert t_bounce > 1.5  # a long flight
    at = first.y_events[0][0]
    v_out, w_out = bounce(at[None, 3:6], at[None, 6:9], params)
    restart = np.concatenate([at[:3], v_out[0], w_out[0]])
    restart[2] = params.radius
    second = solve_ivp(
        fun, (t_bounce, 5), restart, "DOP853", rtol=1e-10, atol=1e-12, events=ground,
        dense_output=True,
    )  # fmt: skip

    traj = simulate_ball(state0[:3], state0[3:6], state0[6:9], duration=t_bounce + 0.5)
    before = traj.t < t_bounce
    reference = solve_ivp(
        fun, (0, t_bounce), state0, "DOP853", rtol=1e-10, atol=1e-12, t_eval=traj.t[before]
    )
    error_before = np.abs(traj.position[before] - reference.y[:3].T).max()
    error_after = np.abs(traj.position[~before] - second.sol(traj.t[~before])[:3].T).max()
    assert error_before < 1e-3 and error_after < 1e-3
    assert abs(traj.bounces[0][0] - t_bounce) < 1e-3
    np.testing.assert_allclose(traj.bounces[0][1][:2], at[:2], atol=1e-3)
    # What the integrator really achieves, far inside the requirement.
    assert error_before < 1e-6 and abs(traj.bounces[0][0] - t_bounce) < 1e-9


launch_states = st.tuples(
    st.floats(-6, 6),
    st.floats(-12, 12),
    st.floats(R, 3.0),
    st.floats(-10, 10),
    st.floats(-35, 35),
    st.floats(-15, 15),
    st.floats(-500, 500),
    st.floats(-500, 500),
    st.floats(-500, 500),
)


@settings(max_examples=20, deadline=None)
@given(st.lists(launch_states, min_size=1, max_size=8))
def test_total_energy_never_rises_along_a_rollout(states) -> None:
    """Drag and spin decay dissipate, lift does no work, bounces and the net only take."""
    s = np.array(states)
    batch = simulate_balls(s[:, :3], s[:, 3:6], s[:, 6:9], duration=1.5, dt=0.01)
    energy = P.energy(batch.position, batch.velocity, batch.spin)  # (B, N)
    assert np.all(np.diff(energy, axis=1) <= 1e-9)
    for b, times in enumerate(batch.bounce_times):
        for t in times:
            i = np.searchsorted(batch.t, t)
            if 0 < i < batch.t.size:
                assert energy[b, i] <= energy[b, i - 1] + 1e-9


@settings(max_examples=200, deadline=None)
@given(
    st.tuples(st.floats(-40, 40), st.floats(-40, 40), st.floats(-30, 0)),
    st.tuples(st.floats(-800, 800), st.floats(-800, 800), st.floats(-800, 800)),
    st.floats(0.0, 1.5),
)
def test_a_bounce_never_adds_energy(velocity, spin, friction) -> None:
    params = replace(P, friction=friction)
    v_in, w_in = np.array([velocity]), np.array([spin])
    v_out, w_out = bounce(v_in, w_in, params)
    zeros = np.zeros((1, 3))
    before = params.energy(zeros, v_in, w_in)
    after = params.energy(zeros, v_out, w_out)
    assert after[0] <= before[0] * (1 + 1e-12) + 1e-12
    assert v_out[0, 2] == pytest.approx(-params.restitution * velocity[2])
    assert w_out[0, 2] == spin[2]


def contact_slip(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    return np.array([v[0] - R * w[1], v[1] + R * w[0]])


def test_gripping_bounce_leaves_rolling_and_keeps_angular_momentum_about_contact() -> None:
    v_in, w_in = np.array([1.0, 8.0, -6.0]), np.array([-100.0, 20.0, 5.0])  # topspin, +y
    v_out, w_out = bounce(v_in[None], w_in[None])
    v_out, w_out = v_out[0], w_out[0]
    np.testing.assert_allclose(contact_slip(v_out, w_out), 0.0, atol=1e-12)

    def about_contact(v, w):
        # L = I w + m (r z) x v; its horizontal part is what the friction impulse cannot change.
        return (P.inertia * w + P.mass * np.cross([0, 0, R], v))[:2]

    np.testing.assert_allclose(about_contact(v_out, w_out), about_contact(v_in, w_in), rtol=1e-12)
    # Topspin kicks: the ball leaves faster along the court than a spinless one would.
    spinless, _ = bounce(v_in[None], np.zeros((1, 3)))
    assert v_out[1] > spinless[0, 1]


def test_sliding_bounce_loses_mu_times_the_normal_impulse_and_gains_topspin() -> None:
    params = replace(P, friction=0.1)
    v_out, w_out = bounce(np.array([[0.0, 25.0, -5.0]]), np.zeros((1, 3)), params)
    dv = params.friction * (1 + params.restitution) * 5.0
    np.testing.assert_allclose(v_out[0], [0.0, 25.0 - dv, params.restitution * 5.0])
    assert w_out[0, 0] < 0  # friction at the bottom spins a +y ball forward (topspin)
    assert contact_slip(v_out[0], w_out[0])[1] > 0  # still sliding: never gripped


def test_groundstroke_clears_the_net_and_lands_deep() -> None:
    traj = groundstroke(spin_x=150.0)  # ~1400 rpm topspin for a ball travelling -y
    assert traj.net_hit_t is None
    at_net = np.argmin(np.abs(traj.position[:, 1]))
    x, _, z = traj.position[at_net]
    assert z - R > net_top_z(x)
    t_first, where = traj.bounces[0]
    assert -HALF_LENGTH < where[1] < -5.0
    assert t_first < 1.2
    assert where[2] == pytest.approx(R)
    # Same stroke with no spin flies further (topspin dips it in).
    assert groundstroke(spin_x=0.0).bounces[0][1][1] < where[1]


def test_a_ball_fired_into_the_net_drops_on_its_own_side() -> None:
    traj = simulate_ball((1.0, 6.0, 0.6), (0.0, -20.0, 0.0), (50.0, 0.0, 0.0), duration=4.0)
    assert traj.net_hit_t is not None
    assert 0.3 < traj.net_hit_t < 0.4  # 6 m at a little under 20 m/s
    assert np.all(traj.position[:, 1] > 0)
    after = traj.t > traj.net_hit_t
    np.testing.assert_allclose(traj.position[after, :2], [[1.0, R]] * after.sum(), atol=1e-12)
    np.testing.assert_allclose(traj.velocity[after, :2], 0.0)
    assert all(t > traj.net_hit_t and p[1] == pytest.approx(R) for t, p in traj.bounces)
    assert traj.position[-1, 2] == pytest.approx(R)  # bounced to rest at the foot of the net


def test_a_rising_ball_does_not_climb_the_net() -> None:
    # Still rising at some 2.5 m/s when it meets the net 0.7 m up (free, 0.3 m higher).
    traj = simulate_ball((0.0, 3.0, 0.2), (0.0, -20.0, 4.0), (0.0, 0.0, 0.0), duration=3.0)
    assert traj.velocity[np.searchsorted(traj.t, traj.net_hit_t) - 1, 2] > 2.0
    assert traj.net_hit_t is not None
    hit = np.searchsorted(traj.t, traj.net_hit_t)
    z_hit = traj.position[hit, 2]
    assert 0.3 < z_hit < net_top_z(0.0)
    assert traj.position[hit:, 2].max() <= z_hit + 0.02
    assert traj.position[-1, 2] == pytest.approx(R)


@pytest.mark.parametrize("x", [NET_POST_X + 0.3, -(NET_POST_X + 0.3)])
def test_a_low_ball_outside_the_posts_passes(x) -> None:
    traj = simulate_ball((x, 6.0, 0.6), (0.0, -20.0, 0.0), duration=0.6)
    assert traj.net_hit_t is None
    assert traj.position[-1, 1] < 0


def test_a_ball_clearing_the_tape_is_not_caught() -> None:
    traj = simulate_ball((0.0, 3.0, 1.2), (0.0, -25.0, 0.0), duration=0.4)
    assert traj.net_hit_t is None and traj.position[-1, 1] < 0


def test_bouncing_ends_with_the_ball_rolling_on_the_court() -> None:
    traj = simulate_ball((0.0, -11.0, 1.0), (0.0, 1.0, 0.0), (-30.0, 0, 0), duration=6.0)
    times = [t for t, _ in traj.bounces]
    assert 5 < len(times) < 40 and np.all(np.diff(times) > 0)
    rolling = traj.t > times[-1]
    np.testing.assert_allclose(traj.position[rolling, 2], R)
    np.testing.assert_allclose(traj.velocity[rolling, 2], 0.0)
    assert np.all(np.diff(traj.position[rolling, 1]) > 0)  # still rolling forward
    assert traj.net_hit_t is None


def test_a_ball_rolling_into_the_net_stops_there() -> None:
    traj = simulate_ball((2.0, -1.0, R), (0.0, 3.0, 0.0), (-3.0 / R, 0, 0), duration=1.0)
    # Set down on the court, it settles at once (one contact at t = 0) and rolls.
    assert len(traj.bounces) == 1 and traj.bounces[0][0] == 0.0
    assert traj.net_hit_t == pytest.approx(1.0 / 3.0, abs=0.01)  # drag barely slows it
    np.testing.assert_allclose(traj.position[-1], [2.0, -R, R])


def test_batched_results_equal_per_ball_results() -> None:
    rng = np.random.default_rng(7)
    n = 6
    positions = np.column_stack(
        [rng.uniform(-4, 4, n), rng.uniform(-11, 11, n), rng.uniform(0.3, 2, n)]
    )
    velocities = np.column_stack(
        [rng.uniform(-5, 5, n), rng.uniform(-30, 30, n), rng.uniform(-3, 8, n)]
    )
    spins = rng.uniform(-300, 300, (n, 3))
    batch = simulate_balls(positions, velocities, spins, duration=2.0, dt=0.004)
    assert batch.position.shape == (n, batch.t.size, 3)
    for b in range(n):
        one = simulate_ball(positions[b], velocities[b], spins[b], duration=2.0, dt=0.004)
        np.testing.assert_allclose(batch.position[b], one.position, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.velocity[b], one.velocity, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.spin[b], one.spin, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.bounce_times[b], [t for t, _ in one.bounces], atol=1e-12)
        assert (one.net_hit_t is None) == np.isnan(batch.net_hit_t[b])
        for (_, expected), got in zip(one.bounces, batch.bounce_positions[b], strict=True):
            np.testing.assert_allclose(got, expected, atol=1e-12)


def test_samples_on_the_dt_grid_and_steps_below_it_agree() -> None:
    coarse = simulate_ball((0, -11, 1), (0, 20, 5), (-200, 0, 0), duration=1.0, dt=0.003)
    assert coarse.t.size == 334 and coarse.t[0] == 0.0 and coarse.t[-1] <= 1.0
    np.testing.assert_allclose(np.diff(coarse.t), 0.003)
    fine = simulate_ball(
        (0, -11, 1), (0, 20, 5), (-200, 0, 0), duration=1.0, dt=0.003, max_step=0.0005
    )
    np.testing.assert_allclose(coarse.position, fine.position, atol=1e-8)
    default = simulate_ball((0, -11, 1), (0, 20, 5), duration=1.0)
    np.testing.assert_allclose(np.diff(default.t), 0.002)


def test_flight_derivative_batched_and_single() -> None:
    rng = np.random.default_rng(3)
    states = rng.normal(size=(5, 9)) * 10
    out = flight_derivative(states)
    assert out.shape == (5, 9)
    np.testing.assert_allclose(out[:, :3], states[:, 3:6])
    np.testing.assert_allclose(flight_derivative(states[2]), out[2])
    still = flight_derivative(np.zeros(9))
    np.testing.assert_allclose(still, [0, 0, 0, 0, 0, -P.gravity, 0, 0, 0])


GOOD = {"positions": np.array([[0.0, -10.0, 1.0]]), "velocities": np.array([[0, 20.0, 3]])}


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"positions": np.array([[np.nan, 0.0, 1.0]])}, "positions"),
        ({"positions": np.array([0.0, 0.0, 1.0])}, "positions"),
        ({"positions": np.zeros((0, 3))}, "positions"),
        ({"velocities": np.array([[0, np.inf, 0]])}, "velocities"),
        ({"velocities": np.zeros((2, 3))}, "velocities"),
        ({"spins": np.zeros((1, 2))}, "spins"),
        ({"spins": np.array([[np.nan, 0, 0]])}, "spins"),
        ({"duration": 0.0}, "duration"),
        ({"duration": -1.0}, "duration"),
        ({"duration": float("nan")}, "duration"),
        ({"dt": 0.0}, "dt"),
        ({"dt": 5.0}, "dt"),
        ({"max_step": -0.001}, "max_step"),
        ({"positions": np.array([[0.0, 0.0, 0.01]])}, "positions"),
        ({"params": "hard court"}, "params"),
    ],
)
def test_simulate_balls_rejects_bad_input(change, match) -> None:
    kwargs = {**GOOD, "spins": None, "duration": 1.0, **change}
    with pytest.raises(ValueError, match=match):
        simulate_balls(**kwargs)


def test_simulate_ball_and_flight_derivative_reject_bad_input() -> None:
    with pytest.raises(ValueError, match="position"):
        simulate_ball((0, 1), (0, 1, 0))
    with pytest.raises(ValueError, match="spin"):
        simulate_ball((0, 0, 1), (0, 1, 0), (0, 0))
    with pytest.raises(ValueError, match="state"):
        flight_derivative(np.zeros((4, 8)))
    with pytest.raises(ValueError, match="state"):
        flight_derivative(np.full(9, np.nan))
    with pytest.raises(ValueError, match="vz"):
        bounce(np.array([[0, 1, 2.0]]), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="shape"):
        bounce(np.zeros((1, 3)), np.zeros((2, 3)))


@pytest.mark.parametrize(
    "change",
    [
        {"mass": 0.0},
        {"radius": -0.03},
        {"restitution": 1.2},
        {"friction": -0.1},
        {"drag_coefficient": float("nan")},
        {"spin_decay": -1.0},
        {"inertia_factor": 1.5},
        {"settle_speed": 0.0},
        {"lift_b": 0.0},
    ],
)
def test_ball_params_validate(change) -> None:
    name = next(iter(change))
    with pytest.raises(ValueError, match=name):
        BallParams(**change)


@pytest.mark.slow
def test_256_balls_for_2_s_take_well_under_a_second() -> None:
    rng = np.random.default_rng(0)
    n = 256
    positions = np.column_stack(
        [rng.uniform(-4, 4, n), np.full(n, HALF_LENGTH), rng.uniform(0.5, 1.5, n)]
    )
    speed, angle = rng.uniform(20, 35, n), np.radians(rng.uniform(3, 12, n))
    velocities = np.column_stack(
        [rng.uniform(-3, 3, n), -speed * np.cos(angle), speed * np.sin(angle)]
    )
    spins = np.column_stack([rng.uniform(-100, 400, n), np.zeros(n), rng.uniform(-50, 50, n)])
    simulate_balls(positions, velocities, spins, duration=0.1)
    start = time.perf_counter()
    simulate_balls(positions, velocities, spins, duration=2.0)
    assert time.perf_counter() - start < 1.0
