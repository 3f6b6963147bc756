from dataclasses import replace

import numpy as np
import pytest

from vehicle_sdk.encoders import Encoders, read_card
from vehicle_sdk.engine import (
    Calibration,
    EngineOptions,
    MatchEngine,
    read_calibration,
    replay,
    write_calibration,
)
from vehicle_sdk.features import PerceptionLogBuilder, TrackWindow, box_at
from vehicle_sdk.imu_window import ImuWindow
from vehicle_sdk.matching import Decision, EvidenceOptions
from vehicle_sdk.matching.fusion import FusionOptions
from vehicle_sdk.window import WindowSpec


class TableEncoders:
    """Stands in for the ONNX encoders: each window's distances come from a table keyed by track id."""

    imu_samples = 450

    def __init__(self):
        self.table: dict[int, float] = {}

    def distances(self, imu, tracks):
        return {t.track_id: self.table[t.track_id] for t in tracks if len(t.v) and t.track_id in self.table}


def _track(track_id):
    return TrackWindow(0, track_id, np.zeros((2, 150, 2), np.float32), np.ones((150, 2), np.float32),
                       np.zeros((150, 4), np.float32), np.ones(150, bool), np.arange(2))


def _imu(moving=True, coverage=1.0, scale=1.0):
    rng = np.random.default_rng(0)
    samples = rng.normal(scale=scale if moving else 0.0, size=(450, 6)).astype(np.float32)
    gap = np.arange(450) >= int(450 * coverage)
    return ImuWindow(np.arange(450, dtype=np.int64), samples, gap)


OPTIONS = EngineOptions(evidence=EvidenceOptions(margin_temperature=0.1, gate_temperature=0.1, absent_distance=1.0),
                        calibrated=True)


def test_a_consistently_nearest_track_becomes_a_match_over_windows():
    encoders = TableEncoders()
    encoders.table = {1: 0.9, 2: 0.5, 3: 1.2}
    engine = MatchEngine(encoders, OPTIONS)
    decisions = [engine.decide("rider", 20 * w, [_track(1), _track(2), _track(3)], _imu(), {2: (1, 2, 3, 4)})
                 for w in range(4)]
    first, last = decisions[0].result, decisions[-1].result
    assert last.decision is Decision.MATCH and last.track_id == 2 and last.box_px == (1, 2, 3, 4)
    assert last.confidence > first.confidence
    assert last.window_end_frame == 60 + 149 and last.distances == encoders.table


def test_a_window_names_the_nearest_candidate_even_when_it_is_not_a_match():
    encoders = TableEncoders()
    encoders.table = {1: 0.95, 2: 0.9}
    result = MatchEngine(encoders, OPTIONS).decide("rider", 0, [_track(1), _track(2)], _imu()).result
    assert result.decision is not Decision.MATCH and result.track_id == 2


def test_no_pick_is_forced_when_every_candidate_is_far():
    encoders = TableEncoders()
    encoders.table = {1: 2.0, 2: 2.5}
    engine = MatchEngine(encoders, OPTIONS)
    for w in range(3):
        result = engine.decide("rider", 20 * w, [_track(1), _track(2)], _imu()).result
    assert result.decision is Decision.NOT_VISIBLE


def test_a_still_phone_is_insufficient_motion_never_a_match():
    encoders = TableEncoders()
    encoders.table = {1: 0.1}
    engine = MatchEngine(encoders, OPTIONS)
    for w in range(5):
        result = engine.decide("rider", 20 * w, [_track(1)], _imu(moving=False)).result
        assert result.decision is Decision.INSUFFICIENT_MOTION


def test_missing_or_gappy_imu_adds_nothing_and_is_uncertain():
    encoders = TableEncoders()
    encoders.table = {1: 0.1}
    engine = MatchEngine(encoders, OPTIONS)
    for imu in (None, _imu(coverage=0.5)):
        decided = engine.decide("rider", 0, [_track(1)], imu)
        assert decided.result.decision is Decision.UNCERTAIN and decided.verdict is None
        assert decided.result.track_id is None and decided.result.distances == {}


def test_forget_drops_a_phones_evidence():
    encoders = TableEncoders()
    encoders.table = {1: 0.2, 2: 1.5}
    engine = MatchEngine(encoders, OPTIONS)
    for w in range(4):
        confident = engine.decide("rider", 20 * w, [_track(1), _track(2)], _imu()).result.confidence
    engine.forget("rider")
    assert engine.decide("rider", 80, [_track(1), _track(2)], _imu()).result.confidence < confident


def test_calibration_round_trips_beside_the_card(tmp_path):
    assert read_calibration(tmp_path) is None
    evidence = EvidenceOptions(margin_temperature=0.3, absent_distance=0.7)
    write_calibration(tmp_path, evidence, {"windows": 3})
    assert read_calibration(tmp_path) == Calibration(evidence)
    fusion = FusionOptions(learned_level=0.9, learned_spread=0.4, physics_level=0.8, physics_spread=0.1,
                           prior_distances=200)
    write_calibration(tmp_path, evidence, {"windows": 3}, fusion)
    assert read_calibration(tmp_path) == Calibration(evidence, fusion)


def test_a_version_2_calibration_reads_as_no_fusion_and_an_unknown_rule_is_ignored(tmp_path):
    path = tmp_path / "matching.json"
    path.write_text('{"format": "rendezvous-matching/2", "evidence": {"match_probability": 0.7}}')
    assert read_calibration(tmp_path) == Calibration(EvidenceOptions(match_probability=0.7))
    path.write_text('{"format": "rendezvous-matching/3", "evidence": {}, "fusion": {"rule": "other/9"}}')
    with pytest.warns(UserWarning, match="does not compute"):
        assert read_calibration(tmp_path) is None


def test_options_come_from_the_card_and_the_calibration_beside_it(tiny_models):
    write_calibration(tiny_models, EvidenceOptions(margin_temperature=0.5, absent_distance=2.0), {})
    options = EngineOptions.for_models(Encoders.load(tiny_models))
    assert options.calibrated and options.evidence.absent_distance == 2.0
    assert options.window == WindowSpec.from_card(read_card(tiny_models))
    assert options.window.min_track_frames == read_card(tiny_models)["window"]["min_track_frames"]


def test_engine_runs_on_the_onnx_encoders(tiny_models):
    engine = MatchEngine(Encoders.load(tiny_models))
    assert not engine.options.calibrated
    result = engine.decide("rider", 0, [_track(1), _track(2)], _imu()).result
    assert set(result.distances) == {1, 2} and all(np.isfinite(list(result.distances.values())))


def test_box_at_takes_the_last_sighting_and_scales():
    builder = PerceptionLogBuilder((100, 50))
    empty = np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2), np.float32)
    builder.add_frame(0, np.array([4]), np.array([[10, 10, 20, 30]], np.float32), np.zeros((1, 2, 3)), *empty)
    builder.add_frame(1, np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros((0, 2, 3)), *empty)
    log = builder.build()
    assert box_at(log, 4, 1, (2.0, 1.0)) == pytest.approx((20, 10, 20, 20))
    assert box_at(log, 5, 1) is None


def test_replay_decides_stored_distances_again_and_can_hide_the_rider():
    encoders = TableEncoders()
    encoders.table = {1: 0.3, 2: 1.4}
    engine = MatchEngine(encoders, EngineOptions(evidence=EvidenceOptions(margin_temperature=10.0, gate_temperature=10.0, absent_distance=1.0)))
    stored = [engine.decide("rider", 20 * w, [_track(1), _track(2)], _imu()).result for w in range(5)]
    assert all(r.decision is not Decision.MATCH for r in stored)  # τ = 10: never sure
    again = replay(stored, OPTIONS.evidence)
    assert again[-1].decision is Decision.MATCH and again[-1].track_id == 1
    hidden = replay(stored, OPTIONS.evidence, {"rider": [1]})
    assert all(r.decision is not Decision.MATCH and 1 not in r.distances for r in hidden)
    assert hidden[-1].decision is Decision.NOT_VISIBLE


def test_replay_with_the_engines_own_evidence_gives_back_its_lines():
    """Including a window with IMU but nobody in view, which ages the evidence, and one without IMU, which does not."""
    encoders = TableEncoders()
    encoders.table = {1: 0.9, 2: 0.5}
    engine = MatchEngine(encoders, OPTIONS)
    people = [_track(1), _track(2)]
    plan = [people, people, [], people, None, people, people]
    stored = [engine.decide("rider", 20 * w, tracks or [], _imu() if tracks is not None else None).result
              for w, tracks in enumerate(plan)]
    assert [(r.decision, r.track_id, r.confidence) for r in replay(stored, OPTIONS.evidence)] == \
        [(r.decision, r.track_id, r.confidence) for r in stored]


def test_a_crossing_track_is_not_matched_and_replay_keeps_the_reason():
    encoders = TableEncoders()
    encoders.table = {1: 0.9, 2: 0.5, 3: 1.2}
    engine = MatchEngine(encoders, OPTIONS)
    stored = [engine.decide("rider", 20 * w, [_track(1), _track(2), _track(3)], _imu(), None, {2: 0.6, 3: 0.6})
              for w in range(4)]
    assert all(d.result.decision is Decision.UNCERTAIN and d.result.track_id == 2 for d in stored)
    assert stored[-1].result.overlaps == {1: 0.0, 2: 0.6, 3: 0.6}
    assert replay([d.result for d in stored], OPTIONS.evidence)[-1].decision is Decision.UNCERTAIN


def test_a_still_phone_among_several_is_not_matched_and_replay_keeps_the_reason():
    """Moving enough to be matched (above 0.02 m/s²) but still (under 0.1 m/s²): the window names its nearest
    candidate, records the phone's motion, and is never MATCH, live or replayed."""
    encoders = TableEncoders()
    encoders.table = {1: 0.9, 2: 0.5, 3: 1.2}
    engine = MatchEngine(encoders, OPTIONS)
    stored = [engine.decide("rider", 20 * w, [_track(1), _track(2), _track(3)], _imu(scale=0.04)).result
              for w in range(5)]
    assert all(r.decision is Decision.UNCERTAIN and r.track_id == 2 for r in stored)
    assert 0.02 <= stored[0].acceleration_std_mps2 < OPTIONS.evidence.still_phone_std_mps2
    assert all(r.decision is Decision.UNCERTAIN for r in replay(stored, OPTIONS.evidence))
    walking = MatchEngine(encoders, OPTIONS)
    assert [walking.decide("rider", 20 * w, [_track(1), _track(2), _track(3)], _imu()).result
            for w in range(5)][-1].decision is Decision.MATCH


def test_a_calibration_fitted_for_other_files_is_ignored(tiny_models):
    card = read_card(tiny_models)
    write_calibration(tiny_models, EvidenceOptions(margin_temperature=0.5), {"model_files_sha256": {"x.onnx": "0"}})
    with pytest.warns(UserWarning, match="other encoder files"):
        assert read_calibration(tiny_models, card) is None
    write_calibration(tiny_models, EvidenceOptions(margin_temperature=0.5), {"model_files_sha256": card["files"]["sha256"]})
    assert read_calibration(tiny_models, card).evidence.margin_temperature == 0.5


def test_a_calibration_of_another_evidence_model_is_ignored_and_a_foreign_file_refused(tiny_models):
    path = tiny_models / "matching.json"
    path.write_text('{"format": "rendezvous-matching/1", "evidence": {"temperature": 0.7}}')
    with pytest.warns(UserWarning, match="another evidence model"):
        assert read_calibration(tiny_models) is None
    path.write_text('{"format": "something-else/1"}')
    with pytest.raises(ValueError):
        read_calibration(tiny_models)


def test_a_window_embeds_its_tracks_once_for_every_phone(tiny_models):
    from vehicle_sdk.features import WindowStep

    encoders = Encoders.load(tiny_models)
    calls = []
    embed = encoders.embed_tracks
    encoders.embed_tracks = lambda tracks: calls.append(len(tracks)) or embed(tracks)
    rng = np.random.default_rng(0)
    tracks = [TrackWindow(0, i, rng.normal(size=(2, 150, 2)).astype(np.float32), np.full((150, 2), 50, np.float32),
                          rng.normal(size=(150, 4)).astype(np.float32), np.ones(150, bool), np.arange(2)) for i in (1, 2)]
    step = WindowStep(PerceptionLogBuilder((64, 48)).build(), 0, 149, 0, 1, tracks)
    imu = {"a": _imu(), "b": _imu(scale=2.0), "c": None}
    decided = MatchEngine(encoders, OPTIONS).decide_window(step, imu)
    assert calls == [2]
    assert decided["c"].result.distances == {}
    for device in ("a", "b"):
        alone = MatchEngine(encoders, OPTIONS).decide(device, 0, tracks, imu[device]).result.distances
        assert decided[device].result.distances == pytest.approx(alone, rel=1e-6)


def _bouncing_imu_and_tracks(carrier: int, others: tuple[int, ...]):
    """An IMU window [450, 6] bouncing at 1.9 Hz, the carrier's track bouncing with it, the others at 1.4 Hz."""
    t_imu, t_vis = np.arange(450) / 90.0, np.arange(150) / 30.0
    samples = np.zeros((450, 6), np.float32)
    samples[:, 1] = 2.0 * np.sin(2 * np.pi * 1.9 * t_imu)

    def track(track_id, hz):
        v = np.zeros((2, 150, 2), np.float32)
        v[:, :, 1] = -3.0 * np.cos(2 * np.pi * hz * t_vis)
        return TrackWindow(0, track_id, v, np.full((150, 2), 100.0, np.float32), np.zeros((150, 4), np.float32),
                           np.ones(150, bool), np.arange(2))

    tracks = [track(carrier, 1.9)] + [track(i, 1.4) for i in others]
    return ImuWindow(np.arange(450, dtype=np.int64), samples, np.zeros(450, bool)), tracks


def test_a_fusing_engine_lets_the_physics_cue_outvote_a_slight_learned_lead():
    encoders = TableEncoders()
    encoders.table = {1: 0.50, 2: 0.52}  # the encoders lean slightly to 1; the phone bounces with 2
    imu, tracks = _bouncing_imu_and_tracks(carrier=2, others=(1,))
    alone = MatchEngine(encoders, OPTIONS).decide("rider", 0, tracks, imu).result
    fused = MatchEngine(encoders, replace(OPTIONS, fusion=FusionOptions())).decide("rider", 0, tracks, imu).result
    assert alone.track_id == 1 and not alone.learned_distances
    assert fused.track_id == 2
    assert fused.learned_distances == encoders.table and set(fused.physics_distances) == {1, 2}
    assert fused.physics_distances[2] < fused.physics_distances[1]


def test_replay_fuses_stored_parts_again_and_leaves_unfused_lines_as_they_were():
    encoders = TableEncoders()
    encoders.table = {1: 0.50, 2: 0.52}
    imu, tracks = _bouncing_imu_and_tracks(carrier=2, others=(1,))
    engine = MatchEngine(encoders, replace(OPTIONS, fusion=FusionOptions()))
    stored = [engine.decide("rider", 20 * w, tracks, imu).result for w in range(3)]
    learned_only = replay(stored, OPTIONS.evidence, fusion=FusionOptions(physics_weight=0.0))
    assert [r.track_id for r in learned_only] == [1, 1, 1]
    assert [r.track_id for r in replay(stored, OPTIONS.evidence, fusion=FusionOptions())] == [2, 2, 2]
    plain = [MatchEngine(encoders, OPTIONS).decide("rider", 0, tracks, imu).result]
    assert replay(plain, OPTIONS.evidence, fusion=FusionOptions())[0].distances == plain[0].distances


def test_a_fused_engine_decides_a_world_that_shifts_and_stretches_every_learned_distance_the_same():
    imu, tracks = _bouncing_imu_and_tracks(carrier=2, others=(1, 3))
    decisions = []
    for shift, stretch in ((0.0, 1.0), (4.0, 30.0)):
        encoders = TableEncoders()
        engine = MatchEngine(encoders, replace(OPTIONS, fusion=FusionOptions()))
        seen = []
        for w, base in enumerate(({1: 0.9, 2: 0.4, 3: 1.1}, {1: 0.8, 2: 0.5, 3: 1.0}, {1: 1.0, 2: 0.3, 3: 0.9})):
            encoders.table = {t: shift + stretch * d for t, d in base.items()}
            result = engine.decide("rider", 20 * w, tracks, imu).result
            seen.append((result.decision, result.track_id, round(result.confidence, 9)))
        decisions.append(seen)
    assert decisions[0] == decisions[1]
