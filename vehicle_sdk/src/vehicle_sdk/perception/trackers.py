"""Trackers: link per-frame person detections into tracks (one verb: ``update(detections) -> tracks``).

The default is roboflow ``trackers``' ByteTrack (Apache-2.0). ``trackers`` declares the GUI build of
OpenCV as a dependency, so the Makefile installs it (and ``supervision``, whose ``Detections`` it speaks)
with ``--no-deps`` beside opencv-python-headless; their pure-Python needs (scipy, rich, ...) are ordinary
dependencies of this SDK. Short occlusion gaps are bridged later, in :mod:`vehicle_sdk.features`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from vehicle_sdk.perception.types import UNTRACKED, Detections


@runtime_checkable
class Tracker(Protocol):
    """Anything that links detections over frames."""

    def update(self, detections: Detections) -> Detections:
        """Detections of the next frame in, the tracked ones out (``track_id`` ≥ 0; unlinked rows dropped)."""
        ...

    def reset(self) -> None:
        """Forget every track (a new video or scene)."""
        ...


@dataclass(frozen=True)
class ByteTrackOptions:
    """ByteTrack settings; the thresholds suit the default SSDLite detector's low confidences on small or
    partly hidden people (chosen on the real clips, see docs/perception.md)."""

    frame_rate: float = 30.0
    lost_track_buffer_frames: int = 30
    track_activation_threshold: float = 0.25
    high_confidence_threshold: float = 0.25
    minimum_consecutive_frames: int = 2
    minimum_iou: float = 0.1


class ByteTracker:
    """ByteTrack (Zhang et al. 2022) from roboflow ``trackers``, speaking :class:`Detections`."""

    def __init__(self, options: ByteTrackOptions | None = None) -> None:
        import supervision as sv  # noqa: PLC0415 - installed --no-deps by the Makefile, imported on use
        from trackers import ByteTrackTracker  # noqa: PLC0415

        self.options = options or ByteTrackOptions()
        self._sv = sv
        self._tracker = ByteTrackTracker(
            lost_track_buffer=self.options.lost_track_buffer_frames,
            frame_rate=self.options.frame_rate,
            track_activation_threshold=self.options.track_activation_threshold,
            minimum_consecutive_frames=self.options.minimum_consecutive_frames,
            minimum_iou_threshold=self.options.minimum_iou,
            high_conf_det_threshold=self.options.high_confidence_threshold,
        )

    def update(self, detections: Detections) -> Detections:
        rows = np.arange(len(detections))
        theirs = self._sv.Detections(
            xyxy=detections.xyxy_px.astype(np.float64).reshape(-1, 4),
            confidence=detections.confidence.astype(np.float64),
            class_id=np.zeros(len(detections), int),
            data={"row": rows},
        )
        tracked = self._tracker.update(theirs)
        if len(tracked) == 0:
            return Detections.empty()
        linked = np.asarray(tracked.tracker_id) != UNTRACKED
        picked = np.asarray(tracked.data["row"])[linked]
        ids = np.asarray(tracked.tracker_id)[linked]
        order = np.argsort(ids, kind="stable")
        return detections[picked[order]].with_track_ids(ids[order])

    def reset(self) -> None:
        self._tracker.reset()


class RecordedTracks:
    """Pass-through for detections that already carry track ids (a recording's detections.txt with ids).

    Rows with id -1 are dropped: a folder that mixes tracked and untracked rows should be run through a
    real tracker instead (see :func:`needs_tracker`).
    """

    def update(self, detections: Detections) -> Detections:
        return detections[detections.track_id != UNTRACKED]

    def reset(self) -> None:
        """Nothing is held."""


def needs_tracker(per_frame: dict[int, Detections]) -> bool:
    """True when any recorded row is untracked (id -1), so the SDK's tracker must link them."""
    return any((d.track_id == UNTRACKED).any() for d in per_frame.values())


TRACKERS = {"bytetrack": ByteTracker, "recorded": RecordedTracks}


def create_tracker(name: str = "bytetrack", **options: object) -> Tracker:
    """A tracker by name: ``"bytetrack"`` (default) or ``"recorded"``; options go to its options dataclass."""
    if name == "bytetrack":
        return ByteTracker(ByteTrackOptions(**options))  # type: ignore[arg-type]
    if name == "recorded":
        return RecordedTracks()
    raise ValueError(f"unknown tracker {name!r}; choose from {sorted(TRACKERS)}")
