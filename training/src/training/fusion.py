"""Our learned distances fused with the physics cue (baseline 7), over a set of samples.

The two rank a sample's candidates on scales that have nothing in common (an embedding distance, 1 − |r|), and a
new world shifts and stretches the learned one. So each method's distances are centred within every sample (only
how the candidates of one window compare counts, never a distance's absolute value) and divided by that method's
spread over the whole set (the root mean square of the centred distances, pooled over every candidate): a window
where a method barely tells its candidates apart keeps little say, one where it separates them clearly keeps much,
and no labels are used. The default weight is fixed, not fitted; :func:`fit_weight` picks one on labelled
validation windows of the worlds a model was trained on — never on the world it is then tested on.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from vehicle_sdk.evaluation import AccuracyTable

from training.evaluation import score
from training.windows import WindowSet

PHYSICS_WEIGHT = 1.0
"""Weight of the physics cue's scaled distance against ours (1: equal say)."""

WEIGHT_GRID = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0)
"""The weights :func:`fit_weight` tries (0: ours alone)."""

FUSED_LABEL = "ours + 7) physics cue, fused"
"""The row name of the fusion in every accuracy table."""


def centred(distances: list[np.ndarray]) -> list[np.ndarray]:
    """Each sample's distances [N_q] minus their own mean (float64)."""
    return [np.asarray(d, dtype=np.float64) - (float(np.mean(d)) if len(d) else 0.0) for d in distances]


def pooled_spread(rows: list[np.ndarray]) -> float:
    """Root mean square over every value of the centred ``rows``; 1.0 when there is no spread at all."""
    compared = [row for row in rows if len(row) > 1]
    spread = float(np.sqrt(np.mean(np.concatenate(compared) ** 2))) if compared else 0.0
    return spread if spread > 0.0 else 1.0


def fuse(learned: list[np.ndarray], physics: list[np.ndarray], physics_weight: float = PHYSICS_WEIGHT) -> list[np.ndarray]:
    """Per sample, our centred distances [N_q] over their pooled spread plus ``physics_weight`` × the same of the cue.

    Raises:
        ValueError: when the two lists differ in length or a sample's rows in candidate count.
    """
    if len(learned) != len(physics):
        raise ValueError(f"{len(learned)} learned rows against {len(physics)} physics rows")
    for q, (ours, cue) in enumerate(zip(learned, physics)):
        if len(ours) != len(cue):
            raise ValueError(f"sample {q}: {len(ours)} learned distances against {len(cue)} physics distances")
    ours_rows, cue_rows = centred(learned), centred(physics)
    ours_spread, cue_spread = pooled_spread(ours_rows), pooled_spread(cue_rows)
    return [ours / ours_spread + physics_weight * cue / cue_spread for ours, cue in zip(ours_rows, cue_rows)]


def fit_weight(
    parts: Sequence[tuple[WindowSet, list[np.ndarray], list[np.ndarray]]], grid: Sequence[float] = WEIGHT_GRID,
) -> float:
    """The weight of ``grid`` whose fusion scores the best mean accuracy N = 2..5 over ``parts``.

    Each part is (windows, our distances, the cue's distances) of one labelled set, fused on its own (its own
    pooled spreads); the parts' tables are summed. Ties go to the smaller weight.

    Raises:
        ValueError: when no part has a sample with two or more candidates.
    """
    best_weight, best_mean = None, -1.0
    for weight in grid:
        table = AccuracyTable()
        for windows, ours, cue in parts:
            table.add(score(windows, fuse(ours, cue, weight)))
        mean = table.mean_2_to_5()
        if mean is None:
            raise ValueError("no sample with two or more candidates to fit the weight on")
        if mean > best_mean:
            best_weight, best_mean = weight, mean
    return float(best_weight)
