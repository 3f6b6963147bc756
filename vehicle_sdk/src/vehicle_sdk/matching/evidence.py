"""Sequential evidence over overlapping windows: "which one" apart from "is the rider in view".

Each window gives, for one phone, an embedding distance ``d_j`` to every candidate track ``j`` in
view. Distances move as a whole from scene to scene and phone to phone (how the phone is carried,
how much the rider moves), so one absolute threshold cannot say which track is the rider. The two
questions are therefore weighed apart:

* **Which one** — relative evidence. In a window with other candidates, track ``j`` gains
  ``(m_j − d_j) / τ_m``, where ``m_j`` is the distance of the nearest *other* candidate: the
  nearest track gains its margin, every other track loses its gap to the nearest. A common shift of
  all distances changes nothing. The gains are summed across windows with a forgetting factor
  ``λ``, following track identities, so a consistently nearest track wins sooner and more surely
  than from one window, an old mistake fades, and a track that just came into view starts at zero.
  A lone candidate gains nothing here: nothing to compare it with.
* **Is the rider in view** — the open-set gate. Each track keeps a smoothed distance ``s_j``
  (exponential average with the same ``λ``; an average, so a track does not gain by being in view
  longer), and ``(δ − s_j) / τ_g`` says how much more likely it is the rider than "nobody here".

With ``q_j`` the softmax of ``R`` over the tracks in view ("if the rider is here, which one") and
``L_j = exp((δ − s_j) / τ_g)``, the posterior of "track ``j`` carries the phone" is proportional to
``q_j · L_j`` and that of "the rider is not in view" to 1. The "which one" evidence thus only shares
out the odds that the rider is in view; it never adds to them. Tracks out of view keep their
decaying evidence and are not candidates until they return.

A track whose box overlapped another track's during the window (intersection over union above
``crossing_iou``) is never named MATCH in that window: where two people cross, a tracker can swap
their identities, and the window's features mix both people's motion. Its evidence still counts.

A window in which the phone is still (std of |a| under ``still_phone_std_mps2``, though above the
paper's 0.02 m/s² "insufficient motion") and two or more candidates are in view adds no evidence and is
never MATCH: a still phone cannot tell one still person from another, and such windows repeat the same
look-alike window after window, so summing them builds confidence in a coin flip. On the simulated
validation set a standing rider beside another standing person was the nearest candidate in 0.48 of
253 windows, and every wrong MATCH on the held-out seeds was such a rider (docs/matching.md). The
window is still scored by its nearest candidate; with one candidate it counts as before.

``τ_m``, ``τ_g``, ``δ``, ``λ`` and the match threshold are fitted on validation windows
(:mod:`vehicle_sdk.matching.calibration`) and stored beside the model card.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

from shared_proto.imu.motion import STILL_PHONE_STD_MPS2, is_still_phone

from vehicle_sdk.matching.decisions import Decision


@dataclass(frozen=True)
class EvidenceOptions:
    """Parameters of the sequential decision (distances in the encoders' embedding units).

    Attributes:
        margin_temperature: τ_m, distance per nat of "which one" evidence (> 0).
        gate_temperature: τ_g, distance per nat of "is the rider in view" evidence (> 0).
        absent_distance: δ, the smoothed distance at which a track is as likely the rider as
            "nobody in view" is.
        forgetting: λ in (0, 1), the weight of the previous evidence at each new window.
        match_probability: posterior of the best track at or above which the decision is MATCH.
        not_visible_probability: posterior of "absent" at or above which it is NOT_VISIBLE.
        crossing_iou: a track whose box overlapped another's by more than this intersection over
            union during the window is not named MATCH in it (1.0 turns the rule off).
        still_phone_std_mps2: below this std of |a| (m/s²) a phone is still: a window of it with two
            or more candidates adds no evidence and is not MATCH (0 turns the rule off). The default is
            ``shared_proto.imu.motion.STILL_PHONE_STD_MPS2`` (0.1, chosen on the validation scenes: the lowest
            value with the fewest fooled rider-absent rides), the threshold under which the phone asks its
            rider to move the phone.
    """

    margin_temperature: float = 0.3
    gate_temperature: float = 0.5
    absent_distance: float = 1.5
    forgetting: float = 0.8
    match_probability: float = 0.8
    not_visible_probability: float = 0.6
    crossing_iou: float = 0.3
    still_phone_std_mps2: float = STILL_PHONE_STD_MPS2

    def __post_init__(self) -> None:
        for name in ("margin_temperature", "gate_temperature"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if not math.isfinite(self.absent_distance):
            raise ValueError("absent_distance must be finite")
        if not 0 < self.forgetting < 1:
            raise ValueError("forgetting must be in (0, 1)")
        for name in ("match_probability", "not_visible_probability"):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in (0, 1]")
        if not 0 <= self.crossing_iou <= 1:
            raise ValueError("crossing_iou must be in [0, 1]")
        if not (math.isfinite(self.still_phone_std_mps2) and self.still_phone_std_mps2 >= 0):
            raise ValueError("still_phone_std_mps2 must be finite and >= 0")

    def crossed(self, track_overlap_iou: float) -> bool:
        """Whether a track with this largest box overlap in the window is kept from MATCH (the crossing rule)."""
        return track_overlap_iou > self.crossing_iou

    def still_phone(self, acceleration_std_mps2: float | None, candidates: int) -> bool:
        """Whether a window is kept from evidence and MATCH by the still-phone rule (None: std not known)."""
        return (acceleration_std_mps2 is not None and candidates >= 2
                and is_still_phone(acceleration_std_mps2, self.still_phone_std_mps2))


@dataclass(frozen=True)
class WindowVerdict:
    """The decision for one phone in one window.

    Attributes:
        decision: the window's decision.
        track_id: the candidate with the highest posterior (``None`` when there is no candidate).
        confidence: the posterior probability that ``track_id`` carries the phone, in [0, 1].
        absent_probability: the posterior of "the rider is not in view".
        posteriors: posterior of every candidate track in this window.
        still_phone: whether the still-phone rule kept this window from evidence and MATCH.
    """

    decision: Decision
    track_id: int | None
    confidence: float
    absent_probability: float
    posteriors: Mapping[int, float]
    still_phone: bool = False


def decision_for(options: EvidenceOptions, track_id: int | None, confidence: float, absent_probability: float, *,
                 sufficient_motion: bool = True, track_overlap_iou: float = 0.0, still_phone: bool = False) -> Decision:
    """The decision rule over a window's posteriors: the one place thresholds are applied.

    ``track_overlap_iou`` is the named track's largest overlap with another track in the window;
    ``still_phone`` whether the still-phone rule holds for the window (:meth:`EvidenceOptions.still_phone`).
    """
    if not sufficient_motion:
        return Decision.INSUFFICIENT_MOTION
    if track_id is None or absent_probability >= options.not_visible_probability:
        return Decision.NOT_VISIBLE
    if confidence >= options.match_probability and not options.crossed(track_overlap_iou) and not still_phone:
        return Decision.MATCH
    return Decision.UNCERTAIN


def margin_gains(distances: Mapping[int, float]) -> dict[int, float]:
    """Per track, the nearest other candidate's distance minus its own (0 for a lone candidate)."""
    if len(distances) < 2:
        return {track: 0.0 for track in distances}
    ordered = sorted(distances.values())
    nearest, second = ordered[0], ordered[1]
    return {track: (second if d == nearest else nearest) - d for track, d in distances.items()}


@dataclass
class SequentialEvidence:
    """Accumulated evidence for one phone (one grant). Feed it each window in time order."""

    options: EvidenceOptions = field(default_factory=EvidenceOptions)
    _which: dict[int, float] = field(default_factory=dict)
    _smoothed_distance: dict[int, float] = field(default_factory=dict)

    def reset(self) -> None:
        """Forget all evidence (for example when the phone's stream had a long gap)."""
        self._which.clear()
        self._smoothed_distance.clear()

    def update(self, distances: Mapping[int, float], *, sufficient_motion: bool = True,
               overlaps: Mapping[int, float] | None = None,
               acceleration_std_mps2: float | None = None) -> WindowVerdict:
        """Add one window and decide.

        Args:
            distances: embedding distance of each candidate track in view (track id → distance);
                non-finite distances are ignored as if that track were not a candidate.
            sufficient_motion: False when the phone's window has too little motion (acceleration
                magnitude std < 0.02 m/s²); such a window adds no evidence and is never a match.
            overlaps: track id → largest intersection over union of its box with another track's in
                this window (:func:`vehicle_sdk.features.track_overlaps`); missing tracks count as 0.
            acceleration_std_mps2: the phone's std of |a| over the window (m/s²), for the still-phone
                rule; None leaves the rule out (a window whose std is not known).
        """
        candidates = {int(track): float(d) for track, d in distances.items() if math.isfinite(d)}
        still = self.options.still_phone(acceleration_std_mps2, len(candidates))
        if sufficient_motion and not still:
            self._accumulate(candidates)
        posteriors, absent = self._posteriors(candidates)
        best = max(posteriors, key=posteriors.__getitem__) if posteriors else None
        confidence = posteriors[best] if best is not None else 0.0
        overlap = (overlaps or {}).get(best, 0.0) if best is not None else 0.0
        decision = decision_for(self.options, best, confidence, absent, sufficient_motion=sufficient_motion,
                                track_overlap_iou=overlap, still_phone=still)
        return WindowVerdict(decision, best, confidence, absent, posteriors, still)

    def _accumulate(self, candidates: Mapping[int, float]) -> None:
        decay = self.options.forgetting
        for track in self._which:
            self._which[track] *= decay
        for track, gain in margin_gains(candidates).items():
            self._which[track] = self._which.get(track, 0.0) + gain / self.options.margin_temperature
        for track, distance in candidates.items():
            previous = self._smoothed_distance.get(track)
            self._smoothed_distance[track] = distance if previous is None else decay * previous + (1 - decay) * distance

    def _posteriors(self, candidates: Mapping[int, float]) -> tuple[dict[int, float], float]:
        """``P(j) ∝ q_j · L_j`` and ``P(absent) ∝ 1``: ``q`` = softmax of the "which one" evidence over the
        tracks in view (so it never adds to the odds that the rider is in view), ``L_j`` the gate's ratio."""
        if not candidates:
            return {}, 1.0
        options = self.options
        which = {track: self._which.get(track, 0.0) for track in candidates}
        top_which = max(which.values())
        log_norm = top_which + math.log(sum(math.exp(v - top_which) for v in which.values()))
        ratios = {track: which[track] - log_norm
                  + (options.absent_distance - self._smoothed_distance.get(track, distance)) / options.gate_temperature
                  for track, distance in candidates.items()}
        top = max(0.0, max(ratios.values()))
        weights = {track: math.exp(ratio - top) for track, ratio in ratios.items()}
        absent_weight = math.exp(-top)
        total = sum(weights.values()) + absent_weight
        return {track: weight / total for track, weight in weights.items()}, absent_weight / total
