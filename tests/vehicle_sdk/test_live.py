import numpy as np
import pytest
from rendezvous.v1 import match_pb2

from vehicle_sdk.engine import EngineOptions, MatchEngine
from vehicle_sdk.features import PerceptionLogBuilder
from vehicle_sdk.imu_window import ImuWindow
from vehicle_sdk.live import LiveMatcher, device_name, paced
from vehicle_sdk.matching import EvidenceOptions
from vehicle_sdk.perception.types import Frame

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


def _matcher(clock):
    engine = MatchEngine(TableEncoders(), EngineOptions(evidence=EvidenceOptions(margin_temperature=0.1, gate_temperature=0.1, absent_distance=1.0)))
    return LiveMatcher(FakeReceiver(), FakeFrontEnd(), engine, settle_ms=500, now_utc_ns=clock)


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
    assert decision in (match_pb2.DECISION_MATCH, match_pb2.DECISION_UNCERTAIN)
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
