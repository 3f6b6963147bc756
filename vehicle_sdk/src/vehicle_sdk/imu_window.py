"""The IMU window of a video window: ``[t0_utc_ns, t1_utc_ns]`` resampled to 450 samples, gaps reported.

One implementation, used by the vehicle's matcher on live buffers and by training on recordings, so the
encoders see exactly the same input in both places. Pure: arrays in, arrays out.

Input is a time series on (roughly) the phone SDK's 100 Hz grid, the form of
``shared_proto.imu.pipeline.UniformImuSeries``: ``utc_ns`` [N] int64 strictly increasing, ``samples`` [N, 6]
float = (a_x, a_y, a_z in m/s², physical acceleration with gravity removed; ω_x, ω_y, ω_z in rad/s),
device frame, and ``is_gap`` [N] bool marking grid points that carry no measurement. Grid points may
also simply be absent from the arrays; a missing stretch is found from the spacing.

Output sample k lies at ``t0_utc_ns + k * (t1_utc_ns - t0_utc_ns) // (n_samples - 1)`` (both ends
included: a 150-frame window from the first frame's stamp to the last frame's gives 3 IMU samples per
frame). Each is linearly interpolated between its two neighbouring measurements. It is a *gap* when
a neighbour is missing, marked as a gap, not finite (in float32), or when the neighbours are further apart than
``max_step_ns``; gap samples are filled by linear interpolation across the gap (held flat at the ends,
zero when the window holds no measurement at all) so that an encoder gets finite numbers, and are
reported in ``ImuWindow.is_gap`` so the caller decides whether the window is usable.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from vehicle_sdk.window import WindowSpec

IMU_CHANNELS = 6
ENCODER_IMU_SAMPLES = WindowSpec().imu_samples
"""Samples of the default window's IMU input (3 per frame over 150 frames: 450); a card's window may say otherwise."""
# Neighbours on a 100 Hz grid are 10 ms apart; 15 ms accepts jitter but never bridges a missing sample.
DEFAULT_MAX_STEP_NS = 15_000_000


class ImuWindowError(ValueError):
    """The arguments do not describe a time series and a window."""


@dataclass(frozen=True)
class ImuWindow:
    """An IMU window ready for the encoder.

    ``utc_ns`` [n] int64: the output sample times. ``samples`` [n, 6] float32: (a in m/s², ω in rad/s),
    device frame. ``is_gap`` [n] bool: True where the value is filled, not measured.
    """

    utc_ns: np.ndarray
    samples: np.ndarray
    is_gap: np.ndarray

    @property
    def coverage(self) -> float:
        """Fraction of the window's samples that are measured, in [0, 1]."""
        return float(1.0 - self.is_gap.mean()) if self.is_gap.size else 0.0

    def gap_intervals_utc_ns(self) -> list[tuple[int, int]]:
        """Each run of gap samples as (first gap sample's utc_ns, last gap sample's utc_ns)."""
        flags = np.concatenate(([False], self.is_gap, [False])).astype(np.int8)
        starts = np.flatnonzero(np.diff(flags) == 1)
        ends = np.flatnonzero(np.diff(flags) == -1) - 1
        return [(int(self.utc_ns[s]), int(self.utc_ns[e])) for s, e in zip(starts, ends)]


def window_times_utc_ns(t0_utc_ns: int, t1_utc_ns: int, n_samples: int = ENCODER_IMU_SAMPLES) -> np.ndarray:
    """The [n_samples] int64 output times of a window, both ends included."""
    if n_samples < 2:
        raise ImuWindowError(f"a window needs at least 2 samples, got {n_samples}")
    if not t1_utc_ns > t0_utc_ns:
        raise ImuWindowError(f"window end {t1_utc_ns} is not after its start {t0_utc_ns}")
    steps = np.arange(n_samples, dtype=np.int64) * np.int64(t1_utc_ns - t0_utc_ns) // np.int64(n_samples - 1)
    return np.int64(t0_utc_ns) + steps


def imu_window(
    utc_ns: np.ndarray,
    samples: np.ndarray,
    is_gap: np.ndarray | None,
    t0_utc_ns: int,
    t1_utc_ns: int,
    n_samples: int = ENCODER_IMU_SAMPLES,
    max_step_ns: int = DEFAULT_MAX_STEP_NS,
) -> ImuWindow:
    """Resample the series (``utc_ns`` [N], ``samples`` [N, 6], ``is_gap`` [N] or None) onto the window.

    Raises :class:`ImuWindowError` when the arrays are not a series (wrong shapes, times not strictly
    increasing) or the window is empty. Values that are not finite in float32 are treated as gaps, never
    propagated.
    """
    times = np.asarray(utc_ns)
    values = np.asarray(samples, dtype=np.float64)
    if times.ndim != 1 or not np.issubdtype(times.dtype, np.integer):
        raise ImuWindowError(f"utc_ns must be a 1-D integer array, got {times.dtype} {times.shape}")
    if values.shape != (times.size, IMU_CHANNELS):
        raise ImuWindowError(f"samples must be [{times.size}, {IMU_CHANNELS}], got {list(values.shape)}")
    gap = np.zeros(times.size, dtype=bool) if is_gap is None else np.asarray(is_gap, dtype=bool)
    if gap.shape != times.shape:
        raise ImuWindowError(f"is_gap must be [{times.size}], got {list(gap.shape)}")
    times = times.astype(np.int64)
    if times.size > 1 and not np.all(np.diff(times) > 0):
        raise ImuWindowError("utc_ns must be strictly increasing")
    out_times = window_times_utc_ns(t0_utc_ns, t1_utc_ns, n_samples)

    # Beyond float32's range a value cannot be represented in the output: as bad as NaN.
    with np.errstate(over="ignore", invalid="ignore"):
        representable = np.all(np.isfinite(values) & (np.abs(values) <= np.finfo(np.float32).max), axis=1)
    measured = ~gap & representable
    out = np.zeros((n_samples, IMU_CHANNELS), dtype=np.float32)
    out_gap = np.ones(n_samples, dtype=bool)
    if not measured.any():
        return ImuWindow(out_times, out, out_gap)

    # An output sample is measured when it sits exactly on a measured input point, or between two
    # measured neighbours that are at most max_step_ns apart.
    right = np.searchsorted(times, out_times, side="left")
    exact = (right < times.size) & (times[np.minimum(right, times.size - 1)] == out_times)
    exact_ok = exact & measured[np.minimum(right, times.size - 1)]
    left = right - 1
    inside = (left >= 0) & (right < times.size)
    left_c = np.clip(left, 0, times.size - 1)
    right_c = np.clip(right, 0, times.size - 1)
    bracket_ok = (
        inside & measured[left_c] & measured[right_c] & ((times[right_c] - times[left_c]) <= max_step_ns)
    )
    out_gap = ~(exact_ok | bracket_ok)

    # Interpolate over measured points only: across gaps this is the fill, elsewhere the value.
    origin = np.int64(t0_utc_ns)
    known_t = (times[measured] - origin).astype(np.float64)
    query_t = (out_times - origin).astype(np.float64)
    known_v = values[measured]
    for channel in range(IMU_CHANNELS):
        out[:, channel] = np.interp(query_t, known_t, known_v[:, channel])
    return ImuWindow(out_times, out, out_gap)


class UniformImuSeriesLike(Protocol):
    """What :func:`imu_window_of_series` reads: the shape of ``shared_proto.imu.grid.UniformImuSeries``."""

    acceleration_mps2: np.ndarray
    rotation_rate_radps: np.ndarray
    gap: np.ndarray
    start_utc_ns: int
    end_utc_ns: int

    def utc_ns(self) -> np.ndarray: ...

    def __len__(self) -> int: ...


def series_covers(series: UniformImuSeriesLike | None, t0_utc_ns: int, t1_utc_ns: int) -> bool:
    """Whether ``series`` spans ``[t0_utc_ns, t1_utc_ns]`` (a window outside it has no IMU, not a filled one)."""
    return series is not None and len(series) > 0 and series.start_utc_ns <= t0_utc_ns and series.end_utc_ns >= t1_utc_ns


def imu_window_of_series(
    series: UniformImuSeriesLike,
    t0_utc_ns: int,
    t1_utc_ns: int,
    n_samples: int = ENCODER_IMU_SAMPLES,
    max_step_ns: int = DEFAULT_MAX_STEP_NS,
) -> ImuWindow:
    """:func:`imu_window` of a phone SDK series (acceleration [N, 3] m/s², rotation rate [N, 3] rad/s, gap [N])."""
    samples = np.hstack([series.acceleration_mps2, series.rotation_rate_radps])
    return imu_window(series.utc_ns(), samples, series.gap, t0_utc_ns, t1_utc_ns, n_samples, max_step_ns)
