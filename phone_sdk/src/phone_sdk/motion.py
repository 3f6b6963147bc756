"""The app's motion hint: tells the app when the phone moves too little to be matched, so it can ask
the rider to move the phone. The rule is the vehicle's still-phone rule, :func:`shared_proto.imu.motion.is_still_phone`
with :data:`~shared_proto.imu.motion.STILL_PHONE_STD_MPS2` (one definition for phone and vehicle): the rider is
asked exactly when the vehicle would not say "match" from this phone among several people.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from shared_proto.imu.grid import UniformImuSeries
from shared_proto.imu.motion import STILL_PHONE_STD_MPS2, is_still_phone

MOTION_WINDOW_SAMPLES = 500
"""5 s at 100 Hz of measured grid points: the span the motion hint judges (not the encoders' 450-sample input)."""


@dataclass(frozen=True)
class MotionStatus:
    """What the app hears: whether the last window moved enough, and by how much.

    Attributes:
        sufficient: False means "ask the rider to move the phone" (the still-phone rule holds).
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
        threshold_mps2: float = STILL_PHONE_STD_MPS2,
        window_samples: int = MOTION_WINDOW_SAMPLES,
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
        status = MotionStatus(not is_still_phone(spread, self.threshold_mps2), spread, int(series.utc_ns()[-1]))
        changed = self.status is None or status.sufficient != self.status.sufficient
        self.status = status
        if changed:
            if self.on_change is not None:
                self.on_change(status)
            return status
        return None
