"""Tiny synthetic windows where the carrier's IMU really follows one of its superpixels.

Each person moves with their own random smooth signal; the phone's acceleration is the time
derivative of the carrier's hand superpixel flow (upsampled 3x) plus noise, so a model can learn
the match and a broken pipeline cannot.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from shared_proto.imu.recording import write_recording_csv
from shared_proto.imu.samples import physical_acceleration_to_core_motion_g
from vehicle_sdk.features import PerceptionLog, PerceptionLogBuilder
from vehicle_sdk.perception.recording import write_frames_csv

from training.config import WindowConfig
from training.windows import TrackFeatures, Window, WindowSet

TINY = WindowConfig(frames=30, stride_frames=10)
START_UTC_NS = 1_700_000_000_000_000_000


def write_phone(folder: Path, device: str, moving: bool, seconds: float = 12.0) -> None:
    """A Core-Motion-style imu/<device>.csv: a swinging phone, or a still one."""
    rng = np.random.default_rng(len(device))
    t = np.arange(0, seconds, 0.01)
    acceleration = np.zeros((len(t), 3))
    if moving:
        acceleration[:, 0] = 1.5 * np.sin(2 * np.pi * 1.8 * t)
        acceleration[:, 2] = 0.7 * np.sin(2 * np.pi * 0.9 * t + 1.0)
    rotation = np.zeros((len(t), 3))
    rotation[:, 1] = 0.4 * np.sin(2 * np.pi * 0.5 * t) if moving else 0.0
    boot_s = 1000.0
    received = START_UTC_NS - int(0.5e9) + ((t * 1e9).astype(np.int64)) + rng.integers(3_000_000, 9_000_000, len(t))
    write_recording_csv(folder / "imu" / f"{device}.csv", boot_s + t, received,
                        physical_acceleration_to_core_motion_g(acceleration), rotation)


def synthetic_log(frames: int = 260, phase: float = 0.0) -> PerceptionLog:
    """Two tracks (ids 1 and 2) with 3 and 2 superpixels over ``frames`` frames at 30 fps."""
    builder = PerceptionLogBuilder((690, 388))
    for frame in range(frames):
        ids = np.array([1, 2])
        boxes = np.array([[100 + frame * 0.5, 100, 160 + frame * 0.5, 260], [400, 120, 450, 250]], np.float32)
        shoulders = np.array([[[120, 130, 0.9], [140, 130, 0.9]], [[415, 150, 0.9], [435, 150, 0.9]]], np.float32)
        sp_track = np.array([1, 1, 1, 2, 2])
        sp_id = np.array([0, 1, 2, 0, 1])
        flow = np.tile([[0.5, np.sin(frame / 5.0 + phase)]], (5, 1)).astype(np.float32)
        builder.add_frame(START_UTC_NS + int(frame * 1e9 / 30), ids, boxes, shoulders, sp_track, sp_id, flow)
    return builder.build()


def write_frames(folder: Path, log: PerceptionLog, scale: float = 1.0) -> None:
    """frames.csv and frames/*.png: a bright box per track (with a moving dark spot) on grey, at ``scale``."""
    width, height = int(log.size_px[0] * scale), int(log.size_px[1] * scale)
    write_frames_csv(folder / "frames.csv", log.frame_utc_ns)
    (folder / "frames").mkdir(parents=True, exist_ok=True)
    for frame in range(log.frame_count):
        image = np.full((height, width, 3), 40, np.uint8)
        for row in np.flatnonzero(log.track_frame == frame):
            x0, y0, x1, y1 = (log.track_xyxy_px[row] * scale).astype(int)
            cv2.rectangle(image, (x0, y0), (x1, y1), (200, 200, 200), -1)
            cv2.circle(image, (x0 + int((10 + frame % 20) * scale), y0 + int(40 * scale)), max(1, int(6 * scale)), (0, 0, 0), -1)
        cv2.imwrite(str(folder / "frames" / f"{frame:06d}.png"), image)


def write_recording(folder: Path, frames: int = 260, phase: float = 0.0, video_scale: float | None = None) -> tuple[Path, PerceptionLog]:
    """A recording folder (scene.json, imu/phone-{a,b,c}.csv, truth.json) and its perception log.

    phone-a (moving) is carried by track 1, phone-b (still) by track 2, phone-c by a track never in view.
    With ``video_scale`` the folder also gets frames.csv and PNG frames at that scale of the log's size.
    """
    write_phone(folder, "phone-a", moving=True, seconds=frames / 30 + 3)
    write_phone(folder, "phone-b", moving=False, seconds=frames / 30 + 3)
    write_phone(folder, "phone-c", moving=True, seconds=frames / 30 + 3)
    (folder / "scene.json").write_text(json.dumps({"format": "rendezvous-recording/1", "fps": 30, "width": 690, "height": 388}))
    (folder / "truth.json").write_text(json.dumps({"carriers": {"phone-a": 1, "phone-b": 2, "phone-c": 99}}))
    log = synthetic_log(frames, phase)
    if video_scale is not None:
        write_frames(folder, log, video_scale)
    return folder, log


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


@pytest.fixture(name="write_recording")
def write_recording_fixture() -> Callable[..., tuple[Path, PerceptionLog]]:
    return write_recording


@pytest.fixture(name="write_phone")
def write_phone_fixture() -> Callable[..., None]:
    return write_phone


@pytest.fixture(name="synthetic_log")
def synthetic_log_fixture() -> Callable[..., PerceptionLog]:
    return synthetic_log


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
        EncoderConfig(hidden_size=16, imu_conv_channels=8, imu_magnitudes=True),  # so export and parity cover them
        TrainConfig(epochs=25, batch_size=32, learning_rate=1e-2, threads=1),
        progress=False,
    )
    return result, windows(60, 2)
