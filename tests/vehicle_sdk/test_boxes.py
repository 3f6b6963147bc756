import numpy as np

from vehicle_sdk.boxes import pairwise_iou


def test_pairwise_iou() -> None:
    iou = pairwise_iou(np.array([[0, 0, 10, 10.0]]), np.array([[0, 0, 10, 10.0], [5, 0, 15, 10], [20, 20, 30, 30]]))
    assert np.allclose(iou, [[1.0, 1 / 3, 0.0]])


def test_empty_sets_and_boxes_without_area_give_zeros_not_nan() -> None:
    assert pairwise_iou(np.zeros((0, 4)), np.array([[0, 0, 1, 1.0]])).shape == (0, 1)
    assert pairwise_iou(np.array([[0, 0, 0, 0.0]]), np.array([[0, 0, 0, 0.0]])).tolist() == [[0.0]]
