import numpy as np

from training.sim.annotate import DetectorFaults, annotate


def _two_people_crossing(frames: int = 120) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = np.linspace(50, 550, frames)
    boxes = np.stack([np.stack([x, np.full(frames, 100.0), x + 60, np.full(frames, 300.0)], -1),
                      np.stack([600 - x, np.full(frames, 90.0), 660 - x, np.full(frames, 300.0)], -1)], axis=1)
    depth = np.stack([np.full(frames, 5.0), np.full(frames, 8.0)], axis=1)
    shoulders = np.stack([boxes[..., [0, 1]] + [15, 30], boxes[..., [0, 1]] + [45, 30]], axis=2)
    return boxes, depth, shoulders


def test_detections_follow_people_with_jitter_and_false_positives() -> None:
    boxes, depth, shoulders = _two_people_crossing()
    faults = DetectorFaults(false_positive_rate=0.5, miss_rate=0.0, miss_run_rate_hz=0.0)
    result = annotate(np.random.default_rng(0), boxes, depth, shoulders, 690, 388, 30.0, faults)
    person_rows = [(f, r) for f, people in result.person_of_row.items() for r in np.flatnonzero(people == 0)]
    errors = [np.abs(result.detections[f].xyxy_px[r] - boxes[f, 0]).max() for f, r in person_rows]
    assert 0.5 < np.median(errors) < 10.0
    false_rows = sum(int(np.sum(p == -1)) for p in result.person_of_row.values())
    assert false_rows > 20


def test_occluded_person_is_missed_more_and_ids_can_swap() -> None:
    boxes, depth, shoulders = _two_people_crossing()
    swaps = 0
    for seed in range(20):
        result = annotate(np.random.default_rng(seed), boxes, depth, shoulders, 690, 388, 30.0,
                          DetectorFaults(swap_probability=0.5, false_positive_rate=0.0))
        spans = result.track_spans(1)
        swaps += len({s["id"] for s in spans}) > 1
        crossing = [f for f in range(50, 70) if f in result.person_of_row]
        far_seen = sum(int(np.any(result.person_of_row[f] == 1)) for f in crossing)
        assert far_seen < len(crossing)
    assert swaps > 0


def test_people_out_of_view_are_not_detected_and_return_with_a_new_id() -> None:
    boxes, depth, shoulders = _two_people_crossing(200)
    boxes[60:120, 0] = np.nan
    result = annotate(np.random.default_rng(1), boxes, depth, shoulders, 690, 388, 30.0,
                      DetectorFaults(miss_rate=0.0, miss_run_rate_hz=0.0, swap_probability=0.0))
    spans = result.track_spans(0)
    assert all(not (60 <= s["first_frame"] <= 119) for s in spans)
    assert len({s["id"] for s in spans}) == 2
    assert result.majority_track(0) in {s["id"] for s in spans}
