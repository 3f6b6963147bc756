"""Fitting the sequential evidence on validation sequences, and checking its confidences.

A validation sequence is one phone's windows in time order, each with the candidates' distances and
the true carrier's track id (``None`` when the carrier is not a candidate). Sequences where the
rider is out of view are made from the same ones by leaving the carrier out of every window —
exactly what the camera shows when the rider is not in it — so calibration needs no extra data.

The fit has two steps, and keeps them apart on purpose:

1. the evidence's parameters (τ_m, τ_g, δ, λ) by minimum sequential negative log-likelihood of the
   truth (the carrier, or "not in view" for the rider-absent copies), so that posteriors mean what
   they say;
2. the match threshold: the lowest posterior at which MATCH decisions on the validation sequences
   are right at least ``min_match_accuracy`` of the time and at most
   ``max_absent_ride_false_match_rate`` of the rider-absent copies see any MATCH at all.

The rider-absent target counts rides, not windows: the phone tells its rider "the vehicle has found
you" at the first MATCH, so one false match spoils a ride whether or not the windows after it
repeat it. Counting windows instead would favour a rule whose false matches are scattered over
many rides (one window alone) over one whose rare mistakes persist within a ride (sequential
evidence following a look-alike).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np

from vehicle_sdk.matching.decisions import Decision
from vehicle_sdk.matching.evidence import EvidenceOptions, SequentialEvidence, decision_for

FORGETTING_GRID = (0.3, 0.5, 0.7, 0.8, 0.9, 0.95)
ONE_WINDOW_FORGETTING = 1e-6
"""λ for "one window alone": no memory, each window decided from its own distances only."""
MATCH_THRESHOLDS = tuple(np.round(np.arange(0.5, 0.9995, 0.001), 3))
"""Candidate match thresholds, 0.001 apart: near 1 the posterior is steep, and a coarser step can overshoot
the lowest threshold that meets the targets by much of the coverage."""


@dataclass(frozen=True)
class LabelledWindow:
    """Candidate distances of one window and its truth.

    Attributes:
        distances: track id → embedding distance, for every candidate in view.
        carrier_track_id: the track that carries the phone, or ``None`` if it is not a candidate.
        overlaps: track id → its largest box overlap (IoU) with another track in the window.
        acceleration_std_mps2: the phone's std of |a| over the window, m/s² (None: not known).
    """

    distances: Mapping[int, float]
    carrier_track_id: int | None
    overlaps: Mapping[int, float] = field(default_factory=dict)
    acceleration_std_mps2: float | None = None


Sequences = Sequence[Sequence[LabelledWindow]]


def absent_sequences(sequences: Sequences) -> list[list[LabelledWindow]]:
    """Each sequence as the camera would show it without the rider: the carrier left out of every window.

    A window that held only the carrier stays, empty: the engine still receives the phone's window with
    nobody in view, and the evidence it holds ages through it.
    """
    return [[LabelledWindow({t: d for t, d in w.distances.items() if t != w.carrier_track_id}, None, w.overlaps,
                            w.acceleration_std_mps2)
             for w in sequence if w.carrier_track_id is not None]
            for sequence in sequences]


@dataclass(frozen=True)
class Outcome:
    """One window's verdict against its truth, for scoring decisions at any match threshold."""

    carrier_track_id: int | None
    track_id: int | None
    confidence: float
    absent_probability: float
    truth_probability: float
    track_overlap_iou: float = 0.0
    still_phone: bool = False


def sequence_outcomes(sequences: Sequences, options: EvidenceOptions) -> list[list[Outcome]]:
    """Each sequence through a fresh :class:`SequentialEvidence`, window by window: one list per sequence."""
    out = []
    for sequence in sequences:
        evidence = SequentialEvidence(options)
        scored = []
        for window in sequence:
            verdict = evidence.update(window.distances, overlaps=window.overlaps,
                                      acceleration_std_mps2=window.acceleration_std_mps2)
            truth = (verdict.posteriors.get(window.carrier_track_id, 0.0) if window.carrier_track_id is not None
                     else verdict.absent_probability)
            scored.append(Outcome(window.carrier_track_id, verdict.track_id, verdict.confidence,
                                  verdict.absent_probability, truth, window.overlaps.get(verdict.track_id, 0.0),
                                  verdict.still_phone))
        out.append(scored)
    return out


def outcomes(sequences: Sequences, options: EvidenceOptions) -> list[Outcome]:
    """:func:`sequence_outcomes` of every sequence, in one list."""
    return [o for scored in sequence_outcomes(sequences, options) for o in scored]


def sequential_nll(sequences: Sequences, options: EvidenceOptions) -> float:
    """Mean −log posterior of the truth (the carrier, or "not in view") over every window with a candidate."""
    scored = [o for o in outcomes(sequences, options) if o.track_id is not None]
    return -sum(math.log(max(o.truth_probability, 1e-12)) for o in scored) / max(len(scored), 1)


@dataclass(frozen=True)
class DecisionRates:
    """How the decisions of an :class:`EvidenceOptions` fare on labelled sequences.

    Attributes:
        coverage: share of windows with the carrier among the candidates that were decided MATCH.
        match_accuracy: share of those MATCH decisions that named the carrier (None without any).
        absent_false_match_rate: share of windows without the carrier (the rider-absent copies) decided MATCH,
            over those with someone else in view.
        absent_ride_false_match_rate: share of rider-absent copies (rides) with at least one MATCH, over those
            with someone else in view at some point.
        first_match_accuracy: share of the rides with a MATCH whose first MATCH named the carrier (None without any).
    """

    coverage: float
    match_accuracy: float | None
    absent_false_match_rate: float
    absent_ride_false_match_rate: float
    first_match_accuracy: float | None


def someone_in_view(rides: Sequence[Sequence[Outcome]]) -> list[Sequence[Outcome]]:
    """The rides (rider-absent copies) with a candidate in at least one window: those a look-alike could fool."""
    return [ride for ride in rides if any(o.track_id is not None for o in ride)]


def decision_rates(sequences: Sequences, options: EvidenceOptions) -> DecisionRates:
    """Run each sequence and its rider-absent copy through :class:`SequentialEvidence` and count decisions."""
    return _rates(sequence_outcomes(sequences, options), sequence_outcomes(absent_sequences(sequences), options),
                  options)


def _rates(present: Sequence[Sequence[Outcome]], absent: Sequence[Sequence[Outcome]],
           options: EvidenceOptions) -> DecisionRates:
    def is_match(o: Outcome) -> bool:
        return decision_for(options, o.track_id, o.confidence, o.absent_probability,
                            track_overlap_iou=o.track_overlap_iou, still_phone=o.still_phone) is Decision.MATCH

    visible = matches = correct = first = first_correct = 0
    for ride in present:
        first_seen = False
        for o in ride:
            matched = is_match(o)
            if matched and not first_seen:
                first_seen = True
                first += 1
                first_correct += o.track_id == o.carrier_track_id
            if o.carrier_track_id is not None:
                visible += 1
                matches += matched
                correct += matched and o.track_id == o.carrier_track_id
    absent_windows = sum(o.track_id is not None for ride in absent for o in ride)
    false_windows = sum(is_match(o) for ride in absent for o in ride)
    rides = someone_in_view(absent)
    false_rides = sum(any(is_match(o) for o in ride) for ride in rides)
    return DecisionRates(matches / max(visible, 1), correct / matches if matches else None,
                         false_windows / max(absent_windows, 1), false_rides / max(len(rides), 1),
                         first_correct / first if first else None)


def fit_evidence(sequences: Sequences, base: EvidenceOptions | None = None, *, min_match_accuracy: float = 0.95,
                 max_absent_ride_false_match_rate: float = 0.05, sweeps: int = 3,
                 forgetting_grid: Sequence[float] = FORGETTING_GRID) -> tuple[EvidenceOptions, float]:
    """Fit the evidence on validation sequences (per phone, its windows in time order).

    Step 1 is a coordinate descent over grids spanning the observed distances (δ over their 5–95th
    percentiles, τ_m and τ_g over 0.02–5 times their spread, λ over ``forgetting_grid``; pass
    ``(ONE_WINDOW_FORGETTING,)`` to fit one window alone); step 2 picks
    the lowest threshold of :data:`MATCH_THRESHOLDS` meeting both targets (the highest when none does).
    ``base`` gives the starting point and ``not_visible_probability``.

    Returns the options and their sequential NLL in nats per window (sequences and their absent copies).
    Raises ValueError when no window has a candidate.
    """
    everything = [list(s) for s in sequences] + absent_sequences(sequences)
    distances = np.array([d for s in everything for w in s for d in w.distances.values()], dtype=float)
    distances = distances[np.isfinite(distances)]
    if distances.size == 0:
        raise ValueError("no distances to calibrate on")
    spread = float(np.std(distances)) or 1.0
    grids = {
        "absent_distance": [float(v) for v in np.percentile(distances, np.linspace(5, 95, 19))],
        "margin_temperature": [float(v) for v in spread * np.geomspace(0.02, 5.0, 17)],
        "gate_temperature": [float(v) for v in spread * np.geomspace(0.02, 5.0, 17)],
        "forgetting": list(forgetting_grid),
    }
    start = base or EvidenceOptions()
    options = replace(start, absent_distance=float(np.median(distances)), margin_temperature=spread / 2,
                      gate_temperature=spread / 2,
                      forgetting=start.forgetting if start.forgetting in forgetting_grid else forgetting_grid[0])
    nll = sequential_nll(everything, options)
    for _ in range(sweeps):
        improved = False
        for name, grid in grids.items():
            for value in grid:
                trial = replace(options, **{name: value})
                trial_nll = sequential_nll(everything, trial)
                if trial_nll < nll - 1e-9:
                    options, nll, improved = trial, trial_nll, True
        if not improved:
            break
    return fit_match_threshold(sequences, options, min_match_accuracy=min_match_accuracy,
                               max_absent_ride_false_match_rate=max_absent_ride_false_match_rate), nll


def fit_match_threshold(sequences: Sequences, options: EvidenceOptions, *, min_match_accuracy: float = 0.95,
                        max_absent_ride_false_match_rate: float = 0.05) -> EvidenceOptions:
    """``options`` with the lowest :data:`MATCH_THRESHOLDS` value whose MATCH decisions on ``sequences`` are right
    at least ``min_match_accuracy`` of the time while at most ``max_absent_ride_false_match_rate`` of their
    rider-absent copies see any MATCH (the highest threshold when none is)."""
    present = sequence_outcomes(sequences, options)
    absent = sequence_outcomes(absent_sequences(sequences), options)
    for threshold in MATCH_THRESHOLDS:
        rates = _rates(present, absent, replace(options, match_probability=float(threshold)))
        if (rates.match_accuracy is not None and rates.match_accuracy >= min_match_accuracy
                and rates.absent_ride_false_match_rate <= max_absent_ride_false_match_rate):
            return replace(options, match_probability=float(threshold))
    return replace(options, match_probability=float(MATCH_THRESHOLDS[-1]))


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
