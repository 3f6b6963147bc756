"""Per-channel input scales, fitted on the training split and carried in the model card.

The rule (the vehicle SDK's :mod:`vehicle_sdk.normalisation`) says what each channel is before its
divisor: pixels, or box heights for flow and shoulders. Inputs are divided by their channel's root
mean square under that rule and never shifted, so that the zeros the feature contract uses for
"out of view" stay zeros after normalisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vehicle_sdk.normalisation import BODY_HEIGHT_RULE, PIXEL_RULE, normalisation_rule_id, offset_scale, visual_inputs

from training.windows import WindowSet

# TrainConfig.normalisation's names for the vehicle SDK's rules.
RULES_BY_NAME = {"body-height": BODY_HEIGHT_RULE, "pixels": PIXEL_RULE}
# Superpixel rows per step when fitting: bounds the temporary copy of the training set's flow.
_FIT_CHUNK_ROWS = 65536


@dataclass(frozen=True)
class Normalisation:
    """The rule and its divisors per channel (float lists so the card stays plain JSON).

    Attributes:
        imu: 6 divisors for (a_x, a_y, a_z) in m/s² and (ω_x, ω_y, ω_z) in rad/s.
        flow_px: 2 divisors for superpixel flow (dx, dy) per frame, in the rule's unit (pixels or box heights).
        shoulders_px: 4 divisors for (ls_x, ls_y, rs_x, rs_y) relative to the box centre, in the rule's unit.
        box_size_px: 2 divisors for box (height, width), pixels.
        rule: one of :data:`vehicle_sdk.normalisation.NORMALISATION_RULES`.
    """

    imu: tuple[float, ...]
    flow_px: tuple[float, ...]
    shoulders_px: tuple[float, ...]
    box_size_px: tuple[float, ...]
    rule: str = PIXEL_RULE

    @classmethod
    def fit(cls, windows: WindowSet, rule: str = BODY_HEIGHT_RULE) -> Normalisation:
        """RMS per channel under ``rule`` over every row of ``windows`` (zero padding included)."""
        flow_squares = np.zeros(windows.flow_px.shape[-1])
        rows = windows.flow_px.shape[0]
        for start in range(0, rows, _FIT_CHUNK_ROWS):
            owner = windows.superpixel_track[start : start + _FIT_CHUNK_ROWS]
            flow = windows.flow_px[start : start + _FIT_CHUNK_ROWS] * offset_scale(rule, windows.box_size_px[owner])
            flow_squares += (flow.astype(np.float64) ** 2).sum(axis=(0, 1))
        shoulders = windows.shoulders_px * offset_scale(rule, windows.box_size_px)
        shoulder_squares = (shoulders.astype(np.float64) ** 2).sum(axis=(0, 1))
        frames = windows.flow_px.shape[1] if windows.flow_px.ndim == 3 else 0
        return cls(
            imu=_rms(windows.imu),
            flow_px=_divisors(flow_squares, rows * frames),
            shoulders_px=_divisors(shoulder_squares, windows.shoulders_px.shape[0] * frames),
            box_size_px=_rms(windows.box_size_px),
            rule=rule,
        )

    def imu_input(self, imu: np.ndarray) -> np.ndarray:
        """Raw IMU [..., 6] (m/s², rad/s) → normalised float32."""
        return (imu / np.asarray(self.imu, np.float32)).astype(np.float32)

    def visual_input(self, flow_px: np.ndarray, shoulders_px: np.ndarray,
                     box_size_px: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Raw rows (flow [..., T, 2], shoulders [..., T, 4], box [..., T, 2], pixels) → normalised float32."""
        return visual_inputs(self.rule, flow_px, shoulders_px, box_size_px, np.asarray(self.flow_px),
                             np.asarray(self.shoulders_px), np.asarray(self.box_size_px))

    def to_json(self) -> dict[str, object]:
        """The divisors as lists and the rule (the card's ``normalisation`` section)."""
        return {"imu": list(self.imu), "flow_px": list(self.flow_px), "shoulders_px": list(self.shoulders_px),
                "box_size_px": list(self.box_size_px), "rule": self.rule}

    @classmethod
    def from_json(cls, data: dict) -> Normalisation:
        """Inverse of :meth:`to_json`; a checkpoint from before the rule was stored is in pixels."""
        divisors = {name: tuple(float(x) for x in data[name]) for name in ("imu", "flow_px", "shoulders_px", "box_size_px")}
        return cls(**divisors, rule=normalisation_rule_id(str(data.get("rule", PIXEL_RULE))))


def _divisors(squares: np.ndarray, count: int) -> tuple[float, ...]:
    rms = np.sqrt(squares / count) if count else np.ones(len(squares))
    return tuple(float(x) if x > 1e-6 else 1.0 for x in rms)


def _rms(values: np.ndarray) -> tuple[float, ...]:
    channels = values.reshape(-1, values.shape[-1]).astype(np.float64)
    return _divisors((channels**2).sum(axis=0), channels.shape[0])
