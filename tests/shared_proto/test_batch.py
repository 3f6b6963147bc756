import numpy as np
import pytest

from shared_proto.batch import (
    ACCELERATION,
    ACCELERATION_SCALE_MPS2,
    ROTATION_RATE_SCALE_RADPS,
    BatchDecodeError,
    Batcher,
    decode_batch,
    encode_batch,
    sequence_of,
)
from shared_proto.imu.grid import SAMPLE_PERIOD_NS, UniformImuSeries
from shared_proto.vectors import load

NOT_BEFORE = 1_796_000_000_004_000_000


def _series(count: int, start_index: int, seed: int = 0, gap=None) -> UniformImuSeries:
    rng = np.random.default_rng(seed)
    acceleration = np.cumsum(rng.normal(0, 0.05, (count, 3)), axis=0)
    rotation = np.cumsum(rng.normal(0, 0.02, (count, 3)), axis=0)
    gap = np.zeros(count, bool) if gap is None else gap
    return UniformImuSeries(start_index * SAMPLE_PERIOD_NS, SAMPLE_PERIOD_NS, acceleration, rotation, gap, 1234)


def test_round_trip_within_half_a_count():
    series = _series(10, 179_600_000_010)
    batch, saturated = encode_batch(series, 42)
    decoded = decode_batch(batch.SerializeToString())
    assert saturated == 0 and decoded.sequence == 42 and decoded.clock_uncertainty_ns == 1234
    assert decoded.start_utc_ns == series.start_utc_ns and np.array_equal(decoded.utc_ns(), series.utc_ns())
    assert np.abs(decoded.acceleration_mps2 - series.acceleration_mps2).max() <= ACCELERATION_SCALE_MPS2 / 2 + 1e-12
    assert np.abs(decoded.rotation_rate_radps - series.rotation_rate_radps).max() <= ROTATION_RATE_SCALE_RADPS / 2 + 1e-12


def test_the_golden_vectors_decode_as_the_proto_describes_padded_or_not():
    vector = next(v for v in load() if v.name == "imu_batch")
    decoded = decode_batch(vector.encoded)
    # Counts 120, -340, 0 then deltas 3, -2, 1: sample 1 is (123, -342, 1) counts.
    assert np.allclose(decoded.acceleration_mps2[1], np.array([123, -342, 1]) * np.float32(0.001))
    assert decoded.gap.tolist() == [False, False, True, False]  # gap_mask 0x04: bit 2
    padded = decode_batch(next(v for v in load() if v.name == "imu_batch_padded").encoded)
    assert padded.sequence == decoded.sequence and padded.start_utc_ns == decoded.start_utc_ns
    assert np.array_equal(padded.acceleration_mps2, decoded.acceleration_mps2) and np.array_equal(padded.gap, decoded.gap)
    assert np.array_equal(padded.rotation_rate_radps, decoded.rotation_rate_radps)


def test_fields_not_granted_are_never_encoded():
    batch, _ = encode_batch(_series(10, 5), 0, frozenset({ACCELERATION}))
    assert not batch.rotation_rate_delta_counts and batch.rotation_rate_scale == 0
    decoded = decode_batch(batch)
    assert decoded.rotation_rate_radps is None
    assert np.isnan(decoded.to_series().rotation_rate_radps).all()


def test_gaps_are_marked_and_their_counts_repeat():
    gap = np.zeros(10, bool)
    gap[[3, 4]] = True
    batch, _ = encode_batch(_series(10, 5, gap=gap), 0)
    assert batch.acceleration_delta_counts[9:15] == [0] * 6
    assert decode_batch(batch).gap.tolist() == gap.tolist()


def test_saturation_is_counted():
    series = _series(2, 0)
    loud = UniformImuSeries(0, SAMPLE_PERIOD_NS, np.full((2, 3), 100.0), series.rotation_rate_radps, series.gap)
    _, saturated = encode_batch(loud, 0)
    assert saturated == 6


@pytest.mark.parametrize(
    "corrupt",
    [
        lambda b: setattr(b, "sample_count", 0),
        lambda b: setattr(b, "sample_count", 11),
        lambda b: setattr(b, "sample_period_ns", -1),
        lambda b: b.fields.append(7),
        lambda b: b.ClearField("acceleration_delta_counts"),
        lambda b: setattr(b, "acceleration_scale", float("nan")),
        lambda b: setattr(b, "gap_mask", b"\xff\xff\xff"),
    ],
)
def test_invalid_batches_are_typed_errors(corrupt):
    batch, _ = encode_batch(_series(10, 5), 0)
    corrupt(batch)
    with pytest.raises(BatchDecodeError):
        decode_batch(batch.SerializeToString())


def test_garbage_bytes_are_a_typed_error():
    with pytest.raises(BatchDecodeError):
        decode_batch(b"\xff\x00garbage")


def test_batcher_aligns_batches_on_sequence_multiples_and_skips_before_not_before():
    batcher = Batcher(NOT_BEFORE, batch_samples=10)
    # Not-before lies 4 ms after a grid point: the first sample sent is the next one, sequence 1.
    first_index = NOT_BEFORE // SAMPLE_PERIOD_NS + 1
    series = _series(57, first_index - 3)
    batches = []
    for start in range(0, 57, 7):
        batches += batcher.push(series[start : start + 7])
    batches += batcher.flush()
    sequences = [b.sequence for b in batches]
    assert sequences == [1, 10, 20, 30, 40, 50]
    assert batcher.early_samples == 3
    assert [b.sample_count for b in batches] == [9] + [10] * 4 + [5]
    assert batches[0].first_sample_utc_ns == first_index * SAMPLE_PERIOD_NS
    assert sequence_of(batches[1].first_sample_utc_ns, NOT_BEFORE, SAMPLE_PERIOD_NS) == 10
    decoded = np.concatenate([decode_batch(b).acceleration_mps2 for b in batches])
    assert np.abs(decoded - series.acceleration_mps2[3:]).max() <= ACCELERATION_SCALE_MPS2


def test_batcher_flushes_at_a_jump_in_the_grid():
    batcher = Batcher(0, batch_samples=10)
    batches = batcher.push(_series(13, 100)) + batcher.push(_series(5, 500))
    assert [b.sequence for b in batches] == [100, 110]
    assert batches[1].sample_count == 3


def test_empty_series_and_bad_fields():
    with pytest.raises(ValueError):
        encode_batch(_series(0, 0), 0)
    with pytest.raises(ValueError):
        encode_batch(_series(3, 0), 0, frozenset({99}))


def test_batcher_stops_at_not_after():
    batcher = Batcher(0, batch_samples=10, not_after_utc_ns=125 * SAMPLE_PERIOD_NS)
    batches = batcher.push(_series(40, 100)) + batcher.flush()
    assert [b.sequence for b in batches] == [100, 110, 120]
    assert batches[-1].sample_count == 6  # 120..125 inclusive
    assert batcher.expired_samples == 14
