"""The live vehicle: receiver, frame source, perception and matching engine in one process.

Each frame goes through the front end as it arrives. When a frame closes a window (every stride), the
window waits ``settle_ms`` for the phones' last batches of it to arrive, then every grant held gets
its decision, which is signed and published back to that phone (``MatchResult``) and handed to the
app. With a :class:`~vehicle_sdk.show_policy.ShowPolicy`, a phone the policy picks after its decision is
asked for a gesture (a signed ``ShowRequest``). Once the request's answer time is over, the phone's next decision
carries the answer (:func:`vehicle_sdk.show_answer.answer_of`: how well the phone followed the rhythm, and which
person in view moved on the same beats at the same reaction time); an answer that names a person makes that
window a ``match`` for them (the gesture is what tells a standing rider from the people beside them).
:class:`vehicle_sdk.Vehicle` (LIVE) runs this loop; ``python -m vehicle_sdk run`` and the pairing demo use it.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Iterable, Iterator

import numpy as np

from rendezvous.v1 import common_pb2, match_pb2
from shared_proto.grant_id import GrantId

from vehicle_sdk.engine import Decided, MatchEngine
from vehicle_sdk.features import WindowStep
from vehicle_sdk.gesture import rhythm_ms
from vehicle_sdk.matching import Decision
from vehicle_sdk.perception.pipeline import FrameResult, FrontEnd
from vehicle_sdk.perception.types import Frame
from vehicle_sdk.receiver import DeletionReason, VehicleReceiver
from vehicle_sdk.receiver.show_requests import DEFAULT_LEAD_NS
from vehicle_sdk.results_file import WindowResult
from vehicle_sdk.show_answer import ShowAnswer, answer_end_utc_ns, answer_imu_span, answer_of, matched_by, phone_fit
from vehicle_sdk.show_policy import Ask, AskReason, ShowPolicy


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
        asked: the show request sent to the phone right after this decision (None: not asked).
        asked_because: why it was asked.
        answer: the answer to the phone's last request, once its answer time is over (on the first decision after
            that; None otherwise): the phone's rhythm fit, each person's, and the person named (the decision is
            then a ``match`` for them).
    """

    ride_id: str
    grant_id: GrantId
    decided: Decided
    window_utc_ns: tuple[int, int]
    decided_utc_ns: int
    published: bool
    asked: match_pb2.ShowRequest | None = None
    asked_because: Ask | None = None
    answer: ShowAnswer | None = None

    @property
    def device(self) -> str:
        """The phone's name in results lines (:func:`device_name`)."""
        return self.decided.result.device

    @property
    def decision(self) -> Decision:
        return self.decided.result.decision

    @property
    def track_id(self) -> int | None:
        """The track named (the evidence's pick on ``match``, else the nearest candidate), or None."""
        return self.decided.result.track_id

    @property
    def box_px(self) -> tuple[float, float, float, float] | None:
        """That track's box ``(x, y, w, h)`` at the window's last frame, in the source's pixels."""
        return self.decided.result.box_px

    @property
    def confidence(self) -> float:
        return self.decided.result.confidence

    @property
    def latency_s(self) -> float:
        """From the window's last frame to the decision, seconds."""
        return (self.decided_utc_ns - self.window_utc_ns[1]) / 1e9


def device_name(ride_id: str, grant_id: GrantId | bytes) -> str:
    """How a live phone is named in results lines: ride and the first 8 hex digits of its grant."""
    return f"{ride_id}:{GrantId.of(grant_id).hex()[:8]}"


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
        show_policy: when to ask a phone for a gesture; None: never.
        now_utc_ns: the vehicle's clock.
    """

    receiver: VehicleReceiver
    front_end: FrontEnd
    engine: MatchEngine
    settle_ms: float = 500.0
    box_scale_xy: tuple[float, float] = (1.0, 1.0)
    final_on_match: bool = True
    on_decision: Callable[[LiveDecision], None] | None = None
    show_policy: ShowPolicy | None = None
    now_utc_ns: Callable[[], int] = time.time_ns
    decisions: list[LiveDecision] = field(default_factory=list)
    _awaiting: dict[str, match_pb2.ShowRequest] = field(default_factory=dict)
    _scheduled: list[tuple[int, tuple[float, ...]]] = field(default_factory=list)
    _asked_now: dict[str, tuple[match_pb2.ShowRequest, Ask]] = field(default_factory=dict)
    _pending: deque = field(default_factory=deque)
    _frames: int = 0

    def process(self, frame: Frame) -> FrameResult:
        """Run the front end on ``frame``; decide every window whose IMU has had time to arrive."""
        result = self.front_end.process(frame)
        self._frames += 1
        self._send_scheduled()
        window = self.engine.options.window
        last = result.frame_index
        if last >= window.frames - 1 and (last - window.frames + 1) % window.stride_frames == 0:
            self._pending.append((last - window.frames + 1, result.utc_ns))
        self._decide_due(wait=False)
        return result

    def schedule_request(self, start_utc_ns: int, beats_s) -> None:
        """Ask every grant held for the rhythm ``beats_s`` (s after the start) starting at ``start_utc_ns`` (vehicle
        clock), sent once a frame comes within ``DEFAULT_LEAD_NS`` of it: a recording played live asks what the
        recorded vehicle asked, when it asked (its phones' answers are in their recorded IMU)."""
        self._scheduled.append((int(start_utc_ns), tuple(float(b) for b in beats_s)))

    def _send_scheduled(self) -> None:
        due = [item for item in self._scheduled if item[0] - DEFAULT_LEAD_NS <= self.now_utc_ns()]
        for start_utc_ns, beats_s in due:
            self._scheduled.remove((start_utc_ns, beats_s))
            ask = Ask(beats_s, AskReason.RECORDED)
            for ride_id in self.receiver.rides():
                for grant_id in self.receiver.grants(ride_id):
                    request = self._ask(ride_id, grant_id, device_name(ride_id, grant_id), ask, start_utc_ns)
                    if request is not None:
                        self._asked_now[device_name(ride_id, grant_id)] = (request, ask)

    def finish(self) -> None:
        """Decide the windows still waiting (end of the stream), waiting out their settle time."""
        self._decide_due(wait=True)

    def forget(self, ride_id: str, grant_id: GrantId | bytes, reason: DeletionReason | None = None) -> None:
        """Drop the evidence derived from a grant's IMU (wire to the receiver's ``on_deleted``)."""
        device = device_name(ride_id, grant_id)
        self.engine.forget(device)
        self._awaiting.pop(device, None)
        if self.show_policy is not None:
            self.show_policy.forget(device)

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
        # Rows this far before a window can still fill its short gaps; older ones are never read again.
        margin = self.engine.options.feature_options().max_gap_frames + 1
        step = self.engine.window_step(self.front_end.log(max(0, start - margin)), start)
        t0, t1 = step.t0_utc_ns, step.t1_utc_ns
        grants = [(ride_id, grant_id) for ride_id in self.receiver.rides() for grant_id in self.receiver.grants(ride_id)]
        imu = {}
        for ride_id, grant_id in grants:
            received = self.receiver.imu_window(ride_id, grant_id, t0, t1, self.engine.imu_samples)
            imu[device_name(ride_id, grant_id)] = received.window if received is not None else None
        decided_by_device = self.engine.decide_window(step, imu, self.box_scale_xy)
        # The tallest candidate (front end pixels): whether anyone is near enough for the policy to ask.
        tallest = (max((box[3] for box in step.boxes().values() if box is not None), default=0.0)
                   if self.show_policy is not None else 0.0)
        for ride_id, grant_id in grants:
            device = device_name(ride_id, grant_id)
            decided = decided_by_device[device]
            answer = self._answer(ride_id, grant_id, device, step)
            if answer is not None and answer.track_id is not None:
                decided = matched_by(decided, answer, step.boxes(self.box_scale_xy))
            published = self._publish(ride_id, grant_id, decided.result, t0, t1)
            ask = self.show_policy.consider(device, decided, t1, tallest) if self.show_policy is not None else None
            asked = self._ask(ride_id, grant_id, device, ask) if ask is not None else None
            if asked is None and device in self._asked_now:
                asked, ask = self._asked_now.pop(device)
            decision = LiveDecision(ride_id, grant_id, decided, (t0, t1), self.now_utc_ns(), published,
                                    asked, ask if asked is not None else None, answer)
            self.decisions.append(decision)
            if self.on_decision is not None:
                self.on_decision(decision)
        # The cost of each window stays flat over a long drive: the next window starts a stride later; the rows
        # of a request still awaiting its answer are kept.
        keep = start + self.engine.options.window.stride_frames - margin
        for request in self._awaiting.values():
            keep = min(keep, int(np.searchsorted(step.log.frame_utc_ns, request.start_utc_ns)) - 1)
        self.front_end.forget_before(max(0, keep))

    def _ask(self, ride_id: str, grant_id: GrantId, device: str, ask: Ask,
             start_utc_ns: int | None = None) -> match_pb2.ShowRequest | None:
        """Send the request (starting ``start_utc_ns``, default the receiver's lead from now); None when the grant
        went away meanwhile."""
        try:
            request = self.receiver.send_show_request(ride_id, grant_id, rhythm_ms(ask.beats_s),
                                                      start_utc_ns=start_utc_ns)
        except KeyError:
            return None
        self._awaiting[device] = request
        return request

    def _answer(self, ride_id: str, grant_id: GrantId, device: str, step: WindowStep) -> ShowAnswer | None:
        """The answer to the phone's pending request, once the window reaches past all of the request's answer time
        (the longest reaction, the rhythm, a tail) and its IMU is in; else None (still waiting)."""
        request = self._awaiting.get(device)
        if request is None:
            return None
        beats_s = [offset / 1000.0 for offset in request.gesture.beat_offsets_ms]
        end_utc_ns = answer_end_utc_ns(request.start_utc_ns, beats_s)
        # The frames of the whole answer time must be in (the window reaches past it), and its IMU (settled).
        if end_utc_ns > step.t1_utc_ns or end_utc_ns + int(self.settle_ms * 1e6) > self.now_utc_ns():
            return None
        del self._awaiting[device]
        received = self.receiver.imu_window(ride_id, grant_id, *answer_imu_span(request.start_utc_ns, beats_s))
        if received is None:
            return None
        phone = phone_fit(received.window, request.start_utc_ns, beats_s)
        first = max(0, int(np.searchsorted(step.log.frame_utc_ns, request.start_utc_ns)) - 1)
        return answer_of(phone, self.front_end.log(first), request.start_utc_ns, beats_s,
                         [track.track_id for track in step.tracks])

    def _publish(self, ride_id: str, grant_id: GrantId, result: WindowResult, t0: int, t1: int) -> bool:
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
