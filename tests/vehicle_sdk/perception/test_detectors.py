from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from vehicle_sdk.perception.detectors import PersonDetector, create_detector, non_max_suppression
from vehicle_sdk.perception.detectors.ssdlite import DetectorModelMissing, SsdLiteDetector, SsdLiteOptions
from vehicle_sdk.perception.detectors.yolo import POSE_CHANNELS, YoloOptions, decode, letterbox
from vehicle_sdk.perception.sources import VideoFileSource
from vehicle_sdk.perception.types import Detections, Frame


def _frames(path: Path, count: int) -> list[Frame]:
    with VideoFileSource(path) as source:
        return [f for f, _ in zip(source, range(count))]


def test_ssdlite_finds_the_walking_people_in_a_real_clip(real_clip: Path) -> None:
    detector = create_detector("ssdlite")
    assert isinstance(detector, PersonDetector)
    frames = _frames(real_clip, 35)
    counts = [len(detector.detect(f)) for f in frames[::5]]
    assert np.mean(counts) >= 1.0 and max(counts) <= 3
    found = detector.detect(frames[20])
    heights = found.xywh_px[:, 3]
    assert (heights > 100).all() and (found.confidence >= 0.15).all()  # people, not clutter


def test_ssdlite_with_tiles_finds_at_least_as_many(real_clip: Path) -> None:
    frame = _frames(real_clip, 21)[20]
    assert len(SsdLiteDetector(SsdLiteOptions(tiles=2)).detect(frame)) >= len(SsdLiteDetector().detect(frame))


def test_a_missing_converted_model_says_how_to_make_it(tmp_path: Path) -> None:
    with pytest.raises(DetectorModelMissing, match="setup_ssdlite"):
        SsdLiteDetector(SsdLiteOptions(model_path=tmp_path / "none.onnx"))


def test_non_max_suppression_keeps_the_best_of_overlapping_boxes() -> None:
    boxes = np.float32([[0, 0, 10, 10], [1, 1, 11, 11], [50, 50, 60, 60]])
    assert non_max_suppression(boxes, np.float32([0.5, 0.9, 0.7]), 0.5).tolist() == [1, 2]
    assert non_max_suppression(np.zeros((0, 4), np.float32), np.zeros(0, np.float32), 0.5).size == 0


def _pose_output(box=(100, 80, 40, 120), left=(110, 50), right=(90, 50), count: int = 20) -> np.ndarray:
    """A raw YOLO pose output [1, 56, N]: one confident person (cx, cy, w, h) = ``box`` (and a weaker
    duplicate), left shoulder visible, right shoulder barely."""
    raw = np.zeros((POSE_CHANNELS, count), np.float32)
    raw[:5, 0] = [*box, 0.9]
    raw[:5, 1] = [box[0] + 2, box[1] + 1, box[2], box[3], 0.8]
    keypoints = np.zeros((17, 3), np.float32)
    keypoints[5] = [*left, 0.95]
    keypoints[6] = [*right, 0.2]
    raw[5:, 0] = keypoints.ravel()
    return raw[None]


def test_yolo_pose_output_decodes_to_one_person_with_shoulders() -> None:
    xyxy, score, shoulders = decode(_pose_output(), YoloOptions())
    np.testing.assert_allclose(xyxy, [[80, 20, 120, 140]])
    np.testing.assert_allclose(score, [0.9])
    np.testing.assert_allclose(shoulders[0], [[110, 50, 0.95], [90, 50, 0.2]])


def test_yolo_detector_maps_back_from_the_letterbox(tmp_path: Path) -> None:
    """A constant-output ONNX model in the YOLO layout stands in for user weights."""
    size = 64
    output = _pose_output(box=(30, 35, 20, 10), left=(30, 32))
    graph = helper.make_graph(
        [helper.make_node("Constant", [], ["raw"], value=numpy_helper.from_array(output)),
         helper.make_node("Identity", ["raw"], ["output0"])],
        "yolo-stand-in",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, list(output.shape))],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, tmp_path / "yolo.onnx")
    detector = create_detector("yolo", model_path=tmp_path / "yolo.onnx")
    frame = Frame(0, 0, np.zeros((64, 128, 3), np.uint8))  # letterboxed: scale 0.5, pad y 16
    found = detector.detect(frame)
    np.testing.assert_allclose(found.xyxy_px, [[40, 28, 80, 48]])
    np.testing.assert_allclose(found.shoulders_px[0], [[60, 32, 0.95], [0, 0, 0]])  # weak shoulder dropped


def test_letterbox_pads_to_a_square() -> None:
    image, scale, pad = letterbox(np.zeros((50, 100, 3), np.uint8), 64)
    assert image.shape == (64, 64, 3) and scale == 0.64 and pad == (0, 16)


def test_recorded_detector_returns_the_rows_of_the_frame_and_nothing_elsewhere() -> None:
    rows = Detections([[0, 0, 5, 5]], [1.0], [4])
    detector = create_detector("recorded", per_frame={3: rows})
    assert detector.detect(Frame(3, 0, np.zeros((8, 8, 3), np.uint8))).track_id.tolist() == [4]
    assert len(detector.detect(Frame(4, 0, np.zeros((8, 8, 3), np.uint8)))) == 0
    with pytest.raises(ValueError):
        create_detector("hog")
