"""Irregular samples onto the protocol's uniform 100 Hz UTC grid (docs/protocol.md).

Grid point ``g`` lies at ``g * period_ns`` UTC, so grid indexes mean the same thing on every
phone and across app restarts. Each grid point is linearly interpolated from the two input
samples around it; where those two lie more than ``max_gap_ns`` apart the point is a *gap*: it
is marked, holds the previous value and must not be used (nothing is invented across a gap).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from shared_proto.imu.samples import ImuSamples

SAMPLE_PERIOD_NS = 10_000_000
"""The protocol's grid period: 10 ms, 100 Hz."""


@dataclass(frozen=True)
class UniformImuSeries:
    """IMU samples on the uniform UTC grid, as the phone sends them.

    Sample ``i`` lies at ``start_utc_ns + i * period_ns``; ``start_utc_ns`` is a multiple of
    ``period_ns``.

    Attributes:
        start_utc_ns: UTC ns of the first sample.
        period_ns: grid period, ns (10_000_000).
        acceleration_mps2: float64 [N, 3], physical acceleration, gravity removed, device frame.
        rotation_rate_radps: float64 [N, 3], rad/s, device frame.
        gap: bool [N]; True marks a grid point with no measurement around it (values repeat the
            previous sample's and must not be used).
        clock_uncertainty_ns: one-sigma uncertainty of the boot-to-UTC mapping, ns.
    """

    start_utc_ns: int
    period_ns: int
    acceleration_mps2: np.ndarray
    rotation_rate_radps: np.ndarray
    gap: np.ndarray
    clock_uncertainty_ns: int = 0

    def __post_init__(self) -> None:
        gap = np.asarray(self.gap, dtype=bool).reshape(-1)
        count = len(gap)
        for name in ("acceleration_mps2", "rotation_rate_radps"):
            array = np.asarray(getattr(self, name), dtype=np.float64)
            if array.shape != (count, 3):
                raise ValueError(f"{name} must have shape [{count}, 3], got {array.shape}")
            object.__setattr__(self, name, array)
        object.__setattr__(self, "gap", gap)
        if self.period_ns <= 0:
            raise ValueError("period_ns must be positive")
        object.__setattr__(self, "start_utc_ns", int(self.start_utc_ns))
        object.__setattr__(self, "period_ns", int(self.period_ns))

    def __len__(self) -> int:
        return len(self.gap)

    def utc_ns(self) -> np.ndarray:
        """UTC ns of every sample, int64 [N]."""
        return self.start_utc_ns + np.arange(len(self), dtype=np.int64) * self.period_ns

    @property
    def start_index(self) -> int:
        """Grid index of the first sample (``start_utc_ns // period_ns``)."""
        return self.start_utc_ns // self.period_ns

    @property
    def end_utc_ns(self) -> int:
        """UTC ns one period after the last sample (where a continuation would start)."""
        return self.start_utc_ns + len(self) * self.period_ns

    def __getitem__(self, index: slice) -> UniformImuSeries:
        """A contiguous slice (step 1) of the series."""
        start, stop, step = index.indices(len(self))
        if step != 1:
            raise ValueError("only contiguous slices keep the grid uniform")
        return UniformImuSeries(
            self.start_utc_ns + start * self.period_ns,
            self.period_ns,
            self.acceleration_mps2[start:stop],
            self.rotation_rate_radps[start:stop],
            self.gap[start:stop],
            self.clock_uncertainty_ns,
        )

    @classmethod
    def empty(cls, start_utc_ns: int = 0, period_ns: int = SAMPLE_PERIOD_NS) -> UniformImuSeries:
        """No samples, starting at ``start_utc_ns``."""
        return cls(start_utc_ns, period_ns, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, bool))


def concatenate(parts: list[UniformImuSeries]) -> list[UniformImuSeries]:
    """Join consecutive series into as few as possible; a series starts where the grid jumps.

    Empty parts are dropped. The last part's clock uncertainty is kept for each joined run.
    """
    runs: list[list[UniformImuSeries]] = []
    for part in parts:
        if len(part) == 0:
            continue
        if runs and runs[-1][-1].end_utc_ns == part.start_utc_ns and runs[-1][-1].period_ns == part.period_ns:
            runs[-1].append(part)
        else:
            runs.append([part])
    return [
        UniformImuSeries(
            run[0].start_utc_ns,
            run[0].period_ns,
            np.concatenate([p.acceleration_mps2 for p in run]),
            np.concatenate([p.rotation_rate_radps for p in run]),
            np.concatenate([p.gap for p in run]),
            run[-1].clock_uncertainty_ns,
        )
        for run in runs
    ]


@dataclass(frozen=True)
class GridOptions:
    """Settings of :class:`GridResampler`.

    Attributes:
        period_ns: grid period (the protocol fixes 10 ms).
        max_gap_ns: two input samples further apart than this leave the grid points between
            them as gaps. 35 ms tolerates the irregular ~10.6 ms Core Motion spacing and one or
            two lost samples, and never bridges more than a few periods.
        restart_after_ns: a jump in input time longer than this (the phone slept, the wall
            clock was stepped) restarts the grid at the new time instead of filling the jump
            with gap points.
    """

    period_ns: int = SAMPLE_PERIOD_NS
    max_gap_ns: int = 35_000_000
    restart_after_ns: int = 2_000_000_000

    def __post_init__(self) -> None:
        if not 0 < self.period_ns <= self.max_gap_ns < self.restart_after_ns:
            raise ValueError("0 < period_ns <= max_gap_ns < restart_after_ns is required")


@dataclass
class GridResampler:
    """Streaming resampler of :class:`ImuSamples` onto the uniform UTC grid.

    :meth:`push` returns the grid points that the new samples complete (a point is emitted as
    soon as a sample at or after it has arrived). Samples not later than the previous one
    (duplicates, out of order) are rejected and counted in :attr:`rejections`; they never
    disturb the samples around them.
    """

    options: GridOptions = field(default_factory=GridOptions)
    rejections: Counter = field(default_factory=Counter)
    _last_utc_ns: int | None = None
    _last_values: np.ndarray | None = None
    _next_index: int | None = None
    _held: np.ndarray | None = None

    def push(self, samples: ImuSamples, clock_uncertainty_ns: int = 0) -> list[UniformImuSeries]:
        """Resample a chunk; returns the completed grid runs (usually one; more after a restart)."""
        period = self.options.period_ns
        times, values = self._accepted(samples)
        if len(times) == 0:
            return []
        runs: list[UniformImuSeries] = []
        previous_time = times[0] if self._last_utc_ns is None else self._last_utc_ns
        steps = np.diff(times, prepend=np.int64(previous_time))
        jumps = np.flatnonzero(steps > self.options.restart_after_ns)
        for piece_times, piece_values in zip(np.split(times, jumps), np.split(values, jumps)):
            if len(piece_times) == 0:
                continue
            if self._last_utc_ns is not None and piece_times[0] - self._last_utc_ns > self.options.restart_after_ns:
                self.rejections["grid_restart"] += 1
                self._last_utc_ns = None
                self._next_index = None
            runs.extend(self._resample(piece_times, piece_values, clock_uncertainty_ns, period))
        return runs

    def _accepted(self, samples: ImuSamples) -> tuple[np.ndarray, np.ndarray]:
        times = samples.utc_ns
        if len(times) == 0:
            return times, np.zeros((0, 6))
        values = np.concatenate([samples.acceleration_mps2, samples.rotation_rate_radps], axis=1)
        # A sample must be later than every sample accepted before it.
        floor = np.iinfo(np.int64).min if self._last_utc_ns is None else self._last_utc_ns
        running_max = np.maximum.accumulate(np.concatenate([np.array([floor], np.int64), times[:-1]]))
        keep = times > running_max
        if not keep.all():
            duplicate = ~keep & (times == running_max)
            for reason, count in (("duplicate", int(duplicate.sum())), ("out_of_order", int((~keep & ~duplicate).sum()))):
                if count:
                    self.rejections[reason] += count
        return times[keep], values[keep]

    def _resample(
        self, times: np.ndarray, values: np.ndarray, clock_uncertainty_ns: int, period: int
    ) -> list[UniformImuSeries]:
        if self._last_utc_ns is not None:
            times = np.concatenate([np.array([self._last_utc_ns], np.int64), times])
            values = np.concatenate([self._last_values[None, :], values])
        if self._next_index is None:
            self._next_index = -(-int(times[0]) // period)
        last_index = int(times[-1]) // period
        self._last_utc_ns = int(times[-1])
        self._last_values = values[-1].copy()
        if last_index < self._next_index:
            return []
        grid = np.arange(self._next_index, last_index + 1, dtype=np.int64) * period
        start_index = self._next_index
        self._next_index = last_index + 1
        right = np.searchsorted(times, grid, side="left")
        left = np.maximum(right - 1, 0)
        exact = times[right] == grid
        span = (times[right] - times[left]).astype(np.float64)
        gap = ~exact & (span > self.options.max_gap_ns)
        weight = np.where(exact | (span == 0), 1.0, (grid - times[left]) / np.where(span == 0, 1.0, span))
        out = values[left] + weight[:, None] * (values[right] - values[left])
        if gap.any():
            out = self._hold_gaps(out, gap)
        self._held = out[-1].copy()
        return [UniformImuSeries(start_index * period, period, out[:, :3], out[:, 3:], gap, clock_uncertainty_ns)]

    def _hold_gaps(self, out: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """Gap points repeat the last non-gap value (or the last emitted one, or zeros)."""
        source = np.maximum.accumulate(np.where(gap, -1, np.arange(len(gap))))
        start = self._held if self._held is not None else np.zeros(out.shape[1])
        held = np.where((source >= 0)[:, None], out[np.maximum(source, 0)], start)
        return np.where(gap[:, None], held, out)
