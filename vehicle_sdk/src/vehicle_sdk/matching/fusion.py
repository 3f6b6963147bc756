"""The learned distances fused with the physics cue (:mod:`vehicle_sdk.matching.physics`).

The two rank a window's candidates on scales that have nothing in common (an embedding distance, 1 − |r|), and a
new world shifts and stretches the learned one. So each method's distances are divided by that method's *spread*:
the root mean square of its distances centred within each window (only how the candidates of one window compare
counts), pooled over every candidate of every window seen. A window where a method barely tells its candidates
apart keeps little say, one where it separates them clearly keeps much, no labels are used, and a stretch of one
world's learned distances changes no ranking. The vehicle also takes each method's *level* out: the mean distance,
over the windows seen, of every candidate but each window's nearest, i.e. the level of the people who do not carry
the phone (a lone candidate adds nothing, so a rider alone in view for minutes does not become the level). The
fused distance of a candidate is

    (d_learned − level_learned) / spread_learned + w · (d_physics − level_physics) / spread_physics,

so differences between a window's candidates (what the "which one" evidence reads) are those of the centred
fusion, and what the open-set gate reads is how far a candidate stands below the world's usual distance, in that
world's own spreads: a new world that shifts or stretches every distance does not turn "the rider is here" into
"not in view". The weight ``w`` is fixed (1: equal say), never fitted in-world: fitted on the training worlds'
validation it came out 0.5 and did worse on the world left out (docs/training.md, "Cross-world, second
measurement"); ``w`` = 0 is the encoders alone, standardised so.

Two forms of one rule: :func:`fuse` over a whole evaluated set (training's tables, which rank and so need no level),
:class:`OnlineFusion` window by window as the vehicle meets them, its levels and spreads pooled over what it has seen
so far and started from a prior (the calibration's, fitted on validation recordings; without one the first windows
set them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

PHYSICS_WEIGHT = 1.0
"""Weight of the physics cue's scaled distance against the learned one's (1: equal say)."""

FUSION_RULE = "learned+physics/1"
"""The id of this rule in ``matching.json``."""


def pooled_spread(distances: Sequence[np.ndarray]) -> float:
    """RMS of every window's centred distances, pooled over windows with two or more candidates; 1.0 without any
    spread."""
    return pooled_scale(distances).spread


def fuse(learned: Sequence[np.ndarray], physics: Sequence[np.ndarray],
         physics_weight: float = PHYSICS_WEIGHT) -> list[np.ndarray]:
    """Per window, the fused distances [N_q] with each method's spread pooled over the whole set.

    Raises:
        ValueError: when the two lists differ in length or a window's rows in candidate count.
    """
    if len(learned) != len(physics):
        raise ValueError(f"{len(learned)} learned rows against {len(physics)} physics rows")
    for q, (ours, cue) in enumerate(zip(learned, physics)):
        if len(ours) != len(cue):
            raise ValueError(f"window {q}: {len(ours)} learned distances against {len(cue)} physics distances")
    learned_spread, physics_spread = pooled_spread(learned), pooled_spread(physics)
    return [np.asarray(ours, np.float64) / learned_spread + physics_weight * np.asarray(cue, np.float64) / physics_spread
            for ours, cue in zip(learned, physics)]


@dataclass(frozen=True)
class FusionOptions:
    """How the vehicle fuses (stored in ``matching.json`` with the evidence fitted on the fused distances).

    Attributes:
        physics_weight: ``w``, the cue's weight (≥ 0).
        learned_level: prior of the learned distances' mean (embedding units), or None for no prior.
        learned_spread: prior of the learned distances' spread (embedding units, > 0), or None for no prior.
        physics_level: prior of the cue's mean distance, or None for no prior.
        physics_spread: prior of the cue's spread (> 0), or None for no prior.
        prior_distances: how many distances each prior counts as (0: none).
    """

    physics_weight: float = PHYSICS_WEIGHT
    learned_level: float | None = None
    learned_spread: float | None = None
    physics_level: float | None = None
    physics_spread: float | None = None
    prior_distances: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.physics_weight) and self.physics_weight >= 0):
            raise ValueError("physics_weight must be finite and >= 0")
        for name in ("learned_spread", "physics_spread"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0")
        for name in ("learned_level", "physics_level"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise ValueError(f"{name} must be finite")
        priors = (self.learned_level, self.learned_spread, self.physics_level, self.physics_spread)
        if self.prior_distances < 0 or (self.prior_distances and None in priors):
            raise ValueError("prior_distances must be >= 0, and > 0 only with every level and spread given")


class RunningScale:
    """The level (mean) and the pooled spread of one method over the windows added so far, started from a prior."""

    def __init__(self, level: float | None = None, spread: float | None = None, prior_distances: int = 0) -> None:
        self._sum = (level or 0.0) * prior_distances
        self._count = prior_distances
        self._sum_squares = (spread or 0.0) ** 2 * prior_distances
        self._compared = prior_distances

    def add(self, distances: Sequence[float]) -> None:
        """Pool one window's distances: all but the nearest into the level, all into the spread (a window with fewer
        than two adds nothing)."""
        row = np.asarray(distances, np.float64)
        if len(row) < 2:
            return
        self._sum += float(row.sum() - row.min())
        self._count += len(row) - 1
        self._sum_squares += float(np.sum((row - row.mean()) ** 2))
        self._compared += len(row)

    @property
    def level(self) -> float:
        """Mean of the pooled distances but each window's nearest (0.0 before any)."""
        return self._sum / self._count if self._count else 0.0

    @property
    def spread(self) -> float:
        """RMS of the centred distances pooled so far (1.0 while there is no spread)."""
        spread = math.sqrt(self._sum_squares / self._compared) if self._compared else 0.0
        return spread if spread > 0.0 else 1.0


def pooled_scale(distances: Sequence[Sequence[float]]) -> RunningScale:
    """The level and spread of ``distances`` (one row per window), with no prior."""
    scale = RunningScale()
    for row in distances:
        scale.add(row)
    return scale


class OnlineFusion:
    """:func:`fuse` window by window: each window's distances join the pooled levels and spreads, then are fused
    with them."""

    def __init__(self, options: FusionOptions) -> None:
        self.options = options
        self._learned = RunningScale(options.learned_level, options.learned_spread, options.prior_distances)
        self._physics = RunningScale(options.physics_level, options.physics_spread, options.prior_distances)

    def fuse(self, learned: Mapping[int, float], physics: Mapping[int, float], pool: bool = True) -> dict[int, float]:
        """One window's fused distance per track of ``learned`` (id → distance; ``physics`` must hold every id).

        Non-finite distances of either method leave that track out of the window. With ``pool`` False (a phone
        that barely moved: its distances say nothing) the window is fused without joining the pooled scales.

        Raises:
            KeyError: a track of ``learned`` that ``physics`` lacks.
        """
        tracks = [t for t in learned if math.isfinite(learned[t]) and math.isfinite(physics[t])]
        if pool:
            self._learned.add([learned[t] for t in tracks])
            self._physics.add([physics[t] for t in tracks])
        ours, cue, weight = self._learned, self._physics, self.options.physics_weight
        return {t: (learned[t] - ours.level) / ours.spread + weight * (physics[t] - cue.level) / cue.spread
                for t in tracks}
