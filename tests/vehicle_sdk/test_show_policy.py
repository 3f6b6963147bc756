import numpy as np
import pytest

from vehicle_sdk.engine import Decided
from vehicle_sdk.gesture import MAX_SPAN_S, MIN_BEATS, MAX_BEATS
from vehicle_sdk.matching import Decision
from vehicle_sdk.matching.evidence import WindowVerdict
from vehicle_sdk.results_file import WindowResult
from vehicle_sdk.show_policy import AskReason, ShowPolicy, ShowPolicyOptions

SECOND_NS = 1_000_000_000


def _decided(decision=Decision.UNCERTAIN, candidates=(1, 2), verdict=True, still_phone=False) -> Decided:
    distances = {track: 0.5 for track in candidates}
    result = WindowResult("ride:01010101", 0, 149, decision, candidates[0] if candidates else None, None, 0.5,
                          distances)
    return Decided(result, WindowVerdict(decision, None, 0.5, 0.1, {}, still_phone) if verdict else None)


def _policy(**options) -> ShowPolicy:
    return ShowPolicy(ShowPolicyOptions(**options), np.random.default_rng(3))


def test_a_still_phone_with_people_in_view_is_asked_at_once_then_not_again_within_the_interval():
    policy = _policy(min_interval_s=10.0, max_requests=2)
    ask = policy.consider("phone", _decided(Decision.INSUFFICIENT_MOTION), 0)
    assert ask is not None and ask.reason is AskReason.STILL_PHONE
    assert MIN_BEATS <= len(ask.beats_s) <= MAX_BEATS and ask.beats_s[0] == 0.0 and ask.beats_s[-1] <= MAX_SPAN_S
    assert policy.consider("phone", _decided(Decision.INSUFFICIENT_MOTION), 9 * SECOND_NS) is None
    assert policy.consider("phone", _decided(Decision.INSUFFICIENT_MOTION), 10 * SECOND_NS) is not None
    assert policy.consider("phone", _decided(Decision.INSUFFICIENT_MOTION), 30 * SECOND_NS) is None  # max_requests
    assert policy.requests("phone") == 2
    # The still-phone rule of the evidence (a phone at rest among several candidates) counts the same.
    assert _policy().consider("other", _decided(still_phone=True), 0).reason is AskReason.STILL_PHONE


def test_a_moving_phone_is_asked_only_after_people_were_in_view_for_a_while_without_a_match():
    policy = _policy(unmatched_s=4.0)
    assert policy.consider("phone", _decided(), 0) is None
    assert policy.consider("phone", _decided(), 3 * SECOND_NS) is None
    ask = policy.consider("phone", _decided(), 4 * SECOND_NS)
    assert ask is not None and ask.reason is AskReason.NO_MATCH


@pytest.mark.parametrize("decided", [
    _decided(Decision.INSUFFICIENT_MOTION, verdict=False),  # no usable IMU
    _decided(Decision.INSUFFICIENT_MOTION, candidates=()),  # nobody in view
])
def test_no_request_without_usable_imu_or_without_anyone_in_view(decided):
    assert _policy().consider("phone", decided, 10 * SECOND_NS) is None


def test_no_request_after_a_match_when_disabled_or_after_forgetting():
    policy = _policy(unmatched_s=0.0)
    policy.consider("phone", _decided(Decision.MATCH), 0)
    assert policy.consider("phone", _decided(Decision.INSUFFICIENT_MOTION), SECOND_NS) is None
    policy.forget("phone")
    assert policy.consider("phone", _decided(Decision.INSUFFICIENT_MOTION), 2 * SECOND_NS) is not None
    assert _policy(enabled=False).consider("phone", _decided(Decision.INSUFFICIENT_MOTION), 0) is None


def test_options_refuse_negative_values():
    with pytest.raises(ValueError):
        ShowPolicyOptions(min_interval_s=-1.0)


def test_no_request_until_someone_in_view_is_near_enough_for_a_raised_arm_to_show():
    policy = _policy(min_person_height_px=120.0)
    assert policy.consider("phone", _decided(Decision.INSUFFICIENT_MOTION), 0, tallest_person_px=60.0) is None
    assert policy.requests("phone") == 0
    assert policy.consider("phone", _decided(Decision.INSUFFICIENT_MOTION), SECOND_NS, tallest_person_px=130.0)
