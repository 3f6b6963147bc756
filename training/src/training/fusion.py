"""Our learned distances fused with the physics cue (baseline 7) in the tables: the vehicle's rule
(:mod:`vehicle_sdk.matching.fusion`, each method's distances over its spread pooled over the evaluated set, weight
fixed at 1), and :func:`fit_weight`, which picks a weight on labelled validation windows of the worlds a model was
trained on — never on the world it is then tested on (measured so, it did worse than the fixed weight:
docs/training.md, "Cross-world, second measurement").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from vehicle_sdk.evaluation import AccuracyTable
from vehicle_sdk.matching.fusion import fuse

from training.evaluation import score
from training.windows import WindowSet

WEIGHT_GRID = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0)
"""The weights :func:`fit_weight` tries (0: ours alone)."""

FUSED_LABEL = "ours + 7) physics cue, fused"
"""The row name of the fusion in every accuracy table."""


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
