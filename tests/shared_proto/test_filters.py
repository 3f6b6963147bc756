import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared_proto.imu.filters import DEFAULT_CUTOFF_HZ, Biquad, LowPassFilter
from shared_proto.imu.grid import UniformImuSeries


def _series(values: np.ndarray, gap: np.ndarray | None = None, start: int = 0) -> UniformImuSeries:
    gap = np.zeros(len(values), bool) if gap is None else gap
    return UniformImuSeries(start, 10_000_000, values[:, :3], values[:, 3:], gap)


def test_response_is_butterworth():
    biquad = Biquad.butterworth_low_pass(8.0, 100.0)
    gain = biquad.gain(np.array([0.0, 8.0, 40.0]), 100.0)
    assert gain[0] == pytest.approx(1.0)
    assert gain[1] == pytest.approx(np.sqrt(0.5), rel=1e-6)
    assert gain[2] < 0.05


def test_sinusoids_pass_or_are_attenuated_by_frequency():
    t = np.arange(2000) / 100.0
    for frequency, low, high in ((1.0, 0.95, 1.05), (30.0, 0.0, 0.1)):
        values = np.repeat(np.sin(2 * np.pi * frequency * t)[:, None], 6, axis=1)
        out = LowPassFilter(DEFAULT_CUTOFF_HZ).process(_series(values)).acceleration_mps2[500:, 0]
        assert low < np.std(out) / np.std(values[500:, 0]) < high


def test_starts_in_steady_state_and_restarts_after_a_gap():
    values = np.full((40, 6), 3.0)
    values[20:] = -1.0
    gap = np.zeros(40, bool)
    gap[15:20] = True
    out = LowPassFilter().process(_series(values, gap))
    assert np.allclose(out.acceleration_mps2[:15], 3.0)
    assert np.allclose(out.acceleration_mps2[15:20], 3.0)  # gap points hold, marked
    assert np.allclose(out.acceleration_mps2[20:], -1.0)  # no transient from before the gap
    assert out.gap[15:20].all()


def test_cutoff_must_be_below_nyquist():
    with pytest.raises(ValueError):
        LowPassFilter(60.0)


@settings(max_examples=50)
@given(
    seed=st.integers(0, 2**31),
    length=st.integers(1, 300),
    chunk=st.integers(1, 50),
    cutoff=st.floats(0.5, 40.0),
)
def test_properties_causal_chunk_invariant_bounded(seed, length, chunk, cutoff):
    rng = np.random.default_rng(seed)
    values = rng.normal(0, 1, (length, 6))
    gap = rng.random(length) < 0.05
    whole = LowPassFilter(cutoff).process(_series(values, gap))
    streaming = LowPassFilter(cutoff)
    parts = [streaming.process(_series(values[i : i + chunk], gap[i : i + chunk], i * 10_000_000)) for i in range(0, length, chunk)]
    assert np.allclose(whole.acceleration_mps2, np.concatenate([p.acceleration_mps2 for p in parts]), rtol=0, atol=0)
    # Causal: changing the future leaves the past alone.
    changed = values.copy()
    changed[length // 2 :] += 100.0
    prefix = LowPassFilter(cutoff).process(_series(changed, gap)).rotation_rate_radps[: length // 2]
    assert np.array_equal(prefix, whole.rotation_rate_radps[: length // 2])
    # A Butterworth low-pass overshoots a step by under 5%: output stays near the input's range.
    span = np.abs(values).max()
    assert np.abs(whole.acceleration_mps2).max() <= 2.5 * span + 1e-9
