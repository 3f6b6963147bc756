"""Candidate-set accuracy in the layout of the paper's Table II (N = 2, 3, 4, 5, more, mean).

A method is scored by the distances it gives each sample's candidates: the nearest candidate is the
prediction, in every eligible window (the paper's protocol). Samples with insufficient motion are
excluded and counted; samples with one candidate are trivially right and kept out of the table.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from vehicle_sdk.evaluation import MEAN_BUCKETS, TABLE_BUCKETS, bucket_of

from training.windows import WindowSet

BUCKETS = TABLE_BUCKETS
"""Table II's columns: N = 2, 3, 4, 5 and 6+ (shared with the vehicle SDK's scoring)."""


@dataclass(frozen=True)
class AccuracyTable:
    """Correct and total counts per column, and what was left out.

    Attributes:
        correct: per column (``BUCKETS``), samples whose nearest candidate was the carrier (an
            expected count for the random guess, hence float).
        total: per column, eligible samples.
        low_motion_excluded: samples dropped for insufficient motion.
        single_candidate_excluded: eligible samples with only one candidate in view.
    """

    correct: dict[str, float] = field(default_factory=dict)
    total: dict[str, int] = field(default_factory=dict)
    low_motion_excluded: int = 0
    single_candidate_excluded: int = 0

    def accuracy(self, bucket: str) -> float | None:
        """Accuracy in one column, None when it has no samples."""
        total = self.total.get(bucket, 0)
        return self.correct.get(bucket, 0) / total if total else None

    def mean_2_to_5(self) -> float | None:
        """Unweighted mean of the N = 2..5 columns that have samples (the goal's figure)."""
        values = [a for a in (self.accuracy(b) for b in MEAN_BUCKETS) if a is not None]
        return float(np.mean(values)) if values else None

    def pooled(self) -> float | None:
        """Accuracy over every eligible sample with two or more candidates."""
        total = sum(self.total.values())
        return sum(self.correct.values()) / total if total else None

    def to_json(self) -> dict[str, object]:
        return {
            "accuracy": {b: self.accuracy(b) for b in BUCKETS},
            "samples": {b: self.total.get(b, 0) for b in BUCKETS},
            "mean_n2_to_n5": self.mean_2_to_5(),
            "pooled": self.pooled(),
            "low_motion_excluded": self.low_motion_excluded,
            "single_candidate_excluded": self.single_candidate_excluded,
        }


def score(windows: WindowSet, distances: list[np.ndarray]) -> AccuracyTable:
    """Accuracy of a method whose ``distances[q]`` [N_q] rank the candidates of sample q.

    Raises:
        ValueError: when the distances do not match the samples' candidate counts.
    """
    if len(distances) != windows.sample_count:
        raise ValueError(f"{len(distances)} distance rows for {windows.sample_count} samples")
    correct: dict[str, float] = {}
    total: dict[str, int] = {}
    low = single = 0
    for q in range(windows.sample_count):
        candidates = windows.candidate_tracks(q)
        if len(distances[q]) != len(candidates):
            raise ValueError(f"sample {q}: {len(distances[q])} distances for {len(candidates)} candidates")
        if windows.sample_low_motion[q]:
            low += 1
            continue
        bucket = bucket_of(len(candidates))
        if bucket is None:
            single += 1
            continue
        predicted = candidates[int(np.argmin(distances[q]))]
        total[bucket] = total.get(bucket, 0) + 1
        correct[bucket] = correct.get(bucket, 0) + int(predicted == windows.sample_target_track[q])
    return AccuracyTable(correct=correct, total=total, low_motion_excluded=low, single_candidate_excluded=single)


def random_guess(windows: WindowSet) -> AccuracyTable:
    """Guessing uniformly: the expected correct count 1/N per sample, on the same samples."""
    expected = [np.full(len(windows.candidate_tracks(q)), 0.0) for q in range(windows.sample_count)]
    table = score(windows, expected)
    correct: dict[str, float] = {}
    for q in range(windows.sample_count):
        bucket = bucket_of(len(expected[q]))
        if bucket is not None and not windows.sample_low_motion[q]:
            correct[bucket] = correct.get(bucket, 0.0) + 1.0 / len(expected[q])
    return AccuracyTable(
        correct=correct,
        total=table.total,
        low_motion_excluded=table.low_motion_excluded,
        single_candidate_excluded=table.single_candidate_excluded,
    )


def markdown_table(rows: dict[str, AccuracyTable]) -> str:
    """The paper's Table II layout: one row per method, N = 2, 3, 4, 5, 6+, mean (2..5), samples."""
    header = "| method | N=2 | N=3 | N=4 | N=5 | N≥6 | mean N=2..5 |\n|---|---|---|---|---|---|---|\n"

    def cell(value: float | None) -> str:
        return "–" if value is None else f"{value:.3f}"

    lines = [
        f"| {name} | " + " | ".join(cell(table.accuracy(b)) for b in BUCKETS) + f" | {cell(table.mean_2_to_5())} |"
        for name, table in rows.items()
    ]
    if rows:
        first = next(iter(rows.values()))
        counts = " | ".join(str(first.total.get(b, 0)) for b in BUCKETS)
        lines.append(f"| samples | {counts} | {sum(first.total.values())} |")
    return header + "\n".join(lines) + "\n"
