import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from shared_proto.imu.clock import BootClockEstimator, ClockOptions

EPOCH = 1_796_000_000_000_000_000
PERIOD = 10_000_000


def _stream(seconds: float, drift_ppm: float, seed: int, stall_probability: float = 0.01):
    rng = np.random.default_rng(seed)
    count = int(seconds * 100)
    since_boot = 3_000_000_000 + np.arange(count, dtype=np.int64) * PERIOD
    true_utc = since_boot + EPOCH + (since_boot * drift_ppm * 1e-6).astype(np.int64)
    delay = (rng.exponential(2e6, count) + 300_000).astype(np.int64)
    # Stalls: the app stops receiving for a while, then everything arrives in a burst.
    stalls = rng.random(count) < stall_probability
    for start in np.flatnonzero(stalls):
        delay[start : start + 20] += np.linspace(200e6, 0, len(delay[start : start + 20])).astype(np.int64)
    # The app receives samples in order: its wall clock at delivery never decreases.
    return since_boot, true_utc, np.maximum.accumulate(true_utc + delay)


def test_lower_envelope_ignores_bursts_and_jitter():
    since_boot, true_utc, received = _stream(60, 0.0, seed=1)
    clock = BootClockEstimator()
    utc = clock.update(since_boot, received)
    error = utc[200:] - true_utc[200:]
    # Late by about the smallest delivery delay (0.3 ms), never by the mean delay (2 ms) or the stalls.
    assert np.median(error) < 1_000_000
    assert np.percentile(np.abs(error), 99) < 2_000_000


def test_follows_drift():
    since_boot, true_utc, received = _stream(120, 80.0, seed=2)  # 80 ppm: 9.6 ms over 2 minutes
    utc = BootClockEstimator().update(since_boot, received)
    late = slice(-3000, None)
    assert np.percentile(np.abs(utc[late] - true_utc[late]), 99) < 1_500_000


def test_uncertainty_is_exposed_and_shrinks_once_the_envelope_forms():
    since_boot, _, received = _stream(30, 0.0, seed=3)
    clock = BootClockEstimator()
    clock.update(since_boot[:50], received[:50])
    early = clock.uncertainty_ns
    clock.update(since_boot[50:], received[50:])
    assert early > 0
    assert 0 <= clock.uncertainty_ns < early


def test_wall_clock_step_backwards_restarts_the_estimate():
    since_boot, true_utc, received = _stream(20, 0.0, seed=4, stall_probability=0.0)
    received[1000:] -= 3_600_000_000_000
    clock = BootClockEstimator()
    utc = clock.update(since_boot, received)
    assert clock.steps_detected == 1
    assert abs(int(utc[-1]) - int(true_utc[-1] - 3_600_000_000_000)) < 5_000_000


@settings(max_examples=40)
@given(
    seed=st.integers(0, 2**31),
    drift_ppm=st.floats(-100, 100),
    chunk=st.integers(1, 500),
    bucket_ms=st.sampled_from([200, 1000]),
)
def test_properties_causal_chunk_invariant_monotonic_never_early(seed, drift_ppm, chunk, bucket_ms):
    since_boot, true_utc, received = _stream(15, drift_ppm, seed)
    options = ClockOptions(bucket_ns=bucket_ms * 1_000_000)
    whole = BootClockEstimator(options).update(since_boot, received)
    chunked_clock = BootClockEstimator(options)
    chunked = np.concatenate(
        [chunked_clock.update(since_boot[i : i + chunk], received[i : i + chunk]) for i in range(0, len(since_boot), chunk)]
    )
    assert np.array_equal(whole, chunked)
    assert np.all(np.diff(whole) > 0)
    # A sample is never placed after the moment it was received (bar the 1 ns steps that keep
    # the mapping strictly increasing through a burst of equal receipt times).
    assert np.all(whole <= received + 1_000)
    # Nor much before the truth: the drift line may undershoot by at most the jitter of the minima.
    assert np.min(whole - true_utc) > -2_000_000
