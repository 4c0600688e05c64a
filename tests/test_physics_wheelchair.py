"""Wheelchair dynamics: limits, motor lag, integration, batching, wheel conversion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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

LIMITS = WheelchairLimits()
TAU = LIMITS.motor_time_constant


def _hold(state, command, seconds, dt, limits=LIMITS):
    steps = round(seconds / dt)
    commands = np.broadcast_to(np.asarray(command, dtype=float), (steps, 2))
    return wheelchair_rollout(np.asarray(state, dtype=float), commands, dt, limits)


def test_defaults_are_esther():
    assert (LIMITS.max_speed, LIMITS.max_yaw_rate) == (4.34, 5.8)
    assert (LIMITS.max_accel, LIMITS.max_decel) == (1.42, 1.60)
    assert LIMITS.max_wheel_speed == pytest.approx(4.34 / 0.30)


@pytest.mark.parametrize(
    "field, value",
    [
        ("max_speed", 0.0),
        ("max_accel", -1.0),
        ("max_decel", math.nan),
        ("track_width", math.inf),
        ("motor_time_constant", -0.1),
        ("wheel_radius", "0.3"),
    ],
)
def test_limits_reject_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        WheelchairLimits(**{field: value})


def test_zero_motor_lag_is_allowed():
    limits = WheelchairLimits(motor_time_constant=0.0)
    state = wheelchair_step(np.zeros(5), [0.01, 0.0], 0.1, limits)
    assert state[3] == pytest.approx(0.01)


@pytest.mark.parametrize("dt", [0.005, 0.01, 0.04])
def test_full_speed_from_rest_respects_acceleration(dt):
    states = _hold(np.zeros(5), [10.0, 0.0], 5.0, dt)
    v = states[:, 3]
    t = np.arange(len(v)) * dt
    assert v.max() <= LIMITS.max_speed + 1e-12
    assert np.diff(v).max() <= LIMITS.max_accel * dt + 1e-12
    near_top = 0.999 * LIMITS.max_speed
    first = t[np.argmax(v >= near_top)]
    assert v[-1] == pytest.approx(LIMITS.max_speed, abs=1e-4)
    # No sooner than the acceleration limit allows; the motor lag adds a short tail.
    assert first >= near_top / LIMITS.max_accel - 1e-9
    assert first <= LIMITS.max_speed / LIMITS.max_accel + 5 * TAU
    assert np.all(states[:, 1] == 0.0) and np.all(states[:, 2] == 0.0)


@pytest.mark.parametrize("dt", [0.005, 0.02])
def test_braking_from_top_speed(dt):
    start = [0.0, 0.0, 0.0, LIMITS.max_speed, 0.0]
    states = _hold(start, [0.0, 0.0], 4.0, dt)
    v = states[:, 3]
    t = np.arange(len(v)) * dt
    assert np.all(np.diff(v) <= 0.0)
    assert -np.diff(v).min() <= LIMITS.max_decel * dt + 1e-12
    stopped = t[np.argmax(v < 0.05)]
    nominal = LIMITS.max_speed / LIMITS.max_decel
    assert nominal - 0.05 / LIMITS.max_decel - 1e-9 <= stopped <= nominal + 3 * TAU
    assert v[-1] == pytest.approx(0.0, abs=1e-3) and v.min() >= 0.0
    distance = states[-1, 0]
    ideal = LIMITS.max_speed**2 / (2 * LIMITS.max_decel)
    assert ideal <= distance <= ideal + LIMITS.max_speed * TAU


def test_turning_in_place_respects_yaw_limits():
    dt = 0.01
    states = _hold(np.zeros(5), [0.0, 20.0], 2.0, dt)
    omega = states[:, 4]
    assert omega.max() <= LIMITS.max_yaw_rate + 1e-12
    assert omega[-1] == pytest.approx(LIMITS.max_yaw_rate, abs=1e-3)
    assert np.abs(np.diff(omega)).max() <= LIMITS.max_yaw_accel * dt + 1e-12
    np.testing.assert_allclose(states[:, :2], 0.0, atol=1e-12)
    turned = np.unwrap(states[:, 2])
    assert turned[-1] == pytest.approx(np.sum(0.5 * (omega[1:] + omega[:-1])) * dt)


@pytest.mark.parametrize("dt", [0.002, 0.01, 0.05])
def test_motor_lag_is_first_order_when_limits_do_not_bind(dt):
    command = np.array([0.1, 0.3])  # needs at most 1 m/s^2 and 3 rad/s^2: under the limits
    states = _hold(np.zeros(5), command, 1.0, dt)
    t = np.arange(len(states)) * dt
    expected = command * -np.expm1(-t / TAU)[:, None]
    np.testing.assert_allclose(states[:, 3:5], expected, atol=1e-12)


def test_reversal_brakes_through_zero_then_accelerates():
    limits = WheelchairLimits(motor_time_constant=0.0)
    dt = 0.01
    # Braking from 0.01 m/s takes 6.25 ms; the rest of the step speeds up backwards.
    out = limit_acceleration([0.01, 0.0], [-1.0, 0.0], dt, limits)
    expected = -limits.max_accel * (dt - 0.01 / limits.max_decel)
    assert out[0] == pytest.approx(expected)
    states = _hold([0, 0, 0, 2.0, 0], [-2.0, 0.0], 4.0, dt, limits)
    v = states[:, 3]
    dv = np.diff(v)
    assert np.all(dv <= 0.0)
    forward, backward = v[1:] > 0.0, v[:-1] < 0.0
    np.testing.assert_allclose(dv[forward], -limits.max_decel * dt)
    np.testing.assert_allclose(dv[backward & (v[1:] > -2.0)], -limits.max_accel * dt)
    assert v[-1] == pytest.approx(-2.0)


def test_limit_twist_keeps_wheels_and_curvature():
    v, omega = limit_twist(4.0, 4.0)
    left, right = twist_to_wheels(v, omega)
    assert max(abs(left), abs(right)) == pytest.approx(LIMITS.max_wheel_speed)
    assert omega / v == pytest.approx(1.0)
    v, omega = limit_twist(-9.0, 0.0)
    assert (v, omega) == (-LIMITS.max_speed, 0.0)
    v, omega = limit_twist(0.0, -9.0)
    assert (v, omega) == (0.0, -LIMITS.max_yaw_rate)


def test_random_commands_never_break_limits():
    rng = np.random.default_rng(3)
    dt = 0.02
    commands = rng.uniform([-6.0, -8.0], [6.0, 8.0], size=(400, 16, 2))
    commands = np.repeat(commands, 10, axis=0)[:400]  # held for 0.2 s at a time
    states = wheelchair_rollout(np.zeros((16, 5)), commands, dt)
    v, omega = states[..., 3], states[..., 4]
    left, right = twist_to_wheels(v, omega)
    assert np.abs(v).max() <= LIMITS.max_speed + 1e-9
    assert np.abs(omega).max() <= LIMITS.max_yaw_rate + 1e-9
    assert max(np.abs(left).max(), np.abs(right).max()) <= LIMITS.max_wheel_speed + 1e-9
    speed = np.abs(v)
    assert np.diff(speed, axis=0).max() <= LIMITS.max_accel * dt + 1e-9
    assert -np.diff(speed, axis=0).min() <= LIMITS.max_decel * dt + 1e-9
    assert np.abs(states[..., 2]).max() <= np.pi


@pytest.mark.parametrize("v, omega", [(1.5, 0.0), (2.0, 1.0), (-1.0, -2.5), (0.5, 5.0)])
@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_constant_twist_follows_exact_arc(v, omega, dt):
    seconds = 2.0
    states = _hold([1.0, -2.0, 0.3, v, omega], [v, omega], seconds, dt)
    heading = 0.3 + omega * seconds
    if omega == 0.0:
        expected = [1.0 + v * seconds * math.cos(0.3), -2.0 + v * seconds * math.sin(0.3)]
    else:
        r = v / omega
        expected = [
            1.0 + r * (math.sin(heading) - math.sin(0.3)),
            -2.0 - r * (math.cos(heading) - math.cos(0.3)),
        ]
    np.testing.assert_allclose(states[-1, :2], expected, atol=1e-9)
    assert states[-1, 2] == pytest.approx(float(wrap_angle(heading)))


def test_batched_equals_looped():
    rng = np.random.default_rng(0)
    states = np.column_stack(
        [
            rng.uniform(-5, 5, (2, 3, 2)).reshape(6, 2),
            rng.uniform(-np.pi, np.pi, 6),
            rng.uniform(-4, 4, 6),
            rng.uniform(-1, 1, 6),
        ]
    ).reshape(2, 3, 5)
    commands = rng.uniform(-6, 6, (2, 3, 2))
    batched = wheelchair_step(states, commands, 0.05)
    assert batched.shape == (2, 3, 5)
    for i in range(2):
        for j in range(3):
            np.testing.assert_array_equal(
                batched[i, j], wheelchair_step(states[i, j], commands[i, j], 0.05)
            )
    one_command = wheelchair_step(states, commands[0, 0], 0.05)
    np.testing.assert_array_equal(
        one_command[1, 2], wheelchair_step(states[1, 2], commands[0, 0], 0.05)
    )


def test_rollout_equals_repeated_steps():
    rng = np.random.default_rng(1)
    commands = rng.uniform(-3, 3, (25, 4, 2))
    rolled = wheelchair_rollout(np.zeros((4, 5)), commands, 0.04)
    state = np.zeros((4, 5))
    for k, command in enumerate(commands):
        state = wheelchair_step(state, command, 0.04)
        np.testing.assert_array_equal(rolled[k + 1], state)
    assert rolled.shape == (26, 4, 5)


finite = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(v=finite, omega=finite)
def test_twist_wheels_round_trip(v, omega):
    left, right = twist_to_wheels(v, omega)
    v2, omega2 = wheels_to_twist(left, right)
    assert v2 == pytest.approx(v, abs=1e-9)
    assert omega2 == pytest.approx(omega, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(left=finite, right=finite)
def test_wheels_twist_round_trip(left, right):
    l2, r2 = twist_to_wheels(*wheels_to_twist(left, right))
    assert l2 == pytest.approx(left, abs=1e-9)
    assert r2 == pytest.approx(right, abs=1e-9)


def test_wheel_speeds_known_values():
    left, right = twist_to_wheels(0.0, 2.0)
    assert right == pytest.approx(2.0 * 0.35 / 0.30) and left == pytest.approx(-right)
    left, right = twist_to_wheels(np.array([3.0, 0.0]), np.array([0.0, 0.0]))
    np.testing.assert_allclose(left, [10.0, 0.0])
    np.testing.assert_allclose(right, [10.0, 0.0])


@pytest.mark.parametrize(
    "angle, expected",
    [(0.0, 0.0), (np.pi, np.pi), (-np.pi, np.pi), (3 * np.pi, np.pi), (1.5 * np.pi, -0.5 * np.pi)],
)
def test_wrap_angle_half_open(angle, expected):
    assert float(wrap_angle(angle)) == pytest.approx(expected)


def test_wrap_angle_range():
    a = np.linspace(-40.0, 40.0, 100001)
    w = wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-9)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-9)


@pytest.mark.parametrize(
    "state, command, dt, match",
    [
        (np.zeros(4), [0.0, 0.0], 0.01, "state"),
        ([0, 0, np.nan, 0, 0], [0.0, 0.0], 0.01, "state"),
        (np.zeros(5), [1.0], 0.01, "command"),
        (np.zeros(5), [np.inf, 0.0], 0.01, "command"),
        (np.zeros(5), [0.0, 0.0], 0.0, "dt"),
        (np.zeros(5), [0.0, 0.0], -0.1, "dt"),
        (np.zeros(5), [0.0, 0.0], math.nan, "dt"),
        (np.zeros((3, 5)), np.zeros((2, 2)), 0.01, "broadcast"),
    ],
)
def test_step_rejects_bad_input(state, command, dt, match):
    with pytest.raises(ValueError, match=match):
        wheelchair_step(state, command, dt)


def test_conversions_reject_nan():
    with pytest.raises(ValueError, match="omega"):
        twist_to_wheels(1.0, math.nan)
    with pytest.raises(ValueError, match="left"):
        wheels_to_twist(math.nan, 0.0)
    with pytest.raises(ValueError, match="commands"):
        wheelchair_rollout(np.zeros(5), np.zeros(2), 0.01)
