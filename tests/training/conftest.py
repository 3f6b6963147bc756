"""Tiny synthetic windows where the carrier's IMU really follows one of its superpixels.

Each person moves with their own random smooth signal; the phone's acceleration is the time
derivative of the carrier's hand superpixel flow (upsampled 3x) plus noise, so a model can learn
the match and a broken pipeline cannot.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import torch

from training.config import WindowConfig
from training.windows import TrackFeatures, Window, WindowSet

TINY = WindowConfig(frames=30, stride_frames=10)


def _smooth(rng: np.random.Generator, length: int, channels: int) -> np.ndarray:
    raw = rng.normal(size=(length + 8, channels))
    kernel = np.hanning(9)
    kernel /= kernel.sum()
    return np.stack([np.convolve(raw[:, c], kernel, mode="valid") for c in range(channels)], axis=1)


def make_window(rng: np.random.Generator, people: int, config: WindowConfig = TINY, scene: str = "synthetic",
                start_frame: int = 0, still_carrier: bool = False) -> Window:
    """One window with ``people`` tracks (ids 10, 11, ...) and one phone carried by the first."""
    t = config.frames
    m = config.margin_samples
    margin_frames = m // config.imu_samples_per_frame
    tracks = []
    hand_flow = None
    for person in range(people):
        k = int(rng.integers(2, 5))
        motion = _smooth(rng, t + 2 * margin_frames, 2) * 3.0
        flow = np.repeat(motion[None, margin_frames : margin_frames + t], k, axis=0) + rng.normal(0, 0.3, (k, t, 2))
        if person == 0:
            hand_flow = motion
        shoulders = np.tile([-10.0, -20.0, 10.0, -20.0], (t, 1)) + rng.normal(0, 1, (t, 4))
        box = np.tile([120.0 + 10 * person, 50.0], (t, 1))
        tracks.append(TrackFeatures(10 + person, flow.astype(np.float32), shoulders.astype(np.float32), box.astype(np.float32)))
    samples = config.imu_samples + 2 * m
    grid = np.arange(samples) / config.imu_samples_per_frame
    acc = np.stack([np.interp(grid, np.arange(hand_flow.shape[0]), np.gradient(hand_flow[:, c])) for c in range(2)], axis=1)
    imu = np.zeros((samples, 6), np.float32)
    imu[:, :2] = acc
    imu[:, 2] = rng.normal(0, 0.05, samples)
    imu[:, 3:] = rng.normal(0, 0.05, (samples, 3))
    if still_carrier:
        imu[:] = 0.001
    return Window(scene, start_frame, tuple(tracks), {"phone-a": imu}, {"phone-a": 10})


@pytest.fixture
def tiny() -> WindowConfig:
    """Window settings small enough for unit tests: 30 frames, 90 IMU samples, margin 9."""
    return TINY


@pytest.fixture(name="make_window")
def make_window_fixture() -> Callable[..., Window]:
    """The :func:`make_window` builder."""
    return make_window


@pytest.fixture
def synthetic_windows() -> Callable[..., WindowSet]:
    """Factory: ``synthetic_windows(count, seed)`` -> a WindowSet of windows with 2 to 5 people."""

    def build(count: int = 40, seed: int = 0, config: WindowConfig = TINY) -> WindowSet:
        rng = np.random.default_rng(seed)
        windows = [make_window(rng, int(rng.integers(2, 6)), config, start_frame=i * config.stride_frames) for i in range(count)]
        return WindowSet.from_windows(windows, config)

    return build


@pytest.fixture(autouse=True)
def _one_torch_thread() -> None:
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def trained(tmp_path_factory):
    """A tiny model trained once per session on synthetic windows: (TrainResult, test WindowSet)."""
    from training.config import EncoderConfig, TrainConfig
    from training.train import train

    torch.set_num_threads(1)

    def windows(count: int, seed: int) -> WindowSet:
        rng = np.random.default_rng(seed)
        return WindowSet.from_windows([make_window(rng, int(rng.integers(2, 6))) for _ in range(count)], TINY)

    result = train(
        windows(200, 0), windows(40, 1), tmp_path_factory.mktemp("train"), TINY,
        EncoderConfig(hidden_size=16, imu_conv_channels=8),
        TrainConfig(epochs=25, batch_size=32, learning_rate=1e-2, threads=1),
        progress=False,
    )
    return result, windows(60, 2)
