from vehicle_sdk.evaluation import format_table, score
from vehicle_sdk.matching import Decision
from vehicle_sdk.results_file import WindowResult


def _window(track_id, distances, decision=Decision.UNCERTAIN, device="phone_0") -> WindowResult:
    return WindowResult(device, 0, 149, decision, track_id, None, 0.5, distances)


def test_nearest_candidate_is_scored_per_candidate_count() -> None:
    results = [
        _window(1, {1: 0.1, 2: 0.9}),
        _window(2, {1: 0.5, 2: 0.3}),
        _window(1, {1: 0.1, 2: 0.9, 3: 1.0}, Decision.MATCH),
        _window(1, {1: 0.2, 2: 0.4, 3: 0.7, 4: 0.9, 5: 1.0, 6: 1.0}),
    ]
    tally = score(results, {"phone_0": 1})
    assert tally.accuracy("2") == 0.5 and tally.accuracy("3") == 1.0 and tally.accuracy("6+") == 1.0
    assert tally.accuracy("4") is None
    assert tally.mean_2_to_5() == 0.75
    assert tally.coverage() == 0.25 and tally.match_accuracy() == 1.0


def test_exclusions_are_counted_not_scored() -> None:
    results = [
        _window(1, {1: 0.1, 2: 0.9}, Decision.INSUFFICIENT_MOTION),
        _window(2, {2: 0.3, 3: 0.9}, Decision.MATCH),
        _window(3, {3: 0.3, 4: 0.9}, Decision.NOT_VISIBLE),
        _window(1, {1: 0.3}),
        _window(7, {7: 0.1, 8: 0.2}, device="nobody_carries_me"),
    ]
    tally = score(results, {"phone_0": 1})
    summary = tally.to_json()
    assert (summary["low_motion_excluded"], summary["single_candidate_excluded"], summary["carrier_not_in_view"]) == (1, 1, 2)
    assert tally.false_match_rate_when_absent() == 0.5
    assert tally.mean_2_to_5() is None


def test_table_has_the_paper_layout_and_says_what_each_row_counted() -> None:
    one = score([_window(1, {1: 0.1, 2: 0.9})], {"phone_0": 1})
    two = score([_window(1, {1: 0.1, 2: 0.9}), _window(2, {1: 0.5, 2: 0.3, 3: 0.9})], {"phone_0": 1})
    lines = format_table({"ours (simulated)": one}).splitlines()
    assert lines[0] == "| method | N=2 | N=3 | N=4 | N=5 | N=6+ | mean N=2..5 |"
    assert lines[2] == "| ours (simulated) | 1.000 | — | — | — | — | 1.000 |"
    assert lines[3] == "| windows | 1 | 0 | 0 | 0 | 0 | 1 |"  # one count row when every row counted the same
    lines = format_table({"one": one, "two": two}).splitlines()
    assert lines[3] == "| two | 1.000 (1) | 0.000 (1) | — | — | — | 0.500 |" and len(lines) == 4
