import numpy as np
import pytest

from vehicle_sdk.perception.track_metrics import greedy_pairs, relink_fragments, score_identities, summarise_tracks
from vehicle_sdk.perception.types import Detections


def _box(x: float, track: int) -> Detections:
    return Detections([[x, 0, x + 20, 60]], [1.0], [track])


def test_greedy_pairs_takes_the_best_overlap_first_and_each_row_and_column_once() -> None:
    iou = np.array([[0.6, 0.9], [0.7, 0.2], [0.4, 0.3]])
    assert greedy_pairs(iou, 0.5) == [(0, 1), (1, 0)]
    assert greedy_pairs(np.zeros((0, 3)), 0.5) == []
    assert iou[0, 1] == 0.9  # the input is left alone


def test_score_counts_a_switch_a_short_interruption_coverage_and_precision() -> None:
    truth = {f: _box(10 * f, 7) for f in range(10)}
    tracks = {f: _box(10 * f, 1 if f < 7 else 2) for f in range(10) if f != 4}
    tracks[0] = Detections.concatenate([tracks[0], _box(500, 9)])  # a track on nobody
    score = score_identities(tracks, truth, frame_count=10, fps=10.0)
    assert (score.people, score.truth_boxes, score.covered_boxes, score.track_boxes) == (1, 10, 9, 10)
    assert score.identity_switches == 1 and score.switches_per_minute == pytest.approx(60.0)
    assert score.ids_per_person == 2.0
    assert (score.interruptions, score.long_interruptions) == (1, 0)
    assert score.coverage == pytest.approx(0.9) and score.precision == pytest.approx(0.9)


def test_a_gap_longer_than_the_bridge_is_a_long_interruption_and_the_same_id_after_it_no_switch() -> None:
    truth = {f: _box(0, 3) for f in range(40)}
    tracks = {f: _box(0, 5) for f in list(range(5)) + list(range(30, 40))}
    score = score_identities(tracks, truth, frame_count=40, fps=20.0, bridged_gap_frames=15)
    assert (score.identity_switches, score.interruptions, score.long_interruptions) == (0, 1, 1)
    assert score.interruptions_per_person == 1.0 and score.ids_per_person == 1.0


def test_frames_where_the_person_is_not_in_view_are_no_interruption_and_boxes_apart_do_not_pair() -> None:
    truth = {0: _box(0, 1), 1: _box(0, 1), 20: _box(0, 1)}
    tracks = {0: _box(0, 4), 1: _box(0, 4), 20: _box(15, 4)}
    score = score_identities(tracks, truth, frame_count=21, fps=1.0)
    assert score.interruptions == 0 and score.covered_boxes == 2 and score.coverage == pytest.approx(2 / 3)


def test_relink_joins_an_id_that_starts_where_another_ended_but_not_far_away_or_long_after() -> None:
    sightings = [(f, 0, 1) for f in range(5)]
    sightings += [(f, 2, 2) for f in range(8, 12)]  # same place, 3 frames later: a fragment
    sightings += [(f, 300, 3) for f in range(8, 12)]  # elsewhere: someone else
    sightings += [(f, 2, 4) for f in range(60, 62)]  # where 2 ended, but 48 frames later
    tracks: dict[int, Detections] = {}
    for frame, x, track in sightings:
        tracks[frame] = Detections.concatenate([tracks.get(frame, Detections.empty()), _box(x, track)])
    assert relink_fragments(tracks, max_gap_frames=30, min_iou=0.3) == 1
    summary = summarise_tracks(tracks)
    assert (summary.tracks, summary.relinked, summary.tracked_people) == (4, 1, 3)
    assert summary.median_length_frames == 4.0
