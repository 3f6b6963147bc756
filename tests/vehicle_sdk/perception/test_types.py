import numpy as np
import pytest

from vehicle_sdk.perception.types import UNTRACKED, Detections


def test_from_xywh_round_trips_and_defaults_to_untracked_without_shoulders() -> None:
    found = Detections.from_xywh([[10, 20, 30, 60]], [0.9])
    np.testing.assert_allclose(found.xyxy_px, [[10, 20, 40, 80]])
    np.testing.assert_allclose(found.xywh_px, [[10, 20, 30, 60]])
    np.testing.assert_allclose(found.centre_px, [[25, 50]])
    assert found.track_id.tolist() == [UNTRACKED]
    assert found.shoulders_px.shape == (1, 2, 3) and not found.shoulders_px.any()


def test_arrays_that_disagree_raise() -> None:
    with pytest.raises(ValueError):
        Detections(np.zeros((2, 4)), np.zeros(3))


def test_masking_scaling_clipping_and_concatenation_keep_rows_parallel() -> None:
    found = Detections(
        [[0, 0, 10, 20], [-5, -5, -1, -1], [50, 50, 70, 90]], [0.5, 0.6, 0.7], [1, 2, 3],
        np.arange(18, dtype=np.float32).reshape(3, 2, 3),
    )
    clipped = found.clipped(60, 60)
    assert clipped.track_id.tolist() == [1, 3]
    np.testing.assert_allclose(clipped.xyxy_px[1], [50, 50, 60, 60])
    scaled = found[np.array([True, False, False])].scaled(2.0, 0.5)
    np.testing.assert_allclose(scaled.xyxy_px, [[0, 0, 20, 10]])
    np.testing.assert_allclose(scaled.shoulders_px[0, :, :2], [[0, 0.5], [6, 2]])
    np.testing.assert_allclose(scaled.shoulders_px[0, :, 2], [2, 5])
    both = Detections.concatenate([found[:1], found[2:]])
    assert both.track_id.tolist() == [1, 3] and len(Detections.concatenate([])) == 0
