import json

import pytest

from vehicle_sdk.evaluate_command import NOT_IN_VIEW, Truth, fitted_fusion, score_folder, seconds_to_first_match
from vehicle_sdk.matching import Decision
from vehicle_sdk.results_file import WindowResult


def _truth(tmp_path, document):
    (tmp_path / "truth.json").write_text(json.dumps(document))
    return Truth.read(tmp_path)


def _result(start, distances, decision=Decision.UNCERTAIN, track=None):
    return WindowResult("phone0", start, start + 149, decision, track, None, 0.5, distances)


SWITCHING = {"carriers": {"phone0": 2}, "carrier_tracks": {"phone0": [
    {"id": 1, "first_frame": 0, "last_frame": 90}, {"id": 3, "first_frame": 91, "last_frame": 200},
    {"id": 2, "first_frame": 400, "last_frame": 599}]}}


def test_the_carrier_follows_identity_switches_by_overlap(tmp_path):
    truth = _truth(tmp_path, SWITCHING)
    # Frames 60-209: id 1 covers 31 frames, id 3 covers 110; both in view: id 3.
    assert truth.carrier_in(_result(60, {1: 0.5, 3: 0.4})) == 3
    # id 1 is someone else at frames 450-599 (its carrier span ended at 90): the carrier is id 2.
    assert truth.carrier_in(_result(450, {1: 0.5, 2: 0.4})) == 2
    # Frames 220-369: no span of the carrier: not in view, whoever holds its old ids now.
    assert truth.carrier_in(_result(220, {1: 0.5, 3: 0.4})) == NOT_IN_VIEW


def test_one_carrier_id_without_spans_covers_every_frame(tmp_path):
    truth = _truth(tmp_path, {"carriers": {"phone0": 4}})
    assert truth.carrier_in(_result(300, {4: 0.1, 5: 0.2})) == 4
    assert truth.carrier_in(WindowResult("other", 0, 149, Decision.UNCERTAIN, None, None, 0.0, {})) is None


def test_scores_and_time_to_first_correct_match(tmp_path):
    truth = _truth(tmp_path, SWITCHING)
    results = [
        _result(0, {1: 0.3, 5: 0.9}),
        _result(20, {1: 0.3, 5: 0.9}, Decision.MATCH, 1),
        _result(220, {5: 0.2, 6: 0.9}, Decision.MATCH, 5),
    ]
    score = score_folder(results, truth)
    assert score.match_decisions == 1 and score.correct_match_decisions == 1
    assert score.carrier_absent_windows == 1 and score.false_matches_when_absent == 1
    assert seconds_to_first_match(results, truth, fps=30.0)["phone0"] == (169 - 0 + 1) / 30.0


def test_a_folder_tracked_by_bytetrack_gets_its_carrier_by_overlap(tmp_path):
    import numpy as np
    from vehicle_sdk.features import FeatureOptions, PerceptionLog, write_feature_cache
    from vehicle_sdk.perception.recording import Scene, write_mot_detections, write_scene
    from vehicle_sdk.perception.types import Detections

    write_scene(tmp_path, Scene(30.0, 200, 100))
    (tmp_path / "truth.json").write_text(json.dumps({"carriers": {"phone0": 3}}))
    recorded = {f: Detections.from_xywh([[20, 10, 30, 60], [120, 10, 30, 60]], [0.9, 0.9], [3, 4]) for f in range(10)}
    write_mot_detections(tmp_path / "detections.txt", recorded)
    log = PerceptionLog(
        frame_utc_ns=np.arange(10, dtype=np.int64), size_px=(100, 50),
        track_frame=np.repeat(np.arange(10), 2), track_id=np.tile([8, 9], 10),
        track_xyxy_px=np.tile(np.array([[60, 5, 75, 35], [10, 5, 25, 35]], np.float32), (10, 1)),
        track_shoulders_px=np.zeros((20, 2, 3), np.float32),
    )
    write_feature_cache(tmp_path / "features.npz", log, FeatureOptions(), {"stages": {"tracker": "bytetrack"}})
    assert Truth.read(tmp_path).spans == {"phone0": [(9, 0, 9)]}


def test_a_fitted_fusion_leaves_out_non_finite_distances_and_still_phones():
    def line(learned, physics, decision=Decision.UNCERTAIN):
        return WindowResult("phone0", 0, 149, decision, 1, None, 0.0, {}, {}, 0.5, learned, physics)

    fusion = fitted_fusion([line({1: 0.5, 2: float("nan"), 3: 1.5}, {1: 0.1, 2: 0.2, 3: 0.9}),
                            line({1: 90.0, 2: 99.0}, {1: 0.0, 2: 1.0}, Decision.INSUFFICIENT_MOTION)])
    assert (fusion.learned_level, fusion.learned_spread) == pytest.approx((1.5, 0.5))
    assert (fusion.physics_level, fusion.physics_spread) == pytest.approx((0.9, 0.4))
