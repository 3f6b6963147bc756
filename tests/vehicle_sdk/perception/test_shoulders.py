import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vehicle_sdk.perception.shoulders import (
    BlazePoseShoulders,
    ShoulderEstimator,
    create_shoulder_estimator,
    landmark_model_path,
    square_crop_box,
)
from vehicle_sdk.perception.sources import VideoFileSource
from vehicle_sdk.perception.types import Detections, Frame

# The two walkers' boxes in frame 20 of face-demographics-walking.gif (480x270), from the YOLO11n-pose
# reference detector at 640 px (see docs/perception.md), rounded.
WALKERS_FRAME_20 = np.float32([[257, 91, 340, 268], [187, 112, 249, 261]])


def test_the_model_file_is_found_without_importing_mediapipe() -> None:
    code = (
        "import sys; from vehicle_sdk.perception.shoulders import landmark_model_path; "
        "p = landmark_model_path(); print(p.name, 'mediapipe' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.split()
    assert out == ["pose_landmark_full.tflite", "False"]
    assert landmark_model_path().stat().st_size > 1_000_000


def test_blazepose_puts_both_shoulders_on_real_walkers(real_clip: Path) -> None:
    with VideoFileSource(real_clip) as source:
        frame = [f for f, _ in zip(source, range(21))][20]
    estimator = create_shoulder_estimator("blazepose")
    assert isinstance(estimator, ShoulderEstimator)
    tracks = estimator.estimate(frame, Detections(WALKERS_FRAME_20, [0.9, 0.9], [1, 2]))
    shoulders = tracks.shoulders_px
    assert (shoulders[..., 2] > 0.5).all()
    for box, (left, right) in zip(WALKERS_FRAME_20, shoulders):
        assert box[0] < right[0] < left[0] < box[2]  # facing the camera: their left is on the image's right
        assert box[1] < left[1] < box[1] + 0.4 * (box[3] - box[1])  # upper part of the box
        assert 15 < left[0] - right[0] < 70


def test_an_empty_crop_gives_no_shoulders() -> None:
    frame = Frame(0, 0, np.zeros((200, 200, 3), np.uint8))
    tracks = BlazePoseShoulders().estimate(frame, Detections([[50, 20, 110, 180], [0, 0, 3, 3]], [1, 1], [1, 2]))
    assert not tracks.shoulders_px.any()


def test_square_crops_are_centred_and_scaled() -> None:
    np.testing.assert_allclose(square_crop_box(np.float32([[10, 0, 30, 100]]), 1.2), [[-40, -10, 80, 110]], atol=1e-4)


def test_keep_passes_recorded_shoulders_through() -> None:
    tracks = Detections([[0, 0, 4, 4]], [1], [1]).with_shoulders(np.ones((1, 2, 3)))
    assert create_shoulder_estimator("keep").estimate(Frame(0, 0, np.zeros((4, 4, 3), np.uint8)), tracks) is tracks
    with pytest.raises(ValueError):
        create_shoulder_estimator("openpose")
