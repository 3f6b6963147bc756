import numpy as np
from shared_proto.imu.pipeline import process_recording
from shared_proto.imu.recording import CoreMotionRecording

from training.sim.imu import PhoneClock, SensorErrors, random_clock, simulate_imu, true_motion
from training.sim.phone import PhoneTrajectory

START_UTC_NS = 1_780_000_000_000_000_000
FINE_HZ = 300.0


def _perfect_sensor() -> SensorErrors:
    return SensorErrors(0.0, (0.0, 0.0, 0.0), 0.0, (1.0, 1.0, 1.0), 0.0, (0.0, 0.0, 0.0), 0.0, (1.0, 1.0, 1.0),
                        1e-9, 0.0, 0.0)


def _clock(offset_ns: int = 0) -> PhoneClock:
    return PhoneClock(START_UTC_NS - 3_600_000_000_000, 100.0, 0.0, offset_ns, 0.0, 0.002, 0.0)


def _shaken_along_x(seconds: float = 6.0) -> tuple[np.ndarray, PhoneTrajectory]:
    t = np.arange(int(seconds * FINE_HZ) + 1) / FINE_HZ
    position = np.zeros((len(t), 3))
    position[:, 0] = 0.05 * np.sin(2 * np.pi * 1.0 * t)
    rotation = np.tile(np.eye(3), (len(t), 1, 1))
    return t, PhoneTrajectory(position, rotation)


def test_physical_acceleration_is_the_second_derivative_in_the_phone_frame() -> None:
    t, trajectory = _shaken_along_x()
    acceleration, omega = true_motion(trajectory, 1 / FINE_HZ)
    expected = -0.05 * (2 * np.pi) ** 2 * np.sin(2 * np.pi * t)
    np.testing.assert_allclose(acceleration[5:-5, 0], expected[5:-5], atol=1e-3)
    np.testing.assert_allclose(omega, 0.0, atol=1e-9)


def test_user_acceleration_has_core_motion_sign() -> None:
    t, trajectory = _shaken_along_x()
    log = simulate_imu(np.random.default_rng(0), trajectory, t, START_UTC_NS, _clock(), _perfect_sensor())
    true_s = log.seconds_since_boot - (START_UTC_NS - _clock().boot_utc_ns) * 1e-9
    physical = -0.05 * (2 * np.pi) ** 2 * np.sin(2 * np.pi * true_s)
    inner = (true_s > 0.1) & (true_s < 5.9)
    np.testing.assert_allclose(log.user_acceleration_g[inner, 0], -physical[inner] / 9.80665, atol=2e-3)
    np.testing.assert_allclose(log.gravity_g, np.tile([0.0, 0.0, -1.0], (len(log.gravity_g), 1)), atol=1e-6)


def test_phone_sdk_pipeline_recovers_the_physical_sign() -> None:
    t, trajectory = _shaken_along_x()
    log = simulate_imu(np.random.default_rng(1), trajectory, t, START_UTC_NS, _clock(), _perfect_sensor())
    series = process_recording(CoreMotionRecording(log.seconds_since_boot, log.received_utc_ns,
                                                   log.user_acceleration_g, log.rotation_rate_radps))
    grid_s = (series.start_utc_ns - START_UTC_NS) * 1e-9 + np.arange(len(series.gap)) * 0.01
    expected = -0.05 * (2 * np.pi) ** 2 * np.sin(2 * np.pi * grid_s)
    inner = (grid_s > 1.0) & (grid_s < 5.0) & ~series.gap
    correlation = np.corrcoef(series.acceleration_mps2[inner, 0], expected[inner])[0, 1]
    assert correlation > 0.95


def test_clocks_jitter_drop_and_stay_within_their_offsets() -> None:
    t, trajectory = _shaken_along_x(10.0)
    rng = np.random.default_rng(3)
    clock = random_clock(rng, START_UTC_NS)
    errors = SensorErrors(0.002, (0.01, 0.0, 0.0), 0.001, (1.01, 1.0, 0.99), 0.01, (0.0, 0.01, 0.0), 0.001,
                          (1.0, 1.0, 1.0), np.radians(1.5), 0.0005, 0.02)
    log = simulate_imu(rng, trajectory, t, START_UTC_NS, clock, errors)
    assert np.all(np.diff(log.seconds_since_boot) > 0)
    assert np.all(np.diff(log.received_utc_ns) >= 0)
    assert len(log.seconds_since_boot) < 10.0 * clock.sample_rate_hz
    true_utc_ns = clock.boot_utc_ns + log.seconds_since_boot * 1e9 / (1 + clock.clock_drift_ppm * 1e-6)
    late_ms = (log.received_utc_ns - true_utc_ns) / 1e6
    assert np.all(late_ms > -101.0) and np.median(late_ms) < 110.0
    leak_g = np.linalg.norm(log.user_acceleration_g.mean(axis=0))
    assert 0.005 < leak_g < 0.08
