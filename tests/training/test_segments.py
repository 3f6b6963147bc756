"""Windows from a recording folder: a real phone CSV through the phone pipeline, a perception log
through the vehicle SDK's window features."""

import json

import numpy as np
import pytest
from phone_sdk.recording import write_recording_csv
from phone_sdk.samples import physical_acceleration_to_core_motion_g
from vehicle_sdk.features import PerceptionLogBuilder, window_starts, FeatureOptions

from training.config import WindowConfig
from training.segments import padded_imu_times, read_carriers, recording_windows
from training.windows import WindowSet

START_UTC_NS = 1_700_000_000_000_000_000
FRAMES = 260


def _write_phone(folder, device, moving: bool, seconds: float = 12.0):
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


def _log():
    builder = PerceptionLogBuilder((690, 388))
    for frame in range(FRAMES):
        ids = np.array([1, 2])
        boxes = np.array([[100 + frame * 0.5, 100, 160 + frame * 0.5, 260], [400, 120, 450, 250]], np.float32)
        shoulders = np.array([[[120, 130, 0.9], [140, 130, 0.9]], [[415, 150, 0.9], [435, 150, 0.9]]], np.float32)
        sp_track = np.array([1, 1, 1, 2, 2])
        sp_id = np.array([0, 1, 2, 0, 1])
        flow = np.tile([[0.5, np.sin(frame / 5.0)]], (5, 1)).astype(np.float32)
        builder.add_frame(START_UTC_NS + int(frame * 1e9 / 30), ids, boxes, shoulders, sp_track, sp_id, flow)
    return builder.build()


@pytest.fixture
def recording(tmp_path):
    folder = tmp_path / "scene-0001"
    _write_phone(folder, "phone-a", moving=True)
    _write_phone(folder, "phone-b", moving=False)
    _write_phone(folder, "phone-c", moving=True)
    (folder / "truth.json").write_text(json.dumps({"carriers": {"phone-a": 1, "phone-b": 2, "phone-c": 99}}))
    return folder


def test_every_carrier_is_a_target_and_misses_are_counted(recording):
    config = WindowConfig()
    windows, counts = recording_windows(recording, _log(), config)
    starts = list(window_starts(FRAMES, FeatureOptions()))
    assert [w.start_frame for w in windows] == starts
    assert counts.windows == len(starts)
    assert counts.pairs["carrier_not_in_view"] == len(starts)
    assert counts.pairs["sample"] == 2 * len(starts)
    assert counts.pairs["low_motion"] == len(starts)
    first = windows[0]
    assert first.carrier_by_device == {"phone-a": 1, "phone-b": 2}
    assert first.imu_by_device["phone-a"].shape == (config.imu_samples + 2 * config.margin_samples, 6)
    assert [t.flow_px.shape for t in first.tracks] == [(3, 150, 2), (2, 150, 2)]
    packed = WindowSet.from_windows(windows, config)
    assert packed.sample_count == 2 * len(starts)
    assert packed.sample_low_motion.sum() == len(starts)
    moving = packed.imu_window(0)
    assert 0.8 < np.abs(moving[:, 0]).max() < 1.6  # the phone pipeline's low-pass keeps a 1.8 Hz swing


def test_imu_outside_the_phone_recording_is_counted(recording, tmp_path):
    _write_phone(recording, "phone-a", moving=True, seconds=4.0)
    _, counts = recording_windows(recording, _log(), WindowConfig())
    assert counts.pairs["imu_outside"] >= 1


def test_padded_grid_contains_the_vehicle_window():
    config = WindowConfig()
    t0, t1 = 0, 149 * 33_333_333
    lo, hi, samples = padded_imu_times(t0, t1, config)
    step = (hi - lo) / (samples - 1)
    assert samples == 468
    assert abs(lo + config.margin_samples * step - t0) < 2
    assert abs(lo + (config.margin_samples + 449) * step - t1) < 2


def test_truth_is_optional_and_checked(tmp_path):
    assert read_carriers(tmp_path) == {}
    (tmp_path / "truth.json").write_text("{}")
    with pytest.raises(ValueError, match="carriers"):
        read_carriers(tmp_path)
