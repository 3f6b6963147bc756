import numpy as np
import pytest

from training.evaluation import random_guess, score
from vehicle_sdk.evaluation import bucket_of, format_table


def _perfect(windows):
    return [np.where(windows.candidate_tracks(q) == windows.sample_target_track[q], 0.0, 1.0) for q in range(windows.sample_count)]


def test_buckets_follow_table_two():
    assert [bucket_of(n) for n in (1, 2, 5, 6, 9)] == [None, "2", "5", "6+", "6+"]


def test_perfect_distances_score_one_and_reversed_score_zero(synthetic_windows):
    windows = synthetic_windows(count=30)
    table = score(windows, _perfect(windows))
    assert table.pooled() == 1.0 and table.mean_2_to_5() == 1.0
    assert sum(table.total.values()) == windows.sample_count
    reversed_table = score(windows, [1.0 - d for d in _perfect(windows)])
    assert reversed_table.pooled() == 0.0


def test_low_motion_and_single_candidates_are_excluded_and_counted(make_window, tiny):
    from training.windows import WindowSet

    rng = np.random.default_rng(0)
    windows = WindowSet.from_windows([make_window(rng, 3), make_window(rng, 3, still_carrier=True), make_window(rng, 1)], tiny)
    table = score(windows, _perfect(windows))
    assert table.low_motion_excluded == 1
    assert table.single_candidate_excluded == 1
    assert table.total == {"3": 1}


def test_random_guess_is_one_over_n(synthetic_windows):
    windows = synthetic_windows(count=30)
    table = random_guess(windows)
    for bucket, expected in (("2", 1 / 2), ("3", 1 / 3), ("4", 1 / 4), ("5", 1 / 5)):
        if table.total.get(bucket):
            assert table.accuracy(bucket) == pytest.approx(expected)


def test_mismatched_distances_are_rejected(synthetic_windows):
    windows = synthetic_windows(count=3)
    with pytest.raises(ValueError):
        score(windows, _perfect(windows)[:-1])
    bad = _perfect(windows)
    bad[0] = bad[0][:1]
    with pytest.raises(ValueError, match="sample 0"):
        score(windows, bad)


def test_markdown_table_has_the_paper_columns(synthetic_windows):
    windows = synthetic_windows(count=30)
    text = format_table({"ours": score(windows, _perfect(windows)), "random guess": random_guess(windows)})
    assert text.splitlines()[0] == "| method | N=2 | N=3 | N=4 | N=5 | N=6+ | mean N=2..5 |"
    assert "| ours | 1.000 | 1.000 | 1.000 | 1.000 | — | 1.000 |" in text
    assert text.splitlines()[-1].startswith("| windows |")
