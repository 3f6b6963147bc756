"""The live vehicle: receiver, frame source, perception and matching engine in one process.

Each frame goes through the front end as it arrives. When a frame closes a window (every stride), the
window waits ``settle_ms`` for the phones' last batches of it to arrive, then every grant held gets
its decision, which is signed and published back to that phone (``MatchResult``) and handed to the
app. ``python -m vehicle_sdk run`` (:mod:`vehicle_sdk.run_command`) and the pairing demo use this loop.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Iterable, Iterator

from rendezvous.v1 import common_pb2

from vehicle_sdk.engine import Decided, MatchEngine, box_at
from vehicle_sdk.features import track_overlaps, window_features
from vehicle_sdk.matching import Decision
from vehicle_sdk.perception.pipeline import FrameResult, FrontEnd
from vehicle_sdk.perception.types import Frame
from vehicle_sdk.receiver import DeletionReason, VehicleReceiver
from vehicle_sdk.results import WindowResult


@dataclass(frozen=True)
class LiveDecision:
    """A decision as it went out.

    Attributes:
        ride_id: the ride.
        grant_id: the phone's grant.
        decided: the engine's results line and verdict.
        window_utc_ns: (first frame, last frame) stamps of the window, vehicle clock.
        decided_utc_ns: when the decision was made (vehicle clock).
        published: whether the signed MatchResult went out (False when the grant went away meanwhile).
    """

    ride_id: str
    grant_id: bytes
    decided: Decided
    window_utc_ns: tuple[int, int]
    decided_utc_ns: int
    published: bool

    @property
    def latency_s(self) -> float:
        """From the window's last frame to the decision, seconds."""
        return (self.decided_utc_ns - self.window_utc_ns[1]) / 1e9


def device_name(ride_id: str, grant_id: bytes) -> str:
    """How a live phone is named in results lines: ride and the first 8 hex digits of its grant."""
    return f"{ride_id}:{grant_id.hex()[:8]}"


@dataclass
class LiveMatcher:
    """Feeds frames to the front end and decides every window for every grant the receiver holds.

    Attributes:
        receiver: the vehicle's receiver (its grants and IMU buffers).
        front_end: the perception front end.
        engine: the matching engine.
        settle_ms: how long after a window's last frame its decision waits for the IMU to arrive.
        box_scale_xy: factor from the front end's pixels to the pixels results are reported in.
        final_on_match: a grant's first ``match`` is published as its final one: the receiver then
            deletes the grant's IMU ``retain_after_final_match_ns`` later (docs/receiver.md, "Retention").
        on_decision: called with each :class:`LiveDecision` (on the caller's thread).
        now_utc_ns: the vehicle's clock.
    """

    receiver: VehicleReceiver
    front_end: FrontEnd
    engine: MatchEngine
    settle_ms: float = 500.0
    box_scale_xy: tuple[float, float] = (1.0, 1.0)
    final_on_match: bool = True
    on_decision: Callable[[LiveDecision], None] | None = None
    now_utc_ns: Callable[[], int] = time.time_ns
    decisions: list[LiveDecision] = field(default_factory=list)
    _pending: deque = field(default_factory=deque)
    _frames: int = 0

    def process(self, frame: Frame) -> FrameResult:
        """Run the front end on ``frame``; decide every window whose IMU has had time to arrive."""
        result = self.front_end.process(frame)
        self._frames += 1
        window = self.engine.options.window_frames
        last = result.frame_index
        if last >= window - 1 and (last - window + 1) % self.engine.options.stride_frames == 0:
            self._pending.append((last - window + 1, result.utc_ns))
        self._decide_due(wait=False)
        return result

    def finish(self) -> None:
        """Decide the windows still waiting (end of the stream), waiting out their settle time."""
        self._decide_due(wait=True)

    def forget(self, ride_id: str, grant_id: bytes, reason: DeletionReason | None = None) -> None:
        """Drop the evidence derived from a grant's IMU (wire to the receiver's ``on_deleted``)."""
        self.engine.forget(device_name(ride_id, grant_id))

    def _decide_due(self, wait: bool) -> None:
        settle_ns = int(self.settle_ms * 1e6)
        while self._pending:
            start, end_utc_ns = self._pending[0]
            delay_ns = end_utc_ns + settle_ns - self.now_utc_ns()
            if delay_ns > 0:
                if not wait:
                    return
                time.sleep(delay_ns / 1e9)
            self._pending.popleft()
            self._decide_window(start)

    def _decide_window(self, start: int) -> None:
        options = self.engine.options
        features = options.feature_options()
        # Rows this far before a window can still fill its short gaps; older ones are never read again.
        margin = features.max_gap_frames + 1
        log = self.front_end.log(max(0, start - margin))
        end = start + options.window_frames - 1
        tracks = window_features(log, start, features)
        boxes = {t.track_id: box_at(log, t.track_id, end, self.box_scale_xy) for t in tracks}
        overlaps = track_overlaps(log, start, options.window_frames)
        t0, t1 = int(log.frame_utc_ns[start]), int(log.frame_utc_ns[end])
        for ride_id in self.receiver.rides():
            for grant_id in self.receiver.grants(ride_id):
                received = self.receiver.imu_window(ride_id, grant_id, t0, t1, self.engine.imu_samples)
                decided = self.engine.decide(device_name(ride_id, grant_id), start, tracks,
                                             received.window if received is not None else None, boxes, overlaps)
                decision = LiveDecision(ride_id, grant_id, decided, (t0, t1), self.now_utc_ns(),
                                        self._publish(ride_id, grant_id, decided.result, t0, t1))
                self.decisions.append(decision)
                if self.on_decision is not None:
                    self.on_decision(decision)
        # The cost of each window stays flat over a long drive: the next window starts a stride later.
        self.front_end.forget_before(max(0, start + options.stride_frames - margin))

    def _publish(self, ride_id: str, grant_id: bytes, result: WindowResult, t0: int, t1: int) -> bool:
        box = None
        if result.box_px is not None:
            x, y, w, h = result.box_px
            box = common_pb2.Box(x_px=x, y_px=y, width_px=w, height_px=h)
        final = self.final_on_match and result.decision is Decision.MATCH
        try:
            self.receiver.publish_result(ride_id, grant_id, result.decision.to_wire(),
                                         track_id=result.track_id if result.track_id is not None else 0, box=box,
                                         confidence=result.confidence, window_start_utc_ns=t0, window_end_utc_ns=t1,
                                         final=final)
        except KeyError:
            return False
        return True

    @property
    def frames_processed(self) -> int:
        return self._frames

    def results(self) -> list[WindowResult]:
        """Every results line so far, in decision order."""
        return [d.decided.result for d in self.decisions]


def paced(frames: Iterable[Frame], shift_ns: int = 0, now_utc_ns: Callable[[], int] = time.time_ns) -> Iterator[Frame]:
    """A recorded stream played as a camera would deliver it: each frame restamped ``utc_ns + shift_ns``
    and yielded no earlier than that time on the vehicle's clock."""
    for frame in frames:
        utc_ns = frame.utc_ns + shift_ns
        delay_ns = utc_ns - now_utc_ns()
        if delay_ns > 0:
            time.sleep(delay_ns / 1e9)
        yield Frame(frame.index, utc_ns, frame.image_bgr)
