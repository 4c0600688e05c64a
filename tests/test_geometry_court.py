"""Tests of the ITF court model: keypoints, lines, net, half-court tests and image masks."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from courtnav.geometry import (
    COURT_LINES,
    DOUBLES_HALF_WIDTH,
    HALF_LENGTH,
    KEYPOINT_NAMES,
    KEYPOINTS,
    LINE_WIDTHS,
    NET_HEIGHT_CENTRE,
    NET_HEIGHT_POST,
    NET_POINT_NAMES,
    NET_POINTS,
    NET_POSTS,
    RUNOFF,
    broadcast_camera,
    half_court_mask,
    half_region,
    in_half,
    look_at,
    net_top_z,
    wall_cameras,
)

EXPECTED_KEYPOINTS = {
    0: ("far_left_doubles", -5.485, 11.885),
    1: ("far_right_doubles", 5.485, 11.885),
    2: ("near_left_doubles", -5.485, -11.885),
    3: ("near_right_doubles", 5.485, -11.885),
    4: ("far_left_singles", -4.115, 11.885),
    5: ("far_right_singles", 4.115, 11.885),
    6: ("near_left_singles", -4.115, -11.885),
    7: ("near_right_singles", 4.115, -11.885),
    8: ("far_service_left", -4.115, 6.40),
    9: ("far_service_right", 4.115, 6.40),
    10: ("near_service_left", -4.115, -6.40),
    11: ("near_service_right", 4.115, -6.40),
    12: ("far_T", 0.0, 6.40),
    13: ("near_T", 0.0, -6.40),
}


@pytest.mark.parametrize("index", range(14))
def test_keypoint_order_and_position(index: int) -> None:
    name, x, y = EXPECTED_KEYPOINTS[index]
    assert KEYPOINT_NAMES[index] == name
    np.testing.assert_allclose(KEYPOINTS[index], (x, y))


def test_keypoints_shape_and_read_only() -> None:
    assert KEYPOINTS.shape == (14, 2) and len(KEYPOINT_NAMES) == 14
    with pytest.raises(ValueError):
        KEYPOINTS[0, 0] = 1.0


def _on_segment(p: np.ndarray, seg: np.ndarray, tol: float = 1e-9) -> bool:
    a, b = seg
    ab, ap = b - a, p - a
    cross = ab[0] * ap[1] - ab[1] * ap[0]
    s = float(ap @ ab) / float(ab @ ab)
    return abs(cross) < tol and -tol <= s <= 1 + tol


@pytest.mark.parametrize("index", range(14))
def test_every_keypoint_is_a_line_intersection(index: int) -> None:
    lines = [name for name, seg in COURT_LINES.items() if _on_segment(KEYPOINTS[index], seg)]
    assert len(lines) >= 2, f"{KEYPOINT_NAMES[index]} lies on {lines}"


@pytest.mark.parametrize(
    ("name", "length", "width"),
    [
        ("far_baseline", 10.97, 0.10),
        ("near_baseline", 10.97, 0.10),
        ("left_doubles_sideline", 23.77, 0.05),
        ("right_doubles_sideline", 23.77, 0.05),
        ("left_singles_sideline", 23.77, 0.05),
        ("right_singles_sideline", 23.77, 0.05),
        ("far_service_line", 8.23, 0.05),
        ("near_service_line", 8.23, 0.05),
        ("centre_service_line", 12.80, 0.05),
        # From the baseline's centre line: half the baseline width plus the 10 cm mark.
        ("far_centre_mark", 0.15, 0.05),
        ("near_centre_mark", 0.15, 0.05),
    ],
)
def test_court_lines(name: str, length: float, width: float) -> None:
    seg = COURT_LINES[name]
    assert seg.shape == (2, 2)
    assert np.linalg.norm(seg[1] - seg[0]) == pytest.approx(length, abs=1e-9)
    assert LINE_WIDTHS[name] == width


def test_line_tables_agree() -> None:
    assert set(COURT_LINES) == set(LINE_WIDTHS)
    assert len(COURT_LINES) == 11
    # Centre marks point into the court from their baseline.
    assert COURT_LINES["near_centre_mark"][:, 1].max() < -HALF_LENGTH + 0.2
    assert COURT_LINES["far_centre_mark"][:, 1].min() > HALF_LENGTH - 0.2


def test_net_points_and_posts() -> None:
    assert NET_POINT_NAMES == ("net_top_centre", "net_post_left_top", "net_post_right_top")
    np.testing.assert_allclose(NET_POINTS, [[0, 0, 0.914], [-6.40, 0, 1.07], [6.40, 0, 1.07]])
    np.testing.assert_allclose(NET_POSTS, [[-6.40, 0, 0], [6.40, 0, 0]])
    # Posts stand 0.914 m outside the doubles sidelines.
    assert NET_POSTS[1, 0] - DOUBLES_HALF_WIDTH == pytest.approx(0.915, abs=2e-3)


@pytest.mark.parametrize(
    ("x", "z"),
    [
        (0.0, NET_HEIGHT_CENTRE),
        (6.40, NET_HEIGHT_POST),
        (-6.40, NET_HEIGHT_POST),
        (3.20, (NET_HEIGHT_CENTRE + NET_HEIGHT_POST) / 2),
        (-3.20, (NET_HEIGHT_CENTRE + NET_HEIGHT_POST) / 2),
    ],
)
def test_net_top_z_values(x: float, z: float) -> None:
    assert net_top_z(x) == pytest.approx(z)


def test_net_top_z_batched_and_outside_posts() -> None:
    xs = np.array([[-7.0, -6.4, 0.0], [1.0, 6.4, 7.0]])
    z = net_top_z(xs)
    assert z.shape == xs.shape
    assert np.isnan(z[0, 0]) and np.isnan(z[1, 2])
    np.testing.assert_allclose(net_top_z(NET_POINTS[:, 0]), NET_POINTS[:, 2])
    with pytest.raises(ValueError, match="x"):
        net_top_z([0.0, math.nan])


@pytest.mark.parametrize(
    ("xy", "margin", "near", "far"),
    [
        ((0.0, -5.0), 0.0, True, False),
        ((0.0, 5.0), 0.0, False, True),
        ((5.485, -11.885), 0.0, True, False),  # corner is inside
        ((0.0, -12.5), 0.0, False, False),  # behind the near baseline
        ((0.0, -12.5), 1.0, True, False),
        ((6.0, 3.0), 0.0, False, False),
        ((6.0, 3.0), 1.0, False, True),
        ((0.0, 0.0), 0.0, True, False),  # the net line belongs to the near half
        ((0.0, -17.5), 100.0, True, False),  # inside the run-off
        ((0.0, -18.5), 100.0, False, False),  # beyond it
    ],
)
def test_in_half_points(xy: tuple, margin: float, near: bool, far: bool) -> None:
    assert bool(in_half(np.array(xy), "near", margin)) is near
    assert bool(in_half(np.array(xy), "far", margin)) is far


def test_in_half_batched_halves_disjoint() -> None:
    rng = np.random.default_rng(3)
    pts = rng.uniform([-10, -20], [10, 20], size=(2000, 2))
    near, far = in_half(pts, "near", 2.0), in_half(pts, "far", 2.0)
    assert near.shape == (2000,) and near.dtype == bool
    assert not (near & far).any()
    expected_near = (np.abs(pts[:, 0]) <= 7.485) & (pts[:, 1] >= -13.885) & (pts[:, 1] <= 0)
    np.testing.assert_array_equal(near, expected_near)


def test_half_region_clips_to_runoff() -> None:
    assert half_region("near", math.inf) == (RUNOFF[0], RUNOFF[1], RUNOFF[2], 0.0)
    assert half_region("far", 0.0) == (-DOUBLES_HALF_WIDTH, DOUBLES_HALF_WIDTH, 0.0, HALF_LENGTH)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: in_half([[0.0, 1.0]], "left"), "side"),
        (lambda: in_half([[0.0, 1.0, 2.0]], "near"), "xy"),
        (lambda: in_half([[0.0, math.nan]], "near"), "NaN"),
        (lambda: in_half([[0.0, 1.0]], "near", -1.0), "margin"),
        (lambda: half_court_mask(np.zeros((3, 3)), 64, 48, "near"), "singular"),
        (lambda: half_court_mask(np.eye(3), 0, 48, "near"), "width"),
        (lambda: half_court_mask(np.eye(3), 64, 48, "top"), "side"),
    ],
)
def test_bad_input_raises(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


def test_half_court_mask_matches_projected_polygon() -> None:
    cam = broadcast_camera()
    H = cam.H / cam.H[2, 2]
    for side in ("near", "far"):
        mask = half_court_mask(H, cam.width, cam.height, side, margin=1.0)
        assert mask.shape == (cam.height, cam.width) and mask.dtype == np.uint8
        assert set(np.unique(mask)) <= {0, 255}
        xmin, xmax, ymin, ymax = half_region(side, 1.0)
        corners = np.array([[xmin, ymin, 0], [xmax, ymin, 0], [xmax, ymax, 0], [xmin, ymax, 0]])
        poly = np.zeros_like(mask)
        cv2.fillPoly(poly, [np.round(cam.project(corners)).astype(np.int32)], 255)
        inter = np.count_nonzero(mask & poly)
        union = np.count_nonzero(mask | poly)
        assert inter / union > 0.99


def test_half_court_masks_disjoint_and_pixel_exact() -> None:
    cam = broadcast_camera()
    near = half_court_mask(cam.H, cam.width, cam.height, "near")
    far = half_court_mask(cam.H, cam.width, cam.height, "far")
    assert not np.any(near & far)
    # Pixels on the near service line's T are near, the far T is far.
    (u_n, v_n), (u_f, v_f) = np.round(cam.project([[0, -6.4, 0], [0, 6.4, 0]])).astype(int)
    assert near[v_n, u_n] == 255 and far[v_n, u_n] == 0
    assert far[v_f, u_f] == 255 and near[v_f, u_f] == 0
    # Each pixel agrees with in_half of the ground point the camera sees there.
    rng = np.random.default_rng(0)
    uv = rng.integers(0, [cam.width, cam.height], size=(500, 2))
    xy = cam.ground_point(uv.astype(float))
    np.testing.assert_array_equal(near[uv[:, 1], uv[:, 0]] == 255, in_half(xy, "near", 3.0))


def test_half_court_mask_is_empty_above_the_horizon() -> None:
    # A low camera looking almost level: its top rows see the sky, which maps to ground points
    # behind the camera, and must not be mistaken for the court.
    cam = look_at((0.0, -25.0, 1.5), (0.0, 0.0, 1.0), 60.0, 320, 180)
    near = half_court_mask(cam.H, cam.width, cam.height, "near", margin=math.inf)
    far = half_court_mask(cam.H, cam.width, cam.height, "far", margin=math.inf)
    horizon_v = cam.project([0.0, 1e6, 0.0])[1]
    top = int(np.floor(horizon_v)) - 1
    assert 0 < top < cam.height
    assert not near[:top].any() and not far[:top].any()
    assert far.any() and near.any()


def test_wall_camera_mask_sees_its_half() -> None:
    cam = wall_cameras()[0]  # behind the near baseline
    near = half_court_mask(cam.H, cam.width, cam.height, "near", margin=0.0)
    assert near.mean() > 0.1
