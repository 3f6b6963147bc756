"""The one internal motion type of the phone SDK, and the converters from each platform into it.

Inside the SDK (and on the wire) acceleration is the *physical* acceleration of the phone with
gravity removed, in m/s², device frame (x right of the screen, y toward its top, z out of the
screen); rotation rate is in rad/s in the same frame; times are UTC ns. Core Motion's
``userAcceleration`` is the negative of that, in g (``../shared/notes/phone-sensors.md``);
Android's ``TYPE_LINEAR_ACCELERATION`` already has the physical sign, in m/s².
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

STANDARD_GRAVITY_MPS2 = 9.80665
"""1 g in m/s² (the unit Core Motion reports accelerations in)."""


class BootToUtc(Protocol):
    """Maps a phone's since-boot clock to UTC (the phone's best estimate)."""

    def utc_ns(self, since_boot_ns: np.ndarray) -> np.ndarray:
        """UTC ns (int64 [N]) of the since-boot instants ``since_boot_ns`` (int64 [N])."""
        ...


@dataclass(frozen=True)
class FixedBootClock:
    """A boot-to-UTC mapping known in advance: UTC = ``boot_utc_ns`` + since-boot time.

    For recordings that carry no wall clock (the TyRex files) and for tests; a live phone uses
    :class:`shared_proto.imu.clock.BootClockEstimator`.
    """

    boot_utc_ns: int

    def utc_ns(self, since_boot_ns: np.ndarray) -> np.ndarray:
        return np.asarray(since_boot_ns, dtype=np.int64) + np.int64(self.boot_utc_ns)


def _vectors(name: str, values: np.ndarray | None, count: int, width: int = 3) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.shape != (count, width):
        raise ValueError(f"{name} must have shape [{count}, {width}], got {array.shape}")
    return array


@dataclass(frozen=True)
class ImuSamples:
    """Motion samples on the phone's UTC estimate, physical sign, SI units, device frame.

    Attributes:
        utc_ns: int64 [N], UTC ns of each sample (not necessarily uniform).
        acceleration_mps2: float64 [N, 3], physical acceleration with gravity removed, m/s².
        rotation_rate_radps: float64 [N, 3], rotation rate, rad/s.
    """

    utc_ns: np.ndarray
    acceleration_mps2: np.ndarray
    rotation_rate_radps: np.ndarray

    def __post_init__(self) -> None:
        utc_ns = np.asarray(self.utc_ns, dtype=np.int64).reshape(-1)
        object.__setattr__(self, "utc_ns", utc_ns)
        object.__setattr__(self, "acceleration_mps2", _vectors("acceleration_mps2", self.acceleration_mps2, len(utc_ns)))
        object.__setattr__(
            self, "rotation_rate_radps", _vectors("rotation_rate_radps", self.rotation_rate_radps, len(utc_ns))
        )

    def __len__(self) -> int:
        return len(self.utc_ns)

    @classmethod
    def empty(cls) -> ImuSamples:
        """No samples."""
        return cls(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)))

    def __getitem__(self, index: slice | np.ndarray) -> ImuSamples:
        """The samples selected by a slice, boolean mask or index array."""
        return ImuSamples(self.utc_ns[index], self.acceleration_mps2[index], self.rotation_rate_radps[index])


def seconds_to_ns(seconds: np.ndarray) -> np.ndarray:
    """Seconds (float) to int64 ns, rounded to the nearest ns."""
    return np.rint(np.asarray(seconds, dtype=np.float64) * 1e9).astype(np.int64)


def core_motion_user_acceleration_to_mps2(user_acceleration_g: np.ndarray) -> np.ndarray:
    """Core Motion ``userAcceleration`` (g, [N, 3]) to physical acceleration (m/s², [N, 3]).

    The sign flips: Core Motion reports the negative of the physical acceleration.
    """
    return -STANDARD_GRAVITY_MPS2 * np.asarray(user_acceleration_g, dtype=np.float64)


def physical_acceleration_to_core_motion_g(acceleration_mps2: np.ndarray) -> np.ndarray:
    """The inverse of :func:`core_motion_user_acceleration_to_mps2` (for simulators and tests)."""
    return -np.asarray(acceleration_mps2, dtype=np.float64) / STANDARD_GRAVITY_MPS2


def from_core_motion(
    seconds_since_boot: np.ndarray,
    user_acceleration_g: np.ndarray,
    rotation_rate_radps: np.ndarray,
    clock: BootToUtc,
) -> ImuSamples:
    """Core-Motion-style samples (CMDeviceMotion fields) to :class:`ImuSamples`.

    Args:
        seconds_since_boot: float [N], ``CMLogItem.timestamp``.
        user_acceleration_g: [N, 3], ``userAcceleration`` in g (Core Motion's sign).
        rotation_rate_radps: [N, 3], ``rotationRate`` in rad/s.
        clock: the boot-to-UTC mapping to stamp the samples with.
    """
    since_boot_ns = seconds_to_ns(seconds_since_boot).reshape(-1)
    count = len(since_boot_ns)
    return ImuSamples(
        clock.utc_ns(since_boot_ns),
        core_motion_user_acceleration_to_mps2(_vectors("user_acceleration_g", user_acceleration_g, count)),
        _vectors("rotation_rate_radps", rotation_rate_radps, count),
    )


def from_android(
    elapsed_realtime_ns: np.ndarray,
    linear_acceleration_mps2: np.ndarray,
    gyroscope_radps: np.ndarray,
    clock: BootToUtc,
) -> ImuSamples:
    """Android-style samples to :class:`ImuSamples` (no sign change: Android is physical).

    Args:
        elapsed_realtime_ns: int64 [N], ``SensorEvent.timestamp`` (elapsedRealtimeNanos base).
        linear_acceleration_mps2: [N, 3], ``TYPE_LINEAR_ACCELERATION`` values, m/s².
        gyroscope_radps: [N, 3], ``TYPE_GYROSCOPE`` values at the same instants, rad/s.
        clock: the boot-to-UTC mapping to stamp the samples with.
    """
    since_boot_ns = np.asarray(elapsed_realtime_ns, dtype=np.int64).reshape(-1)
    count = len(since_boot_ns)
    return ImuSamples(
        clock.utc_ns(since_boot_ns),
        _vectors("linear_acceleration_mps2", linear_acceleration_mps2, count),
        _vectors("gyroscope_radps", gyroscope_radps, count),
    )


def gravity_g_from_attitude(attitude_wxyz: np.ndarray) -> np.ndarray:
    """Gravity in the device frame, in g, Core Motion's convention ([0, 0, -1] lying face up).

    ``attitude_wxyz`` [N, 4] is CMAttitude's quaternion, rotating the device frame into the
    reference frame; gravity in the device frame is the reference down (0, 0, -1) rotated back.
    Checked on the TyRex iPhone recordings, where raw − this gravity leaves ~0.04 g.
    """
    q = np.asarray(attitude_wxyz, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    # Third row of the device-to-reference rotation matrix, negated: R^T (0, 0, -1).
    return -np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)
