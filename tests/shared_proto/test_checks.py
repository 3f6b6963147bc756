import numpy as np
import pytest

from shared_proto.imu.checks import (
    MAX_CHUNK_SAMPLES,
    ChunkError,
    LikelyUnitsError,
    SampleChecker,
    as_chunk,
)

UTC = 1_796_000_000_000_000_000


def _chunk(count: int, start: int = 0):
    since_boot = start + np.arange(count, dtype=np.int64) * 10_000_000
    return as_chunk(since_boot, np.full((count, 3), 0.1), np.full((count, 3), 0.2), UTC + since_boot)


def test_bad_samples_are_counted_and_their_neighbours_kept():
    chunk = _chunk(10)
    chunk.acceleration_mps2[2, 0] = np.nan
    chunk.rotation_rate_radps[4, 1] = np.inf
    chunk.acceleration_mps2[6, 2] = 500.0  # 51 g: no phone measures that
    chunk.received_utc_ns[8] = 0
    checker = SampleChecker()
    accepted = checker.accept(chunk)
    assert accepted.since_boot_ns.tolist() == chunk.since_boot_ns[[0, 1, 3, 5, 7, 9]].tolist()
    assert checker.rejections == {"non_finite": 2, "impossible_magnitude": 1, "bad_receipt_time": 1}


def test_time_going_backwards_or_repeating_is_rejected_across_chunks():
    checker = SampleChecker()
    checker.accept(_chunk(5))
    again = checker.accept(_chunk(8, start=20_000_000))  # starts inside what was already accepted
    assert again.since_boot_ns[0] == 50_000_000
    assert checker.rejections["time_backwards"] == 2 and checker.rejections["duplicate_time"] == 1
    backwards = as_chunk(np.array([5, 100_000_000]), np.zeros((2, 3)), np.zeros((2, 3)), np.array([UTC, UTC]))
    assert len(checker.accept(backwards)) == 1
    assert checker.rejections["time_backwards"] == 3


def test_empty_and_huge_and_ragged_chunks():
    checker = SampleChecker()
    assert len(checker.accept(_chunk(0))) == 0
    with pytest.raises(ChunkError, match="exceeds"):
        as_chunk(np.zeros(MAX_CHUNK_SAMPLES + 1), np.zeros((MAX_CHUNK_SAMPLES + 1, 3)), np.zeros((MAX_CHUNK_SAMPLES + 1, 3)))
    with pytest.raises(ChunkError, match="same length"):
        as_chunk(np.zeros(3), np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(ChunkError):
        as_chunk(np.zeros(3), [["a", "b", "c"]] * 3, np.zeros((3, 3)))


def test_units_are_judged_every_few_samples_and_a_refused_chunk_leaves_no_trace():
    checker = SampleChecker()
    for _ in range(300):
        checker.check_core_motion_units(np.full((1, 3), 0.05), None)  # one at a time: no error
    with pytest.raises(LikelyUnitsError):
        checker.check_core_motion_units(np.full((400, 3), 9.81), None)
    checker.check_core_motion_units(np.full((40, 3), 0.05), None)  # fixed units: accepted again


def test_m_per_s2_passed_as_g_is_a_typed_error():
    checker = SampleChecker()
    checker.check_core_motion_units(np.full((100, 3), 0.05), np.tile([0.0, 0.0, -1.0], (100, 1)))
    with pytest.raises(LikelyUnitsError, match="gravity"):
        checker.check_core_motion_units(np.zeros((20, 3)), np.tile([0.0, 0.0, -9.81], (20, 1)))
    with pytest.raises(LikelyUnitsError, match="m/s"):
        SampleChecker().check_core_motion_units(np.tile([0.0, 0.0, 9.81], (50, 1)), None)
