import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared_proto.imu.grid import SAMPLE_PERIOD_NS, GridOptions, GridResampler, UniformImuSeries, concatenate
from shared_proto.imu.samples import ImuSamples

T0 = 1_796_000_000_003_000_000  # deliberately not on the grid


def _linear(times: np.ndarray) -> ImuSamples:
    """Samples of a signal linear in time (resampling must reproduce it exactly)."""
    seconds = (times - T0) / 1e9
    acceleration = np.stack([seconds, 2 * seconds, -seconds], axis=1)
    return ImuSamples(times, acceleration, 0.5 * acceleration)


def _run(resampler: GridResampler, samples: ImuSamples, chunk: int) -> UniformImuSeries:
    runs = []
    for start in range(0, len(samples), chunk):
        runs += resampler.push(samples[start : start + chunk])
    joined = concatenate(runs)
    assert len(joined) == 1
    return joined[0]


def test_grid_is_anchored_at_multiples_of_the_period():
    times = T0 + np.arange(100, dtype=np.int64) * 10_600_000
    series = _run(GridResampler(), _linear(times), 100)
    assert series.start_utc_ns % SAMPLE_PERIOD_NS == 0
    assert series.start_utc_ns >= times[0]
    assert series.utc_ns()[-1] <= times[-1]
    assert not series.gap.any()
    seconds = (series.utc_ns() - T0) / 1e9
    assert np.allclose(series.acceleration_mps2[:, 1], 2 * seconds)


def test_duplicates_and_out_of_order_are_counted_and_do_not_disturb_neighbours():
    times = T0 + np.arange(50, dtype=np.int64) * 10_000_000
    shuffled = np.r_[times[:10], times[9], times[5], times[10:]]
    resampler = GridResampler()
    series = _run(resampler, _linear(shuffled), 7)
    clean = _run(GridResampler(), _linear(times), 7)
    assert resampler.rejections["duplicate"] == 1
    assert resampler.rejections["out_of_order"] == 1
    assert np.array_equal(series.acceleration_mps2, clean.acceleration_mps2)


def test_gaps_are_marked_not_interpolated():
    times = T0 + np.arange(60, dtype=np.int64) * 10_000_000
    times = np.r_[times[:20], times[30:]]  # 100 ms missing
    series = _run(GridResampler(), _linear(times), 60)
    gap_times = series.utc_ns()[series.gap]
    assert len(gap_times) == 11  # grid points 200..300 ms lie between the samples at 193 and 303 ms
    assert gap_times.min() > times[19] and gap_times.max() < times[20]
    held = series.acceleration_mps2[series.gap]
    assert np.all(held == series.acceleration_mps2[np.flatnonzero(series.gap)[0] - 1])


def test_a_long_jump_restarts_the_grid_instead_of_filling_it():
    times = np.r_[T0 + np.arange(20) * 10_000_000, T0 + 60_000_000_000 + np.arange(20) * 10_000_000]
    resampler = GridResampler()
    runs = resampler.push(_linear(times.astype(np.int64)))
    assert len(runs) == 2
    assert resampler.rejections["grid_restart"] == 1
    assert sum(len(run) for run in runs) < 45


def test_options_are_checked():
    with pytest.raises(ValueError):
        GridOptions(max_gap_ns=1)


@settings(max_examples=60)
@given(
    spacing=st.lists(st.integers(3_000_000, 30_000_000), min_size=5, max_size=300),
    chunk=st.integers(1, 64),
)
def test_properties_uniform_chunk_invariant_exact_on_linear_signals(spacing, chunk):
    times = T0 + np.cumsum(np.array(spacing, dtype=np.int64))
    samples = _linear(times)
    whole = concatenate(GridResampler().push(samples))
    pieces = _run(GridResampler(), samples, chunk) if whole else None
    if not whole:
        return
    series = whole[0]
    assert np.array_equal(series.acceleration_mps2, pieces.acceleration_mps2)
    assert series.start_utc_ns % SAMPLE_PERIOD_NS == 0
    # Every grid point between the first and last sample is emitted exactly once.
    assert series.start_utc_ns == -(-times[0] // SAMPLE_PERIOD_NS) * SAMPLE_PERIOD_NS
    assert series.utc_ns()[-1] == times[-1] // SAMPLE_PERIOD_NS * SAMPLE_PERIOD_NS
    seconds = (series.utc_ns() - T0) / 1e9
    assert np.allclose(series.acceleration_mps2[:, 0], seconds, atol=1e-9)


def test_series_slicing_and_empty():
    series = UniformImuSeries(100, 10, np.zeros((5, 3)), np.zeros((5, 3)), np.zeros(5, bool))
    part = series[2:4]
    assert part.start_utc_ns == 120 and len(part) == 2 and part.start_index == 12
    assert len(UniformImuSeries.empty()) == 0
    with pytest.raises(ValueError):
        UniformImuSeries(0, 10, np.zeros((2, 3)), np.zeros((3, 3)), np.zeros(2, bool))
