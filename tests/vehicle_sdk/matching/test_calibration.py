import numpy as np
import pytest

from vehicle_sdk.matching import calibration
from vehicle_sdk.matching.calibration import LabelledWindow


def _windows(seed: int, count: int) -> list[LabelledWindow]:
    """Carrier distances ~ N(0.5, 0.15), others ~ N(1.2, 0.2), 2–5 candidates."""
    rng = np.random.default_rng(seed)
    windows = []
    for _ in range(count):
        n = int(rng.integers(2, 6))
        distances = {track: float(rng.normal(1.2, 0.2)) for track in range(1, n)}
        distances[0] = float(rng.normal(0.5, 0.15))
        windows.append(LabelledWindow(distances, 0))
    return windows


def test_fit_places_the_open_set_distance_between_carriers_and_others() -> None:
    fitted = calibration.fit(calibration.with_absent_copies(_windows(0, 300)))
    assert 0.5 < fitted.absent_distance < 1.2
    assert fitted.temperature > 0
    worse = calibration.window_nll(calibration.with_absent_copies(_windows(0, 300)), fitted.temperature * 5, 2.0)
    assert fitted.negative_log_likelihood < worse


def test_absent_copies_leave_the_carrier_out() -> None:
    window = LabelledWindow({0: 0.4, 1: 1.0, 2: 1.1}, 0)
    extended = calibration.with_absent_copies([window, LabelledWindow({3: 1.0}, 3)])
    assert extended[-1] == LabelledWindow({1: 1.0, 2: 1.1}, None)
    assert len(extended) == 3


def test_fitted_single_window_confidences_are_reliable_on_fresh_windows() -> None:
    fitted = calibration.fit(calibration.with_absent_copies(_windows(1, 300)))
    confidences, correct = [], []
    for window in _windows(2, 400):
        tracks = list(window.distances)
        logits = np.array([(fitted.absent_distance - window.distances[t]) / fitted.temperature for t in tracks] + [0.0])
        probabilities = np.exp(logits - logits.max())
        probabilities /= probabilities.sum()
        best = int(np.argmax(probabilities[:-1]))
        confidences.append(float(probabilities[best]))
        correct.append(tracks[best] == window.carrier_track_id)
    table = calibration.reliability(confidences, correct, bins=5)
    assert sum(b.count for b in table) == 400
    assert calibration.expected_calibration_error(table) < 0.1


def test_reliability_refuses_mismatched_lengths_and_empty_fit() -> None:
    with pytest.raises(ValueError):
        calibration.reliability([0.5], [True, False])
    with pytest.raises(ValueError):
        calibration.fit([])
