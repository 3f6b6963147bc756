"""Trackers: link per-frame person detections into tracks (one verb: ``update(detections) -> tracks``).

The default is roboflow ``trackers``' ByteTrack (Apache-2.0); its BoT-SORT is an option. Either can move its
predictions with the camera (:class:`CameraMotionCompensation`, off by default for ByteTrack: why, and what it is
worth on a moving dashcam, is in docs/perception.md). ``trackers`` declares the GUI build of
OpenCV as a dependency, so the Makefile installs it (and ``supervision``, whose ``Detections`` it speaks)
with ``--no-deps`` beside opencv-python-headless; their pure-Python needs (scipy, rich, ...) are ordinary
dependencies of this SDK. Short occlusion gaps are bridged later, in :mod:`vehicle_sdk.features`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

from vehicle_sdk.perception.camera_motion import background_flow, global_motion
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


@runtime_checkable
class SeesFrames(Protocol):
    """A tracker that also wants each frame's image and flow (camera-motion compensation); the front end calls
    :meth:`see` just before :meth:`Tracker.update` with the same frame."""

    def see(self, image_bgr: np.ndarray, flow: np.ndarray | None) -> None:
        """The frame at the detections' pixels (uint8 [H, W, 3]) and the dense flow from the previous frame to
        it (float32 [H, W, 2], px/frame; None on the first frame)."""
        ...


CAMERA_MOTION = ("none", "features", "flow", "flow-ring")
"""How a tracker moves its predictions with the camera: not at all; by the global affine transform of
``trackers``' CMC (corners tracked with sparse optical flow, RANSAC); by a global similarity fitted to the front
end's dense flow outside the boxes (:func:`vehicle_sdk.perception.camera_motion.global_motion`); or, per track,
by the median dense flow of the background ring around its box
(:func:`vehicle_sdk.perception.camera_motion.background_flow`)."""


class CameraMotionCompensation:
    """Moves tracklets' Kalman states by the camera's motion between two frames (before the tracker's own
    predict: both are linear in the state, so the order does not change the result)."""

    def __init__(self, mode: str = "none") -> None:
        if mode not in CAMERA_MOTION:
            raise ValueError(f"camera_motion must be one of {', '.join(CAMERA_MOTION)}, not {mode!r}")
        from trackers import CMC, CMCConfig  # noqa: PLC0415 - installed --no-deps by the Makefile, imported on use

        self.mode = mode
        self._cmc_type = CMC
        self._cmc = CMC(CMCConfig(method="sparseOptFlow", downscale=2)) if mode == "features" else None
        self._image: np.ndarray | None = None
        self._flow: np.ndarray | None = None
        self._gray: np.ndarray | None = None
        self._previous_gray: np.ndarray | None = None

    def see(self, image_bgr: np.ndarray, flow: np.ndarray | None) -> None:
        """Keep the frame's image and flow for the next :meth:`apply`."""
        self._image, self._flow = image_bgr, flow
        if self.mode == "flow":
            self._previous_gray, self._gray = self._gray, cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)

    def apply(self, tracklets: list, detections_xyxy_px: np.ndarray) -> None:
        """Warp ``tracklets`` (the package's, in previous-frame pixels) into the frame last seen; ``detections_xyxy_px``
        [N, 4] are masked out of the feature search. Does nothing for "none" or before a frame was seen."""
        if self.mode == "features" and self._image is not None:
            boxes = detections_xyxy_px if len(detections_xyxy_px) else None
            affine = self._cmc.estimate(self._image, boxes)  # type: ignore[union-attr]
            self._cmc_type.apply_batch(affine, tracklets)
        elif self.mode == "flow" and self._flow is not None and tracklets:
            boxes = np.array([t.get_state_bbox() for t in tracklets], np.float64).reshape(-1, 4)
            boxes = np.concatenate([boxes, np.asarray(detections_xyxy_px, np.float64).reshape(-1, 4)])
            self._cmc_type.apply_batch(global_motion(self._flow, boxes, self._previous_gray), tracklets)
        elif self.mode == "flow-ring" and self._flow is not None and tracklets:
            boxes = np.array([t.get_state_bbox() for t in tracklets], np.float64).reshape(-1, 4)
            for tracklet, shift in zip(tracklets, background_flow(self._flow, boxes)):
                self._cmc_type.apply_batch(np.array([[1.0, 0.0, shift[0]], [0.0, 1.0, shift[1]]]), [tracklet])
        self._image = self._flow = None

    def reset(self) -> None:
        """Forget the last frame (a new video)."""
        if self._cmc is not None:
            self._cmc.reset()
        self._image = self._flow = self._gray = self._previous_gray = None


def _to_theirs(sv: object, detections: Detections) -> object:
    """Our Detections as ``supervision.Detections`` (one class; ``data["row"]`` points back at our rows)."""
    return sv.Detections(  # type: ignore[attr-defined]
        xyxy=detections.xyxy_px.astype(np.float64).reshape(-1, 4),
        confidence=detections.confidence.astype(np.float64),
        class_id=np.zeros(len(detections), int),
        data={"row": np.arange(len(detections))},
    )


def _from_theirs(detections: Detections, tracked: object) -> Detections:
    """Our rows that the package's tracker linked, with its ids, sorted by id (unlinked rows dropped)."""
    if len(tracked) == 0:  # type: ignore[arg-type]
        return Detections.empty()
    ids = np.asarray(tracked.tracker_id)  # type: ignore[attr-defined]
    linked = ids != UNTRACKED
    picked = np.asarray(tracked.data["row"])[linked]  # type: ignore[attr-defined]
    order = np.argsort(ids[linked], kind="stable")
    return detections[picked[order]].with_track_ids(ids[linked][order])


@dataclass(frozen=True)
class ByteTrackOptions:
    """ByteTrack settings; the thresholds suit the default MoveNet and SSDLite detectors' low confidences on
    small or partly hidden people (chosen on the real clips and simulated moving-camera scenes, see
    docs/perception.md). ``camera_motion``: one of :data:`CAMERA_MOTION`."""

    frame_rate: float = 30.0
    lost_track_buffer_frames: int = 30
    track_activation_threshold: float = 0.25
    high_confidence_threshold: float = 0.25
    minimum_consecutive_frames: int = 2
    minimum_iou: float = 0.1
    camera_motion: str = "none"


class ByteTracker:
    """ByteTrack (Zhang et al. 2022) from roboflow ``trackers``, speaking :class:`Detections`."""

    def __init__(self, options: ByteTrackOptions | None = None) -> None:
        import supervision as sv  # noqa: PLC0415 - installed --no-deps by the Makefile, imported on use
        from trackers import ByteTrackTracker  # noqa: PLC0415

        self.options = options or ByteTrackOptions()
        self._sv = sv
        self._motion = CameraMotionCompensation(self.options.camera_motion)
        self._tracker = ByteTrackTracker(
            lost_track_buffer=self.options.lost_track_buffer_frames,
            frame_rate=self.options.frame_rate,
            track_activation_threshold=self.options.track_activation_threshold,
            minimum_consecutive_frames=self.options.minimum_consecutive_frames,
            minimum_iou_threshold=self.options.minimum_iou,
            high_conf_det_threshold=self.options.high_confidence_threshold,
        )

    def see(self, image_bgr: np.ndarray, flow: np.ndarray | None) -> None:
        self._motion.see(image_bgr, flow)

    def update(self, detections: Detections) -> Detections:
        self._motion.apply(self._tracker.tracks, detections.xyxy_px)
        return _from_theirs(detections, self._tracker.update(_to_theirs(self._sv, detections)))

    def reset(self) -> None:
        self._tracker.reset()
        self._motion.reset()


@dataclass(frozen=True)
class BoTSortOptions:
    """BoT-SORT settings (roboflow ``trackers``' IoU-only BoT-SORT: no appearance features).

    The package's defaults (activation 0.7, high confidence 0.6) would drop most of MoveNet's and the simulated
    detector's boxes, so the thresholds start at ByteTrack's. ``first_iou``/``second_iou``: the least fused
    similarity (IoU × confidence) of the high- and low-confidence associations. ``camera_motion``: one of
    :data:`CAMERA_MOTION`.
    """

    frame_rate: float = 30.0
    lost_track_buffer_frames: int = 30
    track_activation_threshold: float = 0.25
    high_confidence_threshold: float = 0.25
    minimum_consecutive_frames: int = 2
    first_iou: float = 0.2
    second_iou: float = 0.5
    camera_motion: str = "features"


class BoTSortTracker:
    """BoT-SORT (Aharon et al. 2022) from roboflow ``trackers``, with camera-motion compensation, speaking
    :class:`Detections`."""

    def __init__(self, options: BoTSortOptions | None = None) -> None:
        import supervision as sv  # noqa: PLC0415 - installed --no-deps by the Makefile, imported on use
        from trackers import BoTSORTTracker  # noqa: PLC0415

        self.options = options or BoTSortOptions()
        self._sv = sv
        self._motion = CameraMotionCompensation(self.options.camera_motion)
        self._tracker = BoTSORTTracker(
            lost_track_buffer=self.options.lost_track_buffer_frames,
            frame_rate=self.options.frame_rate,
            track_activation_threshold=self.options.track_activation_threshold,
            minimum_consecutive_frames=self.options.minimum_consecutive_frames,
            minimum_iou_threshold_first_assoc=self.options.first_iou,
            minimum_iou_threshold_second_assoc=self.options.second_iou,
            high_conf_det_threshold=self.options.high_confidence_threshold,
            enable_cmc=False,
        )

    def see(self, image_bgr: np.ndarray, flow: np.ndarray | None) -> None:
        self._motion.see(image_bgr, flow)

    def update(self, detections: Detections) -> Detections:
        self._motion.apply(self._tracker.tracks, detections.xyxy_px)
        return _from_theirs(detections, self._tracker.update(_to_theirs(self._sv, detections)))

    def reset(self) -> None:
        self._tracker.reset()
        self._motion.reset()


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


TRACKERS = {"bytetrack": ByteTracker, "botsort": BoTSortTracker, "recorded": RecordedTracks}


def create_tracker(name: str = "bytetrack", **options: object) -> Tracker:
    """A tracker by name: ``"bytetrack"`` (default), ``"botsort"`` or ``"recorded"``; options go to its options
    dataclass (``camera_motion`` for either of the first two, one of :data:`CAMERA_MOTION`)."""
    if name == "bytetrack":
        return ByteTracker(ByteTrackOptions(**options))  # type: ignore[arg-type]
    if name == "botsort":
        return BoTSortTracker(BoTSortOptions(**options))  # type: ignore[arg-type]
    if name == "recorded":
        return RecordedTracks()
    raise ValueError(f"unknown tracker {name!r}; choose from {sorted(TRACKERS)}")
