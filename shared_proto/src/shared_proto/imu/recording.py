"""File adapters: the recording CSV of docs/contracts.md (read and write) and the raw TyRex recordings.

Readers return the platform's own units and signs (:class:`CoreMotionRecording`,
:class:`AndroidRecording`); :mod:`shared_proto.imu.pipeline` converts them. Nothing here filters,
resamples or maps clocks.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shared_proto.imu.samples import gravity_g_from_attitude

REQUIRED_COLUMNS = (
    "timestamp",
    "received_utc_ns",
    "user_acceleration_x",
    "user_acceleration_y",
    "user_acceleration_z",
    "rotation_rate_x",
    "rotation_rate_y",
    "rotation_rate_z",
)
GRAVITY_COLUMNS = ("gravity_x", "gravity_y", "gravity_z")
ATTITUDE_COLUMNS = ("attitude_w", "attitude_x", "attitude_y", "attitude_z")


class RecordingFormatError(ValueError):
    """A recording file or folder is not in the documented format."""


@dataclass(frozen=True)
class CoreMotionRecording:
    """Core-Motion-style samples as a phone delivered them (Core Motion's units and signs).

    Attributes:
        seconds_since_boot: float64 [N], ``CMLogItem.timestamp``.
        received_utc_ns: int64 [N] wall clock when the app got each sample, or None when the
            source has none (the TyRex files).
        user_acceleration_g: float64 [N, 3], ``userAcceleration`` (negative physical), g.
        rotation_rate_radps: float64 [N, 3], rad/s.
        gravity_g: float64 [N, 3] or None, g.
        attitude_wxyz: float64 [N, 4] or None, CMAttitude quaternion.
        malformed_rows: rows of the file that could not be parsed (skipped, counted).
    """

    seconds_since_boot: np.ndarray
    received_utc_ns: np.ndarray | None
    user_acceleration_g: np.ndarray
    rotation_rate_radps: np.ndarray
    gravity_g: np.ndarray | None = None
    attitude_wxyz: np.ndarray | None = None
    malformed_rows: int = 0

    def __len__(self) -> int:
        return len(self.seconds_since_boot)


@dataclass(frozen=True)
class AndroidRecording:
    """Android-style samples (physical sign, m/s²) on the elapsedRealtimeNanos base.

    Attributes:
        elapsed_realtime_ns: int64 [N].
        linear_acceleration_mps2: float64 [N, 3], ``TYPE_LINEAR_ACCELERATION``.
        gyroscope_radps: float64 [N, 3], ``TYPE_GYROSCOPE`` at the same instants.
        boot_utc_ns: UTC of elapsed time 0 when the source states it, else None.
    """

    elapsed_realtime_ns: np.ndarray
    linear_acceleration_mps2: np.ndarray
    gyroscope_radps: np.ndarray
    boot_utc_ns: int | None = None

    def __len__(self) -> int:
        return len(self.elapsed_realtime_ns)


def _parse_float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def read_recording_csv(path: str | Path) -> CoreMotionRecording:
    """Read ``imu/<device>.csv`` (docs/contracts.md, "Recording folder").

    Rows with the wrong number of fields or an unparsable time are skipped and counted in
    ``malformed_rows``; unparsable sensor values become NaN (the pipeline rejects and counts
    those samples). Raises :class:`RecordingFormatError` if a required column is missing.
    """
    path = Path(path)
    with path.open(newline="") as handle:
        reader = csv.reader(handle)
        try:
            header = [name.strip() for name in next(reader)]
        except StopIteration:
            raise RecordingFormatError(f"{path} is empty") from None
        missing = [name for name in REQUIRED_COLUMNS if name not in header]
        if missing:
            raise RecordingFormatError(f"{path} lacks columns {missing}")
        has_gravity = all(name in header for name in GRAVITY_COLUMNS)
        has_attitude = all(name in header for name in ATTITUDE_COLUMNS)
        float_columns = list(REQUIRED_COLUMNS[2:]) + (list(GRAVITY_COLUMNS) if has_gravity else []) + (
            list(ATTITUDE_COLUMNS) if has_attitude else []
        )
        positions = [header.index(name) for name in float_columns]
        time_at, received_at = header.index("timestamp"), header.index("received_utc_ns")
        seconds, received, values, malformed = [], [], [], 0
        for row in reader:
            if len(row) != len(header):
                malformed += 1
                continue
            try:
                time = float(row[time_at])
                receipt = int(row[received_at])
            except ValueError:
                malformed += 1
                continue
            if not math.isfinite(time):
                malformed += 1
                continue
            seconds.append(time)
            received.append(receipt)
            values.append([_parse_float(row[i]) for i in positions])
    table = np.array(values, dtype=np.float64).reshape(-1, len(float_columns))
    gravity = table[:, 6:9] if has_gravity else None
    attitude = table[:, 6 + 3 * has_gravity : 10 + 3 * has_gravity] if has_attitude else None
    return CoreMotionRecording(
        np.array(seconds, dtype=np.float64),
        np.array(received, dtype=np.int64),
        table[:, 0:3],
        table[:, 3:6],
        gravity,
        attitude,
        malformed,
    )


def write_recording_csv(
    path: str | Path,
    seconds_since_boot: np.ndarray,
    received_utc_ns: np.ndarray,
    user_acceleration_g: np.ndarray,
    rotation_rate_radps: np.ndarray,
    *,
    gravity_g: np.ndarray | None = None,
    attitude_wxyz: np.ndarray | None = None,
) -> Path:
    """Write ``imu/<device>.csv`` in the format of docs/contracts.md (Core Motion's units and sign).

    Args:
        path: file to write (parent folders are created).
        seconds_since_boot: float [N], CMLogItem-style timestamps.
        received_utc_ns: int64 [N], wall clock when the app got each sample.
        user_acceleration_g: [N, 3], Core Motion ``userAcceleration`` in g — the NEGATIVE of the
            physical acceleration divided by 9.80665 (see
            :func:`shared_proto.imu.samples.physical_acceleration_to_core_motion_g`).
        rotation_rate_radps: [N, 3], rad/s.
        gravity_g: optional [N, 3], g.
        attitude_wxyz: optional [N, 4], quaternion.

    Floats are written with 17 significant digits, so reading the file back gives the same
    arrays bit for bit.
    """
    path = Path(path)
    seconds = np.asarray(seconds_since_boot, dtype=np.float64).reshape(-1)
    count = len(seconds)
    columns = [np.asarray(user_acceleration_g, dtype=np.float64), np.asarray(rotation_rate_radps, dtype=np.float64)]
    header = list(REQUIRED_COLUMNS)
    if gravity_g is not None:
        columns.append(np.asarray(gravity_g, dtype=np.float64))
        header += GRAVITY_COLUMNS
    if attitude_wxyz is not None:
        columns.append(np.asarray(attitude_wxyz, dtype=np.float64))
        header += ATTITUDE_COLUMNS
    received = np.asarray(received_utc_ns, dtype=np.int64).reshape(-1)
    if len(received) != count or any(len(column) != count for column in columns):
        raise ValueError("every column must have one row per timestamp")
    table = np.concatenate([column.reshape(count, column.shape[-1] if column.ndim > 1 else 1) for column in columns], axis=1)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for time, receipt, row in zip(seconds.tolist(), received.tolist(), table.tolist()):
            writer.writerow([repr(time), receipt, *(repr(value) for value in row)])
    return path


def _read_table(path: Path, width: int) -> np.ndarray:
    try:
        table = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except (OSError, ValueError) as error:
        raise RecordingFormatError(f"cannot read {path}: {error}") from error
    if table.shape[1] != width:
        raise RecordingFormatError(f"{path} has {table.shape[1]} columns, expected {width}")
    return table


def _ini_value(path: Path, key: str) -> str | None:
    if not path.exists():
        return None
    for line in path.read_text().splitlines():
        name, _, value = line.partition("=")
        if name.strip() == key:
            return value.strip()
    return None


def _interpolate(table: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Columns 1.. of a (time, values...) table, linearly interpolated at ``at``."""
    return np.stack([np.interp(at, table[:, 0], table[:, column]) for column in range(1, table.shape[1])], axis=1)


def read_tyrex_ios(folder: str | Path) -> CoreMotionRecording:
    """A TyRex iPhone recording folder as Core-Motion-style samples.

    The folder holds raw accelerometer (g, gravity included, ~100 Hz), gyroscope and attitude
    (~94.5 Hz, shared stamps, as CMDeviceMotion), times in seconds since boot. Samples are the
    attitude/gyroscope instants within the accelerometer's span; user acceleration is raw −
    gravity (gravity from the attitude, :func:`gravity_g_from_attitude`), which keeps Core
    Motion's sign. The files carry no wall clock: ``received_utc_ns`` is None.
    """
    folder = Path(folder)
    accelerometer = _read_table(folder / "accelerometer.txt", 4)
    gyroscope = _read_table(folder / "gyroscope.txt", 4)
    attitude = _read_table(folder / "attitude.txt", 5)
    times = attitude[:, 0]
    inside = (times >= accelerometer[0, 0]) & (times <= accelerometer[-1, 0])
    times = times[inside]
    quaternion = attitude[inside, 1:]
    gravity = gravity_g_from_attitude(quaternion)
    raw = _interpolate(accelerometer, times)
    rotation = _interpolate(gyroscope, times)
    return CoreMotionRecording(times, None, raw - gravity, rotation, gravity, quaternion)


def read_tyrex_android(folder: str | Path) -> AndroidRecording:
    """A TyRex Nexus 5 recording folder as Android-style samples.

    ``linear-acceleration.txt`` (m/s², gravity removed) sets the instants; the calibrated
    gyroscope (its own ~200 Hz stamps) is interpolated onto them. Times in the files are
    seconds since the recording started; ``record.properties``' StartTime (Unix seconds) gives
    their UTC, reported as ``boot_utc_ns``.
    """
    folder = Path(folder)
    linear = _read_table(folder / "linear-acceleration.txt", 4)
    gyroscope = _read_table(folder / "gyroscope-calibrated.txt", 4)
    times = linear[:, 0]
    inside = (times >= gyroscope[0, 0]) & (times <= gyroscope[-1, 0])
    start = _ini_value(folder / "record.properties", "StartTime")
    return AndroidRecording(
        np.rint(times[inside] * 1e9).astype(np.int64),
        linear[inside, 1:],
        _interpolate(gyroscope, times[inside]),
        None if start is None else int(start) * 1_000_000_000,
    )


def real_recordings(real_imu_dir: str | Path) -> dict[str, CoreMotionRecording | AndroidRecording]:
    """Every TyRex recording under ``real_imu_dir`` (``../shared/data/real_imu``), by folder name."""
    root = Path(real_imu_dir) / "tyrex"
    found: dict[str, CoreMotionRecording | AndroidRecording] = {}
    for folder in sorted((root / "ios").glob("*")):
        if (folder / "accelerometer.txt").exists():
            found[folder.name] = read_tyrex_ios(folder)
    for folder in sorted((root / "android").glob("*")):
        if (folder / "linear-acceleration.txt").exists():
            found[folder.name] = read_tyrex_android(folder)
    return found
