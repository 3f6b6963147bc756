import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vehicle_sdk.matching import Decision, EvidenceOptions, SequentialEvidence

OPTIONS = EvidenceOptions(temperature=0.5, absent_distance=1.0, forgetting=0.8, match_probability=0.8)


def test_a_consistently_nearest_track_becomes_a_match_sooner_than_one_window_allows() -> None:
    evidence = SequentialEvidence(OPTIONS)
    window = {1: 0.6, 2: 0.9, 3: 1.1}
    first = evidence.update(window)
    assert first.track_id == 1 and first.decision is Decision.UNCERTAIN
    verdicts = [evidence.update(window) for _ in range(4)]
    assert verdicts[-1].decision is Decision.MATCH
    assert verdicts[-1].confidence > first.confidence


def test_nobody_near_means_not_visible_and_never_a_forced_pick() -> None:
    evidence = SequentialEvidence(OPTIONS)
    for _ in range(5):
        verdict = evidence.update({4: 1.6, 5: 1.8})
    assert verdict.decision is Decision.NOT_VISIBLE
    assert verdict.absent_probability > 0.9
    assert verdict.track_id == 4


def test_a_track_that_just_appeared_starts_neutral_not_favoured() -> None:
    evidence = SequentialEvidence(OPTIONS)
    for _ in range(5):
        evidence.update({1: 0.5, 2: 1.2})
    verdict = evidence.update({1: 0.5, 2: 1.2, 9: 0.95})
    assert verdict.track_id == 1
    assert verdict.posteriors[9] < verdict.posteriors[1]


def test_low_motion_windows_add_no_evidence_and_are_never_matches() -> None:
    evidence = SequentialEvidence(OPTIONS)
    for _ in range(5):
        verdict = evidence.update({1: 0.1, 2: 2.0}, sufficient_motion=False)
        assert verdict.decision is Decision.INSUFFICIENT_MOTION
    assert evidence.update({1: 1.0, 2: 1.0}).confidence == pytest.approx(1 / 3)


def test_evidence_follows_identities_and_old_mistakes_fade() -> None:
    evidence = SequentialEvidence(OPTIONS)
    for _ in range(3):
        evidence.update({1: 0.4, 2: 1.0})
    for _ in range(8):
        verdict = evidence.update({1: 1.0, 2: 0.4})
    assert verdict.track_id == 2 and verdict.decision is Decision.MATCH


def test_no_candidates_is_not_visible_and_non_finite_distances_are_ignored() -> None:
    evidence = SequentialEvidence(OPTIONS)
    assert evidence.update({}).decision is Decision.NOT_VISIBLE
    verdict = evidence.update({1: math.nan, 2: math.inf})
    assert verdict.track_id is None and verdict.decision is Decision.NOT_VISIBLE


@pytest.mark.parametrize("bad", [dict(temperature=0), dict(forgetting=0), dict(forgetting=1.5), dict(match_probability=0)])
def test_options_out_of_range_are_refused(bad) -> None:
    with pytest.raises(ValueError):
        EvidenceOptions(**bad)


@given(st.lists(st.dictionaries(st.integers(0, 6), st.floats(0, 5), max_size=6), max_size=12))
def test_posteriors_are_a_probability_distribution(windows) -> None:
    evidence = SequentialEvidence(OPTIONS)
    for window in windows:
        verdict = evidence.update(window)
        total = sum(verdict.posteriors.values()) + verdict.absent_probability
        assert total == pytest.approx(1.0)
        assert 0.0 <= verdict.confidence <= 1.0
        assert set(verdict.posteriors) == set(window)
