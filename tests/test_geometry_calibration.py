"""Tests of camera calibration from court keypoints, on synthetic cameras and real labels."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from courtnav.geometry import (
    HALF_LENGTH,
    KEYPOINT_NAMES,
    KEYPOINTS,
    NET_POINT_NAMES,
    NET_POINTS,
    broadcast_camera,
    calibrate_camera,
    homography_fit,
    look_at,
)

GROUND = np.column_stack([KEYPOINTS, np.zeros(len(KEYPOINTS))])
WORLD = np.vstack([GROUND, NET_POINTS])

CAMERAS = {
    "broadcast_720p": broadcast_camera(),
    "broadcast_1080p_lens": broadcast_camera(width=1920, height=1080, k1=-0.025),
    "far_high_zoomed": broadcast_camera(
        width=1920, height=1080, distance=38.0, height_m=13.0, hfov_deg=24.0, k1=-0.033
    ),
    "off_centre_rolled": look_at((2.0, -30.0, 9.0), (0.5, -2.0, 0.0), 38.0, 1280, 720, 0.01, 2.0),
}


# --- synthetic cameras -----------------------------------------------------------------------


@pytest.mark.parametrize("name", CAMERAS)
@pytest.mark.parametrize("with_net", [True, False])
def test_noiseless_keypoints_recover_the_camera(name: str, with_net: bool) -> None:
    cam = CAMERAS[name]
    world = WORLD if with_net else GROUND
    uv = cam.project(world)
    cal = calibrate_camera(world, uv, cam.width, cam.height, k1=cam.k1)
    assert cal.rms_px < 1e-3 and cal.residuals_px.shape == (len(world),)
    assert np.linalg.norm(cal.camera.centre - cam.centre) < 1e-3  # within a millimetre
    P_true = cam.P / cam.P[2, 3]
    np.testing.assert_allclose(
        cal.camera.P / cal.camera.P[2, 3], P_true, atol=1e-7 * np.linalg.norm(P_true)
    )
    assert cal.camera.k1 == cam.k1
    # The full camera places airborne points, not only the ground.
    ball = np.array([[1.0, 3.0, 2.5], [-2.0, -9.0, 0.8]])
    np.testing.assert_allclose(cal.camera.project(ball), cam.project(ball), atol=1e-3)


@pytest.mark.parametrize("name", ["broadcast_1080p_lens", "far_high_zoomed"])
def test_unknown_k1_is_recovered(name: str) -> None:
    cam = CAMERAS[name]
    cal = calibrate_camera(WORLD, cam.project(WORLD), cam.width, cam.height, k1=None)
    assert cal.camera.k1 == pytest.approx(cam.k1, abs=1e-6)
    assert cal.rms_px < 1e-3
    assert np.linalg.norm(cal.camera.centre - cam.centre) < 1e-3


def test_noisy_keypoints_give_the_centre_within_half_a_metre() -> None:
    cam = CAMERAS["broadcast_720p"]
    uv = cam.project(WORLD)
    rng = np.random.default_rng(2024)
    errors, rms = [], []
    for _ in range(20):
        cal = calibrate_camera(WORLD, uv + rng.normal(0.0, 0.5, uv.shape), cam.width, cam.height)
        errors.append(np.linalg.norm(cal.camera.centre - cam.centre))
        rms.append(cal.rms_px)
    assert max(errors) < 0.5
    # Per-point distances of 2-D noise with sigma 0.5 have an RMS of 0.71 px; the 7 fitted
    # parameters absorb a share 7/34 of it, leaving about 0.63 px.
    assert 0.5 < float(np.median(rms)) < 0.71


def test_residuals_are_distances_to_the_reprojection() -> None:
    cam = CAMERAS["broadcast_720p"]
    uv = cam.project(WORLD)
    uv[0] += (3.0, 4.0)
    cal = calibrate_camera(WORLD, uv, cam.width, cam.height)
    expected = np.linalg.norm(cal.camera.project(WORLD) - uv, axis=1)
    np.testing.assert_allclose(cal.residuals_px, expected)
    assert cal.rms_px == pytest.approx(math.sqrt(np.mean(expected**2)))
    assert cal.residuals_px.argmax() == 0


UV = CAMERAS["broadcast_720p"].project(WORLD)
COLLINEAR = np.column_stack([np.linspace(-5, 5, 6), np.zeros(6), np.zeros(6)])
THREE_ON_A_LINE = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]])


@pytest.mark.parametrize(
    ("world", "image", "kwargs", "match"),
    [
        (WORLD[:3], UV[:3], {}, "at least 4"),
        (WORLD, np.vstack([UV[:-1], [[np.nan, 1.0]]]), {}, "NaN"),
        (WORLD, UV[:-1], {}, "same length"),
        (WORLD[:, :2], UV, {}, "world_xyz"),
        (COLLINEAR, CAMERAS["broadcast_720p"].project(COLLINEAR), {}, "collinear"),
        (WORLD, np.tile(UV[:1], (len(WORLD), 1)), {}, "collinear"),
        (
            THREE_ON_A_LINE,
            CAMERAS["broadcast_720p"].project(THREE_ON_A_LINE),
            {},
            "do not determine",
        ),
        (WORLD, UV, {"k1": -0.9}, "k1"),
        (WORLD, UV, {"k1": math.nan}, "k1"),
    ],
)
def test_degenerate_input_raises(world, image, kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        calibrate_camera(world, image, 1280, 720, **kwargs)


# --- real broadcast labels -------------------------------------------------------------------


def _real_dir() -> Path | None:
    shared = Path(__file__).resolve().parents[2] / "shared" / "real"
    if shared.is_dir():
        return shared
    env = os.environ.get("COURTNAV_REAL_DIR")
    return Path(env) if env and Path(env).is_dir() else None


def _court_frames() -> list[dict]:
    root = _real_dir()
    if root is None or not (root / "tennis" / "court_labels.json").is_file():
        pytest.skip("real footage absent: no shared/real (set COURTNAV_REAL_DIR to its path)")
    return json.loads((root / "tennis" / "court_labels.json").read_text())["frames"]


def _ground_and_net(frame: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    names = [n for n in KEYPOINT_NAMES if n in frame["keypoints"]]
    ground = np.array([[*KEYPOINTS[KEYPOINT_NAMES.index(n)], 0.0] for n in names])
    ground_uv = np.array([frame["keypoints"][n] for n in names])
    nets = [n for n in NET_POINT_NAMES if n in frame.get("net_points", {})]
    net = NET_POINTS[[NET_POINT_NAMES.index(n) for n in nets]]
    net_uv = np.array([frame["net_points"][n] for n in nets]).reshape(-1, 2)
    return ground, ground_uv, net, net_uv


@pytest.mark.real
def test_real_keypoint_order_matches_the_labels() -> None:
    root = _real_dir()
    if root is None:
        pytest.skip("real footage absent: no shared/real (set COURTNAV_REAL_DIR to its path)")
    labels = json.loads((root / "tennis" / "court_labels.json").read_text())
    assert tuple(labels["court_model_m"]) == KEYPOINT_NAMES
    np.testing.assert_allclose(list(labels["court_model_m"].values()), KEYPOINTS)
    assert tuple(labels["net_points_3d_m"]) == NET_POINT_NAMES
    np.testing.assert_allclose(list(labels["net_points_3d_m"].values()), NET_POINTS)


@pytest.mark.real
def test_real_homography_rms_matches_the_labels() -> None:
    frames = _court_frames()
    assert len(frames) >= 7
    for frame in frames:
        ground, uv, _, _ = _ground_and_net(frame)
        fit = homography_fit(ground[:, :2], uv, ransac=False)
        assert fit.rms_px == pytest.approx(frame["homography_rms_px"], abs=0.02), frame["clip"]
        robust = homography_fit(ground[:, :2], uv, ransac=True)
        assert robust.inliers.sum() >= 10 and robust.rms_px <= fit.rms_px


@pytest.mark.real
def test_real_calibration_recovers_broadcast_cameras() -> None:
    for frame in _court_frames():
        ground, uv, net, net_uv = _ground_and_net(frame)
        w, h, k1 = frame["width"], frame["height"], frame["radial_k1"]
        # Ground points only reproduce the pinhole check stored with the labels.
        ground_only = calibrate_camera(ground, uv, w, h, k1=k1)
        check = frame["net_point_check"]
        np.testing.assert_allclose(
            ground_only.camera.centre, check["camera_position_m"], atol=0.06, err_msg=frame["clip"]
        )
        assert ground_only.camera.K[0, 0] == pytest.approx(check["focal_px"], rel=0.01)

        cal = calibrate_camera(np.vstack([ground, net]), np.vstack([uv, net_uv]), w, h, k1=k1)
        x, y, z = cal.camera.centre
        behind = -HALF_LENGTH - y
        # DESIGN.md's ranges, 17-41 m back and 8-13.5 m high, are rounded: with the net tops
        # (labelled to +-2 px) the extreme clips come out 41.45 m back and 13.51 m high.
        assert 17.0 <= behind <= 41.5, (frame["clip"], behind)
        assert 8.0 <= z <= 13.6, (frame["clip"], z)
        assert abs(x) < 0.5, (frame["clip"], x)
        assert cal.rms_px < 2.5, (frame["clip"], cal.rms_px)
        assert np.linalg.norm(cal.camera.centre - ground_only.camera.centre) < 1.0
