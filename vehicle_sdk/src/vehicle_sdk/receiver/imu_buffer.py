"""One grant's received IMU, on the phone's 100 Hz UTC grid, in a bounded ring (pure).

Samples are stored by absolute grid index (``utc_ns // period_ns``), so a batch that arrives late
lands in its place, a gap is simply a slot that never filled, and memory never grows past
``capacity_samples`` (the oldest samples are overwritten first).
"""

from __future__ import annotations

import numpy as np

from vehicle_sdk.imu_window import IMU_CHANNELS

DEFAULT_PERIOD_NS = 10_000_000
# 60 s at 100 Hz: a 5 s matching window plus ample time for the decision to settle.
DEFAULT_CAPACITY_SAMPLES = 6000


class ImuBuffer:
    """Ring buffer of IMU samples: ``samples`` rows are (a in m/s², ω in rad/s), device frame."""

    def __init__(self, capacity_samples: int = DEFAULT_CAPACITY_SAMPLES, period_ns: int = DEFAULT_PERIOD_NS) -> None:
        if capacity_samples < 1 or period_ns < 1:
            raise ValueError("capacity_samples and period_ns must be positive")
        self.period_ns = period_ns
        self.capacity_samples = capacity_samples
        self._grid = np.full(capacity_samples, -1, dtype=np.int64)
        self._samples = np.zeros((capacity_samples, IMU_CHANNELS), dtype=np.float64)
        self._is_gap = np.zeros(capacity_samples, dtype=bool)
        self._newest_grid: int | None = None

    def __len__(self) -> int:
        return int(np.count_nonzero(self._grid >= 0))

    @property
    def newest_utc_ns(self) -> int | None:
        """UTC ns (phone clock) of the newest sample held, or None when empty."""
        return None if self._newest_grid is None else self._newest_grid * self.period_ns

    def insert(self, first_grid_index: int, samples: np.ndarray, is_gap: np.ndarray) -> int:
        """Store ``samples`` [n, 6] and ``is_gap`` [n] from grid index ``first_grid_index`` on.

        Samples older than the ring's span behind the newest held are dropped; returns how many were stored.
        """
        count = len(samples)
        if count == 0:
            return 0
        grid = first_grid_index + np.arange(count, dtype=np.int64)
        newest = max(int(grid[-1]), self._newest_grid if self._newest_grid is not None else int(grid[-1]))
        keep = grid > newest - self.capacity_samples
        grid = grid[keep]
        slots = grid % self.capacity_samples
        self._grid[slots] = grid
        self._samples[slots] = samples[keep]
        self._is_gap[slots] = is_gap[keep]
        self._newest_grid = newest
        return int(keep.sum())

    def series(self, t0_utc_ns: int | None = None, t1_utc_ns: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Held samples with phone-clock time in [t0, t1] (all when None), oldest first.

        Returns (``utc_ns`` [M] int64, ``samples`` [M, 6] float64, ``is_gap`` [M] bool), copies.
        """
        held = self._grid >= 0
        utc_ns = self._grid * self.period_ns
        if t0_utc_ns is not None:
            held &= utc_ns >= t0_utc_ns
        if t1_utc_ns is not None:
            held &= utc_ns <= t1_utc_ns
        order = np.argsort(self._grid[held], kind="stable")
        return utc_ns[held][order], self._samples[held][order], self._is_gap[held][order]

    def clear(self) -> None:
        """Forget every sample (overwrites the values, not only the index)."""
        self._grid.fill(-1)
        self._samples.fill(0.0)
        self._is_gap.fill(False)
        self._newest_grid = None
