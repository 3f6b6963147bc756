"""Carriers through our own tracker: tracker ids are mapped to people by overlap with identity boxes."""

import numpy as np

from vehicle_sdk.track_truth import CarrierTrack, carrier_spans, track_identities
from vehicle_sdk.features import PerceptionLog
from vehicle_sdk.perception.types import Detections


def _log(rows: list[tuple[int, int, list[float]]], frames: int) -> PerceptionLog:
    return PerceptionLog(
        frame_utc_ns=np.arange(frames, dtype=np.int64),
        size_px=(100, 100),
        track_frame=np.array([r[0] for r in rows], np.int64),
        track_id=np.array([r[1] for r in rows], np.int64),
        track_xyxy_px=np.array([r[2] for r in rows], np.float32),
        track_shoulders_px=np.zeros((len(rows), 2, 3), np.float32),
    )


def test_an_identity_switch_splits_the_carrier_between_two_tracker_ids() -> None:
    person_a, person_b = [10.0, 10, 30, 60], [60.0, 10, 80, 60]
    rows = []
    for frame in range(40):
        # tracker id 7 follows A for 20 frames, then jumps to B; id 8 takes A over
        rows.append((frame, 7 if frame < 20 else 8, person_a))
        rows.append((frame, 9 if frame < 20 else 7, person_b))
    identity = {f: Detections(np.array([person_a, person_b]) * 2, np.ones(2), np.array([1, 2]), np.zeros((2, 2, 3)))
                for f in range(40)}
    pairs = track_identities(_log(rows, 40), identity, (2.0, 2.0))
    assert pairs[0] == {7: 1, 9: 2} and pairs[30] == {8: 1, 7: 2}
    assert carrier_spans(pairs, [CarrierTrack(1, 0, 2**62)]) == [CarrierTrack(7, 0, 19), CarrierTrack(8, 20, 39)]
    assert carrier_spans(pairs, [CarrierTrack(1, 0, 9)]) == [CarrierTrack(7, 0, 9)]


def test_boxes_that_overlap_too_little_name_nobody() -> None:
    rows = [(0, 3, [0.0, 0, 10, 10])]
    identity = {0: Detections(np.array([[8.0, 8, 18, 18]]), np.ones(1), np.array([1]), np.zeros((1, 2, 3)))}
    assert track_identities(_log(rows, 1), identity, (1.0, 1.0)) == {0: {}}
