"""Tests of the pinhole camera, the radial lens term and the camera presets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.geometry import (
    DOUBLES_HALF_WIDTH,
    HALF_LENGTH,
    KEYPOINTS,
    RUNOFF,
    Camera,
    broadcast_camera,
    distort,
    look_at,
    undistort,
    wall_cameras,
)

W, H = 1920, 1080


def _camera(**kwargs) -> Camera:
    base = dict(K=np.diag([1000.0, 1000.0, 1.0]), R=np.eye(3), t=np.zeros(3), width=640, height=480)
    base.update(kwargs)
    return Camera(**base)


# --- construction ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(K=np.eye(2)), "K"),
        (dict(K=np.array([[1000.0, 0, 0], [1, 1000, 0], [0, 0, 1]])), "upper triangular"),
        (dict(K=np.diag([-1000.0, 1000.0, 1.0])), "focal"),
        (dict(K=np.diag([1000.0, 1000.0, 2.0])), r"K\[2, 2\]"),
        (dict(R=np.diag([1.0, 1.0, 2.0])), "rotation"),
        (dict(R=np.diag([1.0, 1.0, -1.0])), "rotation"),
        (dict(t=np.array([0.0, math.nan, 0.0])), "t"),
        (dict(t=np.zeros(4)), "t"),
        (dict(width=0), "width"),
        (dict(height=2.5), "height"),
        (dict(k1=-0.5), "k1"),
        (dict(k1=math.inf), "k1"),
    ],
)
def test_camera_rejects_bad_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        _camera(**kwargs)


def test_camera_is_immutable_and_compares_by_value() -> None:
    a, b = broadcast_camera(), broadcast_camera()
    assert a == b and hash(a) == hash(b)
    assert a != broadcast_camera(k1=-0.01)
    with pytest.raises(ValueError):
        a.K[0, 0] = 1.0


def test_matrices_agree() -> None:
    cam = broadcast_camera(k1=0.0)
    np.testing.assert_allclose(cam.P, cam.K @ np.hstack([cam.R, cam.t[:, None]]))
    np.testing.assert_allclose(cam.centre, [0.0, -HALF_LENGTH - 21.0, 10.0], atol=1e-9)
    np.testing.assert_allclose(cam.P @ np.append(cam.centre, 1.0), 0.0, atol=1e-6)
    # The ground homography is P restricted to z = 0.
    xy1 = np.column_stack([KEYPOINTS, np.ones(14)])
    xy01 = np.column_stack([KEYPOINTS, np.zeros(14), np.ones(14)])
    np.testing.assert_allclose(xy1 @ cam.H.T, xy01 @ cam.P.T, rtol=1e-12)
    assert cam.hfov_deg == pytest.approx(40.0)


def test_from_projection_round_trip() -> None:
    cam = look_at((3.0, -30.0, 9.0), (-1.0, 2.0, 0.5), 35.0, W, H, roll_deg=4.0)
    back = Camera.from_projection(-2.5 * cam.P, W, H)  # any scale, either sign
    np.testing.assert_allclose(back.K, cam.K, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(back.R, cam.R, atol=1e-9)
    np.testing.assert_allclose(back.centre, cam.centre, atol=1e-7)
    with pytest.raises(ValueError, match="P"):
        Camera.from_projection(np.zeros((3, 4)), W, H)


# --- projection ------------------------------------------------------------------------------


def test_project_batched_single_and_depth() -> None:
    cam = broadcast_camera(k1=-0.02)
    X = np.column_stack([KEYPOINTS, np.zeros(14)])
    uv = cam.project(X)
    assert uv.shape == (14, 2)
    np.testing.assert_allclose(cam.project(X[5]), uv[5])
    z = cam.depth(X)
    assert z.shape == (14,) and (z > 0).all()
    assert cam.depth(X[0]) == pytest.approx(z[0])
    # Pinhole projection before the lens term, by hand.
    q = X @ cam.P[:, :3].T + cam.P[:, 3]
    np.testing.assert_allclose(uv, distort(q[:, :2] / q[:, 2:], -0.02, 1280, 720), atol=1e-9)


def test_project_behind_camera() -> None:
    cam = broadcast_camera()
    X = np.array([[0.0, 0.0, 0.0], [0.0, -40.0, 0.0], cam.centre])
    with pytest.raises(ValueError, match="behind"):
        cam.project(X)
    uv = cam.project(X, behind="nan")
    assert np.isfinite(uv[0]).all() and np.isnan(uv[1:]).all()
    with pytest.raises(ValueError, match="NaN"):
        cam.project([[0.0, math.nan, 0.0]])
    assert np.isnan(cam.project([[0.0, math.nan, 0.0]], allow_nan=True)).all()


def test_ray_passes_through_point() -> None:
    cam = broadcast_camera(k1=-0.03)
    X = np.array([[1.0, 2.0, 1.5], [-3.0, -10.0, 0.2], [0.0, 11.0, 3.0]])
    origin, d = cam.ray(cam.project(X))
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    to_x = (X - origin) / np.linalg.norm(X - origin, axis=1, keepdims=True)
    np.testing.assert_allclose(d, to_x, atol=1e-10)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-9.0, 9.0),
    y=st.floats(-18.0, 18.0),
    k1=st.floats(-0.04, 0.02),
)
def test_ground_point_inverts_project(x: float, y: float, k1: float) -> None:
    cam = broadcast_camera(width=W, height=H, k1=k1)
    uv = cam.project([x, y, 0.0])
    np.testing.assert_allclose(cam.ground_point(uv), [x, y], atol=1e-7)


def test_ground_point_above_horizon() -> None:
    cam = look_at((0.0, -25.0, 1.5), (0.0, 0.0, 1.0), 60.0, 320, 180)
    uv = np.array([[160.0, 0.0], [160.0, 179.0]])
    with pytest.raises(ValueError, match="horizon"):
        cam.ground_point(uv)
    xy = cam.ground_point(uv, behind="nan")
    assert np.isnan(xy[0]).all() and np.isfinite(xy[1]).all()


# --- lens ------------------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    u=st.floats(-0.0, W - 1.0),
    v=st.floats(0.0, H - 1.0),
    k1=st.floats(-0.04, 0.04),
)
def test_distort_undistort_round_trip(u: float, v: float, k1: float) -> None:
    seen = np.array([[u, v]])
    np.testing.assert_allclose(distort(undistort(seen, k1, W, H), k1, W, H), seen, atol=1e-8)
    np.testing.assert_allclose(undistort(distort(seen, k1, W, H), k1, W, H), seen, atol=1e-8)


def test_undistort_closed_form() -> None:
    c = np.array([(W - 1) / 2, (H - 1) / 2])
    k1 = -0.03
    # At r = 1 (half the width right of the centre) the factor is 1 + k1.
    out = undistort(c + [W / 2, 0.0], k1, W, H)
    np.testing.assert_allclose(out, c + [W / 2 * (1 + k1), 0.0])
    np.testing.assert_allclose(undistort(c, k1, W, H), c)
    np.testing.assert_allclose(distort(c, k1, W, H), c)


def test_distort_beyond_the_fold_is_nan() -> None:
    k1 = -0.037
    c = np.array([(W - 1) / 2, (H - 1) / 2])
    r_max = 2 / (3 * math.sqrt(-3 * k1)) * W / 2  # largest pinhole radius with a seen image
    out = distort(c + np.array([[0.99 * r_max, 0.0], [1.01 * r_max, 0.0]]), k1, W, H)
    assert np.isfinite(out[0]).all() and np.isnan(out[1]).all()


def test_lens_bends_the_near_baseline_as_real_footage() -> None:
    # DESIGN.md: up to 3-4 px sagitta on the near baseline at 1920x1080 for real k1.
    cam = broadcast_camera(width=W, height=H, k1=-0.02)
    ends_mid = np.array([[-DOUBLES_HALF_WIDTH, -HALF_LENGTH, 0], [0, -HALF_LENGTH, 0]])
    ends_mid = np.vstack([ends_mid, [DOUBLES_HALF_WIDTH, -HALF_LENGTH, 0]])
    p = cam.project(ends_mid)
    sagitta = abs(p[1, 1] - (p[0, 1] + p[2, 1]) / 2)
    assert 1.0 < sagitta < 4.0
    straight = broadcast_camera(width=W, height=H).project(ends_mid)
    assert abs(straight[1, 1] - (straight[0, 1] + straight[2, 1]) / 2) < 1e-9


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: distort(np.zeros((3, 3)), 0.0, W, H), "uv"),
        (lambda: undistort([[0.0, math.nan]], 0.0, W, H), "NaN"),
        (lambda: undistort([[0.0, 0.0]], -1.0, W, H), "k1"),
        (lambda: distort([[0.0, 0.0]], 0.0, -5, H), "width"),
    ],
)
def test_lens_bad_input(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


# --- look_at and presets ---------------------------------------------------------------------


def test_look_at_centres_the_target() -> None:
    target = np.array([1.0, 2.0, 0.5])
    cam = look_at((4.0, -20.0, 6.0), target, 30.0, 800, 600)
    np.testing.assert_allclose(cam.project(target), [399.5, 299.5], atol=1e-9)
    assert cam.hfov_deg == pytest.approx(30.0)
    assert cam.K[0, 0] == cam.K[1, 1]
    # The world's horizontal x axis stays horizontal in the image without roll ...
    level = look_at((0.0, -20.0, 6.0), (0.0, 0.0, 0.0), 30.0, 800, 600)
    a, b = level.project([[-3.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    assert a[1] == pytest.approx(b[1]) and a[0] < b[0]
    # ... and a positive roll turns the scene counter-clockwise in the image (v up to the right).
    rolled = look_at((0.0, -20.0, 6.0), (0.0, 0.0, 0.0), 30.0, 800, 600, roll_deg=10.0)
    a, b = rolled.project([[-3.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    assert math.degrees(math.atan2(a[1] - b[1], b[0] - a[0])) == pytest.approx(10.0, abs=0.5)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(position=(0, 0, 5), target=(0, 0, 0)), "vertical"),
        (dict(position=(1, 2, 3), target=(1, 2, 3)), "coincide"),
        (dict(hfov_deg=180.0), "hfov"),
        (dict(position=(0, math.nan, 5)), "position"),
    ],
)
def test_look_at_bad_input(kwargs: dict, match: str) -> None:
    args = dict(position=(0, -20, 5), target=(0, 0, 0), hfov_deg=30.0, width=640, height=360)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        look_at(**args)


@pytest.mark.parametrize(("width", "height"), [(1280, 720), (1920, 1080)])
def test_broadcast_preset_frames_court_like_real_cameras(width: int, height: int) -> None:
    cam = broadcast_camera(width=width, height=height)
    C = cam.centre
    assert 17.0 <= -HALF_LENGTH - C[1] <= 41.0 and 8.0 <= C[2] <= 13.5 and abs(C[0]) < 0.2
    assert 25.0 <= cam.hfov_deg <= 40.0
    far_l, far_r, near_l, near_r = cam.project(np.column_stack([KEYPOINTS[:4], np.zeros(4)]))
    # DESIGN.md's measurements of real broadcast frames.
    assert 0.54 <= (near_r[0] - near_l[0]) / width <= 0.75
    assert 0.29 <= (far_r[0] - far_l[0]) / width <= 0.44
    assert 0.19 <= far_l[1] / height <= 0.30
    assert 0.71 <= near_l[1] / height <= 0.81


def test_broadcast_preset_bad_input() -> None:
    with pytest.raises(ValueError, match="distance"):
        broadcast_camera(distance=-1.0)
    with pytest.raises(ValueError, match="height_m"):
        broadcast_camera(height_m=0.0)


def test_wall_cameras_surround_and_cover_the_court() -> None:
    cams = wall_cameras()
    assert len(cams) == 6
    centres = np.array([c.centre for c in cams])
    np.testing.assert_allclose(centres[:, 2], 3.0)
    xmin, xmax, ymin, ymax = RUNOFF
    on_wall = np.isclose(np.abs(centres[:, 0]), xmax) | np.isclose(np.abs(centres[:, 1]), ymax)
    assert on_wall.all()
    assert len({tuple(np.round(c, 6)) for c in centres}) == 6
    gx, gy = np.meshgrid(np.linspace(-5.485, 5.485, 12), np.linspace(-11.885, 11.885, 25))
    for z in (0.0, 1.5):
        pts = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)])
        seen = np.zeros(len(pts), dtype=int)
        for cam in cams:
            u, v = cam.project(pts, behind="nan").T
            seen += (u >= 0) & (u <= cam.width - 1) & (v >= 0) & (v <= cam.height - 1)
        assert seen.min() >= 4


@pytest.mark.parametrize("n", [1, 4, 6, 9])
def test_wall_cameras_count_and_facing(n: int) -> None:
    cams = wall_cameras(n=n, width=640, height=360)
    assert len(cams) == n
    for cam in cams:
        assert cam.depth(np.zeros(3)) > 0  # the court centre is in front
        assert (cam.width, cam.height) == (640, 360)


def test_wall_cameras_bad_n() -> None:
    with pytest.raises(ValueError, match="n"):
        wall_cameras(n=0)
