"""The physics cue: the phone's bounce against each person's vertical image acceleration."""

import numpy as np
import pytest

from vehicle_sdk.features import TrackWindow
from vehicle_sdk.matching.physics import (band_pass, dominant_axis_acceleration, per_frame, physics_distances,
                                          track_bounces, track_physics_distances)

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


def _walk() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A phone bouncing at 1.9 Hz [3T, 3], its carrier's image velocity [T, 2] and another walker's."""
    rng = np.random.default_rng(1)
    t_imu, t_vis = np.arange(3 * FRAMES) / 90.0, np.arange(FRAMES) / 30.0
    phone = np.sin(2 * np.pi * 1.9 * t_imu)[:, None] * np.array([0.2, 0.9, 0.1]) + 0.05 * rng.normal(size=(3 * FRAMES, 3))
    # image velocity whose derivative follows the phone's acceleration (image y points down)
    carrier = np.stack([np.zeros(FRAMES), -np.cos(2 * np.pi * 1.9 * t_vis) * 3.0], -1)
    other = np.stack([np.zeros(FRAMES), -np.cos(2 * np.pi * 1.5 * t_vis + 1.0) * 3.0], -1)
    return phone, carrier, other


def test_the_person_who_bounces_with_the_phone_is_nearest() -> None:
    phone, carrier, other = _walk()
    height = np.full(FRAMES, 120.0)
    distances = physics_distances(phone, [(other, height), (carrier, height)], 30.0)
    assert distances.argmin() == 1
    assert physics_distances(phone, [], 30.0).shape == (0,)


def test_a_track_window_is_read_as_its_mean_superpixel_flow_and_box_height() -> None:
    phone, carrier, other = _walk()
    imu = np.concatenate([phone, np.zeros_like(phone)], axis=1)

    def track(track_id: int, flow: np.ndarray, superpixels: int) -> TrackWindow:
        v = np.repeat(flow[None].astype(np.float32), superpixels, axis=0)
        b = np.tile(np.array([[120.0, 50.0]], np.float32), (FRAMES, 1))
        return TrackWindow(0, track_id, v, b, np.zeros((FRAMES, 4), np.float32), np.ones(FRAMES, bool),
                           np.arange(superpixels))

    tracks = [track(4, other, 3), track(9, carrier, 2), track(11, carrier, 0)]
    distances = track_physics_distances(imu, track_bounces(tracks, 30.0), 30.0)
    assert set(distances) == {4, 9, 11}
    assert distances[9] < distances[4]
    assert distances[11] == 1.0  # no superpixels: no flow to correlate


def test_samples_are_averaged_per_frame() -> None:
    np.testing.assert_allclose(per_frame(np.arange(6.0), 2), [1.0, 4.0])
    with pytest.raises(ValueError, match="divide"):
        per_frame(np.arange(7.0), 2)
