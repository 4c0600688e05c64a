"""Algorithm 1's warps: task space <-> expert image space round trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from courtnav.geometry import broadcast_camera
from courtnav.transfer import ball_to_image, chair_to_image, image_to_court

CAMERA = broadcast_camera(width=1280, height=720)

court_xy = st.tuples(st.floats(-8.0, 8.0, allow_nan=False), st.floats(-17.0, 17.0, allow_nan=False))


@settings(max_examples=200, deadline=None)
@given(st.lists(court_xy, min_size=1, max_size=20))
def test_chair_round_trip_through_h(points):
    xy = np.asarray(points)
    uv = chair_to_image(CAMERA.H, xy)
    back = image_to_court(CAMERA.H, uv)
    np.testing.assert_allclose(back, xy, atol=1e-6)


@settings(max_examples=200, deadline=None)
@given(st.lists(court_xy, min_size=1, max_size=20))
def test_ball_on_ground_agrees_with_chair_warp(points):
    # A ball resting on the court is a ground point: P and H must agree on its pixel.
    xy = np.asarray(points)
    xyz = np.column_stack([xy, np.zeros(len(xy))])
    np.testing.assert_allclose(
        ball_to_image(CAMERA.P, xyz), chair_to_image(CAMERA.H, xy), atol=1e-6
    )


@settings(max_examples=100, deadline=None)
@given(court_xy, st.floats(0.05, 4.0))
def test_airborne_ball_is_not_its_ground_shadow(xy, z):
    # An airborne ball projects above (smaller v) its shadow for a camera looking down.
    ball = ball_to_image(CAMERA.P, np.array([[xy[0], xy[1], z]]))
    shadow = chair_to_image(CAMERA.H, np.array([xy]))
    assert ball[0, 1] < shadow[0, 1]


def test_ball_pixels_match_the_camera_projection():
    xyz = np.array([[0.0, 0.0, 1.0], [3.0, 8.0, 2.0], [-4.0, -10.0, 0.5]])
    pinhole = CAMERA.P @ np.column_stack([xyz, np.ones(3)]).T
    np.testing.assert_allclose(ball_to_image(CAMERA.P, xyz), (pinhole[:2] / pinhole[2]).T)


def test_point_behind_camera_raises():
    behind = CAMERA.centre + (CAMERA.centre - np.array([0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="behind the camera"):
        ball_to_image(CAMERA.P, behind[None, :])


@pytest.mark.parametrize(
    ("fn", "matrix", "pts", "match"),
    [
        (chair_to_image, np.eye(3), np.zeros((3, 3)), "shape"),
        (chair_to_image, np.eye(3), np.array([[np.nan, 0.0]]), "NaN"),
        (image_to_court, np.zeros((3, 3)), np.zeros((2, 2)), "singular|invert"),
        (ball_to_image, np.eye(3), np.zeros((1, 3)), "shape"),
    ],
)
def test_bad_input_raises(fn, matrix, pts, match):
    with pytest.raises(ValueError, match=match):
        fn(matrix, pts)
