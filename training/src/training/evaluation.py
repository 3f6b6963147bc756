"""Candidate-set accuracy of a method over a :class:`~training.windows.WindowSet`, in the vehicle's one table.

A method is scored by the distances it gives each sample's candidates: the nearest candidate is the
prediction, in every eligible window (the paper's protocol). Samples with insufficient motion are
excluded and counted; samples with one candidate are trivially right and kept out of the table. The
table, its JSON and its Markdown layout are the vehicle SDK's (:mod:`vehicle_sdk.evaluation`).
"""

from __future__ import annotations

import numpy as np
from vehicle_sdk.evaluation import TABLE_BUCKETS, AccuracyTable

from training.windows import WindowSet

BUCKETS = TABLE_BUCKETS
"""Table II's columns: N = 2, 3, 4, 5 and 6+ (shared with the vehicle SDK's scoring)."""

def score(windows: WindowSet, distances: list[np.ndarray]) -> AccuracyTable:
    """Accuracy of a method whose ``distances[q]`` [N_q] rank the candidates of sample q.

    Raises:
        ValueError: when the distances do not match the samples' candidate counts.
    """
    if len(distances) != windows.sample_count:
        raise ValueError(f"{len(distances)} distance rows for {windows.sample_count} samples")
    table = AccuracyTable()
    for q in range(windows.sample_count):
        candidates = windows.candidate_tracks(q)
        if len(distances[q]) != len(candidates):
            raise ValueError(f"sample {q}: {len(distances[q])} distances for {len(candidates)} candidates")
        hit = len(candidates) > 0 and candidates[int(np.argmin(distances[q]))] == windows.sample_target_track[q]
        table.count(len(candidates), int(hit), bool(windows.sample_low_motion[q]))
    return table

def random_guess(windows: WindowSet) -> AccuracyTable:
    """Guessing uniformly: the expected correct count 1/N per sample, on the same samples."""
    table = AccuracyTable()
    for q in range(windows.sample_count):
        candidate_count = len(windows.candidate_tracks(q))
        table.count(candidate_count, 1.0 / max(candidate_count, 1), bool(windows.sample_low_motion[q]))
    return table
