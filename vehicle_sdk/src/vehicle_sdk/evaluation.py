"""Scoring results against truth with the evaluation protocol of DESIGN.md.

Per the paper's protocol the nearest candidate (``track_id``) is scored in every eligible window:
the carrier is among the candidates and the phone moved enough. Beside that accuracy table come
what a product needs: coverage and accuracy of MATCH decisions, and the false-match rate in
windows where the rider is not in view.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import Iterable, Mapping

from vehicle_sdk.matching.decisions import Decision
from vehicle_sdk.results import WindowResult

# Candidate-count buckets of the paper's Table II, plus one for larger crowds.
TABLE_BUCKETS = ("2", "3", "4", "5", "6+")
MEAN_BUCKETS = ("2", "3", "4", "5")


def bucket_of(candidate_count: int) -> str | None:
    """The table bucket of a window with ``candidate_count`` candidates (``None`` below 2)."""
    if candidate_count < 2:
        return None
    return str(candidate_count) if candidate_count <= 5 else "6+"


@dataclass
class Score:
    """Counts and rates over a set of windows. Accuracies are ``None`` where no window counted."""

    correct: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    eligible: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    single_candidate_windows: int = 0
    insufficient_motion_windows: int = 0
    carrier_absent_windows: int = 0
    false_matches_when_absent: int = 0
    match_decisions: int = 0
    correct_match_decisions: int = 0

    def accuracy(self, bucket: str) -> float | None:
        """Nearest-candidate accuracy in one bucket of :data:`TABLE_BUCKETS`."""
        return self.correct[bucket] / self.eligible[bucket] if self.eligible[bucket] else None

    def mean_accuracy(self) -> float | None:
        """Mean of the per-bucket accuracies over N = 2..5 that have windows (the paper's mean)."""
        values = [a for a in (self.accuracy(b) for b in MEAN_BUCKETS) if a is not None]
        return sum(values) / len(values) if values else None

    def coverage(self) -> float | None:
        """Share of eligible windows (N ≥ 2) decided MATCH."""
        total = sum(self.eligible.values())
        return self.match_decisions / total if total else None

    def match_accuracy(self) -> float | None:
        """Share of MATCH decisions (N ≥ 2, carrier in view) that named the carrier."""
        return self.correct_match_decisions / self.match_decisions if self.match_decisions else None

    def false_match_rate_when_absent(self) -> float | None:
        """Share of carrier-not-in-view windows that were nevertheless decided MATCH."""
        if not self.carrier_absent_windows:
            return None
        return self.false_matches_when_absent / self.carrier_absent_windows

    def as_dict(self) -> dict:
        """A JSON-ready summary."""
        return {
            "accuracy": {b: self.accuracy(b) for b in TABLE_BUCKETS},
            "windows": {b: self.eligible[b] for b in TABLE_BUCKETS},
            "mean_accuracy_n2_5": self.mean_accuracy(),
            "coverage": self.coverage(),
            "match_accuracy": self.match_accuracy(),
            "false_match_rate_when_absent": self.false_match_rate_when_absent(),
            "excluded": {
                "insufficient_motion": self.insufficient_motion_windows,
                "single_candidate": self.single_candidate_windows,
                "carrier_not_in_view": self.carrier_absent_windows,
            },
        }


def score(results: Iterable[WindowResult], carriers: Mapping[str, int]) -> Score:
    """Score results of devices whose carrier track is known.

    Args:
        results: window results (devices not in ``carriers`` are skipped: phones nobody in the
            scene carries have no truth to score against).
        carriers: device → the track id that carries it (truth.json's ``carriers``).
    """
    tally = Score()
    for result in results:
        if result.device not in carriers:
            continue
        carrier = carriers[result.device]
        if result.decision is Decision.INSUFFICIENT_MOTION:
            tally.insufficient_motion_windows += 1
            continue
        if carrier not in result.distances:
            tally.carrier_absent_windows += 1
            tally.false_matches_when_absent += result.decision is Decision.MATCH
            continue
        bucket = bucket_of(len(result.distances))
        if bucket is None:
            tally.single_candidate_windows += 1
            continue
        hit = result.track_id == carrier
        tally.eligible[bucket] += 1
        tally.correct[bucket] += hit
        if result.decision is Decision.MATCH:
            tally.match_decisions += 1
            tally.correct_match_decisions += hit
    return tally


def format_table(rows: Mapping[str, Score]) -> str:
    """A Markdown table in the layout of the paper's Table II, one row per method."""
    header = "| method | " + " | ".join(f"N={b}" for b in TABLE_BUCKETS) + " | mean N=2..5 |"
    lines = [header, "|---" * (len(TABLE_BUCKETS) + 2) + "|"]
    for method, tally in rows.items():
        cells = [_cell(tally.accuracy(b), tally.eligible[b]) for b in TABLE_BUCKETS]
        mean = tally.mean_accuracy()
        lines.append(f"| {method} | " + " | ".join(cells) + f" | {'—' if mean is None else f'{mean:.3f}'} |")
    return "\n".join(lines)


def _cell(accuracy: float | None, count: int) -> str:
    return "—" if accuracy is None else f"{accuracy:.3f} ({count})"
