import numpy as np
import pytest

from shared_proto.imu.recording import (
    RecordingFormatError,
    read_recording_csv,
    read_tyrex_android,
    read_tyrex_ios,
    real_recordings,
    write_recording_csv,
)

from .conftest import TEXTING


def test_csv_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(0)
    seconds = 1234.5 + np.cumsum(rng.uniform(0.009, 0.011, 50))
    received = (1_796_000_000_000_000_000 + seconds * 1e9).astype(np.int64)
    user, rotation, gravity = rng.normal(0, 0.1, (50, 3)), rng.normal(0, 1, (50, 3)), rng.normal(0, 1, (50, 3))
    attitude = rng.normal(0, 1, (50, 4))
    path = write_recording_csv(tmp_path / "imu" / "phone.csv", seconds, received, user, rotation, gravity_g=gravity, attitude_wxyz=attitude)
    recording = read_recording_csv(path)
    assert np.array_equal(recording.seconds_since_boot, seconds)
    assert np.array_equal(recording.received_utc_ns, received)
    assert np.array_equal(recording.user_acceleration_g, user)
    assert np.array_equal(recording.rotation_rate_radps, rotation)
    assert np.array_equal(recording.gravity_g, gravity)
    assert np.array_equal(recording.attitude_wxyz, attitude)


def test_csv_without_optional_columns_and_with_bad_rows(tmp_path):
    path = tmp_path / "phone.csv"
    write_recording_csv(path, np.array([1.0, 1.01, 1.02]), np.array([5, 6, 7]) + 10**18, np.zeros((3, 3)), np.zeros((3, 3)))
    with path.open("a") as handle:
        handle.write("1.03,not-a-number,0,0,0,0,0,0\n1.04,7,0,0\n1.05,8,0,oops,0,0,0,0\n")
    recording = read_recording_csv(path)
    assert recording.gravity_g is None and recording.attitude_wxyz is None
    assert len(recording) == 4 and recording.malformed_rows == 2
    assert np.isnan(recording.user_acceleration_g[3, 1])


def test_csv_missing_columns_is_a_typed_error(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("timestamp,user_acceleration_x\n1,2\n")
    with pytest.raises(RecordingFormatError, match="lacks"):
        read_recording_csv(path)
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(RecordingFormatError, match="empty"):
        read_recording_csv(tmp_path / "empty.csv")


def test_tyrex_ios_reads_core_motion_convention(real_imu_dir):
    recording = read_tyrex_ios(TEXTING)
    assert len(recording) > 11_000 and recording.received_utc_ns is None
    assert np.all(np.diff(recording.seconds_since_boot) > 0)
    # Held face up in front of the walker: Core Motion's gravity reads about -1 g on z.
    assert np.mean(recording.gravity_g[:, 2]) < -0.9
    assert np.median(np.linalg.norm(recording.user_acceleration_g, axis=1)) < 0.2


def test_tyrex_android_and_every_real_recording_reads(real_imu_dir):
    found = real_recordings(real_imu_dir)
    assert len(found) == 4
    android = read_tyrex_android(real_imu_dir / "tyrex" / "android" / "Guillaume_Nexus5_NoDist_Texting")
    assert android.boot_utc_ns == 1464871631 * 10**9
    assert android.linear_acceleration_mps2.shape == android.gyroscope_radps.shape == (len(android), 3)


def test_missing_tyrex_file_is_a_typed_error(tmp_path):
    with pytest.raises(RecordingFormatError):
        read_tyrex_ios(tmp_path)
