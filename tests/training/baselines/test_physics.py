"""Baseline 7: the phone's bounce against each person's vertical image acceleration."""

import numpy as np

from training.baselines.physics import band_pass, dominant_axis_acceleration, physics_distances

FRAMES = 150


def test_band_pass_keeps_walking_and_drops_drift() -> None:
    t = np.arange(FRAMES) / 30.0
    walking, drift = np.sin(2 * np.pi * 1.8 * t), 3.0 * t
    assert np.allclose(band_pass(walking + drift, 30.0), band_pass(walking, 30.0), atol=0.35)
    assert np.corrcoef(band_pass(walking + drift, 30.0), walking)[0, 1] > 0.9


def test_dominant_axis_is_found_whatever_the_phone_orientation() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(3 * FRAMES) / 90.0
    bounce = np.sin(2 * np.pi * 1.9 * t)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    samples = bounce[:, None] * axis + 0.05 * rng.normal(size=(len(t), 3))
    assert abs(np.corrcoef(dominant_axis_acceleration(samples), bounce)[0, 1]) > 0.98


def test_the_person_who_bounces_with_the_phone_is_nearest() -> None:
    rng = np.random.default_rng(1)
    t_imu, t_vis = np.arange(3 * FRAMES) / 90.0, np.arange(FRAMES) / 30.0
    phone = np.sin(2 * np.pi * 1.9 * t_imu)[:, None] * np.array([0.2, 0.9, 0.1]) + 0.05 * rng.normal(size=(3 * FRAMES, 3))
    height = np.full(FRAMES, 120.0)
    # image velocity whose derivative follows the phone's acceleration (image y points down)
    carrier = np.stack([np.zeros(FRAMES), -np.cos(2 * np.pi * 1.9 * t_vis) * 3.0], -1)
    other = np.stack([np.zeros(FRAMES), -np.cos(2 * np.pi * 1.5 * t_vis + 1.0) * 3.0], -1)
    distances = physics_distances(phone, [(other, height), (carrier, height)])
    assert distances.argmin() == 1
