"""The "recorded" detector: a recording folder's detections.txt, frame by frame."""

from __future__ import annotations

from vehicle_sdk.perception.types import Detections, Frame


class RecordedDetector:
    """Returns the recorded Detections of ``frame.index`` (none for frames without rows)."""

    def __init__(self, per_frame: dict[int, Detections]) -> None:
        self.per_frame = per_frame

    def detect(self, frame: Frame) -> Detections:
        return self.per_frame.get(frame.index, Detections.empty())
