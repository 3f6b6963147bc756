import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shared_proto.imu.grid import UniformImuSeries

from vehicle_sdk.imu_window import (
    ENCODER_IMU_SAMPLES,
    ImuWindowError,
    imu_window,
    imu_window_of_series,
    window_times_utc_ns,
)

PERIOD_NS = 10_000_000
T0 = 1_780_000_000_000_000_000


def _series(count=700, start=T0 - 50 * PERIOD_NS):
    utc_ns = start + np.arange(count, dtype=np.int64) * PERIOD_NS
    seconds = (utc_ns - T0) / 1e9
    # Linear in time: interpolation must reproduce it exactly.
    samples = np.stack([seconds * (k + 1) + k for k in range(6)], axis=1)
    return utc_ns, samples


def test_a_five_second_window_has_450_samples_from_first_to_last_stamp():
    t1 = T0 + 149 * 1_000_000_000 // 30
    utc_ns, samples = _series()
    window = imu_window(utc_ns, samples, None, T0, t1)
    assert window.samples.shape == (ENCODER_IMU_SAMPLES, 6) and window.samples.dtype == np.float32
    assert window.utc_ns[0] == T0 and window.utc_ns[-1] == t1
    assert not window.is_gap.any() and window.coverage == 1.0
    expected = np.stack([(window.utc_ns - T0) / 1e9 * (k + 1) + k for k in range(6)], axis=1)
    np.testing.assert_allclose(window.samples, expected, rtol=1e-6, atol=1e-5)


def test_marked_and_missing_samples_are_reported_as_gaps_and_filled():
    utc_ns, samples = _series()
    is_gap = np.zeros(len(utc_ns), bool)
    is_gap[200:230] = True  # phone-marked gap
    keep = np.ones(len(utc_ns), bool)
    keep[400:450] = False  # never arrived
    window = imu_window(utc_ns[keep], samples[keep], is_gap[keep], T0, T0 + 5_000_000_000)
    intervals = window.gap_intervals_utc_ns()
    assert len(intervals) == 2
    (a0, a1), (b0, b1) = intervals
    assert utc_ns[199] < a0 and a1 < utc_ns[230]
    assert utc_ns[399] < b0 and b1 < utc_ns[450]
    assert np.isfinite(window.samples).all()
    assert 0.8 < window.coverage < 0.9


def test_window_beyond_the_data_is_all_gap_but_finite():
    utc_ns, samples = _series(count=10)
    window = imu_window(utc_ns, samples, None, T0 + 10**10, T0 + 2 * 10**10)
    assert window.is_gap.all() and np.isfinite(window.samples).all()
    empty = imu_window(np.zeros(0, np.int64), np.zeros((0, 6)), None, T0, T0 + 10**9)
    assert empty.is_gap.all() and not empty.samples.any()


def test_non_finite_values_count_as_gaps():
    utc_ns, samples = _series()
    samples[300, 2] = np.nan
    window = imu_window(utc_ns, samples, None, T0, T0 + 5_000_000_000)
    assert window.is_gap.sum() in (1, 2) and np.isfinite(window.samples).all()


@pytest.mark.parametrize(
    "args",
    [
        (np.array([0, 1]), np.zeros((3, 6)), None, 0, 10),
        (np.array([0, 0]), np.zeros((2, 6)), None, 0, 10),
        (np.array([0.0, 1.0]), np.zeros((2, 6)), None, 0, 10),
        (np.array([0, 1]), np.zeros((2, 6)), np.zeros(3, bool), 0, 10),
        (np.array([0, 1]), np.zeros((2, 6)), None, 10, 10),
    ],
    ids=["shape", "not-increasing", "float-times", "gap-shape", "empty-window"],
)
def test_bad_arguments_raise_a_typed_error(args):
    with pytest.raises(ImuWindowError):
        imu_window(*args)


def test_a_phone_sdk_series_goes_in_directly():
    utc_ns, samples = _series()
    series = UniformImuSeries(int(utc_ns[0]), PERIOD_NS, samples[:, :3], samples[:, 3:], np.zeros(len(utc_ns), bool))
    direct = imu_window(utc_ns, samples, None, T0, T0 + 4_000_000_000)
    via = imu_window_of_series(series, T0, T0 + 4_000_000_000)
    np.testing.assert_array_equal(direct.samples, via.samples)


@settings(max_examples=300)
@given(
    start=st.integers(-(10**12), 10**12),
    length=st.integers(1, 10**11),
    n=st.integers(2, 2000),
)
def test_window_times_are_increasing_and_span_exactly(start, length, n):
    times = window_times_utc_ns(start, start + length, n)
    assert times[0] == start and times[-1] == start + length
    assert len(times) == n and np.all(np.diff(times) >= 0)
