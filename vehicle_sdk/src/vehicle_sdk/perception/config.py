"""What the front end is built from: :class:`FrontEndConfig` (plain values) and :func:`create_front_end`.

The commands' ``--detector``/``--shoulders``/``--tracker``/``--tracker-camera-motion``/``--detect-every``/
``--pose-every``/``--camera-motion``/``--working-size``/``--flow-preset``/``--flow-scale`` options are one
:class:`FrontEndConfig` (:meth:`FrontEndConfig.from_args`); :class:`vehicle_sdk.Vehicle` takes one in its options.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from vehicle_sdk.perception.detectors import DEFAULT_DETECTOR, PersonDetector, create_detector
from vehicle_sdk.perception.flow import WORKING_SIZE_PX, DenseFlow, DisFlowOptions
from vehicle_sdk.perception.pipeline import CAMERA_MOTION, FrontEnd, FrontEndOptions
from vehicle_sdk.perception.recording import Recording
from vehicle_sdk.perception.shoulders import KeepShoulders, ShoulderEstimator, create_shoulder_estimator
from vehicle_sdk.perception.trackers import CAMERA_MOTION as TRACKER_CAMERA_MOTION
from vehicle_sdk.perception.trackers import RecordedTracks, Tracker, create_tracker, needs_tracker

DETECTORS = ("auto", "movenet", "ssdlite", "yolo", "recorded")
SHOULDERS = ("auto", "blazepose", "keep")
TRACKERS = ("auto", "bytetrack", "botsort", "recorded")


@dataclass(frozen=True)
class FrontEndConfig:
    """Which perception stages to run, and how often.

    Attributes:
        detector: "auto" (a recording's ``detections.txt`` when it has one, else the SDK's default detector),
            "movenet", "ssdlite", "yolo" (needs ``yolo_model``) or "recorded" (a recording's detections).
        yolo_model: the YOLO-family ONNX file for ``detector="yolo"``.
        shoulders: "auto" (a recording's ``keypoints.csv`` or a pose-head detector's when there, else BlazePose),
            "blazepose" or "keep" (the detector's).
        tracker: "auto" (a recording's track ids when every recorded row has one, else ByteTrack), "bytetrack",
            "botsort" (BoT-SORT with the camera-motion compensation of roboflow ``trackers``) or "recorded".
        tracker_camera_motion: how ByteTrack or BoT-SORT move their predictions with the camera: "none", "features"
            (roboflow ``trackers``' CMC; 9–12 ms/frame here), "flow" (a similarity fitted to the front end's dense
            flow; 4–6 ms) or "flow-ring"; BoT-SORT's "auto" is "features", ByteTrack's "none" (see docs/perception.md).
        detect_every: run the detector on every n-th frame (between runs the flow carries the boxes).
        pose_every: run the shoulder model on each track every n-th frame.
        camera_motion: "none", or "subtract-background" for a camera on a moving vehicle.
        size_px: (width, height) every stage works at and the features are in (default the paper's 691x389;
            a larger size keeps more of a far person's pixels for the flow, at about the cost of its area).
        flow_preset: OpenCV DIS's preset ("ultrafast", "fast" or "medium"; docs/perception.md, "Dense optical flow").
        flow_scale: the flow is computed on frames enlarged by this factor (1–4) and returned at the working size.
        flow_scale_below_px: with ``flow_scale`` > 1, enlarge only crops around people shorter than this (working
            px), the rest at the working size; None enlarges the whole frame.
    """

    detector: str = "auto"
    yolo_model: Path | None = None
    shoulders: str = "auto"
    tracker: str = "auto"
    tracker_camera_motion: str = "auto"
    detect_every: int = 1
    pose_every: int = 1
    camera_motion: str = "none"
    size_px: tuple[int, int] = WORKING_SIZE_PX
    flow_preset: str = "ultrafast"
    flow_scale: float = 1.0
    flow_scale_below_px: float | None = None

    def __post_init__(self) -> None:
        for name, value, allowed in (("detector", self.detector, DETECTORS), ("shoulders", self.shoulders, SHOULDERS),
                                     ("tracker", self.tracker, TRACKERS),
                                     ("tracker_camera_motion", self.tracker_camera_motion,
                                      ("auto", *TRACKER_CAMERA_MOTION)),
                                     ("camera_motion", self.camera_motion, CAMERA_MOTION)):
            if value not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}, not {value!r}")
        if self.detect_every < 1 or self.pose_every < 1:
            raise ValueError("detect_every and pose_every must be at least 1")
        if len(self.size_px) != 2 or not all(isinstance(v, int) and v >= 16 for v in self.size_px):
            raise ValueError(f"the working size (--working-size) must be whole pixels, at least 16 each way, "
                             f"not {self.size_px!r}")
        self.flow_options()  # raises for an unknown preset or a scale out of range

    def flow_options(self) -> DisFlowOptions:
        """The dense flow's settings."""
        return DisFlowOptions(preset=self.flow_preset, scale=self.flow_scale,  # type: ignore[arg-type]
                              scale_people_below_px=self.flow_scale_below_px)

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> FrontEndConfig:
        """The config of a command's front-end options (``add_front_end_arguments``); absent ones take the defaults."""
        defaults = cls()
        return cls(**{name: getattr(args, name, getattr(defaults, name)) for name in cls.__dataclass_fields__})


def create_front_end(config: FrontEndConfig, recording: Recording | None, fps: float) -> tuple[FrontEnd, dict[str, str]]:
    """The front end ``config`` calls for over ``recording`` (or a camera: None) at ``fps``, and the names of the
    stages chosen (for a feature cache's meta). Raises ValueError for a choice the source cannot serve."""
    recorded = recording is not None and recording.detections is not None
    detector_name = config.detector if config.detector != "auto" else ("recorded" if recorded else DEFAULT_DETECTOR)
    detector: PersonDetector
    if detector_name == "recorded":
        if not recorded:
            raise ValueError("--detector recorded needs a recording folder with detections.txt")
        detector = create_detector("recorded", per_frame=recording.detections)
    elif detector_name == "yolo":
        if config.yolo_model is None:
            raise ValueError("--detector yolo needs --yolo-model")
        detector = create_detector("yolo", model_path=config.yolo_model)
    else:
        detector = create_detector(detector_name)
    tracker: Tracker
    if config.tracker == "recorded" and (detector_name != "recorded" or needs_tracker(recording.detections)):
        raise ValueError("--tracker recorded needs recorded detections that all carry a track id")
    if detector_name == "recorded" and config.tracker in ("auto", "recorded") and not needs_tracker(recording.detections):
        tracker, tracker_name = RecordedTracks(), "recorded"
    else:
        tracker_name = "botsort" if config.tracker == "botsort" else "bytetrack"
        compensation = config.tracker_camera_motion
        if compensation == "auto":
            compensation = "features" if tracker_name == "botsort" else "none"
        tracker = create_tracker(tracker_name, frame_rate=fps, camera_motion=compensation)
        if compensation != "none":
            tracker_name = f"{tracker_name}+{compensation}"
    shoulders_name = config.shoulders
    if shoulders_name == "auto":
        keypoints = detector_name == "recorded" and recording.has_keypoints
        shoulders_name = "keep" if keypoints or detector_name == "yolo" else "blazepose"
    shoulders: ShoulderEstimator = KeepShoulders() if shoulders_name == "keep" else create_shoulder_estimator("blazepose")
    if tracker_name == "recorded" and config.detect_every != 1:
        raise ValueError("recorded tracks are used on every frame: --detect-every must be 1")
    front_end = FrontEnd(detector, tracker, shoulders,
                         FrontEndOptions(size_px=tuple(config.size_px), detect_every=config.detect_every,
                                         pose_every=config.pose_every, camera_motion=config.camera_motion),
                         flow=DenseFlow(config.flow_options()))
    return front_end, {"detector": detector_name, "tracker": tracker_name, "shoulders": shoulders_name,
                       "camera_motion": front_end.options.camera_motion,
                       "working_size": "{}x{}".format(*front_end.options.size_px), "flow_preset": config.flow_preset,
                       "flow_scale": f"{config.flow_scale:g}"
                       + ("" if config.flow_scale_below_px is None else f" below {config.flow_scale_below_px:g} px")}
