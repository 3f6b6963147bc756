"""Boot time to UTC: a lower-envelope estimate from (since-boot time, wall clock at receipt) pairs.

Every sample reaches the app some time after the sensor stamped it, so ``received_utc_ns −
since_boot_ns`` is the boot's UTC *plus a delivery delay that is never negative*. The smallest
values are the least delayed, which is why the estimate follows the lower envelope of these
offsets, never their mean (jitter and stalls that release bursts only ever add delay).

The offsets are gathered into buckets (1 s of since-boot time by default); each closed bucket
contributes its minimum. With enough buckets, a robust least-squares line through the recent
minima follows the drift between the phone's sensor clock and its wall clock; before that, the
lowest of the last five minima is used. The spread of the minima about that line is the exposed uncertainty.
What no receiver can observe is the constant part of the delivery delay (the fastest delivery
is still a little late): the estimate is late by that amount, typically well under 1 ms.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

_MAD_TO_SIGMA = 1.4826
RECENT_MINIMA = 5


@dataclass(frozen=True)
class ClockOptions:
    """Settings of :class:`BootClockEstimator`.

    Attributes:
        bucket_ns: since-boot span whose minimum offset becomes one envelope point.
        window_buckets: how many recent envelope points the drift line is fitted to.
        min_buckets_for_drift: envelope points needed before a drift slope is fitted.
        min_drift_span_ns: the envelope points must also span this long before a slope is
            fitted: over a short span the delivery jitter swamps any real drift.
        max_drift_ppm: the fitted slope is clamped to ±this (crystals drift tens of ppm; NTP
            slews at most 500 ppm): a wild slope extrapolated forward would misplace samples.
        step_threshold_ns: an envelope point this far from the model means the wall clock was
            stepped (set by the user or by NTP): the estimator starts over from that point.
    """

    bucket_ns: int = 1_000_000_000
    window_buckets: int = 60
    min_buckets_for_drift: int = 10
    min_drift_span_ns: int = 20_000_000_000
    max_drift_ppm: float = 500.0
    step_threshold_ns: int = 500_000_000

    def __post_init__(self) -> None:
        if self.bucket_ns <= 0 or self.window_buckets < 2 or self.min_buckets_for_drift < 2:
            raise ValueError("bucket_ns > 0, window_buckets >= 2 and min_buckets_for_drift >= 2 are required")


@dataclass(frozen=True)
class _Line:
    """offset(t) = intercept_ns + slope * (t - reference_ns), all since-boot ns."""

    reference_ns: int
    intercept_ns: float
    slope: float

    def offset_ns(self, since_boot_ns: np.ndarray) -> np.ndarray:
        return self.intercept_ns + self.slope * (since_boot_ns - self.reference_ns).astype(np.float64)


class BootClockEstimator:
    """Streaming boot-to-UTC estimator; implements :class:`shared_proto.imu.samples.BootToUtc`.

    Feed it every sample's pair with :meth:`update`, which returns the UTC of each sample as
    the estimate stood when that sample arrived (causal: the result does not depend on how
    samples were split into chunks). The mapping never runs backwards: for increasing since-boot
    times it returns strictly increasing UTC.
    """

    def __init__(self, options: ClockOptions | None = None) -> None:
        self.options = options or ClockOptions()
        self._minima: deque[tuple[int, int]] = deque(maxlen=self.options.window_buckets)
        self._bucket: int | None = None
        self._bucket_min: tuple[int, int] | None = None
        self._bucket_range: tuple[int, int] | None = None
        self._line: _Line | None = None
        self._residual_sigma_ns = 0.0
        self._last_utc_ns: int | None = None
        # Offsets are ~1.8e18 ns: kept relative to the first one seen so float64 holds them exactly.
        self._base_ns: int | None = None
        self.steps_detected = 0

    @property
    def ready(self) -> bool:
        """Whether any pair has been seen (before that, there is no estimate)."""
        return self._line is not None or self._bucket_min is not None

    def _current_min(self) -> float:
        return np.inf if self._bucket_min is None else float(self._bucket_min[1])

    @property
    def uncertainty_ns(self) -> int:
        """One-sigma uncertainty of the current offset estimate, ns (observable part only).

        With fewer than three envelope points it is half the range of the offsets seen in the
        current bucket, a conservative bound while the envelope is still forming.
        """
        if len(self._minima) >= 3:
            return int(round(self._residual_sigma_ns))
        if self._bucket_range is None:
            return 0
        return int(round((self._bucket_range[1] - self._bucket_range[0]) / 2))

    def offset_ns(self, since_boot_ns: int) -> int:
        """Current estimate of UTC − since-boot time at ``since_boot_ns``, ns."""
        if not self.ready:
            raise RuntimeError("no (since-boot, wall clock) pair has been seen yet")
        relative = self._offsets(np.array([since_boot_ns], dtype=np.int64), np.array([self._current_min()]))[0]
        return self._base_ns + int(round(relative))

    def utc_ns(self, since_boot_ns: np.ndarray) -> np.ndarray:
        """UTC ns of since-boot instants under the current estimate (no update, no monotonic clamp)."""
        since_boot_ns = np.asarray(since_boot_ns, dtype=np.int64)
        if not self.ready:
            raise RuntimeError("no (since-boot, wall clock) pair has been seen yet")
        offsets = self._offsets(since_boot_ns, np.full(len(since_boot_ns), self._current_min()))
        return since_boot_ns + self._base_ns + np.rint(offsets).astype(np.int64)

    def update(self, since_boot_ns: np.ndarray, received_utc_ns: np.ndarray) -> np.ndarray:
        """Learn from pairs and return each sample's UTC ns (int64 [N]).

        Args:
            since_boot_ns: int64 [N], the sensor's since-boot stamps (non-decreasing).
            received_utc_ns: int64 [N], the app's wall clock when each sample was delivered.
        """
        since_boot_ns = np.asarray(since_boot_ns, dtype=np.int64).reshape(-1)
        received_utc_ns = np.asarray(received_utc_ns, dtype=np.int64).reshape(-1)
        if since_boot_ns.shape != received_utc_ns.shape:
            raise ValueError("since_boot_ns and received_utc_ns must have the same length")
        out = np.empty_like(since_boot_ns)
        if len(since_boot_ns) == 0:
            return out
        buckets = since_boot_ns // self.options.bucket_ns
        starts = np.concatenate([[0], np.flatnonzero(buckets[1:] != buckets[:-1]) + 1])
        ends = np.concatenate([starts[1:], [len(buckets)]])
        for start, end in zip(starts, ends):
            bucket = int(buckets[start])
            if self._bucket is not None and bucket > self._bucket:
                self._close_bucket()
            if self._bucket is None or bucket > self._bucket:
                self._bucket = bucket
            out[start:end] = self._update_segment(since_boot_ns[start:end], received_utc_ns[start:end])
        return out

    def _update_segment(self, since_boot_ns: np.ndarray, received_utc_ns: np.ndarray) -> np.ndarray:
        if len(since_boot_ns) == 0:
            return since_boot_ns.copy()
        if self._base_ns is None:
            self._base_ns = int(received_utc_ns[0] - since_boot_ns[0])
        offsets = received_utc_ns - since_boot_ns - self._base_ns
        stepped_back = self._first_backward_step(since_boot_ns, offsets)
        if stepped_back is not None:
            before = self._update_segment(since_boot_ns[:stepped_back], received_utc_ns[:stepped_back])
            self._restart()
            after = self._update_segment(since_boot_ns[stepped_back:], received_utc_ns[stepped_back:])
            return np.concatenate([before, after])
        running_min = np.minimum.accumulate(np.minimum(offsets.astype(np.float64), self._current_min()))
        mapped = since_boot_ns + self._base_ns + np.rint(self._offsets(since_boot_ns, running_min)).astype(np.int64)
        lowest = int(np.argmin(offsets))
        if self._bucket_min is None or offsets[lowest] < self._bucket_min[1]:
            self._bucket_min = (int(since_boot_ns[lowest]), int(offsets[lowest]))
        low, high = int(offsets.min()), int(offsets.max())
        if self._bucket_range is None:
            self._bucket_range = (low, high)
        else:
            self._bucket_range = (min(low, self._bucket_range[0]), max(high, self._bucket_range[1]))
        # Never backwards: u'_i = max(u_i, u'_{i-1} + 1), computed as a running max of u_i - i.
        index = np.arange(len(mapped), dtype=np.int64)
        floor = -np.iinfo(np.int64).max if self._last_utc_ns is None else self._last_utc_ns + 1
        monotonic = np.maximum.accumulate(np.maximum(mapped - index, floor)) + index
        self._last_utc_ns = int(monotonic[-1])
        return monotonic

    def _first_backward_step(self, since_boot_ns: np.ndarray, offsets: np.ndarray) -> int | None:
        """Index of the first pair whose offset lies a wall-clock step below the estimate."""
        if not self.ready:
            return None
        expected = self._offsets(since_boot_ns, np.full(len(since_boot_ns), self._current_min()))
        below = np.flatnonzero(offsets < expected - self.options.step_threshold_ns)
        return int(below[0]) if len(below) else None

    def _restart(self) -> None:
        """Forget everything: the wall clock was stepped back, the old envelope is void."""
        self.steps_detected += 1
        self._minima.clear()
        self._bucket_min = None
        self._bucket_range = None
        self._line = None
        self._last_utc_ns = None
        self._base_ns = None

    def _offsets(self, since_boot_ns: np.ndarray, running_min: np.ndarray) -> np.ndarray:
        """Offset per instant: the model where one exists, never above the current bucket's minimum."""
        if self._line is None:
            return running_min
        return np.minimum(self._line.offset_ns(since_boot_ns), running_min)

    def _close_bucket(self) -> None:
        if self._bucket_min is None:
            return
        point = self._bucket_min
        if self._line is not None and abs(point[1] - self._line.offset_ns(np.array([point[0]]))[0]) > self.options.step_threshold_ns:
            self.steps_detected += 1
            self._minima.clear()
        self._minima.append(point)
        self._bucket_min = None
        self._bucket_range = None
        self._fit()

    def _fit(self) -> None:
        times = np.array([t for t, _ in self._minima], dtype=np.int64)
        offsets = np.array([o for _, o in self._minima], dtype=np.float64)
        reference = int(times[-1])
        if len(times) < self.options.min_buckets_for_drift or times[-1] - times[0] < self.options.min_drift_span_ns:
            # The lowest of the last few minima: low enough to skip a stalled bucket, recent
            # enough to follow drift before a slope can be fitted.
            self._line = _Line(reference, float(offsets[-RECENT_MINIMA:].min()), 0.0)
            self._residual_sigma_ns = float(_MAD_TO_SIGMA * np.median(np.abs(offsets - np.median(offsets))))
            return
        x = (times - reference).astype(np.float64)
        keep = np.ones(len(x), dtype=bool)
        for _ in range(2):
            slope, intercept = np.polyfit(x[keep], offsets[keep], 1)
            residuals = offsets - (intercept + slope * x)
            sigma = _MAD_TO_SIGMA * np.median(np.abs(residuals[keep] - np.median(residuals[keep])))
            # Buckets in which every delivery was late (a stall) sit above the envelope: drop them.
            keep = residuals <= 3.0 * sigma + 200_000.0
            if keep.sum() < self.options.min_buckets_for_drift // 2:
                keep[:] = True
                break
        limit = self.options.max_drift_ppm * 1e-6
        if abs(slope) > limit:
            slope = float(np.clip(slope, -limit, limit))
            intercept = float(np.median(offsets[keep] - slope * x[keep]))
        self._line = _Line(reference, float(intercept), float(slope))
        self._residual_sigma_ns = float(sigma)
