"""Scoring with the evaluation protocol (docs/contracts.md, "Evaluation protocol"): one table for all.

Per the paper's protocol the nearest candidate is scored in every eligible window: the carrier is among
two or more candidates and the phone moved enough. :class:`AccuracyTable` holds those counts per
number of candidates (the paper's Table II) and is what every scorer returns: training's (distances over
windows), the vehicle's (:func:`score`, over results lines) and the benchmarks'. :class:`Score` adds what a
product needs beside it: coverage and accuracy of MATCH decisions, and the false-match rate in windows
where the rider is not in view. :func:`format_table` is the one Markdown layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Iterable, Mapping

from vehicle_sdk.matching.decisions import Decision
from vehicle_sdk.results_file import WindowResult

# Candidate-count buckets of the paper's Table II, plus one for larger crowds.
TABLE_BUCKETS = ("2", "3", "4", "5", "6+")
MEAN_BUCKETS = ("2", "3", "4", "5")


def bucket_of(candidate_count: int) -> str | None:
    """The table bucket of a window with ``candidate_count`` candidates (``None`` below 2)."""
    if candidate_count < 2:
        return None
    return str(candidate_count) if candidate_count <= 5 else "6+"


@dataclass
class AccuracyTable:
    """Nearest-candidate counts per bucket of :data:`TABLE_BUCKETS`, and what was left out.

    Attributes:
        correct: per bucket, windows whose nearest candidate was the carrier (an expected count for
            the random guess, hence float).
        total: per bucket, eligible windows.
        low_motion_excluded: windows dropped for insufficient motion.
        single_candidate_excluded: windows with only one candidate (trivially right, kept out).
    """

    correct: dict[str, float] = field(default_factory=dict)
    total: dict[str, int] = field(default_factory=dict)
    low_motion_excluded: int = 0
    single_candidate_excluded: int = 0

    def count(self, candidate_count: int, hit: float, low_motion: bool = False) -> str | None:
        """Count one window: excluded for low motion or a single candidate, else ``hit`` (1, 0, or an
        expectation) in its bucket, which is returned (``None`` when excluded)."""
        if low_motion:
            self.low_motion_excluded += 1
            return None
        bucket = bucket_of(candidate_count)
        if bucket is None:
            self.single_candidate_excluded += 1
            return None
        self.total[bucket] = self.total.get(bucket, 0) + 1
        self.correct[bucket] = self.correct.get(bucket, 0) + hit
        return bucket

    def add(self, other: AccuracyTable) -> None:
        """Add ``other``'s counts (of the same class) into this table."""
        for item in fields(self):
            mine, theirs = getattr(self, item.name), getattr(other, item.name)
            if isinstance(mine, dict):
                for key, value in theirs.items():
                    mine[key] = mine.get(key, 0) + value
            else:
                setattr(self, item.name, mine + theirs)

    def accuracy(self, bucket: str) -> float | None:
        """Accuracy in one bucket, ``None`` when it has no window."""
        total = self.total.get(bucket, 0)
        return self.correct.get(bucket, 0) / total if total else None

    def mean_2_to_5(self) -> float | None:
        """Unweighted mean of the N = 2..5 buckets that have windows (the paper's mean, the goals' figure)."""
        values = [a for a in (self.accuracy(b) for b in MEAN_BUCKETS) if a is not None]
        return sum(values) / len(values) if values else None

    def pooled(self) -> float | None:
        """Accuracy over every eligible window with two or more candidates."""
        total = sum(self.total.values())
        return sum(self.correct.values()) / total if total else None

    def to_json(self) -> dict[str, object]:
        """A JSON-ready summary (the layout model cards keep)."""
        return {
            "accuracy": {b: self.accuracy(b) for b in TABLE_BUCKETS},
            "samples": {b: self.total.get(b, 0) for b in TABLE_BUCKETS},
            "mean_n2_to_n5": self.mean_2_to_5(),
            "pooled": self.pooled(),
            "low_motion_excluded": self.low_motion_excluded,
            "single_candidate_excluded": self.single_candidate_excluded,
        }


@dataclass
class Score(AccuracyTable):
    """An :class:`AccuracyTable` of results lines, with the decisions' counts a product needs."""

    carrier_absent_windows: int = 0
    false_matches_when_absent: int = 0
    match_decisions: int = 0
    correct_match_decisions: int = 0

    def coverage(self) -> float | None:
        """Share of eligible windows (N ≥ 2) decided MATCH."""
        total = sum(self.total.values())
        return self.match_decisions / total if total else None

    def match_accuracy(self) -> float | None:
        """Share of MATCH decisions (N ≥ 2, carrier in view) that named the carrier."""
        return self.correct_match_decisions / self.match_decisions if self.match_decisions else None

    def false_match_rate_when_absent(self) -> float | None:
        """Share of carrier-not-in-view windows that were nevertheless decided MATCH."""
        if not self.carrier_absent_windows:
            return None
        return self.false_matches_when_absent / self.carrier_absent_windows

    def to_json(self) -> dict[str, object]:
        """The table's summary plus the decisions' rates and the carrier-not-in-view count."""
        return {
            **super().to_json(),
            "carrier_not_in_view": self.carrier_absent_windows,
            "coverage": self.coverage(),
            "match_decisions": self.match_decisions,
            "correct_match_decisions": self.correct_match_decisions,
            "match_accuracy": self.match_accuracy(),
            "false_match_rate_when_absent": self.false_match_rate_when_absent(),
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
        low_motion = result.decision is Decision.INSUFFICIENT_MOTION
        if not low_motion and carrier not in result.distances:
            tally.carrier_absent_windows += 1
            tally.false_matches_when_absent += result.decision is Decision.MATCH
            continue
        hit = result.track_id == carrier
        if tally.count(len(result.distances), int(hit), low_motion) is not None and result.decision is Decision.MATCH:
            tally.match_decisions += 1
            tally.correct_match_decisions += hit
    return tally


def format_table(rows: Mapping[str, AccuracyTable]) -> str:
    """A Markdown table in the layout of the paper's Table II, one row per method.

    When every row counts the same windows (methods on one split) a last ``windows`` row gives the
    counts; otherwise each cell carries its own count in parentheses.
    """
    totals = [[table.total.get(b, 0) for b in TABLE_BUCKETS] for table in rows.values()]
    shared = len({tuple(t) for t in totals}) == 1
    lines = ["| method | " + " | ".join(f"N={b}" for b in TABLE_BUCKETS) + " | mean N=2..5 |",
             "|---" * (len(TABLE_BUCKETS) + 2) + "|"]
    for (method, table), counts in zip(rows.items(), totals):
        cells = [_cell(table.accuracy(b)) + ("" if shared or not n else f" ({n})") for b, n in zip(TABLE_BUCKETS, counts)]
        lines.append(f"| {method} | " + " | ".join(cells) + f" | {_cell(table.mean_2_to_5())} |")
    if shared and totals:
        lines.append("| windows | " + " | ".join(str(n) for n in totals[0]) + f" | {sum(totals[0])} |")
    return "\n".join(lines) + "\n"


def _cell(value: float | None) -> str:
    return "—" if value is None else f"{value:.3f}"
