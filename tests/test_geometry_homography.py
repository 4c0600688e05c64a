"""Tests of homography fitting, application, inversion, composition and the canonical view."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.geometry import (
    KEYPOINTS,
    NET_POINTS,
    apply_homography,
    broadcast_camera,
    compose,
    fit_homography,
    homography_fit,
    invert_homography,
    look_at,
    to_canonical,
    warp_to_canonical,
)

CAM = broadcast_camera()
H_TRUE = CAM.H / CAM.H[2, 2]
UV = apply_homography(H_TRUE, KEYPOINTS)


# --- fitting ---------------------------------------------------------------------------------


@pytest.mark.parametrize("ransac", [True, False])
def test_fit_recovers_exact_homography(ransac: bool) -> None:
    fit = homography_fit(KEYPOINTS, UV, ransac=ransac)
    assert fit.H[2, 2] == 1.0
    np.testing.assert_allclose(fit.H, H_TRUE, atol=1e-8 * np.linalg.norm(H_TRUE))
    assert fit.inliers.all() and fit.rms_px < 1e-4  # OpenCV stops its LM at ~1e-5 px
    assert fit.residuals_px.shape == (14,)
    np.testing.assert_allclose(fit_homography(KEYPOINTS, UV, ransac=ransac), fit.H)


def test_fit_matches_camera_projection() -> None:
    # The fitted H agrees with the camera's full projection on the ground.
    H = fit_homography(KEYPOINTS, CAM.project(np.column_stack([KEYPOINTS, np.zeros(14)])))
    xy = np.random.default_rng(1).uniform([-8, -17], [8, 17], size=(50, 2))
    np.testing.assert_allclose(
        apply_homography(H, xy), CAM.project(np.column_stack([xy, np.zeros(50)])), atol=1e-6
    )


def test_ransac_rejects_an_outlier() -> None:
    rng = np.random.default_rng(7)
    noisy = UV + rng.normal(0.0, 0.3, UV.shape)
    noisy[12] += (25.0, -18.0)  # a far_T label 30 px off
    fit = homography_fit(KEYPOINTS, noisy, ransac=True, threshold_px=3.0)
    expected = np.ones(14, dtype=bool)
    expected[12] = False
    np.testing.assert_array_equal(fit.inliers, expected)
    assert fit.rms_px < 1.0 and fit.residuals_px[12] > 20.0
    # The true position of the rejected point is predicted to within a pixel.
    assert np.linalg.norm(apply_homography(fit.H, KEYPOINTS[12]) - UV[12]) < 1.0
    plain = homography_fit(KEYPOINTS, noisy, ransac=False)
    assert plain.inliers.all() and plain.rms_px > 3.0


def test_fit_with_exactly_four_points() -> None:
    corners = KEYPOINTS[:4]
    H = fit_homography(corners, UV[:4])
    np.testing.assert_allclose(apply_homography(H, KEYPOINTS), UV, atol=1e-6)


COLLINEAR = np.column_stack([np.linspace(-5, 5, 6), np.zeros(6)])
THREE_ON_A_LINE = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]])


@pytest.mark.parametrize(
    ("court", "image", "match"),
    [
        (KEYPOINTS[:3], UV[:3], "at least 4"),
        (COLLINEAR, COLLINEAR * 10 + 100, "degenerate"),
        (THREE_ON_A_LINE, THREE_ON_A_LINE * 50 + 10, "degenerate"),
        (KEYPOINTS, np.vstack([UV[:13], [[math.nan, 3.0]]]), "NaN"),
        (KEYPOINTS, UV[:13], "same length"),
        (np.column_stack([KEYPOINTS, np.zeros(14)]), UV, "court_xy"),
        (KEYPOINTS, np.full((14, 2), 5.0), "degenerate"),
    ],
)
def test_fit_rejects_degenerate_input(court, image, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        fit_homography(court, image)


def test_fit_rejects_bad_threshold() -> None:
    with pytest.raises(ValueError, match="threshold_px"):
        fit_homography(KEYPOINTS, UV, threshold_px=0.0)


# --- applying, inverting, composing ----------------------------------------------------------


def test_apply_single_batched_and_nan() -> None:
    out = apply_homography(H_TRUE, KEYPOINTS)
    assert out.shape == (14, 2)
    np.testing.assert_allclose(apply_homography(H_TRUE, KEYPOINTS[3]), out[3])
    pts = KEYPOINTS.copy()
    pts[2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        apply_homography(H_TRUE, pts)
    masked = apply_homography(H_TRUE, pts, allow_nan=True)
    assert np.isnan(masked[2]).all()
    np.testing.assert_allclose(np.delete(masked, 2, axis=0), np.delete(out, 2, axis=0))


@pytest.mark.parametrize(
    ("H", "pts", "match"),
    [
        (np.zeros((3, 3)), KEYPOINTS, "singular"),
        (np.ones((3, 3)), KEYPOINTS, "singular"),
        (np.eye(2), KEYPOINTS, "shape"),
        (np.full((3, 3), np.nan), KEYPOINTS, "NaN"),
        (np.eye(3), np.zeros((4, 3)), "pts"),
        # The last row sends x = 1 to infinity.
        (np.array([[1.0, 0, 0], [0, 1, 0], [1, 0, -1]]), [[1.0, 5.0]], "infinity"),
    ],
)
def test_apply_bad_input(H, pts, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        apply_homography(H, pts)


@settings(max_examples=100, deadline=None)
@given(x=st.floats(-9.0, 9.0), y=st.floats(-18.0, 18.0))
def test_invert_round_trip(x: float, y: float) -> None:
    uv = apply_homography(H_TRUE, [x, y])
    np.testing.assert_allclose(apply_homography(invert_homography(H_TRUE), uv), [x, y], atol=1e-8)


def test_invert_keeps_sign_and_rejects_singular() -> None:
    Hinv = invert_homography(CAM.H)
    np.testing.assert_allclose(Hinv @ CAM.H / (Hinv @ CAM.H)[0, 0], np.eye(3), atol=1e-12)
    # The scale is positive: ground pixels still map to w > 0.
    assert (np.column_stack([UV, np.ones(14)]) @ Hinv.T)[:, 2].min() > 0
    with pytest.raises(ValueError, match="singular"):
        invert_homography(np.diag([1.0, 1.0, 0.0]))


def test_compose_order() -> None:
    shift = np.array([[1.0, 0, 10], [0, 1, -5], [0, 0, 1]])
    scale = np.diag([2.0, 3.0, 1.0])
    pts = np.array([[1.0, 2.0], [-4.0, 0.5]])
    np.testing.assert_allclose(
        apply_homography(compose(shift, scale, H_TRUE), pts),
        apply_homography(shift, apply_homography(scale, apply_homography(H_TRUE, pts))),
    )
    np.testing.assert_allclose(compose(H_TRUE), H_TRUE)
    with pytest.raises(ValueError, match="at least one"):
        compose()
    with pytest.raises(ValueError, match=r"Hs\[1\]"):
        compose(np.eye(3), np.zeros((3, 3)))


# --- canonical view --------------------------------------------------------------------------


def _airborne_points(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform([-6.0, -13.0, 0.3], [6.0, 12.0, 4.0], size=(n, 3))


@pytest.mark.parametrize(
    ("target", "hfov", "roll"),
    [((0.0, 2.0, 0.0), 30.0, 0.0), ((-3.0, -6.0, 1.0), 22.0, 1.5), ((4.0, 0.0, 0.0), 45.0, -2.0)],
)
def test_to_canonical_is_exact_for_a_rotating_zooming_camera(target, hfov, roll) -> None:
    canonical = broadcast_camera(width=1280, height=720)
    # Same centre, panned/tilted/rolled and zoomed, at another resolution.
    frame_cam = look_at(canonical.centre, target, hfov, 1920, 1080, roll_deg=roll)
    M = to_canonical(canonical.H, frame_cam.H)
    X = _airborne_points(200, 0)
    np.testing.assert_allclose(
        apply_homography(M, frame_cam.project(X)), canonical.project(X), atol=1e-6
    )


def test_to_canonical_holds_only_on_the_ground_when_the_camera_moves() -> None:
    canonical = broadcast_camera()
    moved = look_at(canonical.centre + (3.0, 2.0, 1.0), (0.0, 0.0, 0.0), 35.0, 1280, 720)
    M = to_canonical(canonical.H, moved.H)
    ground = np.column_stack([KEYPOINTS, np.zeros(14)])
    np.testing.assert_allclose(
        apply_homography(M, moved.project(ground)), canonical.project(ground), atol=1e-6
    )
    X = _airborne_points(50, 1)
    err = np.linalg.norm(apply_homography(M, moved.project(X)) - canonical.project(X), axis=1)
    assert err.max() > 5.0  # parallax: the identity of DESIGN.md needs a fixed centre


def test_to_canonical_net_tops() -> None:
    canonical = broadcast_camera()
    frame_cam = look_at(canonical.centre, (2.0, 0.0, 0.0), 25.0, 1280, 720)
    M = to_canonical(canonical.H / canonical.H[2, 2], frame_cam.H / frame_cam.H[2, 2])
    np.testing.assert_allclose(
        apply_homography(M, frame_cam.project(NET_POINTS)), canonical.project(NET_POINTS), atol=1e-6
    )


def test_warp_to_canonical_moves_a_dot() -> None:
    canonical = broadcast_camera(width=320, height=180)
    frame_cam = look_at(canonical.centre, (1.0, 1.0, 0.0), 30.0, 320, 180)
    X = np.array([0.5, -2.0, 1.2])
    u, v = frame_cam.project(X)
    frame = np.zeros((180, 320), dtype=np.uint8)
    cv2.circle(frame, (round(u * 16), round(v * 16)), 3 * 16, 255, -1, shift=4)
    out = warp_to_canonical(frame, canonical.H, frame_cam.H, (320, 180))
    assert out.shape == (180, 320)
    m = cv2.moments(out.astype(np.float64))
    centroid = np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])
    np.testing.assert_allclose(centroid, canonical.project(X), atol=0.5)
    with pytest.raises(ValueError, match="size"):
        warp_to_canonical(frame, canonical.H, frame_cam.H, (0, 180))
    with pytest.raises(ValueError, match="frame"):
        warp_to_canonical(np.zeros(5), canonical.H, frame_cam.H, (320, 180))
