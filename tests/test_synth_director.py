"""The broadcast director: shot schedule and camera paths."""

from __future__ import annotations

import numpy as np
import pytest

from courtnav.geometry import to_canonical
from courtnav.synth.director import SCENES, DirectorConfig, Shot, plan_broadcast
from courtnav.synth.rally import generate_match


@pytest.fixture(scope="module")
def script():
    return generate_match(150.0, 25.0, seed=3)


@pytest.fixture(scope="module")
def plan(script):
    return plan_broadcast(script, 640, 360, seed=5)


def test_every_frame_has_one_shot(plan, script):
    assert plan.n_frames == len(script.t)
    assert plan.shots[0].start == 0 and plan.shots[-1].end == plan.n_frames
    for a, b in zip(plan.shots, plan.shots[1:], strict=False):
        assert a.end == b.start
    assert set(np.unique(plan.scene)) <= set(SCENES)


def test_points_are_on_the_main_camera(plan, script):
    for row in script.points.itertuples():
        frames = np.arange(round(row.t_start * 25), min(round(row.t_end * 25), plan.n_frames))
        assert np.all(plan.scene[frames] == "matchplay"), row.point_id


def test_broadcast_mix_is_realistic(plan):
    share = np.mean(plan.scene == "matchplay")
    # Reference footage keeps about 46 % of frames as matchplay.
    assert 0.3 < share < 0.65, share
    assert len({s.kind for s in plan.shots}) >= 4


def test_main_camera_has_a_fixed_centre_and_moves(plan):
    centres = np.array([c.centre for c in plan.main_cameras[::25]])
    np.testing.assert_allclose(centres - centres[0], 0.0, atol=1e-6)
    rotations = np.array([c.R for c in plan.main_cameras[::25]])
    assert np.abs(rotations - rotations[0]).max() > 1e-3  # it pans


def test_canonical_mapping_is_exact_for_an_airborne_point(plan):
    a, b = plan.main_cameras[0], plan.main_cameras[-1]
    point = np.array([[2.0, 5.0, 1.5]])
    a0 = a.__class__(a.K, a.R, a.t, a.width, a.height)  # pinhole: no lens term
    b0 = b.__class__(b.K, b.R, b.t, b.width, b.height)
    mapped = to_canonical(a0.H, b0.H) @ np.append(b0.project(point)[0], 1.0)
    np.testing.assert_allclose(mapped[:2] / mapped[2], a0.project(point)[0], atol=1e-6)


def test_same_seed_same_plan(script, plan):
    again = plan_broadcast(script, 640, 360, seed=5)
    assert again.shots == plan.shots
    assert plan_broadcast(script, 640, 360, seed=6).shots != plan.shots


@pytest.mark.parametrize(
    "kwargs",
    [{"replay_probability": 1.5}, {"replay_rate": 0.0}, {"cutaway_weights": {"crowd": 1.0}}],
)
def test_bad_config_raises(kwargs):
    with pytest.raises(ValueError):
        DirectorConfig(**kwargs)


def test_bad_shot_raises():
    with pytest.raises(ValueError, match="kind"):
        Shot(kind="advert", start=0, end=3, seed=0)
    with pytest.raises(ValueError, match="non-empty"):
        Shot(kind="crowd", start=5, end=5, seed=0)
