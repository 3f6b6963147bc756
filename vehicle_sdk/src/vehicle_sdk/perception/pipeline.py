"""The perception front end: frame in, tracked people with shoulders and superpixel flows out.

    frame (any size) -> working size (691x389 by default) -> person detector (every ``detect_every`` frames; between
    them the last detections are carried by the flow) -> tracker -> shoulders (each track every ``pose_every``
    frames, tracks taking turns; between turns a track keeps its shoulders' offsets from the box centre)
    -> DIS flow (given the previous frame's boxes when it spends more on people) -> temporal superpixels per track

Each stage is a protocol (see its module), so tests and recordings can swap any of them. Every frame's
output is also appended to a :class:`~vehicle_sdk.features.PerceptionLog`, which
:func:`vehicle_sdk.features.window_features` cuts into windows.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from types import TracebackType

import cv2
import numpy as np

from vehicle_sdk.features import PerceptionLog, PerceptionLogBuilder
from vehicle_sdk.perception.camera_motion import background_flow, compensate
from vehicle_sdk.perception.detectors import PersonDetector
from vehicle_sdk.perception.flow import WORKING_SIZE_PX, DenseFlow, FlowBackend, SeesPeople, resize_to_working
from vehicle_sdk.perception.shoulders import ShoulderEstimator
from vehicle_sdk.perception.trackers import SeesFrames, Tracker
from vehicle_sdk.perception.tsp import SuperpixelFrame, TemporalSuperpixels
from vehicle_sdk.perception.types import Detections, Frame

STAGES = ("resize", "detect", "track", "shoulders", "flow", "superpixels")
CAMERA_MOTION = ("none", "subtract-background")


@dataclass(frozen=True)
class FrontEndOptions:
    """How often the costly stages run, and at what size.

    Attributes:
        size_px: (width, height) everything is computed at; features are in these pixels.
        detect_every: run the detector on every n-th frame (1 = every frame).
        pose_every: run the shoulder model on each track every n-th frame (tracks take turns).
        camera_motion: "none" keeps superpixel flows as measured; "subtract-background" takes the median flow of
            the background around each person out of their superpixels' flows
            (:mod:`vehicle_sdk.perception.camera_motion`), for a camera on a moving vehicle.
    """

    size_px: tuple[int, int] = WORKING_SIZE_PX
    detect_every: int = 1
    pose_every: int = 1
    camera_motion: str = "none"


@dataclass(frozen=True)
class FrameResult:
    """One frame through the front end.

    Attributes:
        frame_index: 0-based index in the log.
        utc_ns: the frame's UTC time, ns.
        image_bgr: the frame at the working size (for drawing).
        tracks: tracked people in working px, with shoulders.
        superpixels: the frame's superpixel flows and per-track label grids.
        stage_ms: wall time of each stage in ms (those that ran).
    """

    frame_index: int
    utc_ns: int
    image_bgr: np.ndarray
    tracks: Detections
    superpixels: SuperpixelFrame
    stage_ms: dict[str, float] = field(default_factory=dict)


def shift_by_flow(detections: Detections, flow: np.ndarray) -> Detections:
    """Boxes (and shoulders) moved by the median flow inside each box: how a tracker bridges frames
    without detections. ``flow`` float32 [H, W, 2] from the previous frame to this one."""
    height, width = flow.shape[:2]
    xyxy = detections.xyxy_px.copy()
    shoulders = detections.shoulders_px.copy()
    for row, (x0, y0, x1, y1) in enumerate(detections.xyxy_px.astype(int)):
        x0, x1 = max(x0, 0), min(max(x1, x0 + 1), width)
        y0, y1 = max(y0, 0), min(max(y1, y0 + 1), height)
        if x1 <= x0 or y1 <= y0:
            continue
        motion = np.median(flow[y0:y1, x0:x1].reshape(-1, 2), axis=0)
        xyxy[row] += np.tile(motion, 2)
        found = shoulders[row, :, 2] > 0
        shoulders[row, found, :2] += motion
    return Detections(xyxy, detections.confidence, detections.track_id, shoulders)


class FrontEnd:
    """The per-frame perception front end; owns its stages and the growing :class:`PerceptionLog`."""

    def __init__(
        self,
        detector: PersonDetector,
        tracker: Tracker,
        shoulders: ShoulderEstimator,
        options: FrontEndOptions | None = None,
        flow: FlowBackend | None = None,
        superpixels: TemporalSuperpixels | None = None,
    ) -> None:
        self.options = options or FrontEndOptions()
        if self.options.detect_every < 1 or self.options.pose_every < 1:
            raise ValueError("detect_every and pose_every must be at least 1")
        if self.options.camera_motion not in CAMERA_MOTION:
            raise ValueError(f"camera_motion must be one of {CAMERA_MOTION}")
        self.detector = detector
        self.tracker = tracker
        self.shoulders = shoulders
        self.flow = flow or DenseFlow()
        self.superpixels = superpixels or TemporalSuperpixels()
        self._log = PerceptionLogBuilder(self.options.size_px)
        self._previous_gray: np.ndarray | None = None
        self._previous_detections = Detections.empty()
        self._shoulder_offsets: dict[int, np.ndarray] = {}
        self._count = 0

    def process(self, frame: Frame) -> FrameResult:
        """Run every stage on ``frame`` (frames must come in capture order)."""
        timings: dict[str, float] = {}
        clock = time.perf_counter()

        def lap(stage: str) -> None:
            nonlocal clock
            now = time.perf_counter()
            timings[stage] = (now - clock) * 1e3
            clock = now

        index = self._count
        source_width, source_height = frame.size_px
        image = resize_to_working(frame.image_bgr, self.options.size_px)
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        working = Frame(frame.index, frame.utc_ns, image)
        lap("resize")

        if self._previous_gray is None:
            flow = None
        elif isinstance(self.flow, SeesPeople):
            flow = self.flow.compute_around_people(self._previous_gray, gray, self._previous_detections.xyxy_px)
        else:
            flow = self.flow.compute(self._previous_gray, gray)
        lap("flow")

        if index % self.options.detect_every == 0 or flow is None:
            detections = self.detector.detect(frame)
            width, height = self.options.size_px
            detections = detections.scaled(width / source_width, height / source_height)
            lap("detect")
        else:
            # The tracker is fed every frame: between detector runs, the last detections carried by the
            # flow, so tracks still being confirmed keep their streak and the Kalman state stays per-frame.
            detections = shift_by_flow(self._previous_detections, flow).clipped(*self.options.size_px)
        if isinstance(self.tracker, SeesFrames):
            self.tracker.see(image, flow)
        tracks = self.tracker.update(detections)
        lap("track")

        # Each track gets the pose model every pose_every frames, tracks staggered by id so the cost per
        # frame stays even; between its turns a track keeps its shoulders' offsets from the box centre.
        estimated = (tracks.track_id + index) % self.options.pose_every == 0
        if estimated.any():
            shoulders = tracks.shoulders_px.copy()
            shoulders[estimated] = self.shoulders.estimate(working, tracks[estimated]).shoulders_px
            tracks = tracks.with_shoulders(shoulders)
            lap("shoulders")
        tracks = self._carry_shoulders(tracks, estimated)

        superpixels = self.superpixels.update(index, image, tracks, flow)
        if self.options.camera_motion == "subtract-background" and flow is not None and len(tracks):
            moved = compensate(superpixels.track_id, superpixels.flow_px, tracks.track_id,
                               background_flow(flow, tracks.xyxy_px))
            superpixels = replace(superpixels, flow_px=moved)
        lap("superpixels")

        self._log.add_frame(
            frame.utc_ns, tracks.track_id, tracks.xyxy_px, tracks.shoulders_px,
            superpixels.track_id, superpixels.superpixel_id, superpixels.flow_px,
        )
        self._previous_gray = gray
        self._previous_detections = detections
        self._count += 1
        return FrameResult(index, frame.utc_ns, image, tracks, superpixels, timings)

    def _carry_shoulders(self, tracks: Detections, estimated: np.ndarray) -> Detections:
        """Rows where the pose model ran (``estimated``, bool [N]) refresh their track's shoulder offsets from
        the box centre; the other rows get their shoulders placed at those offsets."""
        shoulders = tracks.shoulders_px.copy()
        centres = tracks.centre_px
        for row, track in enumerate(tracks.track_id):
            track = int(track)
            known = self._shoulder_offsets.setdefault(track, np.zeros((2, 3), np.float32))
            for side in range(2):
                if estimated[row]:
                    found = shoulders[row, side, 2] > 0
                    known[side] = (*(shoulders[row, side, :2] - centres[row]), shoulders[row, side, 2]) if found else 0
                elif known[side, 2] > 0:
                    shoulders[row, side] = (*(known[side, :2] + centres[row]), known[side, 2])
        live = {int(t) for t in tracks.track_id}
        self._shoulder_offsets = {t: o for t, o in self._shoulder_offsets.items() if t in live}
        return tracks.with_shoulders(shoulders)

    def log(self, first_frame: int = 0) -> PerceptionLog:
        """Everything processed so far, as a :class:`PerceptionLog` (rows from ``first_frame`` on)."""
        return self._log.build(first_frame)

    def forget_before(self, frame: int) -> None:
        """Free the logged rows of frames before ``frame`` (a live vehicle, once their windows are done)."""
        self._log.forget_before(frame)

    def close(self) -> None:
        self.tracker.reset()
        self.superpixels.reset()

    def __enter__(self) -> FrontEnd:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None) -> None:
        self.close()
