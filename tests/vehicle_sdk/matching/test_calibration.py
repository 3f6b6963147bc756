import numpy as np
import pytest

from vehicle_sdk.matching import Decision, EvidenceOptions, SequentialEvidence
from vehicle_sdk.matching import calibration
from vehicle_sdk.matching.calibration import LabelledWindow


def _sequence(rng, windows=15, carrier=(0.6, 0.2), others=(0.9, 0.2), count=3, shift=0.0):
    """One phone's windows: the carrier (track 1) and ``count - 1`` others, every distance moved by ``shift``."""
    return [LabelledWindow({1: float(rng.normal(*carrier)) + shift,
                            **{t: float(rng.normal(*others)) + shift for t in range(2, count + 1)}}, 1)
            for _ in range(windows)]


def test_absent_copies_leave_the_carrier_out_and_keep_emptied_windows() -> None:
    sequence = [LabelledWindow({0: 0.4, 1: 1.0, 2: 1.1}, 0), LabelledWindow({3: 1.0}, 3), LabelledWindow({4: 2.0}, None)]
    assert calibration.absent_sequences([sequence]) == [[LabelledWindow({1: 1.0, 2: 1.1}, None), LabelledWindow({}, None)]]


def test_emptied_windows_age_the_evidence_as_the_engine_does() -> None:
    """A look-alike (track 2) near the phone twice, with windows where only the carrier was in view between: in the
    rider-absent copy those windows are empty, and the evidence fades through them as it does live."""
    options = EvidenceOptions(margin_temperature=0.1, gate_temperature=0.1, absent_distance=1.0, forgetting=0.5,
                              match_probability=0.9)
    lookalike = LabelledWindow({1: 0.2, 2: 0.3, 3: 1.5}, 1)
    ride = [lookalike, LabelledWindow({1: 0.2}, 1), LabelledWindow({1: 0.2}, 1), lookalike]
    [absent] = calibration.sequence_outcomes(calibration.absent_sequences([ride]), options)
    live = SequentialEvidence(options)
    expected = [live.update(w.distances) for w in calibration.absent_sequences([ride])[0]]
    assert [o.confidence for o in absent] == pytest.approx([v.confidence for v in expected])
    assert [o.track_id for o in absent] == [2, None, None, 2]
    gapless = calibration.sequence_outcomes(calibration.absent_sequences([[lookalike, lookalike]]), options)[0]
    assert absent[-1].confidence < gapless[-1].confidence
    # A ride whose rider-absent copy never shows anyone could fool no one: it counts in neither rate.
    alone = [LabelledWindow({1: 0.2}, 1)] * 3
    with_alone = calibration.decision_rates([ride, alone], options)
    without = calibration.decision_rates([ride], options)
    assert with_alone.absent_false_match_rate == without.absent_false_match_rate
    assert with_alone.absent_ride_false_match_rate == without.absent_ride_false_match_rate


def test_the_fit_keeps_matches_accurate_and_rare_with_the_rider_absent() -> None:
    rng = np.random.default_rng(6)
    sequences = [_sequence(rng) for _ in range(8)]
    evidence, nll = calibration.fit_evidence(sequences)
    rates = calibration.decision_rates(sequences, evidence)
    assert rates.coverage > 0 and rates.match_accuracy >= 0.95 and rates.absent_ride_false_match_rate <= 0.05
    assert np.isfinite(nll)
    assert calibration.sequential_nll(sequences + calibration.absent_sequences(sequences), evidence) == pytest.approx(nll)


def test_rider_absent_false_matches_are_counted_per_ride_and_first_matches_scored() -> None:
    """Two rides whose rider-absent copies are one fooled by a look-alike (track 2) in all three windows, one never."""
    options = EvidenceOptions(margin_temperature=0.1, gate_temperature=0.1, absent_distance=1.0, forgetting=0.5,
                              match_probability=0.9)
    fooled = [LabelledWindow({1: 0.2, 2: 0.3, 3: 1.5}, 1)] * 3
    clean = [LabelledWindow({1: 0.2, 2: 1.6, 3: 1.5}, 1)] * 3
    rates = calibration.decision_rates([fooled, clean], options)
    assert rates.absent_false_match_rate == pytest.approx(3 / 6)
    assert rates.absent_ride_false_match_rate == pytest.approx(1 / 2)
    assert rates.first_match_accuracy == 1.0


def test_the_fit_finds_matches_when_distances_shift_from_phone_to_phone() -> None:
    """Each phone's distances sit at its own level (0 to 1.2 higher): the margin still names the carrier."""
    rng = np.random.default_rng(7)
    sequences = [_sequence(rng, carrier=(0.5, 0.15), others=(1.0, 0.15), shift=shift) for shift in np.linspace(0, 1.2, 8)]
    evidence, _ = calibration.fit_evidence(sequences)
    fresh = [_sequence(rng, carrier=(0.5, 0.15), others=(1.0, 0.15), shift=shift) for shift in np.linspace(0, 1.2, 8)]
    rates = calibration.decision_rates(fresh, evidence)
    assert rates.coverage > 0.3 and rates.match_accuracy >= 0.95


def test_fitted_sequential_confidences_are_calibrated_on_fresh_noisy_windows() -> None:
    """Carrier nearest about 70 % of the time in single windows: after fitting, the named track is right about
    as often as its confidence says."""
    rng = np.random.default_rng(5)
    evidence, _ = calibration.fit_evidence([_sequence(rng, 20, (0.5, 0.15), (0.7, 0.15), 2) for _ in range(12)])
    scored = [o for o in calibration.outcomes([_sequence(rng, 20, (0.5, 0.15), (0.7, 0.15), 2) for _ in range(30)],
                                              evidence)]
    table = calibration.reliability([o.confidence for o in scored], [o.track_id == 1 for o in scored], bins=5)
    assert calibration.expected_calibration_error(table) < 0.12


def test_one_window_alone_is_fitted_without_memory_and_decides_fewer_windows() -> None:
    """Carrier nearest in most single windows: following it across windows covers more of them at the same
    targets than each window alone."""
    rng = np.random.default_rng(9)
    fitting = [_sequence(rng, 20, (0.5, 0.15), (0.7, 0.15), 2) for _ in range(12)]
    fresh = [_sequence(rng, 20, (0.5, 0.15), (0.7, 0.15), 2) for _ in range(12)]
    sequential, _ = calibration.fit_evidence(fitting)
    alone, _ = calibration.fit_evidence(fitting, forgetting_grid=(calibration.ONE_WINDOW_FORGETTING,))
    assert alone.forgetting == calibration.ONE_WINDOW_FORGETTING and sequential.forgetting > 0.1
    assert calibration.decision_rates(fresh, sequential).coverage > calibration.decision_rates(fresh, alone).coverage


def test_no_setting_meeting_the_targets_leaves_the_strictest_threshold() -> None:
    rng = np.random.default_rng(8)
    coin_flips = [_sequence(rng, carrier=(1.0, 0.3), others=(1.0, 0.3)) for _ in range(4)]
    evidence, _ = calibration.fit_evidence(coin_flips)
    assert evidence.match_probability == calibration.MATCH_THRESHOLDS[-1]


def test_fit_refuses_windows_without_candidates_and_reliability_mismatched_lengths() -> None:
    with pytest.raises(ValueError):
        calibration.fit_evidence([[LabelledWindow({}, None)]])
    with pytest.raises(ValueError):
        calibration.reliability([0.5], [True, False])


def test_outcomes_replay_what_sequential_evidence_decides() -> None:
    options = EvidenceOptions(margin_temperature=0.2, gate_temperature=0.2, absent_distance=1.0)
    sequence = [LabelledWindow({1: 0.5, 2: 0.9}, 1)] * 5
    state = SequentialEvidence(options)
    verdicts = [state.update(w.distances) for w in sequence]
    scored = calibration.outcomes([sequence], options)
    assert [o.confidence for o in scored] == [v.confidence for v in verdicts]
    assert verdicts[-1].decision is Decision.MATCH


def test_a_looser_accuracy_target_never_raises_the_match_threshold() -> None:
    rng = np.random.default_rng(9)
    sequences = [_sequence(rng, carrier=(0.6, 0.25), others=(0.9, 0.25)) for _ in range(8)]
    options = EvidenceOptions(margin_temperature=0.2, gate_temperature=0.3, absent_distance=0.9)
    strict = calibration.fit_match_threshold(sequences, options, min_match_accuracy=0.99)
    loose = calibration.fit_match_threshold(sequences, options, min_match_accuracy=0.8)
    assert loose.match_probability <= strict.match_probability
    assert loose.margin_temperature == options.margin_temperature


def test_the_still_phone_rule_is_applied_to_labelled_windows_and_their_absent_copies() -> None:
    """The fit and its rates see the rule as the engine applies it: a still phone beside a look-alike is never MATCH,
    in the ride or in its rider-absent copy; the same windows with the phone moving are matched."""
    options = EvidenceOptions(margin_temperature=0.1, gate_temperature=0.1, absent_distance=1.0, forgetting=0.5,
                              match_probability=0.9)
    moving = [LabelledWindow({1: 0.2, 2: 0.3, 3: 1.5}, 1, {}, 1.2)] * 4
    still = [LabelledWindow({1: 0.2, 2: 0.3, 3: 1.5}, 1, {}, 0.05)] * 4
    assert calibration.absent_sequences([still])[0][0].acceleration_std_mps2 == 0.05
    matched = calibration.decision_rates([moving], options)
    assert matched.coverage > 0 and matched.absent_ride_false_match_rate == 1.0
    kept = calibration.decision_rates([still], options)
    assert kept.coverage == 0 and kept.absent_ride_false_match_rate == 0.0
    assert all(o.still_phone for o in calibration.outcomes([still], options))
