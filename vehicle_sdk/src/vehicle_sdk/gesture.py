"""Gestures only one rider makes: random rhythms for show requests and how well a phone's motion follows one.

Pure (numpy only). The vehicle picks a rhythm per request at random (:func:`random_rhythm`: 3 or 4 beats
at uneven intervals of at least :data:`MIN_GAP_S` within :data:`MAX_SPAN_S`), sends it in a ``ShowRequest``
(``VehicleReceiver.send_show_request``, beats in ms: :func:`rhythm_ms`), and looks for it in the phone's IMU
(:func:`rhythm_fit`): the band-passed, rectified and smoothed acceleration magnitude (the motion's energy,
whatever the phone's orientation) correlated with a train of pulses at the beat times, searched over a
lag of 0 to :data:`MAX_LAG_S` after the request's start for the rider's reaction time. Pearson correlation
weighs the quiet between the beats as much as the beats, so continuous motion (walking, waving) and
another rhythm score low. docs/matching.md ("Show requests: the rhythm") measures how often two
independent rhythms coincide.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_BEATS = 3
MAX_BEATS = 4
MIN_GAP_S = 0.6
"""Shortest interval between two beats: a raise and lower of a phone takes about half a second."""
MAX_GAP_S = 1.8
MAX_SPAN_S = 4.0
"""The last beat lies at most this long after the first."""
MIN_GAP_DIFFERENCE_S = 0.25
"""Any two intervals of a rhythm differ by at least this much, so it is uneven (no steady beat a waver could hit)."""
MAX_LAG_S = 3.0
"""The longest reaction time searched: a rider answers 0.5-3 s after the prompt."""
BAND_HZ = (0.4, 4.0)
"""The band of a hand's raise or shake; gravity leaks, drift and tremor lie outside."""
SMOOTH_S = 0.15
"""Width of the moving average that turns the rectified band-passed magnitude into an envelope."""
PULSE_SIGMA_S = 0.12
"""Width (standard deviation) of each beat's pulse in the template: covers a rider's timing error."""
TAIL_S = 1.0
"""How long after the last beat (at the longest lag) the window scored reaches."""
SCORE_RATE_HZ = 25.0
"""The envelope is scored at about this rate (it holds nothing faster)."""
MATCH_SCORE = 0.7
"""A fit at or above this says the phone followed the rhythm. On 10 000 synthetic answers (docs/matching.md,
"Show requests: the rhythm"), 11 % of real answers fall under it and 5.3 % of independent random rhythms reach it:
one request of 3-4 beats is evidence, not proof, on its own."""


@dataclass(frozen=True)
class RhythmFit:
    """How well a phone's motion follows a rhythm.

    Attributes:
        score: the best Pearson correlation in [-1, 1] between the motion's envelope and the beat pulses over the
            lags searched (0 when the motion is flat or the window holds no full lag).
        lag_s: the lag of that best correlation, s after the start (the rider's reaction time).
    """

    score: float
    lag_s: float

    @property
    def matches(self) -> bool:
        """Whether the fit reaches :data:`MATCH_SCORE`."""
        return self.score >= MATCH_SCORE


def random_rhythm(rng: np.random.Generator, beats: int | None = None) -> np.ndarray:
    """Beat offsets in seconds after the start (the first 0): 3 or 4 beats (``beats`` picks), intervals in
    [:data:`MIN_GAP_S`, :data:`MAX_GAP_S`] that differ pairwise by at least :data:`MIN_GAP_DIFFERENCE_S`, the last
    beat within :data:`MAX_SPAN_S`. Offsets are whole milliseconds (what a ``Gesture`` carries)."""
    count = int(rng.integers(MIN_BEATS, MAX_BEATS + 1)) if beats is None else int(beats)
    if not MIN_BEATS <= count <= MAX_BEATS:
        raise ValueError(f"a rhythm has {MIN_BEATS} to {MAX_BEATS} beats")
    while True:
        gaps = np.round(rng.uniform(MIN_GAP_S, MAX_GAP_S, count - 1), 3)
        if gaps.sum() > MAX_SPAN_S:
            continue
        differences = np.abs(gaps[:, None] - gaps[None, :])[np.triu_indices(count - 1, 1)]
        if differences.size and differences.min() < MIN_GAP_DIFFERENCE_S:
            continue
        return np.concatenate([[0.0], np.cumsum(gaps)]).round(3)


def rhythm_ms(beats_s) -> list[int]:
    """Beat offsets in whole ms, as ``Gesture.beat_offsets_ms`` carries them."""
    return [int(round(beat * 1000.0)) for beat in np.asarray(beats_s, dtype=np.float64)]


def _band_pass(signal: np.ndarray, rate_hz: float, band_hz: tuple[float, float]) -> np.ndarray:
    """Zero-phase FFT band-pass (a cosine taper of 0.2 Hz at each edge), zero-padded to twice the length so the
    end of the window does not ring into its start (the FFT is circular): the fit of a window must not depend on
    what the phone did just after it."""
    count = len(signal)
    padded = 2 * count
    spectrum = np.fft.rfft(signal - signal.mean(), padded)
    frequency = np.fft.rfftfreq(padded, 1.0 / rate_hz)
    low, high = band_hz
    taper = 0.2
    gain = np.clip((frequency - (low - taper)) / taper, 0.0, 1.0) * np.clip(((high + taper) - frequency) / taper, 0.0, 1.0)
    return np.fft.irfft(spectrum * gain, padded)[:count]


def motion_envelope(imu_accel_mps2: np.ndarray, rate_hz: float) -> tuple[np.ndarray, float]:
    """The motion's energy over time: |a| band-passed to :data:`BAND_HZ`, rectified, smoothed over
    :data:`SMOOTH_S` and decimated to about :data:`SCORE_RATE_HZ`; returns (envelope, its rate in Hz).
    Non-finite rows (gaps) are bridged linearly between their neighbours (no step for the band-pass to ring on)."""
    acceleration = np.asarray(imu_accel_mps2, dtype=np.float64).reshape(-1, 3)
    finite = np.isfinite(acceleration).all(axis=1)
    if not finite.any():
        return np.zeros(0), rate_hz
    if not finite.all():
        index = np.arange(len(acceleration))
        acceleration = np.stack([np.interp(index, index[finite], axis[finite]) for axis in acceleration.T], axis=1)
    band = np.linalg.norm(np.stack([_band_pass(axis, rate_hz, BAND_HZ) for axis in acceleration.T], axis=1), axis=1)
    width = max(1, int(round(SMOOTH_S * rate_hz)))
    smooth = np.convolve(band, np.ones(width) / width, mode="same")
    step = max(1, int(round(rate_hz / SCORE_RATE_HZ)))
    return smooth[::step], rate_hz / step


def rhythm_fit(imu_accel_mps2: np.ndarray, rate_hz: float, beats_s, start_s: float, max_lag_s: float = MAX_LAG_S) -> RhythmFit:
    """How well the phone's motion follows the rhythm ``beats_s`` (s after the start, the first 0) asked for at
    ``start_s`` (s after the first IMU sample: the request's ``start_utc_ns`` on the IMU's clock).

    ``imu_accel_mps2`` [N, 3] is the phone's acceleration (gravity removed, m/s²) on a uniform grid of ``rate_hz``;
    its :func:`motion_envelope` is scored by :func:`envelope_fit`.
    """
    envelope, rate = motion_envelope(imu_accel_mps2, rate_hz)
    return envelope_fit(envelope, rate, beats_s, start_s, max_lag_s)


def envelope_fit(envelope: np.ndarray, rate_hz: float, beats_s, start_s: float, max_lag_s: float = MAX_LAG_S,
                 lags_s: np.ndarray | None = None) -> RhythmFit:
    """How well a motion envelope [N] (uniform at ``rate_hz``, its first sample at 0 s) follows the rhythm
    ``beats_s`` asked for at ``start_s``: the phone's (:func:`rhythm_fit`) or a person's in the video
    (``vehicle_sdk.show_answer``).

    The window scored is fixed, from the start to ``max_lag_s`` + the rhythm + :data:`TAIL_S` (or the end of
    the data); for each lag from 0 to ``max_lag_s`` (those whose rhythm and tail the data covers; or only those
    of ``lags_s`` among them) the template is a Gaussian pulse (:data:`PULSE_SIGMA_S`) at each beat plus the lag
    and quiet everywhere else, so every move in the window that is not on a beat counts against the fit, before,
    between and after the beats.
    """
    beats = np.asarray(beats_s, dtype=np.float64).reshape(-1)
    if len(beats) == 0 or not np.all(np.isfinite(beats)):
        raise ValueError("a rhythm needs at least one finite beat")
    envelope = np.asarray(envelope, dtype=np.float64).reshape(-1)
    rate = float(rate_hz)
    first = max(0, int(round(start_s * rate)))
    window = envelope[first : first + int(np.ceil((max_lag_s + beats[-1] + TAIL_S) * rate)) + 1]
    offset_s = first / rate - start_s  # > 0 only when the data starts after the request's start
    lags = np.arange(int(np.floor(max_lag_s * rate)) + 1) / rate if lags_s is None else np.asarray(lags_s, float)
    times = offset_s + np.arange(len(window)) / rate
    lags = lags[(lags >= offset_s) & (lags + beats[-1] + TAIL_S <= times[-1] + 0.5 / rate)] if len(window) else lags[:0]
    centred = window - window.mean() if len(window) else window
    spread = float(np.linalg.norm(centred))
    if len(lags) == 0 or spread < 1e-9:
        return RhythmFit(0.0, 0.0)
    pulses = np.exp(-0.5 * ((times[None, :, None] - lags[:, None, None] - beats[None, None, :]) / PULSE_SIGMA_S) ** 2).sum(axis=2)
    pulses -= pulses.mean(axis=1, keepdims=True)
    correlation = (pulses @ centred) / (np.linalg.norm(pulses, axis=1) * spread)
    best = int(np.argmax(correlation))
    return RhythmFit(float(correlation[best]), float(lags[best]))


def rhythm_score(imu_accel_mps2: np.ndarray, rate_hz: float, beats_s, start_s: float, max_lag_s: float = MAX_LAG_S) -> float:
    """:func:`rhythm_fit`'s score alone: the best correlation in [-1, 1] over the lags searched."""
    return rhythm_fit(imu_accel_mps2, rate_hz, beats_s, start_s, max_lag_s).score
