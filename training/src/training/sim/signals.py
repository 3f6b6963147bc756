"""Smooth random signals and ramps on the simulator's uniform time grid."""

from __future__ import annotations

import numpy as np


def smooth_noise(rng: np.random.Generator, count: int, dt_s: float, cutoff_hz: float, std: float) -> np.ndarray:
    """Zero-mean Gaussian noise band-limited to about ``cutoff_hz``, standard deviation ``std``: [count].

    White noise shaped in the frequency domain by a Gaussian of width ``cutoff_hz``, so the result is
    smooth (every derivative exists), which keeps its second derivative (acceleration) finite.
    """
    if count == 0 or std == 0.0:
        return np.zeros(count)
    spectrum = np.fft.rfft(rng.standard_normal(count))
    freqs = np.fft.rfftfreq(count, dt_s)
    spectrum *= np.exp(-0.5 * (freqs / max(cutoff_hz, 1e-6)) ** 2)
    spectrum[0] = 0.0
    signal = np.fft.irfft(spectrum, count)
    spread = signal.std()
    return signal * (std / spread) if spread > 1e-12 else np.zeros(count)


def raised_cosine(t_s: np.ndarray, start_s: float, duration_s: float) -> np.ndarray:
    """0 before ``start_s``, 1 after ``start_s + duration_s``, a half-cosine in between: [len(t_s)]."""
    u = np.clip((np.asarray(t_s) - start_s) / max(duration_s, 1e-9), 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * u)

