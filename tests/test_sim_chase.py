"""The closed-loop chase: ball physics + intercept rule + PD control + safety + dynamics."""

from __future__ import annotations

import numpy as np
import pytest

from courtnav.sim import ChaseConfig, Launch, choose_intercept, run_chase, sample_launches


def test_sampled_launches_land_in_the_near_court_and_are_seeded():
    a = sample_launches(5, seed=3)
    b = sample_launches(5, seed=3)
    assert a == b
    assert a != sample_launches(5, seed=4)
    for launch in a:
        assert launch.velocity[1] < 0  # towards the near side
        assert 18.0 <= launch.speed <= 32.0


def test_easy_ball_is_reached_and_limits_hold():
    # A slow ball aimed at the chair's home: it should get there in time.
    launch = Launch((0.0, 11.9, 1.0), (0.0, -16.0, 6.0), (0.0, 0.0, 0.0))
    res = run_chase(launch)
    assert len(res.bounce_times) >= 2
    assert res.success, res.min_distance
    config = ChaseConfig()
    assert np.all(np.abs(res.chair[:, 3]) <= config.limits.max_speed + 1e-9)
    assert np.all(np.abs(res.chair[:, 4]) <= config.limits.max_yaw_rate + 1e-9)
    assert res.t[-1] <= res.deadline + 1e-9


def test_unreachable_ball_is_a_miss():
    # Fast, flat, to the far corner of the near court while the chair waits at the other.
    config = ChaseConfig(start=(8.0, -16.0, np.pi / 2))
    launch = Launch((-3.0, 11.9, 1.0), (-3.2, -30.0, 1.0), (0.0, 0.0, 0.0))
    res = run_chase(launch, config)
    assert not res.success
    assert res.min_distance > config.success_radius


def test_chair_moves_towards_the_ball():
    launch = sample_launches(1, seed=0)[0]
    res = run_chase(launch)
    first = np.argmin(np.abs(res.t - res.bounce_times[0]))
    # Closer to the ball at its best moment than it was at the start to the first bounce.
    assert res.min_distance < np.linalg.norm(res.chair[0, :2] - res.ball[first, :2])
    assert np.linalg.norm(res.chair[-1, :2] - res.chair[0, :2]) > 0.3


def test_intercept_prefers_the_earliest_reachable_point():
    t = np.linspace(0.0, 2.0, 201)
    # Ball rolling along x at hitting height after the first bounce at t = 0.5.
    xyz = np.column_stack([np.linspace(-5, 5, 201), np.full(201, -10.0), np.full(201, 1.0)])
    chair = np.array([0.0, -10.0, 0.0, 0.0, 0.0])
    config = ChaseConfig()
    target = choose_intercept(0.0, chair, t, xyz, first_bounce=0.5, deadline=2.0, config=config)
    # At t = 0.5 the ball is at x = -2.5: 1.7 m beyond reach, about 1.5 s of driving: too far.
    # The first reachable point comes later and nearer the chair.
    assert -2.5 < target[0] < 0.9


@pytest.mark.parametrize(
    "kwargs", [{"control_rate": 0}, {"success_radius": 0}, {"hitting_band": (1.0, 0.5)}]
)
def test_bad_config_raises(kwargs):
    with pytest.raises(ValueError):
        ChaseConfig(**kwargs)
