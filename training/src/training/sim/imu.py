"""A simulated phone's IMU: physics of the phone's pose, then a Core Motion sensor with its faults.

Truth: the physical acceleration is the second derivative of the phone's world position, rotated
into the phone frame; the rotation rate is the phone's body rate. The sensor then adds what real
phones add: white noise, a bias that drifts, a scale error, gravity leaking into the user
acceleration through a 1–2° attitude error, sample-time jitter, dropped samples, and clocks: each
phone has its own boot time, a sensor clock that runs slightly fast or slow, and a wall clock
that is off UTC by up to ±100 ms, drifts, and delivers samples late and in bursts. Output is in
Core Motion's own units and sign (``userAcceleration`` = −physical / g; see
``../shared/notes/phone-sensors.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shared_proto.imu.samples import physical_acceleration_to_core_motion_g

from training.sim.geometry import axis_angle, body_rate_radps, quaternion_wxyz, rot_z
from training.sim.phone import PhoneTrajectory
from training.sim.signals import smooth_noise

_DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class SensorErrors:
    """Error model of one phone's accelerometer, gyroscope and attitude filter."""

    accel_noise_g: float
    accel_bias_g: tuple[float, float, float]
    accel_bias_drift_g: float
    accel_scale: tuple[float, float, float]
    gyro_noise_radps: float
    gyro_bias_radps: tuple[float, float, float]
    gyro_bias_drift_radps: float
    gyro_scale: tuple[float, float, float]
    attitude_error_rad: float
    sample_jitter_s: float
    drop_rate: float


@dataclass(frozen=True)
class PhoneClock:
    """One phone's clocks.

    Attributes:
        boot_utc_ns: true UTC at which the phone booted (its since-boot clock's zero).
        sample_rate_hz: nominal device-motion rate (real iPhones deliver 94–100 Hz).
        clock_drift_ppm: how fast the since-boot clock runs against true time.
        wall_offset_ns: the phone's wall clock minus true UTC at the scene start.
        wall_drift_ppm: drift of that offset over the scene.
        latency_mean_s: mean delivery delay from sampling to the app.
        stall_rate_hz: how often delivery stalls (and then releases a burst).
    """

    boot_utc_ns: int
    sample_rate_hz: float
    clock_drift_ppm: float
    wall_offset_ns: int
    wall_drift_ppm: float
    latency_mean_s: float
    stall_rate_hz: float


@dataclass(frozen=True)
class ImuRecording:
    """What the phone's app logged: rows of ``imu/<device>.csv``.

    Attributes:
        seconds_since_boot: float64 [N], CMLogItem timestamps.
        received_utc_ns: int64 [N], the phone's wall clock when the app got each sample.
        user_acceleration_g: float64 [N, 3], Core Motion's sign (−physical / g), phone frame.
        rotation_rate_radps: float64 [N, 3], phone frame.
        gravity_g: float64 [N, 3], the phone's (slightly wrong) gravity estimate, phone frame.
        attitude_wxyz: float64 [N, 4], the phone's attitude estimate (reference frame z up).
    """

    seconds_since_boot: np.ndarray
    received_utc_ns: np.ndarray
    user_acceleration_g: np.ndarray
    rotation_rate_radps: np.ndarray
    gravity_g: np.ndarray
    attitude_wxyz: np.ndarray


def random_errors(rng: np.random.Generator) -> SensorErrors:
    """Errors drawn around published iPhone-class MEMS figures (noise 1–3 mg and ~0.01 rad/s per
    100 Hz sample, biases of a few mg and mrad/s, scale within ±1.5%, attitude 1–2° off)."""
    return SensorErrors(
        accel_noise_g=float(rng.uniform(0.001, 0.003)),
        accel_bias_g=tuple(rng.normal(0.0, 0.006, 3).tolist()),
        accel_bias_drift_g=float(rng.uniform(0.0005, 0.002)),
        accel_scale=tuple((1.0 + rng.uniform(-0.015, 0.015, 3)).tolist()),
        gyro_noise_radps=float(rng.uniform(0.005, 0.012)),
        gyro_bias_radps=tuple(rng.normal(0.0, 0.008, 3).tolist()),
        gyro_bias_drift_radps=float(rng.uniform(0.0005, 0.002)),
        gyro_scale=tuple((1.0 + rng.uniform(-0.01, 0.01, 3)).tolist()),
        attitude_error_rad=float(np.radians(rng.uniform(1.0, 2.0))),
        sample_jitter_s=float(rng.uniform(0.0001, 0.0006)),
        drop_rate=float(rng.uniform(0.0, 0.02)),
    )


def random_clock(rng: np.random.Generator, scene_start_utc_ns: int) -> PhoneClock:
    """A phone booted 1 h to 20 days before the scene, 94–100 Hz, its wall clock off UTC by a normal
    error of σ 35 ms clipped to ±100 ms (NTP on a phone is usually within a few tens of ms)."""
    return PhoneClock(
        boot_utc_ns=int(scene_start_utc_ns - rng.uniform(3600.0, 20 * 86400.0) * 1e9),
        sample_rate_hz=float(rng.uniform(94.0, 100.0)),
        clock_drift_ppm=float(rng.uniform(-30.0, 30.0)),
        wall_offset_ns=int(np.clip(rng.normal(0.0, 0.035), -0.1, 0.1) * 1e9),
        wall_drift_ppm=float(rng.uniform(-20.0, 20.0)),
        latency_mean_s=float(rng.uniform(0.001, 0.006)),
        stall_rate_hz=float(rng.uniform(0.0, 0.1)),
    )


def true_motion(trajectory: PhoneTrajectory, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Physical acceleration (m/s²) and body rate (rad/s) in the phone frame, each [T, 3]."""
    acceleration_world = np.gradient(np.gradient(trajectory.position_m, dt_s, axis=0), dt_s, axis=0)
    acceleration_phone = np.einsum("tji,tj->ti", trajectory.rotation, acceleration_world)
    return acceleration_phone, body_rate_radps(trajectory.rotation, dt_s)


def _sample_times(
    rng: np.random.Generator, seconds: float, clock: PhoneClock, errors: SensorErrors, start_utc_ns: int
) -> tuple[np.ndarray, np.ndarray]:
    """True scene times [N] (s) of the samples kept, and their since-boot stamps [N] (s)."""
    boot_at_start_s = (start_utc_ns - clock.boot_utc_ns) * 1e-9 * (1.0 + clock.clock_drift_ppm * 1e-6)
    period = 1.0 / clock.sample_rate_hz
    first = boot_at_start_s + rng.uniform(0.0, period)
    count = int(seconds / period)
    stamps = first + np.arange(count) * period + rng.normal(0.0, errors.sample_jitter_s, count)
    stamps = np.maximum.accumulate(stamps)
    keep = rng.random(count) >= errors.drop_rate
    burst_starts = np.flatnonzero(rng.random(count) < 0.002)
    for start in burst_starts:
        keep[start : start + int(rng.integers(3, 15))] = False
    stamps = stamps[keep]
    true_s = stamps / (1.0 + clock.clock_drift_ppm * 1e-6) - (start_utc_ns - clock.boot_utc_ns) * 1e-9
    inside = (true_s >= 0.0) & (true_s <= seconds)
    return true_s[inside], stamps[inside]


def _received_utc_ns(rng: np.random.Generator, true_s: np.ndarray, clock: PhoneClock, start_utc_ns: int) -> np.ndarray:
    delivered = true_s + rng.exponential(clock.latency_mean_s, true_s.shape)
    stall_count = rng.poisson(clock.stall_rate_hz * (true_s[-1] - true_s[0] if len(true_s) else 0.0))
    for _ in range(stall_count):
        begin = rng.uniform(true_s[0], true_s[-1])
        end = begin + rng.uniform(0.05, 0.3)
        stalled = (delivered >= begin) & (delivered < end)
        delivered[stalled] = end + np.arange(np.count_nonzero(stalled)) * 2e-5
    delivered = np.maximum.accumulate(delivered)
    wall_error_s = clock.wall_offset_ns * 1e-9 + clock.wall_drift_ppm * 1e-6 * delivered
    return start_utc_ns + np.rint((delivered + wall_error_s) * 1e9).astype(np.int64)


def _interp(t_new: np.ndarray, t_grid: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t_new, t_grid, values[:, axis]) for axis in range(values.shape[1])], axis=-1)


def simulate_imu(
    rng: np.random.Generator,
    trajectory: PhoneTrajectory,
    t_s: np.ndarray,
    start_utc_ns: int,
    clock: PhoneClock,
    errors: SensorErrors,
) -> ImuRecording:
    """The phone's log for a phone moving along ``trajectory``.

    Args:
        rng: randomness of the noise, drops and delivery.
        trajectory: phone pose on the uniform fine grid ``t_s``.
        t_s: [T] scene times of the grid, seconds from the scene start (true time).
        start_utc_ns: true UTC of the scene start (the camera's frame 0).
        clock: the phone's clocks.
        errors: the sensor's error model.
    """
    dt = float(t_s[1] - t_s[0])
    seconds = float(t_s[-1])
    acceleration_phone, omega = true_motion(trajectory, dt)
    count = t_s.shape[0]
    axis = np.cross(rng.normal(size=3), [0.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis)
    wander = np.stack([smooth_noise(rng, count, dt, 0.05, errors.attitude_error_rad * 0.3) for _ in range(3)], axis=-1)
    error_vec = errors.attitude_error_rad * axis + wander
    error_angle = np.linalg.norm(error_vec, axis=-1)
    attitude_error = axis_angle(error_vec / error_angle[:, None], error_angle)
    estimated = trajectory.rotation @ attitude_error
    gravity_true = np.einsum("tji,j->ti", trajectory.rotation, _DOWN)
    gravity_estimated = np.einsum("tji,j->ti", estimated, _DOWN)
    raw_g = gravity_true + physical_acceleration_to_core_motion_g(acceleration_phone)
    true_s, stamps = _sample_times(rng, seconds, clock, errors, start_utc_ns)
    samples = true_s.shape[0]
    bias_walk_a = np.stack([smooth_noise(rng, count, dt, 0.02, errors.accel_bias_drift_g) for _ in range(3)], axis=-1)
    bias_walk_w = np.stack([smooth_noise(rng, count, dt, 0.02, errors.gyro_bias_drift_radps) for _ in range(3)], axis=-1)
    measured_raw = _interp(true_s, t_s, raw_g * np.array(errors.accel_scale) + bias_walk_a) + np.array(errors.accel_bias_g)
    measured_raw += rng.normal(0.0, errors.accel_noise_g, (samples, 3))
    gravity_out = _interp(true_s, t_s, gravity_estimated)
    gravity_out /= np.linalg.norm(gravity_out, axis=-1, keepdims=True)
    rate = _interp(true_s, t_s, omega * np.array(errors.gyro_scale) + bias_walk_w) + np.array(errors.gyro_bias_radps)
    rate += rng.normal(0.0, errors.gyro_noise_radps, (samples, 3))
    reference = rot_z(rng.uniform(-np.pi, np.pi))
    attitude_rot = reference @ estimated
    attitude = quaternion_wxyz(attitude_rot[np.clip(np.searchsorted(t_s, true_s), 0, count - 1)])
    return ImuRecording(
        seconds_since_boot=stamps,
        received_utc_ns=_received_utc_ns(rng, true_s, clock, start_utc_ns),
        user_acceleration_g=measured_raw - gravity_out,
        rotation_rate_radps=rate,
        gravity_g=gravity_out,
        attitude_wxyz=attitude,
    )

