"""Background flow around each person: what a moving camera adds, taken out of their superpixels."""

import numpy as np

from vehicle_sdk.perception.camera_motion import background_flow, compensate, global_motion


def test_the_ring_around_a_box_gives_the_camera_flow_not_the_persons() -> None:
    flow = np.zeros((120, 200, 2), np.float32)
    flow[..., 0] = 3.0  # the camera pans: everything moves 3 px right
    flow[..., 1] = np.linspace(-1.0, 1.0, 120)[:, None]  # and expands vertically
    flow[40:90, 90:110] = (-5.0, 2.0)  # the person moves on their own
    background = background_flow(flow, np.array([[90, 40, 110, 90.0]]))
    assert np.allclose(background[0, 0], 3.0)
    assert abs(background[0, 1] - np.linspace(-1, 1, 120)[65]) < 0.3


def test_a_box_with_no_free_ring_falls_back_on_the_frame_median() -> None:
    flow = np.full((60, 80, 2), 1.5, np.float32)
    boxes = np.array([[0, 0, 80, 30.0], [0, 30, 80, 60]])
    assert np.allclose(background_flow(flow, boxes), 0.0)
    flow_partly_free = flow.copy()
    assert np.allclose(background_flow(flow_partly_free, boxes[:1]), 1.5)


def test_compensate_subtracts_each_tracks_own_background() -> None:
    moved = compensate(np.array([7, 7, 9, 4]), np.array([[1.0, 1], [2, 2], [5, 5], [1, 1]], np.float32),
                       np.array([9, 7]), np.array([[5.0, 5], [1, 1]], np.float32))
    assert np.allclose(moved, [[0, 0], [1, 1], [0, 0], [1, 1]])


def test_global_motion_recovers_the_cameras_similarity_from_the_flow_outside_the_boxes() -> None:
    angle, scale = np.radians(1.0), 1.01
    camera = np.array([[scale * np.cos(angle), -scale * np.sin(angle), 3.0],
                       [scale * np.sin(angle), scale * np.cos(angle), -2.0]])
    ys, xs = np.mgrid[0:200, 0:320].astype(np.float64)
    points = np.stack([xs, ys, np.ones_like(xs)], axis=-1)
    flow = (points @ camera.T - points[..., :2]).astype(np.float32)
    flow[50:150, 100:140] = (12.0, 0.0)  # a person walking on their own
    np.testing.assert_allclose(global_motion(flow, np.array([[100, 50, 140, 150.0]])), camera, atol=1e-3)


def test_global_motion_is_the_identity_when_boxes_cover_the_frame() -> None:
    flow = np.full((80, 80, 2), 4.0, np.float32)
    assert np.array_equal(global_motion(flow, np.array([[0, 0, 80, 80.0]])), np.eye(2, 3))


def test_global_motion_ignores_flat_areas_whose_flow_is_not_to_be_trusted() -> None:
    gray = np.zeros((160, 240), np.uint8)
    gray[:80] = np.random.default_rng(5).integers(0, 255, (80, 240))  # textured facades above, a flat road below
    flow = np.zeros((160, 240, 2), np.float32)
    flow[:80] = (2.0, 0.0)  # the camera's true motion
    flow[60:] = (15.0, 4.0)  # a flat road: wrong, but coherent, and more of the frame than the texture
    np.testing.assert_allclose(global_motion(flow, np.zeros((0, 4)), gray)[:, 2], [2.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(global_motion(flow, np.zeros((0, 4)))[:, 2], [15.0, 4.0], atol=1e-3)  # without it
