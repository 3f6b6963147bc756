"""Motion sufficiency: is the phone moving enough for its motion to be matched?

The paper drops windows whose target acceleration magnitude has a standard deviation under
0.02 m/s² (about 25% of its samples): such a phone cannot be told apart from any still person.
The phone SDK tells the app so it can ask the rider to move the phone. One definition, used
here and importable by the vehicle and training (:func:`acceleration_magnitude_std`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from phone_sdk.grid import UniformImuSeries

LOW_MOTION_STD_MPS2 = 0.02
"""The paper's threshold on the std of |acceleration| over a window, m/s²."""

WINDOW_SAMPLES = 500
"""5 s at 100 Hz: the matching window's span."""


def acceleration_magnitude_std(acceleration_mps2: np.ndarray) -> float:
    """Standard deviation of |a| over a window; ``acceleration_mps2`` [N, 3] in m/s² (NaN rows ignored)."""
    magnitude = np.linalg.norm(np.asarray(acceleration_mps2, dtype=np.float64).reshape(-1, 3), axis=1)
    magnitude = magnitude[np.isfinite(magnitude)]
    return float(magnitude.std()) if len(magnitude) else 0.0


def is_sufficient_motion(acceleration_std_mps2: float, threshold_mps2: float = LOW_MOTION_STD_MPS2) -> bool:
    """The rule itself, on a window's |a| std (m/s²) already computed: moving enough when it is ≥ the threshold."""
    return acceleration_std_mps2 >= threshold_mps2


def has_sufficient_motion(acceleration_mps2: np.ndarray, threshold_mps2: float = LOW_MOTION_STD_MPS2) -> bool:
    """Whether a window moves enough to be matched (|a| std ≥ the threshold)."""
    return is_sufficient_motion(acceleration_magnitude_std(acceleration_mps2), threshold_mps2)


@dataclass(frozen=True)
class MotionStatus:
    """What the app hears: whether the last window moved enough, and by how much.

    Attributes:
        sufficient: False means "ask the rider to move the phone".
        acceleration_std_mps2: std of |a| over the window, m/s².
        window_end_utc_ns: UTC ns of the window's last sample.
    """

    sufficient: bool
    acceleration_std_mps2: float
    window_end_utc_ns: int


class MotionMonitor:
    """Streams grid series; calls ``on_change`` when the recent window's sufficiency changes.

    The window is the last ``window_samples`` measured (non-gap) grid points; nothing is said
    until the first window is full. The std is computed at most once per ``every_samples`` points
    (the cost stays negligible at 100 Hz).
    """

    def __init__(
        self,
        on_change: Callable[[MotionStatus], None] | None = None,
        *,
        threshold_mps2: float = LOW_MOTION_STD_MPS2,
        window_samples: int = WINDOW_SAMPLES,
        every_samples: int = 10,
    ) -> None:
        self.on_change = on_change
        self.threshold_mps2 = threshold_mps2
        self._magnitudes: deque[float] = deque(maxlen=window_samples)
        self._every = every_samples
        self._since_check = 0
        self.status: MotionStatus | None = None

    def push(self, series: UniformImuSeries) -> MotionStatus | None:
        """Add grid samples; returns the new status when it changed, else None."""
        measured = ~series.gap
        self._magnitudes.extend(np.linalg.norm(series.acceleration_mps2[measured], axis=1).tolist())
        self._since_check += int(measured.sum())
        if len(self._magnitudes) < self._magnitudes.maxlen or self._since_check < self._every or len(series) == 0:
            return None
        self._since_check = 0
        spread = float(np.std(np.fromiter(self._magnitudes, float)))
        status = MotionStatus(spread >= self.threshold_mps2, spread, int(series.utc_ns()[-1]))
        changed = self.status is None or status.sufficient != self.status.sufficient
        self.status = status
        if changed:
            if self.on_change is not None:
                self.on_change(status)
            return status
        return None
