import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vehicle_sdk.matching import Decision, EvidenceOptions, SequentialEvidence
from vehicle_sdk.matching.evidence import margin_gains

OPTIONS = EvidenceOptions(margin_temperature=0.2, gate_temperature=0.2, absent_distance=1.0, forgetting=0.8,
                          match_probability=0.8)


def test_a_consistently_nearest_track_becomes_a_match_sooner_than_one_window_allows() -> None:
    evidence = SequentialEvidence(OPTIONS)
    window = {1: 0.6, 2: 0.7, 3: 1.1}
    first = evidence.update(window)
    assert first.track_id == 1 and first.decision is Decision.UNCERTAIN
    verdicts = [evidence.update(window) for _ in range(4)]
    assert verdicts[-1].decision is Decision.MATCH
    assert verdicts[-1].confidence > first.confidence


def test_a_track_crossing_another_is_not_named_match_but_keeps_its_evidence() -> None:
    evidence = SequentialEvidence(OPTIONS)
    window = {1: 0.6, 2: 0.7, 3: 1.1}
    for _ in range(4):
        crossing = evidence.update(window, overlaps={1: 0.5, 2: 0.5})
        assert crossing.decision is not Decision.MATCH
    clear = evidence.update(window, overlaps={1: OPTIONS.crossing_iou, 2: 0.5})
    assert clear.decision is Decision.MATCH and clear.track_id == 1
    assert crossing.track_id == 1 and crossing.confidence > OPTIONS.match_probability
    plain = SequentialEvidence(OPTIONS)
    same = [plain.update(window) for _ in range(5)][-1]
    assert clear.confidence == pytest.approx(same.confidence)


def test_which_one_does_not_depend_on_a_shift_of_every_distance() -> None:
    """A phone whose distances all sit higher (carried differently) still gets its nearest track named, with
    the same share of the in-view odds: the margin, not the level, says which one."""
    near, far = SequentialEvidence(OPTIONS), SequentialEvidence(OPTIONS)
    for _ in range(6):
        low = near.update({1: 0.6, 2: 0.9})
        high = far.update({1: 1.6, 2: 1.9})
    assert low.track_id == high.track_id == 1
    assert low.posteriors[1] / low.posteriors[2] == pytest.approx(high.posteriors[1] / high.posteriors[2])
    assert high.absent_probability > low.absent_probability


def test_margins_reward_the_nearest_and_charge_the_others_their_gap() -> None:
    assert margin_gains({1: 0.5, 2: 0.8, 3: 1.0}) == pytest.approx({1: 0.3, 2: -0.3, 3: -0.5})
    assert margin_gains({7: 0.4}) == {7: 0.0}
    assert margin_gains({1: 0.5, 2: 0.5}) == {1: 0.0, 2: 0.0}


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
    verdict = evidence.update({1: 0.5, 2: 1.2, 9: 0.55})
    assert verdict.track_id == 1
    assert verdict.posteriors[9] < verdict.posteriors[1]


def test_a_long_seen_track_gains_no_presence_from_time_alone() -> None:
    """The gate averages distances: a track at δ for many windows is no surer to be the rider than after one."""
    evidence = SequentialEvidence(OPTIONS)
    first = evidence.update({1: 1.0})
    for _ in range(20):
        last = evidence.update({1: 1.0})
    assert first.absent_probability == pytest.approx(0.5) and last.absent_probability == pytest.approx(0.5)


def test_low_motion_windows_add_no_evidence_and_are_never_matches() -> None:
    evidence = SequentialEvidence(OPTIONS)
    for _ in range(5):
        verdict = evidence.update({1: 0.1, 2: 2.0}, sufficient_motion=False)
        assert verdict.decision is Decision.INSUFFICIENT_MOTION
    # Two tracks at δ: even odds of being in view, shared evenly.
    assert evidence.update({1: 1.0, 2: 1.0}).confidence == pytest.approx(1 / 4)


def test_a_still_phone_among_several_people_adds_no_evidence_and_is_never_a_match() -> None:
    """Two still people look alike to a still phone; the same look-alike window after window must not add up."""
    still = OPTIONS.still_phone_std_mps2 / 2
    evidence = SequentialEvidence(OPTIONS)
    for _ in range(6):
        verdict = evidence.update({1: 0.6, 2: 0.7, 3: 1.1}, acceleration_std_mps2=still)
        assert verdict.still_phone and verdict.decision is Decision.UNCERTAIN and verdict.track_id == 1
    fresh = SequentialEvidence(OPTIONS).update({1: 1.0, 2: 1.0})
    assert evidence.update({1: 1.0, 2: 1.0}).confidence == pytest.approx(fresh.confidence)
    # Moving (or std not known), the same windows add up to a match as before.
    moving = SequentialEvidence(OPTIONS)
    assert [moving.update({1: 0.6, 2: 0.7, 3: 1.1}, acceleration_std_mps2=OPTIONS.still_phone_std_mps2)
            for _ in range(5)][-1].decision is Decision.MATCH


def test_a_still_phone_with_one_candidate_counts_as_before() -> None:
    alone = SequentialEvidence(OPTIONS)
    plain = SequentialEvidence(OPTIONS)
    for _ in range(4):
        verdict = alone.update({1: 0.3}, acceleration_std_mps2=0.0)
        same = plain.update({1: 0.3})
    assert not verdict.still_phone and verdict == same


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


def test_reset_forgets_everything() -> None:
    evidence = SequentialEvidence(OPTIONS)
    first = evidence.update({1: 0.4, 2: 1.0})
    for _ in range(5):
        evidence.update({1: 0.4, 2: 1.0})
    evidence.reset()
    assert evidence.update({1: 0.4, 2: 1.0}) == first


@pytest.mark.parametrize("bad", [dict(margin_temperature=0), dict(gate_temperature=-1), dict(forgetting=0),
                                 dict(forgetting=1.0), dict(match_probability=0), dict(absent_distance=math.nan),
                                 dict(crossing_iou=1.5), dict(still_phone_std_mps2=-0.1),
                                 dict(still_phone_std_mps2=math.inf)])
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


def test_the_crossing_rule_keeps_only_overlaps_above_its_iou() -> None:
    assert not OPTIONS.crossed(OPTIONS.crossing_iou) and OPTIONS.crossed(OPTIONS.crossing_iou + 1e-6)
    assert not EvidenceOptions(crossing_iou=1.0).crossed(1.0)
