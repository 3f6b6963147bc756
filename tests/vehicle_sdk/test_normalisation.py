import numpy as np
import pytest

from vehicle_sdk.normalisation import BODY_HEIGHT_RULE, PIXEL_RULE, offset_scale, visual_inputs


def test_body_height_rule_makes_flow_independent_of_distance():
    # The same body motion seen twice as near: twice the pixels and twice the box.
    flow_far = np.full((1, 3, 2), 1.5, np.float32)
    box_far = np.tile(np.array([60.0, 25.0], np.float32), (1, 3, 1))
    shoulders_far = np.full((1, 3, 4), 6.0, np.float32)
    divisors = (np.ones(2), np.ones(4), np.ones(2))
    far = visual_inputs(BODY_HEIGHT_RULE, flow_far, shoulders_far, box_far, *divisors)
    near = visual_inputs(BODY_HEIGHT_RULE, 2 * flow_far, 2 * shoulders_far, 2 * box_far, *divisors)
    np.testing.assert_allclose(near[0], far[0])
    np.testing.assert_allclose(near[1], far[1])
    np.testing.assert_allclose(far[0], 1.5 / 60.0)
    np.testing.assert_allclose(near[2], 2 * far[2])  # box size stays in pixels


def test_frames_without_a_box_stay_zero_and_finite():
    box = np.array([[[0.0, 0.0], [0.5, 0.3], [40.0, 20.0]]], np.float32)
    scale = offset_scale(BODY_HEIGHT_RULE, box)
    np.testing.assert_allclose(scale[0, :, 0], [0.0, 0.0, 1 / 40.0])
    flow, shoulders, _ = visual_inputs(BODY_HEIGHT_RULE, np.ones((1, 3, 2)), np.ones((1, 3, 4)), box,
                                       np.array([0.5, 0.5]), np.ones(4), np.ones(2))
    assert np.isfinite(flow).all() and np.isfinite(shoulders).all()
    np.testing.assert_allclose(flow[0, :, 0], [0.0, 0.0, 2 / 40.0])


def test_pixel_rule_only_divides_and_unknown_rules_are_refused():
    box = np.full((2, 5, 2), 80.0, np.float32)
    np.testing.assert_array_equal(offset_scale(PIXEL_RULE, box), np.ones((2, 5, 1)))
    flow, _, size = visual_inputs(PIXEL_RULE, np.full((2, 5, 2), 3.0), np.zeros((2, 5, 4)), box,
                                  np.array([3.0, 1.5]), np.ones(4), np.array([80.0, 40.0]))
    np.testing.assert_allclose(flow[..., 1], 2.0)
    np.testing.assert_allclose(size[..., 1], 2.0)
    assert flow.dtype == np.float32
    with pytest.raises(ValueError, match="unknown normalisation rule"):
        offset_scale("input * 2", box)
