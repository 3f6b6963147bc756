"""Sequential evidence over overlapping windows, with an explicit "rider not in view" hypothesis.

Each window gives, for one phone, an embedding distance ``d_j`` to every candidate track ``j`` in
view. A window alone says ``P(j) ∝ exp(-d_j / τ)`` and ``P(absent) ∝ exp(-δ / τ)``: the rider is
in view only if some candidate is nearer than the open-set distance ``δ``. Evidence is kept as
each track's log-likelihood ratio against "absent", ``(δ - d_j) / τ`` per window, summed across
windows with a forgetting factor ``λ`` and following track identities: a consistent nearest
track wins sooner and more surely than from one window, an old mistake fades, and a track that
just came into view starts neutral (as likely as "absent") rather than favoured. Tracks out of
view keep their decaying evidence and are not candidates until they return.

``τ`` and ``δ`` come from calibration on validation windows (:mod:`vehicle_sdk.matching.calibration`)
and travel in the model card.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

from vehicle_sdk.matching.decisions import Decision


@dataclass(frozen=True)
class EvidenceOptions:
    """Parameters of the sequential decision.

    Attributes:
        temperature: τ, distance units per nat of evidence (> 0).
        absent_distance: δ, the distance at which a candidate is as likely the rider as "nobody in
            view" is.
        forgetting: λ in (0, 1], the weight of the previous evidence at each new window.
        match_probability: posterior of the best track at or above which the decision is MATCH.
        not_visible_probability: posterior of "absent" at or above which it is NOT_VISIBLE.
    """

    temperature: float = 1.0
    absent_distance: float = 1.0
    forgetting: float = 0.8
    match_probability: float = 0.8
    not_visible_probability: float = 0.6

    def __post_init__(self) -> None:
        if not self.temperature > 0:
            raise ValueError("temperature must be > 0")
        if not 0 < self.forgetting <= 1:
            raise ValueError("forgetting must be in (0, 1]")
        for name in ("match_probability", "not_visible_probability"):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in (0, 1]")


@dataclass(frozen=True)
class WindowVerdict:
    """The decision for one phone in one window.

    Attributes:
        decision: the window's decision.
        track_id: the candidate with the highest posterior (``None`` when there is no candidate).
        confidence: the posterior probability that ``track_id`` carries the phone, in [0, 1].
        absent_probability: the posterior of "the rider is not in view".
        posteriors: posterior of every candidate track in this window.
    """

    decision: Decision
    track_id: int | None
    confidence: float
    absent_probability: float
    posteriors: Mapping[int, float]


@dataclass
class SequentialEvidence:
    """Accumulated evidence for one phone (one grant). Feed it each window in time order."""

    options: EvidenceOptions = field(default_factory=EvidenceOptions)
    _log_ratios: dict[int, float] = field(default_factory=dict)

    def reset(self) -> None:
        """Forget all evidence (for example when the phone's stream had a long gap)."""
        self._log_ratios.clear()

    def update(self, distances: Mapping[int, float], *, sufficient_motion: bool = True) -> WindowVerdict:
        """Add one window and decide.

        Args:
            distances: embedding distance of each candidate track in view (track id → distance);
                non-finite distances are ignored as if that track were not a candidate.
            sufficient_motion: False when the phone's window has too little motion (acceleration
                magnitude std < 0.02 m/s²); such a window adds no evidence and is never a match.
        """
        candidates = {int(track): float(d) for track, d in distances.items() if math.isfinite(d)}
        if sufficient_motion:
            self._accumulate(candidates)
        posteriors, absent = self._posteriors(candidates)
        best = max(posteriors, key=posteriors.__getitem__) if posteriors else None
        confidence = posteriors[best] if best is not None else 0.0
        if not sufficient_motion:
            decision = Decision.INSUFFICIENT_MOTION
        elif best is None or absent >= self.options.not_visible_probability:
            decision = Decision.NOT_VISIBLE
        elif confidence >= self.options.match_probability:
            decision = Decision.MATCH
        else:
            decision = Decision.UNCERTAIN
        return WindowVerdict(decision, best, confidence, absent, posteriors)

    def _accumulate(self, candidates: Mapping[int, float]) -> None:
        decay = self.options.forgetting
        for track in self._log_ratios:
            self._log_ratios[track] *= decay
        for track, distance in candidates.items():
            gain = (self.options.absent_distance - distance) / self.options.temperature
            self._log_ratios[track] = self._log_ratios.get(track, 0.0) + gain

    def _posteriors(self, candidates: Mapping[int, float]) -> tuple[dict[int, float], float]:
        """Softmax over the candidates' log-ratios and "absent" (log-ratio 0)."""
        ratios = {track: self._log_ratios.get(track, 0.0) for track in candidates}
        if not ratios:
            return {}, 1.0
        top = max(0.0, max(ratios.values()))
        weights = {track: math.exp(ratio - top) for track, ratio in ratios.items()}
        absent_weight = math.exp(-top)
        total = sum(weights.values()) + absent_weight
        return {track: weight / total for track, weight in weights.items()}, absent_weight / total
