"""Shoulder keypoints per tracked person (one verb: ``estimate(frame, tracks) -> tracks with shoulders``).

The default runs the BlazePose landmark model (``pose_landmark_full.tflite``, Apache-2.0) that ships in the
``mediapipe==0.10.14`` wheel, on a square crop around each box, with ``ai-edge-litert``. The file is found
with importlib without importing mediapipe: mediapipe's own pins (protobuf < 5, jax, a second OpenCV) must
not enter this environment, so the Makefile installs the wheel with ``--no-deps`` for its files only.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

from vehicle_sdk.perception.types import Detections, Frame

LANDMARK_MODEL = "modules/pose_landmark/pose_landmark_full.tflite"
BLAZEPOSE_LEFT_SHOULDER, BLAZEPOSE_RIGHT_SHOULDER = 11, 12
INPUT_PX = 256


class PoseModelMissing(FileNotFoundError):
    """The BlazePose landmark model is not installed (pip install --no-deps mediapipe==0.10.14; make setup does)."""


@runtime_checkable
class ShoulderEstimator(Protocol):
    """Anything that fills ``shoulders_px`` of tracked people."""

    def estimate(self, frame: Frame, tracks: Detections) -> Detections:
        """``tracks`` with ``shoulders_px`` [N, 2, 3] (left, right; x_px, y_px, confidence) in frame pixels."""
        ...


def landmark_model_path() -> Path:
    """The BlazePose landmark .tflite inside the installed mediapipe wheel (mediapipe is not imported)."""
    spec = importlib.util.find_spec("mediapipe")
    if spec is None or not spec.submodule_search_locations:
        raise PoseModelMissing("mediapipe==0.10.14 is not installed: pip install --no-deps mediapipe==0.10.14")
    path = Path(next(iter(spec.submodule_search_locations))) / LANDMARK_MODEL
    if not path.is_file():
        raise PoseModelMissing(f"{path} is missing (only mediapipe 0.10.14 ships the .tflite files)")
    return path


def square_crop_box(xyxy_px: np.ndarray, scale: float) -> np.ndarray:
    """float32 [N, 4] square boxes around each box centre, side ``scale`` × the longer box side."""
    centre = (xyxy_px[:, :2] + xyxy_px[:, 2:]) / 2
    half = scale * np.max(xyxy_px[:, 2:] - xyxy_px[:, :2], axis=1, keepdims=True) / 2
    return np.concatenate([centre - half, centre + half], axis=1).astype(np.float32)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1 / (1 + np.exp(-x))


@dataclass(frozen=True)
class BlazePoseOptions:
    """Settings of :class:`BlazePoseShoulders`.

    Attributes:
        crop_scale: crop side over the box's longer side (BlazePose wants the whole body with a margin).
        min_visibility: shoulders less visible than this are reported absent (0, 0, 0).
        min_presence: crops whose pose-presence score is below this give no shoulders at all.
        threads: LiteRT threads.
    """

    crop_scale: float = 1.25
    min_visibility: float = 0.5
    min_presence: float = 0.5
    threads: int = 1


class BlazePoseShoulders:
    """The default :class:`ShoulderEstimator`: BlazePose landmarks on a square crop per person."""

    def __init__(self, options: BlazePoseOptions | None = None, model_path: Path | None = None) -> None:
        from ai_edge_litert.interpreter import Interpreter  # noqa: PLC0415 - heavy import kept off the module path

        self.options = options or BlazePoseOptions()
        self._interpreter = Interpreter(model_path=str(model_path or landmark_model_path()), num_threads=self.options.threads)
        self._interpreter.allocate_tensors()
        self._input = self._interpreter.get_input_details()[0]["index"]
        outputs = {tuple(d["shape"]): d["index"] for d in self._interpreter.get_output_details()}
        self._landmarks = outputs[(1, 195)]
        self._presence = outputs[(1, 1)]

    def landmarks(self, crop_rgb: np.ndarray) -> tuple[np.ndarray, float]:
        """BlazePose on one 256x256 RGB uint8 crop: (float32 [39, 5] in crop px, pose-presence probability)."""
        self._interpreter.set_tensor(self._input, (crop_rgb.astype(np.float32) / 255)[None])
        self._interpreter.invoke()
        landmarks = self._interpreter.get_tensor(self._landmarks).reshape(39, 5)
        # The pose-presence output is already a probability; the landmarks' visibilities are logits.
        presence = float(self._interpreter.get_tensor(self._presence)[0, 0])
        return landmarks, presence

    def estimate(self, frame: Frame, tracks: Detections) -> Detections:
        shoulders = np.zeros((len(tracks), 2, 3), np.float32)
        rgb = cv2.cvtColor(frame.image_bgr, cv2.COLOR_BGR2RGB)
        for row, (x0, y0, x1, y1) in enumerate(square_crop_box(tracks.xyxy_px, self.options.crop_scale)):
            side = x1 - x0
            if side < 8:
                continue
            scale = INPUT_PX / side
            # An affine warp crops and scales in one step and pads with black beyond the frame edges.
            warp = np.float32([[scale, 0, -x0 * scale], [0, scale, -y0 * scale]])
            crop = cv2.warpAffine(rgb, warp, (INPUT_PX, INPUT_PX), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0))
            landmarks, presence = self.landmarks(crop)
            if presence < self.options.min_presence:
                continue
            for side_index, landmark in enumerate((BLAZEPOSE_LEFT_SHOULDER, BLAZEPOSE_RIGHT_SHOULDER)):
                x, y, _, visibility, _ = landmarks[landmark]
                confidence = float(_sigmoid(visibility))
                if confidence >= self.options.min_visibility:
                    shoulders[row, side_index] = (x0 + x / scale, y0 + y / scale, confidence)
        return tracks.with_shoulders(shoulders)


class KeepShoulders:
    """For tracks whose shoulders came with them (a recording's keypoints.csv, or a pose-head detector)."""

    def estimate(self, frame: Frame, tracks: Detections) -> Detections:
        return tracks


def create_shoulder_estimator(name: str = "blazepose", **options: object) -> ShoulderEstimator:
    """``"blazepose"`` (default) or ``"keep"`` (shoulders already on the tracks)."""
    if name == "blazepose":
        return BlazePoseShoulders(BlazePoseOptions(**options))  # type: ignore[arg-type]
    if name == "keep":
        return KeepShoulders()
    raise ValueError(f"unknown shoulder estimator {name!r}; choose from ['blazepose', 'keep']")
