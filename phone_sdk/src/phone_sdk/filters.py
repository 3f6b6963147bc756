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

from phone_sdk.grid import SAMPLE_PERIOD_NS, UniformImuSeries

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
        self._state: np.ndarray | None = None  # [2, 6], transposed direct form II
        self._held = np.zeros(6)

    def reset(self) -> None:
        """Forget the past (the next measured point restarts the filter)."""
        self._state = None

    def process(self, series: UniformImuSeries) -> UniformImuSeries:
        """Filter one chunk of a series; state carries over to the next call."""
        x = np.concatenate([series.acceleration_mps2, series.rotation_rate_radps], axis=1)
        y = np.empty_like(x)
        c = self.coefficients
        state = self._state
        held = self._held
        for i in range(len(x)):
            if series.gap[i]:
                state = None
                y[i] = held
                continue
            sample = x[i]
            if state is None:
                # Steady state for a constant input equal to this sample (unity DC gain).
                state = np.stack([sample * (1.0 - c.b0), sample * (c.b2 - c.a2)])
            out = c.b0 * sample + state[0]
            state = np.stack([c.b1 * sample - c.a1 * out + state[1], c.b2 * sample - c.a2 * out])
            y[i] = out
            held = out
        self._state = state
        self._held = held
        return UniformImuSeries(series.start_utc_ns, series.period_ns, y[:, :3], y[:, 3:], series.gap, series.clock_uncertainty_ns)
