"""Windows from a recording folder: a real phone CSV through the phone pipeline, a perception log
through the vehicle SDK's window features."""

import json

import numpy as np
import pytest
from vehicle_sdk.features import FeatureOptions, window_starts
from vehicle_sdk.track_truth import read_carriers

from training.config import WindowConfig
from training.segments import carrier_in_window, padded_imu_times, recording_windows
from training.windows import WindowSet

FRAMES = 260


@pytest.fixture
def recording(tmp_path, write_recording):
    return write_recording(tmp_path / "scene-0001", FRAMES)[0]


def test_every_carrier_is_a_target_and_misses_are_counted(recording, synthetic_log):
    config = WindowConfig()
    windows, counts = recording_windows(recording, synthetic_log(FRAMES), config)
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


def test_imu_outside_the_phone_recording_is_counted(recording, synthetic_log, write_phone):
    write_phone(recording, "phone-a", moving=True, seconds=4.0)
    _, counts = recording_windows(recording, synthetic_log(FRAMES), WindowConfig())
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


def test_a_carrier_who_re_enters_is_followed_through_their_new_track_id(tmp_path):
    (tmp_path / "truth.json").write_text(json.dumps({
        "carriers": {"phone0": 1},
        "carrier_tracks": {"phone0": [{"id": 1, "first_frame": 35, "last_frame": 307},
                                      {"id": 3, "first_frame": 475, "last_frame": 727}]},
    }))
    spans = read_carriers(tmp_path)["phone0"]
    assert carrier_in_window(spans, {1, 2}, 0, 150) == 1
    assert carrier_in_window(spans, {3, 2}, 500, 150) == 3
    assert carrier_in_window(spans, {2}, 500, 150) is None
    assert carrier_in_window(spans, {1, 3}, 280, 250) == 3  # overlaps both; the longer stretch wins
