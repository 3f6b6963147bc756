"""Causal low-pass filtering of the uniform IMU series (the paper's best IMU variant: low-passed (a, ω)).

A second-order Butterworth section (bilinear transform, cut-off pre-warped) run forward only, so
a live phone and an offline replay compute the same value from the same past, sample for sample.
The default cut-off is measured on the real recordings: see docs/phone_sdk.md, "Choosing the
cut-off".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared_proto.imu.grid import SAMPLE_PERIOD_NS, UniformImuSeries

DEFAULT_CUTOFF_HZ = 8.0
"""Default cut-off, Hz: above it the real recordings' spectra are at their noise floor (docs)."""


@dataclass(frozen=True)
class Biquad:
    """Coefficients of ``y[n] = b0 x[n] + b1 x[n-1] + b2 x[n-2] - a1 y[n-1] - a2 y[n-2]``."""

    b0: float
    b1: float
    b2: float
    a1: float
    a2: float

    @classmethod
    def butterworth_low_pass(cls, cutoff_hz: float, sample_rate_hz: float) -> Biquad:
        """Second-order Butterworth low-pass; unity gain at DC."""
        if not 0 < cutoff_hz < sample_rate_hz / 2:
            raise ValueError(f"cut-off {cutoff_hz} Hz must lie in (0, {sample_rate_hz / 2}) Hz")
        k = math.tan(math.pi * cutoff_hz / sample_rate_hz)
        norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
        b0 = k * k * norm
        return cls(b0, 2.0 * b0, b0, 2.0 * (k * k - 1.0) * norm, (1.0 - math.sqrt(2.0) * k + k * k) * norm)

    def gain(self, frequency_hz: np.ndarray, sample_rate_hz: float) -> np.ndarray:
        """Magnitude response |H| at ``frequency_hz``."""
        z = np.exp(-2j * np.pi * np.asarray(frequency_hz, dtype=np.float64) / sample_rate_hz)
        return np.abs((self.b0 + self.b1 * z + self.b2 * z * z) / (1.0 + self.a1 * z + self.a2 * z * z))


class LowPassFilter:
    """Streaming causal low-pass over the 6 channels (a_x, a_y, a_z, ω_x, ω_y, ω_z) of a series.

    Gap points pass through unchanged (they are marked and unused) and do not feed the filter;
    the first measured point after a gap (or at the start) starts the filter in its steady state
    at that value, so no transient is invented from data that does not exist.
    """

    def __init__(self, cutoff_hz: float = DEFAULT_CUTOFF_HZ, period_ns: int = SAMPLE_PERIOD_NS) -> None:
        self.cutoff_hz = float(cutoff_hz)
        self.coefficients = Biquad.butterworth_low_pass(self.cutoff_hz, 1e9 / period_ns)
        self._state: tuple[list[float], list[float]] | None = None  # transposed direct form II, 6 channels
        self._held = [0.0] * 6

    def reset(self) -> None:
        """Forget the past (the next measured point restarts the filter)."""
        self._state = None

    def process(self, series: UniformImuSeries) -> UniformImuSeries:
        """Filter one chunk of a series; state carries over to the next call."""
        x = np.concatenate([series.acceleration_mps2, series.rotation_rate_radps], axis=1)
        c = self.coefficients
        b0, b1, b2, a1, a2 = c.b0, c.b1, c.b2, c.a1, c.a2
        # Plain floats: at 6 channels and tens of samples per call, numpy's per-call overhead
        # would cost ten times the arithmetic.
        state = self._state
        held = self._held
        rows = []
        for sample, is_gap in zip(x.tolist(), series.gap.tolist()):
            if is_gap:
                state = None
                rows.append(held)
                continue
            if state is None:
                # Steady state for a constant input equal to this sample (unity DC gain).
                state = ([v * (1.0 - b0) for v in sample], [v * (b2 - a2) for v in sample])
            s0, s1 = state
            out = [b0 * v + z0 for v, z0 in zip(sample, s0)]
            state = (
                [b1 * v - a1 * y + z1 for v, y, z1 in zip(sample, out, s1)],
                [b2 * v - a2 * y for v, y in zip(sample, out)],
            )
            rows.append(out)
            held = out
        self._state = state
        self._held = held
        y = np.array(rows, dtype=np.float64).reshape(-1, 6)
        return UniformImuSeries(series.start_utc_ns, series.period_ns, y[:, :3], y[:, 3:], series.gap, series.clock_uncertainty_ns)
