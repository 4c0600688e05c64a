"""Trajectory metrics: RMSE, DTW (checked against dtaidistance), ICP, RMS jerk, in metres."""

from __future__ import annotations

import numpy as np
import pytest
from dtaidistance import dtw_ndim
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from courtnav.data import default_canonical_camera
from courtnav.eval import (
    dtw,
    dtw_distances,
    icp_distance,
    icp_distances,
    rigid_align,
    rms_jerk,
    rmse,
    to_court,
    trajectory_metrics,
)
from courtnav.transfer import chair_to_image

H = default_canonical_camera().H
RNG = np.random.default_rng(7)


def walks(n: int, t: int = 18, seed: int = 0) -> np.ndarray:
    """(n, t, 2) random smooth-ish court paths near the near baseline, metres."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, 0.15, (n, t, 2)).cumsum(axis=1)
    return steps + rng.uniform([-4.0, -13.0], [4.0, -8.0], (n, 1, 2))


def rotation(theta: float) -> np.ndarray:
    return np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])


def in_pixels(court: np.ndarray) -> np.ndarray:
    return chair_to_image(H, court.reshape(-1, 2)).reshape(court.shape)


# --- RMSE ------------------------------------------------------------------------------------


def test_rmse_of_a_constant_offset_is_its_length():
    truth = walks(5)
    assert rmse(truth + [0.3, 0.4], truth) == pytest.approx(0.5)
    assert rmse(truth, truth) == 0.0
    assert rmse(truth[0] + [0.3, 0.4], truth[0]) == pytest.approx(0.5)  # one (T, 2) pair


def test_rmse_mask_leaves_steps_out():
    truth = walks(3)
    pred = truth.copy()
    pred[:, 10:] += 5.0  # wrong only where the mask says the demonstration was padded
    mask = np.zeros((3, 18), bool)
    mask[:, :10] = True
    assert rmse(pred, truth, mask) == 0.0
    assert rmse(pred, truth) > 1.0


def test_metrics_of_image_plans_are_in_court_metres():
    truth, pred = walks(4, seed=1), walks(4, seed=2)
    np.testing.assert_allclose(to_court(in_pixels(truth), H), truth, atol=1e-9)
    assert rmse(in_pixels(pred), in_pixels(truth), H=H) == pytest.approx(rmse(pred, truth))
    assert dtw(in_pixels(pred), in_pixels(truth), H=H) == pytest.approx(dtw(pred, truth))
    assert icp_distance(in_pixels(pred), in_pixels(truth), H=H) == pytest.approx(
        icp_distance(pred, truth)
    )
    assert rms_jerk(in_pixels(pred), 25.0, H=H) == pytest.approx(rms_jerk(pred, 25.0))


# --- DTW -------------------------------------------------------------------------------------

paths = hnp.arrays(
    np.float64,
    st.tuples(st.integers(1, 12), st.just(2)),
    elements=st.floats(-10.0, 10.0),
)


@settings(max_examples=60, deadline=None)
@given(a=paths, b=paths)
def test_dtw_sum_of_distances_matches_dtaidistance_euclidean(a, b):
    if len(a) != len(b):  # the metric compares equal-length plans
        b = np.resize(b, a.shape)
    ours = dtw_distances(a, b)[0]
    assert ours == pytest.approx(dtw_ndim.distance(a, b, inner_dist="euclidean"), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(a=paths, b=paths)
def test_dtw_root_sum_squares_matches_dtaidistance_default(a, b):
    if len(a) != len(b):
        b = np.resize(b, a.shape)
    ours = dtw_distances(a, b, root_sum_squares=True)[0]
    assert ours == pytest.approx(dtw_ndim.distance(a, b), abs=1e-9)


def test_dtw_batch_and_mask_match_dtaidistance_per_pair():
    pred, truth = walks(6, seed=3), walks(6, seed=4)
    mask = np.ones((6, 18), bool)
    mask[1, 12:] = False
    mask[4, [2, 3]] = False
    got = dtw_distances(pred, truth, mask)
    want = [
        dtw_ndim.distance(p[m], t[m], inner_dist="euclidean")
        for p, t, m in zip(pred, truth, mask, strict=True)
    ]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert dtw(pred, truth, mask) == pytest.approx(np.mean(want))


def test_dtw_of_a_delayed_copy_is_below_the_pointwise_sum():
    t = np.linspace(0.0, 1.0, 18)
    truth = np.column_stack([3.0 * t, -12.0 + np.sin(3 * t)])
    delayed = np.vstack([truth[:1], truth[:-1]])  # one step late
    pointwise = np.linalg.norm(delayed - truth, axis=1).sum()
    assert dtw(truth, truth) == 0.0
    assert 0.0 < dtw(delayed, truth) < 0.5 * pointwise


# --- ICP -------------------------------------------------------------------------------------


@pytest.mark.parametrize("theta_deg", [0.0, 15.0, -40.0, 90.0, 170.0])
@pytest.mark.parametrize("shift", [(0.0, 0.0), (2.5, -1.0), (-30.0, 12.0)])
def test_icp_of_a_rotated_translated_copy_is_zero(theta_deg, shift):
    truth = walks(8, seed=5)
    R = rotation(np.radians(theta_deg))
    moved = np.einsum("ij,ntj->nti", R, truth) + np.asarray(shift)
    assert icp_distances(moved, truth) == pytest.approx(np.zeros(8), abs=1e-9)


def test_icp_measures_shape_not_placement():
    truth = walks(8, seed=6)
    bent = truth + np.random.default_rng(1).normal(0.0, 0.2, truth.shape)
    d = icp_distances(bent, truth)
    assert (d > 0.01).all()
    # Moving the plan rigidly does not change its score.
    moved = np.einsum("ij,ntj->nti", rotation(0.3), bent) + [4.0, -2.0]
    np.testing.assert_allclose(icp_distances(moved, truth), d, atol=1e-6)
    # ICP can only improve on its start, the step-by-step rigid fit.
    R, t = rigid_align(bent, truth)
    start = np.einsum("nij,nkj->nki", R, bent) + t[:, None]
    raw = np.linalg.norm(start[:, :, None] - truth[:, None], axis=3).min(axis=2).mean(axis=1)
    assert (d <= raw + 1e-12).all()
    assert (d <= np.linalg.norm(start - truth, axis=2).mean(axis=1) + 1e-12).all()


def test_rigid_align_recovers_a_rotation_and_translation():
    src = walks(4, seed=8)
    R, t = rotation(0.7), np.array([1.0, -3.0])
    Rs, ts = rigid_align(src, src @ R.T + t)
    np.testing.assert_allclose(Rs, np.broadcast_to(R, (4, 2, 2)), atol=1e-12)
    np.testing.assert_allclose(ts, np.broadcast_to(t, (4, 2)), atol=1e-9)
    mirrored = src * [-1.0, 1.0]  # a reflection is not a rigid motion: no exact fit
    Rm, _ = rigid_align(src, mirrored)
    np.testing.assert_allclose(np.linalg.det(Rm), 1.0)


# --- jerk ------------------------------------------------------------------------------------


@pytest.mark.parametrize("fps", [25.0, 30.0, 60.0])
def test_rms_jerk_of_a_cubic_is_its_third_derivative(fps):
    t = np.arange(18) / fps
    a, b = 2.0, -0.5  # x''' = 6a, y''' = 6b everywhere
    traj = np.column_stack([a * t**3 - t**2 + 3 * t, b * t**3 + 0.7 * t**2 - 12.0])
    assert rms_jerk(traj, fps) == pytest.approx(6.0 * np.hypot(a, b), rel=1e-6)
    # Two trajectories with different constant jerks: RMS over both.
    other = np.column_stack([4.0 * t**3, np.zeros_like(t)])
    want = np.sqrt(((6 * np.hypot(a, b)) ** 2 + 24.0**2) / 2)
    assert rms_jerk(np.stack([traj, other]), fps) == pytest.approx(want, rel=1e-6)


def test_rms_jerk_of_constant_velocity_is_zero_and_mask_skips_steps():
    t = np.arange(18) / 25.0
    line = np.column_stack([2.0 * t, -12.0 + t])
    assert rms_jerk(line, 25.0) == pytest.approx(0.0, abs=1e-6)
    kinked = line.copy()
    kinked[12:] += 1.0  # a jump the mask leaves out
    mask = np.arange(18) < 12
    assert rms_jerk(kinked, 25.0, mask) == pytest.approx(0.0, abs=1e-6)
    assert rms_jerk(kinked, 25.0) > 100.0


# --- all four, and bad input -----------------------------------------------------------------


def test_trajectory_metrics_reports_the_four_numbers():
    truth = walks(5, seed=9)
    pred = truth + [0.3, 0.4]
    m = trajectory_metrics(in_pixels(pred), in_pixels(truth), 25.0, H=H)
    assert set(m) == {"rmse", "dtw", "icp", "jerk"}
    assert m["rmse"] == pytest.approx(0.5)
    assert m["icp"] == pytest.approx(0.0, abs=1e-6)  # a translated copy
    assert m["dtw"] <= 18 * 0.5 + 1e-9
    assert m["jerk"] == pytest.approx(rms_jerk(pred, 25.0), rel=1e-6)


@pytest.mark.parametrize(
    ("fn", "args", "match"),
    [
        (rmse, (np.zeros((2, 18, 2)), np.zeros((2, 17, 2))), "same shape"),
        (rmse, (np.zeros((2, 18, 3)), np.zeros((2, 18, 3))), "pred"),
        (rmse, (np.full((2, 18, 2), np.nan), np.zeros((2, 18, 2))), "NaN"),
        (rmse, (np.zeros((2, 18, 2)), np.zeros((2, 18, 2)), np.ones((2, 17))), "mask"),
        (rmse, (np.zeros((2, 18, 2)), np.zeros((2, 18, 2)), np.zeros((2, 18))), "no step"),
        (dtw, (np.zeros((2, 18, 2)), np.zeros((2, 18, 2)), np.zeros((2, 18))), "no trajectory"),
        (icp_distance, (np.zeros((18, 2)), np.zeros((18, 2)), np.zeros(18)), "no trajectory"),
        (rms_jerk, (np.zeros((2, 3, 2)), 25.0), "at least 4"),
        (rms_jerk, (np.zeros((2, 18, 2)), 0.0), "fps"),
        (rms_jerk, (np.zeros((2, 18, 2)), 25.0, np.eye(2, 18, dtype=bool)), "four"),
    ],
)
def test_bad_input_raises(fn, args, match):
    with pytest.raises(ValueError, match=match):
        fn(*args)
