"""The street world's phone sensors: Android-class IMUs at 50–200 Hz, a complementary-filter gravity estimate, batched
delivery and wall clocks that step.

Truth comes from the same physics as everywhere (``training.sim.imu.true_motion``: the phone's world position and
orientation differentiated). The errors are modelled differently from the studio world: a fixed axis misalignment
and cross-axis coupling, biases that random-walk (integrated white noise), quantisation, native rates of 50, 60,
100 or 200 Hz with millisecond jitter, dropouts in Gilbert–Elliott bursts, and a gravity estimate that the phone
makes itself by fusing its (biased) gyroscope with its accelerometer, so user acceleration leaks gravity whenever
the phone turns fast. Delivery comes in sensor-FIFO batches; the wall clock may take an NTP step mid-scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shared_proto.imu.samples import physical_acceleration_to_core_motion_g

from training.sim.geometry import axis_angle, quaternion_wxyz
from training.sim.imu import ImuRecording, true_motion
from training.sim.phone import PhoneTrajectory

_DOWN = np.array([0.0, 0.0, -1.0])
ACCEL_LSB_G = 1.0 / 4096.0
GYRO_LSB_RADPS = np.radians(1.0 / 16.4)


@dataclass(frozen=True)
class StreetSensor:
    """One phone's sensor and clock model."""

    rate_hz: float
    jitter_s: float
    misalignment: np.ndarray
    accel_scale: np.ndarray
    gyro_scale: np.ndarray
    accel_noise_g: float
    gyro_noise_radps: float
    accel_bias_g: np.ndarray
    gyro_bias_radps: np.ndarray
    bias_walk_g: float
    gyro_walk_radps: float
    fusion_gain_hz: float
    drop_rate: float
    burst_rate_hz: float
    boot_utc_ns: int
    clock_drift_ppm: float
    wall_offset_ns: int
    ntp_step_s: float | None
    ntp_step_ns: int
    batch_s: float

    def as_json(self) -> dict[str, object]:
        return {
            "model": "street/android-like",
            "sample_rate_hz": round(self.rate_hz, 3),
            "boot_utc_ns": self.boot_utc_ns,
            "wall_clock_offset_ms": round(self.wall_offset_ns / 1e6, 3),
            "ntp_step_s": None if self.ntp_step_s is None else round(self.ntp_step_s, 3),
            "ntp_step_ms": round(self.ntp_step_ns / 1e6, 3),
            "sensor_clock_drift_ppm": round(self.clock_drift_ppm, 3),
            "fusion_gain_hz": round(self.fusion_gain_hz, 4),
            "batch_ms": round(self.batch_s * 1e3, 1),
        }


def random_sensor(rng: np.random.Generator, start_utc_ns: int) -> StreetSensor:
    """A sensor from the street world's ranges."""
    skew = rng.normal(0.0, np.radians(0.8), 3)
    misalignment = axis_angle((skew / max(np.linalg.norm(skew), 1e-12))[None], np.array([np.linalg.norm(skew)]))[0]
    misalignment = misalignment + rng.normal(0.0, 0.004, (3, 3))
    good_ntp = rng.random() < 0.7
    offset_s = rng.normal(0.0, 0.015) if good_ntp else rng.uniform(-0.12, 0.12)
    return StreetSensor(
        rate_hz=float(rng.choice([50.0, 60.0, 100.0, 100.0, 200.0]) * rng.uniform(0.995, 1.005)),
        jitter_s=float(rng.uniform(0.0005, 0.003)),
        misalignment=misalignment,
        accel_scale=1.0 + rng.uniform(-0.03, 0.03, 3),
        gyro_scale=1.0 + rng.uniform(-0.02, 0.02, 3),
        accel_noise_g=float(rng.uniform(0.0015, 0.006)),
        gyro_noise_radps=float(rng.uniform(0.003, 0.02)),
        accel_bias_g=rng.normal(0.0, 0.01, 3),
        gyro_bias_radps=rng.normal(0.0, 0.01, 3),
        bias_walk_g=float(rng.uniform(0.0002, 0.001)),
        gyro_walk_radps=float(rng.uniform(0.0001, 0.0008)),
        fusion_gain_hz=float(rng.uniform(0.2, 2.0)),
        drop_rate=float(rng.uniform(0.0, 0.04)),
        burst_rate_hz=float(rng.uniform(0.0, 0.15)),
        boot_utc_ns=int(start_utc_ns - rng.uniform(600.0, 40 * 86400.0) * 1e9),
        clock_drift_ppm=float(rng.uniform(-50.0, 50.0)),
        wall_offset_ns=int(np.clip(offset_s, -0.15, 0.15) * 1e9),
        ntp_step_s=float(rng.uniform(3.0, 25.0)) if rng.random() < 0.2 else None,
        ntp_step_ns=int(rng.uniform(-0.04, 0.04) * 1e9),
        batch_s=float(rng.choice([0.0, 0.02, 0.05, 0.1])),
    )


def _kept(rng: np.random.Generator, count: int, sensor: StreetSensor) -> np.ndarray:
    """Gilbert–Elliott dropouts: a good state losing ``drop_rate`` and bursts of 50–500 ms losing everything."""
    keep = rng.random(count) >= sensor.drop_rate
    period = 1.0 / sensor.rate_hz
    bursts = rng.poisson(sensor.burst_rate_hz * count * period)
    for _ in range(bursts):
        start = int(rng.integers(count))
        keep[start : start + int(rng.uniform(0.05, 0.5) / period)] = False
    return keep


def _complementary_gravity(raw_g: np.ndarray, rate_radps: np.ndarray, dt_s: np.ndarray, gain_hz: float) -> np.ndarray:
    """The phone's own gravity estimate [N, 3] (unit, phone frame, Core Motion's "down"): gyro propagation with a
    correction toward the accelerometer at ``gain_hz``."""
    estimate = raw_g[0] / np.linalg.norm(raw_g[0])
    out = np.empty_like(raw_g)
    for index in range(raw_g.shape[0]):
        step = float(dt_s[index])
        estimate = estimate - np.cross(rate_radps[index], estimate) * step
        measured = raw_g[index] / max(np.linalg.norm(raw_g[index]), 1e-9)
        estimate = estimate + min(gain_hz * step, 1.0) * (measured - estimate)
        estimate /= np.linalg.norm(estimate)
        out[index] = estimate
    return out


def simulate_street_imu(rng: np.random.Generator, trajectory: PhoneTrajectory, t_s: np.ndarray, start_utc_ns: int,
                        sensor: StreetSensor) -> ImuRecording:
    """The phone's log (Core Motion's units and sign, as the recording folder wants) for ``trajectory`` on ``t_s``."""
    dt = float(t_s[1] - t_s[0])
    seconds = float(t_s[-1])
    acceleration_phone, omega = true_motion(trajectory, dt)
    gravity_true = np.einsum("tji,j->ti", trajectory.rotation, _DOWN)
    raw_true_g = gravity_true + physical_acceleration_to_core_motion_g(acceleration_phone)
    period = 1.0 / sensor.rate_hz
    count = int(seconds / period)
    true_s = np.sort(rng.uniform(0.0, period) + np.arange(count) * period + rng.normal(0.0, sensor.jitter_s, count))
    true_s = true_s[(true_s >= 0.0) & (true_s <= seconds)]
    samples = true_s.shape[0]
    interp = lambda values: np.stack([np.interp(true_s, t_s, values[:, a]) for a in range(3)], -1)  # noqa: E731
    walk_a = np.cumsum(rng.normal(0.0, sensor.bias_walk_g * np.sqrt(period), (samples, 3)), axis=0)
    walk_w = np.cumsum(rng.normal(0.0, sensor.gyro_walk_radps * np.sqrt(period), (samples, 3)), axis=0)
    raw = interp(raw_true_g) @ sensor.misalignment.T * sensor.accel_scale + sensor.accel_bias_g + walk_a
    raw += rng.normal(0.0, sensor.accel_noise_g, raw.shape)
    raw = np.round(raw / ACCEL_LSB_G) * ACCEL_LSB_G
    rate = interp(omega) @ sensor.misalignment.T * sensor.gyro_scale + sensor.gyro_bias_radps + walk_w
    rate += rng.normal(0.0, sensor.gyro_noise_radps, rate.shape)
    rate = np.round(rate / GYRO_LSB_RADPS) * GYRO_LSB_RADPS
    gravity = _complementary_gravity(raw, rate, np.diff(true_s, prepend=true_s[0] - period), sensor.fusion_gain_hz)
    keep = _kept(rng, samples, sensor)
    boot_at_start_s = (start_utc_ns - sensor.boot_utc_ns) * 1e-9
    stamps = (boot_at_start_s + true_s) * (1.0 + sensor.clock_drift_ppm * 1e-6)
    if sensor.batch_s > 0:
        delivered = (np.floor(true_s / sensor.batch_s) + 1.0) * sensor.batch_s + rng.exponential(0.002, samples)
    else:
        delivered = true_s + rng.exponential(0.003, samples)
    delivered = np.maximum.accumulate(delivered)
    wall = sensor.wall_offset_ns * 1e-9 + (0.0 if sensor.ntp_step_s is None else (delivered >= sensor.ntp_step_s) * sensor.ntp_step_ns * 1e-9)
    received = start_utc_ns + np.rint((delivered + wall) * 1e9).astype(np.int64)
    index = np.clip(np.searchsorted(t_s, true_s), 0, len(t_s) - 1)
    attitude = quaternion_wxyz(trajectory.rotation[index])
    return ImuRecording(
        seconds_since_boot=stamps[keep],
        received_utc_ns=received[keep],
        user_acceleration_g=(raw - gravity)[keep],
        rotation_rate_radps=rate[keep],
        gravity_g=gravity[keep],
        attitude_wxyz=attitude[keep],
    )
