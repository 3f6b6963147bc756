"""Fitting the open-set rule and the temperature on validation windows, and checking confidences.

A validation window is the candidates' distances and the true carrier's track id. Windows where
the rider is out of view are made from the same windows by leaving the carrier out of the
candidates — which is exactly what the camera shows when the rider is not in it — so calibration
needs no extra data.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np


@dataclass(frozen=True)
class LabelledWindow:
    """Candidate distances of one window and its truth.

    Attributes:
        distances: track id → embedding distance, for every candidate in view.
        carrier_track_id: the track that carries the phone, or ``None`` if it is not a candidate.
    """

    distances: Mapping[int, float]
    carrier_track_id: int | None


@dataclass(frozen=True)
class Calibration:
    """The fitted single-window model. ``negative_log_likelihood`` is per window, in nats."""

    temperature: float
    absent_distance: float
    negative_log_likelihood: float


def with_absent_copies(windows: Sequence[LabelledWindow]) -> list[LabelledWindow]:
    """``windows`` plus, for each with a visible carrier and another candidate, a copy without it."""
    extended = list(windows)
    for window in windows:
        if window.carrier_track_id is not None and len(window.distances) > 1:
            others = {t: d for t, d in window.distances.items() if t != window.carrier_track_id}
            extended.append(LabelledWindow(others, None))
    return extended


def window_nll(windows: Sequence[LabelledWindow], temperature: float, absent_distance: float) -> float:
    """Mean negative log-likelihood of the truth under the single-window open-set softmax."""
    total = 0.0
    for window in windows:
        tracks = list(window.distances)
        logits = np.array([(absent_distance - window.distances[t]) / temperature for t in tracks] + [0.0])
        top = logits.max()
        log_norm = top + np.log(np.exp(logits - top).sum())
        index = tracks.index(window.carrier_track_id) if window.carrier_track_id is not None else len(tracks)
        total += log_norm - logits[index]
    return total / max(len(windows), 1)


def fit(windows: Sequence[LabelledWindow], *, grid_size: int = 41) -> Calibration:
    """Fit (τ, δ) by minimum mean NLL on a grid spanning the observed distances.

    Args:
        windows: labelled windows, usually :func:`with_absent_copies` of validation windows.
        grid_size: points per axis of the search grid (then refined once around the best).
    """
    distances = np.array([d for w in windows for d in w.distances.values()], dtype=float)
    if distances.size == 0:
        raise ValueError("no distances to calibrate on")
    spread = float(np.std(distances)) or 1.0
    low, high = float(distances.min()), float(distances.max())
    temperatures = spread * np.geomspace(0.01, 10.0, grid_size)
    absents = np.linspace(low, high, grid_size)
    best = _grid_search(windows, temperatures, absents)
    step_t = temperatures[1] / temperatures[0]
    step_a = absents[1] - absents[0] if grid_size > 1 else spread
    finer_t = best.temperature * np.geomspace(1 / step_t, step_t, 11)
    finer_a = best.absent_distance + np.linspace(-step_a, step_a, 11)
    return _grid_search(windows, finer_t, finer_a)


def _grid_search(windows: Sequence[LabelledWindow], temperatures: np.ndarray, absents: np.ndarray) -> Calibration:
    scored = (
        (window_nll(windows, float(t), float(a)), float(t), float(a)) for t in temperatures for a in absents
    )
    nll, temperature, absent = min(scored)
    return Calibration(temperature, absent, nll)


@dataclass(frozen=True)
class ReliabilityBin:
    """Windows whose confidence fell in [low, high): how many, mean confidence, observed accuracy."""

    low: float
    high: float
    count: int
    mean_confidence: float
    accuracy: float


def reliability(confidences: Sequence[float], correct: Sequence[bool], *, bins: int = 10) -> list[ReliabilityBin]:
    """Reliability table: confidences that mean what they say have accuracy ≈ mean confidence."""
    confidence = np.asarray(confidences, dtype=float)
    hits = np.asarray(correct, dtype=bool)
    if confidence.shape != hits.shape:
        raise ValueError("confidences and correct differ in length")
    edges = np.linspace(0.0, 1.0, bins + 1)
    index = np.clip(np.digitize(confidence, edges) - 1, 0, bins - 1)
    table = []
    for b in range(bins):
        members = index == b
        count = int(members.sum())
        table.append(
            ReliabilityBin(
                float(edges[b]),
                float(edges[b + 1]),
                count,
                float(confidence[members].mean()) if count else float("nan"),
                float(hits[members].mean()) if count else float("nan"),
            )
        )
    return table


def expected_calibration_error(table: Sequence[ReliabilityBin]) -> float:
    """Count-weighted mean |accuracy − confidence| over the non-empty bins."""
    total = sum(b.count for b in table)
    if total == 0:
        return float("nan")
    return sum(b.count * abs(b.accuracy - b.mean_confidence) for b in table if b.count) / total
