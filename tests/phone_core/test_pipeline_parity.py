"""The Rust phone core's IMU pipeline (``phone_core``, binary ``pipeline_csv``) against ``shared_proto.imu.pipeline``
on every real recording in ../shared/data/real_imu: same grid instants, same gaps, values within 1e-6.

The real recordings carry no wall clock, so each is written as a recording CSV (docs/contracts.md) with receipt
times that a phone would see: the sensor time plus a boot instant, a 40 ppm drift between the sensor clock and the
wall clock, and a jittery non-negative delivery delay. Both pipelines then estimate the boot clock from the same
file, so the parity covers units and sign, checks, the boot-to-UTC estimator, the grid and the low-pass filter.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from shared_proto.imu.pipeline import process_csv
from shared_proto.imu.recording import AndroidRecording, real_recordings, write_recording_csv
from shared_proto.imu.samples import physical_acceleration_to_core_motion_g

TOLERANCE = 1e-6
BOOT_UTC_NS = 1_796_000_000_000_000_000
DRIFT_PPM = 40.0


def _as_recording_csv(recording, path, seed: int):
    """A recording as ``imu/<device>.csv`` in Core Motion's units, with simulated receipt times."""
    if isinstance(recording, AndroidRecording):
        seconds = recording.elapsed_realtime_ns / 1e9
        user_g = physical_acceleration_to_core_motion_g(recording.linear_acceleration_mps2)
        rotation, gravity = recording.gyroscope_radps, None
    else:
        seconds, user_g = recording.seconds_since_boot, recording.user_acceleration_g
        rotation, gravity = recording.rotation_rate_radps, recording.gravity_g
    rng = np.random.default_rng(seed)
    since_boot_ns = seconds * 1e9
    delay_ns = 3e5 + rng.exponential(2e6, len(seconds))
    received = (BOOT_UTC_NS + since_boot_ns * (1 + DRIFT_PPM * 1e-6) + delay_ns).astype(np.int64)
    return write_recording_csv(path, seconds, received, user_g, rotation, gravity_g=gravity)


def _rust_pipeline(binary, csv_path, out_path) -> np.ndarray:
    subprocess.run([str(binary), str(csv_path), "--out", str(out_path)], check=True, capture_output=True, timeout=300)
    return np.loadtxt(out_path, delimiter=",", skiprows=1, dtype=np.float64, ndmin=2)


def _rust_utc_ns(out_path) -> np.ndarray:
    with open(out_path) as handle:
        next(handle)
        return np.array([int(line.split(",", 1)[0]) for line in handle], dtype=np.int64)


def test_the_rust_pipeline_equals_the_python_one_on_every_real_recording(phone_core_binary, real_imu_dir, tmp_path) -> None:
    binary = phone_core_binary("pipeline_csv")
    recordings = real_recordings(real_imu_dir)
    assert recordings, f"no real recordings under {real_imu_dir}"
    for seed, (name, recording) in enumerate(sorted(recordings.items())):
        csv_path = _as_recording_csv(recording, tmp_path / f"{name}.csv", seed)
        expected = process_csv(csv_path)
        rust = _rust_pipeline(binary, csv_path, tmp_path / f"{name}.out.csv")
        utc_ns = _rust_utc_ns(tmp_path / f"{name}.out.csv")
        assert len(utc_ns) == len(expected) > 1000, name
        np.testing.assert_array_equal(utc_ns, expected.utc_ns(), err_msg=name)
        np.testing.assert_array_equal(rust[:, 1].astype(bool), expected.gap, err_msg=name)
        python_values = np.concatenate([expected.acceleration_mps2, expected.rotation_rate_radps], axis=1)
        np.testing.assert_allclose(rust[:, 2:], python_values, rtol=0, atol=TOLERANCE, err_msg=name)


def test_a_file_without_its_columns_is_refused_with_a_one_line_error(phone_core_binary, tmp_path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("timestamp,received_utc_ns\n1.0,2\n")
    run = subprocess.run([str(phone_core_binary("pipeline_csv")), str(bad)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert "lacks columns" in run.stderr and len(run.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("cutoff_hz", [2.0, 20.0])
def test_the_cutoff_option_reaches_the_filter_as_in_python(phone_core_binary, real_imu_dir, tmp_path, cutoff_hz) -> None:
    name, recording = sorted(real_recordings(real_imu_dir).items())[0]
    csv_path = _as_recording_csv(recording, tmp_path / f"{name}.csv", 0)
    out = tmp_path / "out.csv"
    subprocess.run([str(phone_core_binary("pipeline_csv")), str(csv_path), "--cutoff-hz", str(cutoff_hz), "--out", str(out)],
                   check=True, capture_output=True, timeout=300)
    rust = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    expected = process_csv(csv_path, cutoff_hz=cutoff_hz)
    np.testing.assert_allclose(rust[:, 2:5], expected.acceleration_mps2, rtol=0, atol=TOLERANCE)
