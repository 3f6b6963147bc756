import numpy as np
import pytest
from rendezvous.v1 import match_pb2

from vehicle_sdk.engine import EngineOptions, MatchEngine
from vehicle_sdk.features import PerceptionLogBuilder
from vehicle_sdk.gesture import rhythm_ms
from vehicle_sdk.imu_window import ImuWindow
from vehicle_sdk.live import LiveMatcher, device_name, paced
from vehicle_sdk.matching import Decision, EvidenceOptions
from vehicle_sdk.perception.types import Frame
from vehicle_sdk.show_policy import AskReason, ShowPolicy, ShowPolicyOptions

FRAME_NS = 33_333_333


class FakeFrontEnd:
    """Stands in for the perception front end: one person walking right, 3 superpixels."""

    def __init__(self):
        self.builder = PerceptionLogBuilder((691, 389))

    def process(self, frame):
        x = 100 + frame.index
        ids = np.array([7, 7, 7])
        self.builder.add_frame(frame.utc_ns, np.array([7]), np.array([[x, 100, x + 20, 160]], np.float32),
                               np.zeros((1, 2, 3)), ids, np.arange(3), np.ones((3, 2), np.float32))

        class Result:
            frame_index = frame.index
            utc_ns = frame.utc_ns

        return Result()

    def log(self, first_frame=0):
        return self.builder.build(first_frame)

    def forget_before(self, frame):
        self.forgotten_before = frame
        self.builder.forget_before(frame)


class FakeReceiver:
    """Stands in for the VehicleReceiver: one ride, two grants (one revoked before its result goes out)."""

    def __init__(self):
        self.published = []
        self.asked = []

    def rides(self):
        return ["ride"]

    def grants(self, ride_id=None):
        return [b"\x01" * 16, b"\x02" * 16]

    def imu_window(self, ride_id, grant_id, t0, t1, n_samples=450):
        self.asked.append((grant_id, t0, t1))

        class Received:
            window = ImuWindow(np.arange(450, dtype=np.int64),
                               np.random.default_rng(0).normal(size=(450, 6)).astype(np.float32), np.zeros(450, bool))

        return Received()

    def publish_result(self, ride_id, grant_id, decision, **fields):
        if grant_id == b"\x02" * 16:
            raise KeyError("revoked")
        self.published.append((decision, fields))


class Clock:
    def __init__(self):
        self.now = 0

    def __call__(self):
        return self.now


class TableEncoders:
    imu_samples = 450

    def distances(self, imu, tracks):
        return {t.track_id: 0.2 for t in tracks if len(t.v)}


def _engine():
    """An engine whose evidence names one close candidate a match within a window."""
    return MatchEngine(TableEncoders(), EngineOptions(evidence=EvidenceOptions(margin_temperature=0.1,
                                                                               gate_temperature=0.1,
                                                                               absent_distance=1.0)))


def _matcher(clock):
    return LiveMatcher(FakeReceiver(), FakeFrontEnd(), _engine(), settle_ms=500, now_utc_ns=clock)


def test_windows_are_decided_every_stride_after_the_settle_time():
    clock = Clock()
    matcher = _matcher(clock)
    for index in range(160):
        clock.now = index * FRAME_NS
        matcher.process(Frame(index, index * FRAME_NS, np.zeros((4, 4, 3), np.uint8)))
    assert matcher.decisions == []  # the first window ended at frame 149, under 500 ms ago
    clock.now = 149 * FRAME_NS + 500_000_000
    matcher.process(Frame(160, 160 * FRAME_NS, np.zeros((4, 4, 3), np.uint8)))
    assert [d.decided.result.window_start_frame for d in matcher.decisions] == [0, 0]
    first = matcher.decisions[0]
    assert first.window_utc_ns == (0, 149 * FRAME_NS) and first.latency_s == pytest.approx(0.5)
    assert matcher.receiver.asked[0] == (b"\x01" * 16, 0, 149 * FRAME_NS)
    assert [d.published for d in matcher.decisions] == [True, False]
    decision, fields = matcher.receiver.published[0]
    # One moving phone, one candidate at distance 0.2, far under absent_distance 1.0: the engine names it MATCH,
    # and final_on_match (the default) sends that first MATCH as the grant's final result.
    assert decision == match_pb2.DECISION_MATCH and fields["final"] is True
    assert fields["confidence"] > 0.99
    assert fields["track_id"] == 7 and fields["box"].width_px == pytest.approx(20)
    assert matcher.front_end.forgotten_before == 20 - 16  # the next window (frame 20 on) keeps its margin


def test_finish_decides_what_is_still_waiting():
    clock = Clock()
    matcher = _matcher(clock)
    for index in range(150):
        matcher.process(Frame(index, index * FRAME_NS, np.zeros((4, 4, 3), np.uint8)))
    clock.now = 10**12
    matcher.finish()
    assert len(matcher.results()) == 2
    assert matcher.results()[0].device == device_name("ride", b"\x01" * 16)


def test_paced_restamps_and_never_runs_ahead_of_the_clock():
    frames = [Frame(i, 1_000 + i * FRAME_NS, np.zeros((2, 2, 3), np.uint8)) for i in range(3)]
    out = list(paced(frames, shift_ns=5, now_utc_ns=lambda: 10**18))
    assert [f.utc_ns for f in out] == [1_005 + i * FRAME_NS for i in range(3)]


class StillRiderReceiver(FakeReceiver):
    """One grant whose phone lies still until asked, then moves on each beat of the rhythm 1 s after the start."""

    def __init__(self):
        super().__init__()
        self.requests = []

    def grants(self, ride_id=None):
        return [b"\x01" * 16]

    def imu_window(self, ride_id, grant_id, t0, t1, n_samples=450):
        utc_ns = np.linspace(t0, t1, n_samples).astype(np.int64)
        samples = np.random.default_rng(1).normal(scale=0.005, size=(n_samples, 6)).astype(np.float32)
        for request in self.requests:
            for offset_ms in request.gesture.beat_offsets_ms:
                beat_ns = request.start_utc_ns + 1_000_000_000 + offset_ms * 1_000_000
                samples[:, 2] += 3.0 * np.exp(-0.5 * ((utc_ns - beat_ns) / 1e8) ** 2) * np.sin((utc_ns - beat_ns) / 5e7)

        class Received:
            window = ImuWindow(utc_ns, samples, np.zeros(n_samples, bool))

        return Received()

    def send_show_request(self, ride_id, grant_id, beat_offsets_ms, start_utc_ns=None):
        start_utc_ns = self.now_utc_ns() + 500_000_000 if start_utc_ns is None else start_utc_ns
        request = match_pb2.ShowRequest(ride_id=ride_id, grant_id=grant_id, sequence=len(self.requests) + 1,
                                        start_utc_ns=start_utc_ns,
                                        gesture=match_pb2.Gesture(beat_offsets_ms=beat_offsets_ms))
        self.requests.append(request)
        return request


def test_a_still_phone_is_asked_and_its_answer_is_scored_once_its_time_is_over():
    clock = Clock()
    receiver = StillRiderReceiver()
    receiver.now_utc_ns = clock
    matcher = LiveMatcher(receiver, FakeFrontEnd(), _engine(), settle_ms=0, now_utc_ns=clock,
                          show_policy=ShowPolicy(ShowPolicyOptions(min_interval_s=60.0, min_person_height_px=0.0),
                                                 np.random.default_rng(5)))
    for index in range(150 + 20 * 20):
        clock.now = index * FRAME_NS
        matcher.process(Frame(index, index * FRAME_NS, np.zeros((4, 4, 3), np.uint8)))
    asked = [d for d in matcher.decisions if d.asked is not None]
    assert len(asked) == 1 and len(receiver.requests) == 1  # once: the interval is 60 s
    assert asked[0].decision is Decision.INSUFFICIENT_MOTION and asked[0].asked_because.reason is AskReason.STILL_PHONE
    assert list(asked[0].asked.gesture.beat_offsets_ms) == rhythm_ms(asked[0].asked_because.beats_s)
    answered = [d for d in matcher.decisions if d.answer is not None]
    assert len(answered) == 1 and answered[0].decided_utc_ns > asked[0].asked.start_utc_ns + 5_000_000_000
    assert answered[0].answer.phone.matches and answered[0].answer.phone.lag_s == pytest.approx(1.0, abs=0.15)
    # The one person in view walks at a steady pace: no limb moves on the beats, so the answer names nobody.
    assert answered[0].answer.track_id is None and answered[0].answer.people[7].score < 0.5


class AnsweringFrontEnd(FakeFrontEnd):
    """The person in view stands and raises an arm on each beat of the receiver's requests, 1 s after the start."""

    def __init__(self, receiver):
        super().__init__()
        self.receiver = receiver

    def process(self, frame):
        speed = 0.0
        for request in self.receiver.requests:
            for offset_ms in request.gesture.beat_offsets_ms:
                beat_ns = request.start_utc_ns + 1_000_000_000 + offset_ms * 1_000_000
                speed += 6.0 * np.exp(-0.5 * ((frame.utc_ns - beat_ns) / 1.5e8) ** 2)
        flows = np.zeros((5, 2), np.float32)
        flows[0, 1] = -speed
        self.builder.add_frame(frame.utc_ns, np.array([7]), np.array([[100, 100, 120, 160]], np.float32),
                               np.zeros((1, 2, 3)), np.full(5, 7), np.arange(5), flows)

        class Result:
            frame_index = frame.index
            utc_ns = frame.utc_ns

        return Result()


def test_the_person_who_answers_on_the_beats_is_matched_when_the_answer_comes_in():
    clock = Clock()
    receiver = StillRiderReceiver()
    receiver.now_utc_ns = clock
    matcher = LiveMatcher(receiver, AnsweringFrontEnd(receiver), _engine(), settle_ms=0, now_utc_ns=clock,
                          show_policy=ShowPolicy(ShowPolicyOptions(min_interval_s=60.0, min_person_height_px=0.0),
                                                 np.random.default_rng(5)))
    for index in range(150 + 20 * 20):
        clock.now = index * FRAME_NS
        matcher.process(Frame(index, index * FRAME_NS, np.zeros((4, 4, 3), np.uint8)))
    (answered,) = [d for d in matcher.decisions if d.answer is not None]
    assert answered.answer.track_id == 7 and answered.decision is Decision.MATCH and answered.track_id == 7
    assert answered.box_px == pytest.approx((100, 100, 20, 60))
    decision, fields = receiver.published[matcher.decisions.index(answered)]
    assert decision == match_pb2.DECISION_MATCH and fields["track_id"] == 7 and fields["final"] is True


def test_a_scheduled_request_goes_out_once_its_start_is_near_and_its_answer_is_matched():
    """A recording played live asks what the recorded vehicle asked, when it asked (no policy)."""
    clock = Clock()
    receiver = StillRiderReceiver()
    receiver.now_utc_ns = clock
    matcher = LiveMatcher(receiver, AnsweringFrontEnd(receiver), _engine(), settle_ms=0, now_utc_ns=clock)
    start_ns = 6_000_000_000
    matcher.schedule_request(start_ns, (0.0, 0.8, 2.1))
    sent_at = None
    for index in range(150 + 20 * 20):
        clock.now = index * FRAME_NS
        matcher.process(Frame(index, index * FRAME_NS, np.zeros((4, 4, 3), np.uint8)))
        if sent_at is None and receiver.requests:
            sent_at = clock.now
    (request,) = receiver.requests
    assert request.start_utc_ns == start_ns and list(request.gesture.beat_offsets_ms) == [0, 800, 2100]
    assert start_ns - 1_500_000_000 <= sent_at < start_ns - 1_500_000_000 + FRAME_NS
    (asked,) = [d for d in matcher.decisions if d.asked is not None]
    assert asked.asked_because.reason is AskReason.RECORDED
    (answered,) = [d for d in matcher.decisions if d.answer is not None]
    assert answered.answer.track_id == 7 and answered.decision is Decision.MATCH
