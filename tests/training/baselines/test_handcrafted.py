import numpy as np
import pytest

from training.baselines.handcrafted import (
    METHODS,
    baseline_distances,
    cosine_distance,
    magnitude_histogram,
)
from training.evaluation import score
from vehicle_sdk.matching.physics import per_frame


def test_cosine_distance() -> None:
    assert cosine_distance(np.array([1.0, 0.0]), np.array([2.0, 0.0])) == pytest.approx(0.0)
    assert cosine_distance(np.array([1.0, 0.0]), np.array([0.0, 3.0])) == pytest.approx(1.0)
    assert cosine_distance(np.zeros(2), np.ones(2)) == 1.0


def test_histogram() -> None:
    histogram = magnitude_histogram(np.array([0.0, 1.0, 1.0]), bins=2)
    np.testing.assert_allclose(histogram, [1.0, 2.0])
    assert magnitude_histogram(np.zeros(4)).sum() == 0


def _bursty(t: np.ndarray, period_s: float, phase_s: float) -> np.ndarray:
    return np.exp(-(((t - phase_s) % period_s) / 0.12) ** 2)


@pytest.mark.parametrize("method", ["velocity", "velocity_histogram", "acceleration", "acceleration_histogram"])
def test_the_matching_candidate_is_nearest(method: str) -> None:
    frames = 150
    t_frames = np.arange(frames) / 30.0
    t_imu = np.arange(3 * frames) / 90.0
    carrier_a = _bursty(t_imu, 0.55, 0.1)
    acceleration = np.stack([3.0 * carrier_a, np.zeros_like(t_imu), np.zeros_like(t_imu)], axis=-1)
    velocity = np.cumsum(carrier_a - carrier_a.mean()) / 90.0
    if method.startswith("velocity"):
        carrier_flow = per_frame(np.abs(velocity - velocity.mean()), frames)
    else:
        carrier_flow = np.cumsum(per_frame(carrier_a, frames)) / 3.0
    other_flow = np.full(frames, 0.4) + 0.05 * np.sin(2 * np.pi * 0.3 * t_frames)
    flows = [np.stack([other_flow, np.zeros(frames)], -1), np.stack([carrier_flow, np.zeros(frames)], -1)]
    distances = baseline_distances(method, acceleration, 1 / 90.0, flows)
    assert distances.shape == (2,)
    assert int(np.argmin(distances)) == 1


def test_methods_score_a_window_set(synthetic_windows) -> None:
    windows = synthetic_windows(6, 0)
    assert len(METHODS) == 4
    for method in METHODS.values():
        distances = method(windows)
        assert len(distances) == windows.sample_count
        table = score(windows, distances)
        assert sum(table.total.values()) > 0
