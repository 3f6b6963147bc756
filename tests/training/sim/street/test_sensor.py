"""The street world's phone sensor: Core Motion's units, its own rates, a gravity estimate from fusion."""

import numpy as np

from training.sim.phone import PhoneTrajectory
from training.sim.street.sensor import random_sensor, simulate_street_imu

START_UTC_NS = 1_767_225_600_000_000_000


def _still_phone(seconds: float = 10.0) -> tuple[PhoneTrajectory, np.ndarray]:
    t_s = np.arange(int(seconds * 300)) / 300.0
    position = np.zeros((len(t_s), 3))
    rotation = np.tile(np.eye(3), (len(t_s), 1, 1))
    return PhoneTrajectory(position, rotation), t_s


def test_a_still_phone_reads_gravity_down_and_almost_no_user_acceleration() -> None:
    trajectory, t_s = _still_phone()
    for seed in range(4):
        rng = np.random.default_rng(seed)
        sensor = random_sensor(rng, START_UTC_NS)
        log = simulate_street_imu(rng, trajectory, t_s, START_UTC_NS, sensor)
        rate = (len(log.seconds_since_boot) - 1) / (log.seconds_since_boot[-1] - log.seconds_since_boot[0])
        assert 40.0 < rate < 210.0
        assert np.all(np.diff(log.seconds_since_boot) > 0)
        assert np.all(np.diff(log.received_utc_ns) >= 0)
        assert np.allclose(log.gravity_g[len(log.gravity_g) // 2:].mean(axis=0), [0.0, 0.0, -1.0], atol=0.1)
        assert np.abs(log.user_acceleration_g[len(log.gravity_g) // 2:].mean(axis=0)).max() < 0.06


def test_a_bouncing_phone_shows_its_bounce_in_user_acceleration() -> None:
    t_s = np.arange(3000) / 300.0
    position = np.zeros((len(t_s), 3))
    position[:, 2] = 0.03 * np.sin(2 * np.pi * 2.0 * t_s)
    trajectory = PhoneTrajectory(position, np.tile(np.eye(3), (len(t_s), 1, 1)))
    rng = np.random.default_rng(9)
    log = simulate_street_imu(rng, trajectory, t_s, START_UTC_NS, random_sensor(rng, START_UTC_NS))
    expected_g = 0.03 * (2 * np.pi * 2.0) ** 2 / 9.80665
    assert 0.5 * expected_g < np.abs(log.user_acceleration_g[:, 2]).max() < 2.0 * expected_g
