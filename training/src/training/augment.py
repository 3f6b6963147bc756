"""Training-time perturbations that mimic what the vehicle meets (all on raw units, numpy).

- Clock offset: the phone's UTC mapping is off by up to ±100 ms, so the IMU window is taken shifted
  against the video (the window set keeps that much IMU on either side).
- IMU noise: white noise on acceleration (m/s²) and rotation rate (rad/s) plus a constant bias.
- Dropped frames: the camera loses a frame; flow then spans two frames, boxes and shoulders are
  linearly interpolated across the gap (what the feature code does for short gaps).
- Track fragments: the tracker starts the track late or loses it early; the missing frames are
  zero, as the feature contract pads out-of-view frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AugmentConfig:
    """Strengths of each perturbation; ``AugmentConfig.off()`` disables all.

    Attributes:
        clock_offset_s: largest |offset| between phone and camera clocks, seconds.
        acceleration_noise_mps2: standard deviation of white noise on acceleration, m/s².
        rotation_noise_radps: standard deviation of white noise on rotation rate, rad/s.
        acceleration_bias_mps2: standard deviation of a per-window constant bias, m/s².
        dropped_frame_probability: chance that any one frame is lost.
        fragment_probability: chance that a track is cut at its start or end.
        fragment_max_fraction: the longest cut, as a fraction of the window.
    """

    clock_offset_s: float = 0.1
    acceleration_noise_mps2: float = 0.05
    rotation_noise_radps: float = 0.02
    acceleration_bias_mps2: float = 0.02
    dropped_frame_probability: float = 0.02
    fragment_probability: float = 0.2
    fragment_max_fraction: float = 0.3

    @classmethod
    def off(cls) -> AugmentConfig:
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def clock_shift_samples(rng: np.random.Generator, config: AugmentConfig, samples_per_second: float, margin: int) -> int:
    """A uniform shift in whole IMU samples within ±clock_offset_s, never beyond the stored margin."""
    largest = min(margin, int(np.floor(config.clock_offset_s * samples_per_second)))
    return int(rng.integers(-largest, largest + 1)) if largest > 0 else 0


def add_imu_noise(rng: np.random.Generator, imu: np.ndarray, config: AugmentConfig) -> np.ndarray:
    """Noisy copy of an IMU window [S, 6] (m/s², rad/s)."""
    noisy = imu.copy()
    noisy[:, :3] += rng.normal(0.0, config.acceleration_noise_mps2, (imu.shape[0], 3))
    noisy[:, :3] += rng.normal(0.0, config.acceleration_bias_mps2, 3)
    noisy[:, 3:] += rng.normal(0.0, config.rotation_noise_radps, (imu.shape[0], 3))
    return noisy.astype(np.float32)


def drop_frames(
    rng: np.random.Generator, flow: np.ndarray, shoulders: np.ndarray, box_size: np.ndarray, probability: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lose random frames of one track: flow [T, 2], shoulders [T, 4], box_size [T, 2] copies.

    A lost frame's flow is carried into the next frame (flow then spans the gap); shoulders and box
    are interpolated from the kept frames. The first and last frames are kept.
    """
    frames = flow.shape[0]
    lost = rng.random(frames) < probability
    lost[0] = lost[-1] = False
    if not lost.any():
        return flow, shoulders, box_size
    flow = flow.copy()
    for t in np.flatnonzero(lost)[::-1]:
        flow[t + 1] += flow[t]
        flow[t] = 0.0
    kept = np.flatnonzero(~lost)
    lost_at = np.flatnonzero(lost)

    def interpolate(values: np.ndarray) -> np.ndarray:
        out = values.copy()
        for c in range(values.shape[1]):
            out[lost_at, c] = np.interp(lost_at, kept, values[kept, c])
        return out

    return flow, interpolate(shoulders), interpolate(box_size)


def fragment_track(
    rng: np.random.Generator, flow: np.ndarray, shoulders: np.ndarray, box_size: np.ndarray, config: AugmentConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maybe zero a random head or tail of one track (flow [T, 2], shoulders [T, 4], box_size [T, 2])."""
    frames = flow.shape[0]
    longest = int(config.fragment_max_fraction * frames)
    if longest < 1 or rng.random() >= config.fragment_probability:
        return flow, shoulders, box_size
    cut = int(rng.integers(1, longest + 1))
    region = slice(0, cut) if rng.random() < 0.5 else slice(frames - cut, frames)
    flow, shoulders, box_size = flow.copy(), shoulders.copy(), box_size.copy()
    for values in (flow, shoulders, box_size):
        values[region] = 0.0
    return flow, shoulders, box_size
