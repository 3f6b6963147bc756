"""Temporal confirmation around any detector: unsure detections must be seen again before they count.

A detection at or above ``confident`` passes at once; one below it (but above the wrapped detector's own
floor) passes only when it overlaps, at IoU ≥ ``min_iou``, one of the previous call's detections (sure or
unsure). This lets a detector run at a low confidence floor for recall while one-frame flickers are dropped.
On the real clips it bought little (docs/perception.md): the false positives that remain are steady ones.
"""

from __future__ import annotations

import numpy as np

from vehicle_sdk.boxes import pairwise_iou
from vehicle_sdk.perception.detectors import PersonDetector
from vehicle_sdk.perception.types import Detections, Frame


class TemporalConfirmation:
    """A :class:`~vehicle_sdk.perception.detectors.PersonDetector` that confirms ``detector``'s unsure
    detections with the previous call's."""

    def __init__(self, detector: PersonDetector, confident: float, min_iou: float = 0.3) -> None:
        self.detector = detector
        self.confident = confident
        self.min_iou = min_iou
        self._previous = np.zeros((0, 4), np.float32)

    def reset(self) -> None:
        """Forget the previous frame (a new clip)."""
        self._previous = np.zeros((0, 4), np.float32)

    def detect(self, frame: Frame) -> Detections:
        found = self.detector.detect(frame)
        keep = found.confidence >= self.confident
        if len(self._previous) and len(found):
            keep |= pairwise_iou(found.xyxy_px, self._previous).max(axis=1) >= self.min_iou
        self._previous = found.xyxy_px
        return found[keep]
