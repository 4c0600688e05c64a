"""PD controller, differential drive re-exports, safety layer, and the closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from courtnav.control import (
    DEFAULT_GEOFENCE,
    PDController,
    PDGains,
    SafetyLayer,
    limit_twist,
    to_robot_frame,
    twist_to_wheels,
    wheels_to_twist,
)
from courtnav.geometry import RUNOFF
from courtnav.physics.wheelchair import WheelchairLimits, wheelchair_step

LIMITS = WheelchairLimits()
DT = 0.02  # 50 Hz control


def _drive(start, target, seconds, safety=None, gains=None, last_target_t=math.inf):
    """PD -> safety -> dynamics at 50 Hz. Targets stop arriving after ``last_target_t``.
    Returns times [T], states [T, 5] (state before each tick) and safe commands [T, 2]."""
    controller = PDController(gains, LIMITS)
    safety = safety or SafetyLayer(LIMITS)
    state = np.array([*start, 0.0, 0.0], dtype=float)
    target = np.asarray(target, dtype=float)
    times, states, commands = [], [], []
    for k in range(round(seconds / DT)):
        t = k * DT
        target_t = min(t, last_target_t)
        command = controller.command(to_robot_frame(target, state[:3]), DT)
        command = safety.filter(command, state, t, target_t)
        times.append(t)
        states.append(state)
        commands.append(command)
        state = wheelchair_step(state, command, DT, LIMITS)
    return np.array(times), np.array(states), np.array(commands)


# --- robot frame and PD law -------------------------------------------------------------


def test_to_robot_frame_known_points():
    pose = np.array([1.0, 2.0, np.pi / 2])  # facing +y
    np.testing.assert_allclose(to_robot_frame([1.0, 5.0], pose), [3.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(to_robot_frame([0.0, 2.0], pose), [0.0, 1.0], atol=1e-12)
    batch = to_robot_frame(np.array([[1.0, 5.0], [2.0, 2.0]]), pose)
    np.testing.assert_allclose(batch, [[3.0, 0.0], [0.0, -1.0]], atol=1e-12)


def test_to_robot_frame_rejects_bad_input():
    with pytest.raises(ValueError, match="pose"):
        to_robot_frame([0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="point_xy"):
        to_robot_frame([np.nan, 0.0], [0.0, 0.0, 0.0])


@pytest.mark.parametrize("field", ["k1p", "k1d", "k2p", "k2d", "turn_fade_radius"])
@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf])
def test_gains_validate(field, value):
    with pytest.raises(ValueError, match=field):
        PDGains(**{field: value})


def test_pd_first_call_is_proportional():
    gains = PDGains(k1p=0.5, k1d=3.0, k2p=1.5, k2d=3.0, turn_fade_radius=0.0)
    v, omega = PDController(gains).command([2.0, 1.0], DT)
    assert v == pytest.approx(0.5 * 2.0)
    assert omega == pytest.approx(1.5 * math.atan2(1.0, 2.0))


def test_pd_derivative_terms_damp_an_approach():
    gains = PDGains(k1p=1.0, k1d=0.5, k2p=2.0, k2d=0.2, turn_fade_radius=0.0)
    controller = PDController(gains)
    controller.command([3.0, 0.6], DT)
    # The target got closer and more centred: both rates are negative, both outputs drop.
    v, omega = controller.command([2.9, 0.5], DT)
    e0, e1 = math.atan2(0.6, 3.0), math.atan2(0.5, 2.9)
    assert v == pytest.approx(1.0 * 2.9 + 0.5 * (2.9 - 3.0) / DT)
    assert omega == pytest.approx(2.0 * e1 + 0.2 * (e1 - e0) / DT)
    assert v < 2.9 and omega < 2.0 * e1
    controller.reset()
    v, _ = controller.command([2.9, 0.5], DT)
    assert v == pytest.approx(2.9)


@pytest.mark.parametrize(
    "target, turn",
    [
        ([-3.0, 0.2], 1),  # just behind the left shoulder: turn left
        ([-3.0, -0.2], -1),  # just behind the right: turn right
        ([-3.0, 0.0], 1),  # dead behind: +pi, so always left
        ([-3.0, -0.0], 1),
        ([0.0, 2.0], 1),
        ([0.5, -2.0], -1),
    ],
)
def test_pd_turns_the_short_way(target, turn):
    _, omega = PDController().command(target, DT)
    assert np.sign(omega) == turn


def test_pd_heading_rate_survives_the_wrap():
    gains = PDGains(k1p=0.0, k1d=0.0, k2p=0.0, k2d=1.0, turn_fade_radius=0.0)
    controller = PDController(gains)
    controller.command([-3.0, 0.01], DT)  # e just under +pi
    _, omega = controller.command([-3.0, -0.01], DT)  # e just over -pi
    # The bearing swung ~0.0067 rad anticlockwise through pi, not 2 pi clockwise.
    assert omega == pytest.approx(2 * math.atan2(0.01, 3.0) / DT, rel=1e-6)


def test_pd_output_saturates_to_the_wheels():
    v, omega = PDController().command([40.0, 30.0], DT)
    left, right = twist_to_wheels(v, omega, LIMITS)
    assert max(abs(left), abs(right)) == pytest.approx(LIMITS.max_wheel_speed)
    assert abs(v) <= LIMITS.max_speed and abs(omega) <= LIMITS.max_yaw_rate


def test_pd_batched_targets_match_single():
    targets = np.array([[4.0, 1.0], [-2.0, 0.5], [0.1, -3.0]])
    v, omega = PDController().command(targets, DT)
    for i, target in enumerate(targets):
        vi, oi = PDController().command(target, DT)
        assert (v[i], omega[i]) == pytest.approx((vi, oi))


def test_pd_rejects_bad_input():
    controller = PDController()
    with pytest.raises(ValueError, match="target_robot"):
        controller.command([1.0, 2.0, 3.0], DT)
    with pytest.raises(ValueError, match="target_robot"):
        controller.command([np.nan, 0.0], DT)
    with pytest.raises(ValueError, match="dt"):
        controller.command([1.0, 0.0], 0.0)


def test_control_reexports_the_physics_conversion():
    left, right = twist_to_wheels(1.0, 0.5)
    assert wheels_to_twist(left, right) == pytest.approx((1.0, 0.5))
    assert limit_twist(10.0, 0.0) == pytest.approx((LIMITS.max_speed, 0.0))


# --- safety layer -----------------------------------------------------------------------


def test_safety_ramps_at_the_acceleration_limit():
    safety = SafetyLayer(LIMITS)
    outputs = np.array([safety.filter((9.0, 0.0), np.zeros(5), k * DT, k * DT) for k in range(200)])
    v = outputs[:, 0]
    assert v[0] == 0.0  # the first call starts from the chair's own twist
    ramp = np.diff(v)[: int(LIMITS.max_speed / (LIMITS.max_accel * DT))]
    np.testing.assert_allclose(ramp, LIMITS.max_accel * DT, rtol=1e-9)
    assert v[-1] == LIMITS.max_speed


def test_safety_keeps_both_wheels_in_limits():
    safety = SafetyLayer(LIMITS)
    outputs = np.array([safety.filter((9.0, 9.0), np.zeros(5), k * DT, k * DT) for k in range(200)])
    left, right = twist_to_wheels(outputs[:, 0], outputs[:, 1])
    assert max(np.abs(left).max(), np.abs(right).max()) <= LIMITS.max_wheel_speed + 1e-9
    assert max(np.abs(left[-1]), np.abs(right[-1])) == pytest.approx(LIMITS.max_wheel_speed)
    assert np.abs(outputs[:, 1]).max() <= LIMITS.max_yaw_rate


def test_watchdog_stops_on_stale_target():
    safety = SafetyLayer(LIMITS, watchdog_timeout=0.3)
    assert safety.filter((1.0, 0.5), np.zeros(5), 1.0, 0.5) == (0.0, 0.0)
    assert safety.watchdog_tripped
    assert safety.filter((1.0, 0.5), np.zeros(5), 1.02, None) == (0.0, 0.0)
    safety.reset()
    v, _ = safety.filter((1.0, 0.0), [0, 0, 0, 1.0, 0], 2.0, 1.9)
    assert v == 1.0 and not safety.watchdog_tripped


def test_watchdog_stop_decelerates_at_the_limit():
    safety = SafetyLayer(LIMITS, watchdog_timeout=0.3)
    moving = np.array([0.0, 0.0, 0.0, 3.0, 0.0])
    v = [safety.filter((3.0, 0.0), moving, k * DT, 0.0)[0] for k in range(200)]
    v = np.array(v)
    fresh = round(0.3 / DT) + 1
    np.testing.assert_array_equal(v[:fresh], 3.0)
    ramp = -np.diff(v[fresh - 1 :])
    ramp = ramp[v[fresh:] > 0.0]
    np.testing.assert_allclose(ramp, LIMITS.max_decel * DT, rtol=1e-9)
    assert v[-1] == 0.0


def test_fence_stops_a_chair_facing_the_wall_but_lets_it_back_away():
    safety = SafetyLayer(LIMITS, geofence=(-9, 9, -18, 18), margin=0.05)
    at_wall = np.array([0.0, 17.95, np.pi / 2, 0.0, 0.0])
    assert safety.filter((2.0, 0.0), at_wall, 0.0, 0.0)[0] == 0.0
    assert safety.fence_limited is False  # the first call holds the chair's zero speed
    v, _ = safety.filter((2.0, 0.0), at_wall, DT, DT)
    assert v == 0.0 and safety.fence_limited
    safety.reset()
    v, _ = safety.filter((-1.0, 0.0), [0, 17.95, np.pi / 2, -1.0, 0.0], 0.0, 0.0)
    assert v == -1.0 and not safety.fence_limited


def test_fence_cuts_speed_to_what_can_still_stop():
    safety = SafetyLayer(LIMITS, geofence=(-9, 9, -18, 18), margin=0.0)
    state = np.array([0.0, 16.0, np.pi / 2, 4.0, 0.0])
    v, _ = safety.filter((4.0, 0.0), state, 0.0, 0.0)
    lag = LIMITS.motor_time_constant
    assert v * lag + v**2 / (2 * LIMITS.max_decel) == pytest.approx(2.0)
    sideways = np.array([0.0, 16.0, 0.0, 4.0, 0.0])
    safety.reset()
    assert safety.filter((4.0, 0.0), sideways, 0.0, 0.0)[0] == 4.0


def test_fence_accounts_for_turning_towards_the_wall():
    safety = SafetyLayer(LIMITS, geofence=(-9, 9, -18, 18), margin=0.0)
    # Facing along the wall at 3 m/s, 1 m from it: fine straight on, not while turning in.
    straight = np.array([0.0, 17.0, 0.0, 3.0, 0.0])
    assert safety.filter((3.0, 0.0), straight, 0.0, 0.0)[0] == 3.0
    safety.reset()
    turning = np.array([0.0, 17.0, 0.0, 3.0, 1.0])
    v, _ = safety.filter((3.0, 1.0), turning, 0.0, 0.0)
    assert v < 3.0 and safety.fence_limited


@pytest.mark.parametrize(
    "heading, allowed", [(-np.pi / 2, True), (np.pi / 2, False), (0.0, True), (-0.3, True)]
)
def test_outside_the_fence_only_inward_motion_passes(heading, allowed):
    safety = SafetyLayer(LIMITS, geofence=(-9, 9, -18, 18))
    state = np.array([0.0, 18.5, heading, 1.0, 0.0])
    v, _ = safety.filter((1.0, 0.0), state, 0.0, 0.0)
    assert (v > 0.0) is allowed


def test_default_geofence_is_the_runoff():
    assert DEFAULT_GEOFENCE == RUNOFF == (-9.0, 9.0, -18.0, 18.0)
    assert SafetyLayer().geofence == DEFAULT_GEOFENCE


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"geofence": (9, -9, -18, 18)}, "geofence"),
        ({"geofence": (0, 1, 2)}, "geofence"),
        ({"geofence": (0, np.nan, 0, 1)}, "geofence"),
        ({"watchdog_timeout": 0.0}, "watchdog_timeout"),
        ({"margin": -0.1}, "margin"),
    ],
)
def test_safety_rejects_bad_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SafetyLayer(LIMITS, **kwargs)


def test_safety_rejects_bad_calls():
    safety = SafetyLayer(LIMITS)
    with pytest.raises(ValueError, match="command"):
        safety.filter((np.nan, 0.0), np.zeros(5), 0.0, 0.0)
    with pytest.raises(ValueError, match="state"):
        safety.filter((0.0, 0.0), np.zeros(3), 0.0, 0.0)
    with pytest.raises(ValueError, match="target_t"):
        safety.filter((0.0, 0.0), np.zeros(5), 0.0, 1.0)
    safety.filter((0.0, 0.0), np.zeros(5), 1.0, 1.0)
    with pytest.raises(ValueError, match="backwards"):
        safety.filter((0.0, 0.0), np.zeros(5), 0.5, 0.5)


# --- closed loop ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "heading",
    [0.0, np.pi / 4, np.pi / 2, 0.9 * np.pi, np.pi, -0.9 * np.pi, -np.pi / 2],
    ids=["ahead", "45-left", "left", "behind-left", "behind", "behind-right", "right"],
)
def test_chase_static_target_6m(heading):
    # The target sits 6 m along +x; the chair starts facing `heading`.
    target = np.array([6.0, 1.0])
    times, states, _ = _drive((0.0, 1.0, heading), target, 12.0)
    final = np.linalg.norm(states[-1, :2] - target)
    assert final < 0.2
    assert abs(states[-1, 3]) < 0.05
    assert np.abs(states[:, 3]).max() <= LIMITS.max_speed
    if heading != 0.0 and abs(heading) != np.pi:
        # Short way round: a target on the right of the robot frame means turning left.
        first_turn = states[np.argmax(np.abs(states[:, 4]) > 0.1), 4]
        assert np.sign(first_turn) == -np.sign(heading)


def test_default_gains_reach_5m_quickly_without_overshoot():
    target = np.array([5.0, 0.0])
    times, states, _ = _drive((0.0, 0.0, 0.0), target, 10.0)
    distance = np.linalg.norm(states[:, :2] - target, axis=1)
    reached = times[np.argmax(distance < 0.2)]
    assert distance.min() < 0.2 and reached < 6.0
    assert states[:, 0].max() - 5.0 < 0.05  # overshoot past the target along the way


@pytest.mark.parametrize(
    "start, target",
    [
        ((0.0, 8.0, np.pi / 2), (0.0, 30.0)),
        ((0.0, -8.0, 0.0), (0.0, -30.0)),
        ((0.0, 0.0, 0.0), (20.0, 1.0)),
        ((0.0, 0.0, np.pi / 2), (15.0, 25.0)),
        ((-7.0, -16.0, np.pi), (-30.0, -30.0)),
    ],
)
def test_target_outside_the_fence_stops_inside(start, target):
    xmin, xmax, ymin, ymax = DEFAULT_GEOFENCE
    _, states, _ = _drive(start, target, 14.0)
    x, y = states[:, 0], states[:, 1]
    assert np.all((x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax))
    assert abs(states[-1, 3]) < 1e-3
    gap = min(x[-1] - xmin, xmax - x[-1], y[-1] - ymin, ymax - y[-1])
    assert gap < 0.5  # it drove up to the fence rather than giving up early


def test_watchdog_brings_the_chair_to_rest():
    last = 2.0  # targets stop arriving here
    timeout = 0.3
    times, states, commands = _drive((0.0, 0.0, 0.0), (8.0, 0.0), 8.0, last_target_t=last)
    v_cmd = commands[:, 0]
    tick = np.argmax(times > last + timeout)
    assert v_cmd[tick - 1] > 1.0  # still driving while the target is fresh
    v_at_trip = v_cmd[tick - 1]
    stop_tick = tick + np.argmax(v_cmd[tick:] == 0.0)
    assert np.all(np.diff(v_cmd[tick - 1 : stop_tick + 1]) < 0.0)
    expected_stop = last + timeout + v_at_trip / LIMITS.max_decel
    assert times[stop_tick] == pytest.approx(expected_stop, abs=2 * DT)
    assert np.all(v_cmd[stop_tick:] == 0.0)
    at_rest = np.abs(states[stop_tick:, 3]) < 1e-3
    assert np.all(at_rest[-10:]) and times[stop_tick + np.argmax(at_rest)] < expected_stop + 0.6


def test_stale_target_never_starts_the_chair():
    # No fresh target for 0.5 s: the chair at rest must stay at rest.
    times, states, commands = _drive((0.0, 0.0, 0.0), (5.0, 0.0), 1.0, last_target_t=-0.5)
    assert np.all(commands == 0.0)
    assert np.all(states[:, :2] == 0.0)
