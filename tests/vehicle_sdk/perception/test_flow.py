import numpy as np
import pytest
import cv2

from vehicle_sdk.perception.flow import (
    DenseFlow,
    DisFlowOptions,
    FlowError,
    mean_flow_per_label,
    resize_to_working,
)


def _texture(height: int = 120, width: int = 160, seed: int = 0) -> np.ndarray:
    noise = np.random.default_rng(seed).uniform(0, 255, (height, width)).astype(np.float32)
    return cv2.GaussianBlur(noise, (0, 0), 2.0).clip(0, 255).astype(np.uint8)


def _shift(image: np.ndarray, dx: float, dy: float) -> np.ndarray:
    matrix = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(image, matrix, image.shape[::-1], borderMode=cv2.BORDER_REFLECT)


@pytest.mark.parametrize("preset", ["ultrafast", "fast", "medium"])
def test_a_known_translation_is_recovered_in_pixels_per_frame(preset: str) -> None:
    prev = _texture()
    flow = DenseFlow(DisFlowOptions(preset=preset)).compute(prev, _shift(prev, 3.0, -2.0))
    assert flow.shape == (120, 160, 2) and flow.dtype == np.float32
    interior = flow[20:-20, 20:-20].reshape(-1, 2)
    np.testing.assert_allclose(np.median(interior, axis=0), [3.0, -2.0], atol=0.3)



@pytest.mark.parametrize("scale", [1.5, 2.0])
def test_an_enlarged_flow_comes_back_at_the_frames_size_in_their_pixels(scale: float) -> None:
    prev = _texture()
    flow = DenseFlow(DisFlowOptions(scale=scale)).compute(prev, _shift(prev, 3.0, -2.0))
    assert flow.shape == (120, 160, 2) and flow.dtype == np.float32
    np.testing.assert_allclose(np.median(flow[20:-20, 20:-20].reshape(-1, 2), axis=0), [3.0, -2.0], atol=0.3)
    for bad in (0.5, 5.0, float("nan")):
        with pytest.raises(ValueError, match="scale"):
            DisFlowOptions(scale=bad)


def test_only_small_people_get_the_enlarged_flow() -> None:
    background, block = _texture(), _texture(40, 20, seed=3)
    prev, gray = background.copy(), background.copy()
    prev[40:80, 60:80] = block
    gray[40:80, 63:83] = block  # the block moved 3 px to the right
    plain = DenseFlow().compute(prev, gray)
    flow = DenseFlow(DisFlowOptions(scale=2.0, scale_people_below_px=50))
    box = np.array([[60.0, 40, 80, 80]])
    refined = flow.compute_around_people(prev, gray, box)
    np.testing.assert_array_equal(flow.compute(prev, gray), plain)  # nobody given: the frame's own flow
    np.testing.assert_array_equal(flow.compute_around_people(prev, gray, box * [1, 0.5, 1, 2]), plain)  # too tall
    assert not np.array_equal(refined[30:90, 55:85], plain[30:90, 55:85])
    np.testing.assert_array_equal(refined[:25], plain[:25])  # outside the grown box the frame's own flow stays
    np.testing.assert_allclose(np.median(refined[45:75, 64:76].reshape(-1, 2), axis=0), [3.0, 0.0], atol=0.5)


def test_tiny_boxes_or_boxes_out_of_the_frame_neither_fail_nor_touch_the_rest() -> None:
    prev = _texture()
    gray = _shift(prev, 1.0, 0.0)
    plain = DenseFlow().compute(prev, gray)
    flow = DenseFlow(DisFlowOptions(scale=1.2, scale_people_below_px=60))
    boxes = np.array([[100.0, 100, 104, 104], [-4, -4, 4, 4], [np.nan, 0, 10, 10], [50, 50, 40, 60], [150, 110, 400, 300]])
    out = flow.compute_around_people(prev, gray, boxes)
    assert out.shape == plain.shape and np.isfinite(out).all()
    np.testing.assert_array_equal(out[20:90, 20:90], plain[20:90, 20:90])  # away from every box
    for bad in ({"scale": 2.0, "scale_people_below_px": 0}, {"scale": 1.0, "scale_people_below_px": 60}):
        with pytest.raises(ValueError, match="--flow-scale-below"):
            DisFlowOptions(**bad)


def test_identical_frames_give_zero_flow_and_bgr_is_accepted() -> None:
    gray = _texture()
    bgr = cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
    flow = DenseFlow().compute(bgr, bgr)
    assert np.abs(flow).max() < 0.05


def test_mismatched_or_non_uint8_frames_raise_a_typed_error() -> None:
    flow = DenseFlow()
    with pytest.raises(FlowError):
        flow.compute(_texture(), _texture(100, 160))
    with pytest.raises(FlowError):
        flow.compute(_texture().astype(np.float32), _texture().astype(np.float32))
    with pytest.raises(ValueError):
        DenseFlow(DisFlowOptions(preset="warp"))  # type: ignore[arg-type]


def test_tiny_frames_give_a_zero_field() -> None:
    tiny = np.zeros((4, 6), np.uint8)
    assert DenseFlow().compute(tiny, tiny).shape == (4, 6, 2)


def test_resize_to_working_gives_the_default_691x389() -> None:
    assert resize_to_working(np.zeros((432, 768, 3), np.uint8)).shape == (389, 691, 3)


def test_mean_flow_per_label_averages_and_ignores_negative_labels() -> None:
    flow = np.zeros((2, 3, 2), np.float32)
    flow[..., 0] = [[1, 3, 9], [0, 0, 0]]
    flow[..., 1] = [[2, 2, 9], [4, 4, 4]]
    labels = np.array([[0, 0, -1], [1, 1, 1]])
    means = mean_flow_per_label(flow, labels, 3)
    np.testing.assert_allclose(means, [[2, 2], [0, 4], [0, 0]])
