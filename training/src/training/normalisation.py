"""Per-channel input scales, fitted on the training split and carried in the model card.

Inputs are divided by their channel's root mean square and never shifted, so that the zeros the
feature contract uses for "out of view" stay zeros after normalisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from training.windows import WindowSet


@dataclass(frozen=True)
class Normalisation:
    """Divisors per channel (float lists so the card stays plain JSON).

    Attributes:
        imu: 6 divisors for (a_x, a_y, a_z) in m/s² and (ω_x, ω_y, ω_z) in rad/s.
        flow_px: 2 divisors for superpixel flow (dx, dy), pixels per frame.
        shoulders_px: 4 divisors for (ls_x, ls_y, rs_x, rs_y) relative to the box centre, pixels.
        box_size_px: 2 divisors for box (height, width), pixels.
    """

    imu: tuple[float, ...]
    flow_px: tuple[float, ...]
    shoulders_px: tuple[float, ...]
    box_size_px: tuple[float, ...]

    @classmethod
    def fit(cls, windows: WindowSet) -> Normalisation:
        """RMS per channel over every row of ``windows`` (zero padding included)."""
        return cls(
            imu=_rms(windows.imu),
            flow_px=_rms(windows.flow_px),
            shoulders_px=_rms(windows.shoulders_px),
            box_size_px=_rms(windows.box_size_px),
        )

    def to_json(self) -> dict[str, list[float]]:
        return {name: list(values) for name, values in self.__dict__.items()}

    @classmethod
    def from_json(cls, data: dict[str, list[float]]) -> Normalisation:
        return cls(**{name: tuple(float(x) for x in data[name]) for name in ("imu", "flow_px", "shoulders_px", "box_size_px")})


def _rms(values: np.ndarray) -> tuple[float, ...]:
    channels = values.reshape(-1, values.shape[-1]).astype(np.float64)
    rms = np.sqrt((channels**2).mean(axis=0)) if channels.size else np.ones(values.shape[-1])
    return tuple(float(x) if x > 1e-6 else 1.0 for x in rms)
