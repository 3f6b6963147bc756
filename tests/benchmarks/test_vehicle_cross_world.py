"""benchmarks/vehicle_cross_world.py: stored fused lines replayed under each calibration, scored per world."""

from __future__ import annotations

import numpy as np
from vehicle_sdk.evaluate_command import Truth
from vehicle_sdk.matching import Decision
from vehicle_sdk.results_file import WindowResult

from .scripts import benchmark

vehicle_cross_world = benchmark("vehicle_cross_world")


def _scene(seed: int, learned_right: bool) -> tuple[list[WindowResult], Truth]:
    """A phone carried by track 1 among tracks 1–3 for 12 windows; the cue always ranks the carrier first, the
    encoders only when ``learned_right``."""
    rng = np.random.default_rng(seed)
    lines = []
    for w in range(12):
        learned = {1: 0.5 if learned_right else 1.5, 2: 1.0 + 0.1 * rng.random(), 3: 1.2}
        physics = {1: 0.1, 2: 0.8 + 0.1 * rng.random(), 3: 0.9}
        lines.append(WindowResult("phone0", 20 * w, 20 * w + 149, Decision.UNCERTAIN, 1, None, 0.0, dict(learned), {},
                                  0.5, learned, physics))
    return lines, Truth({"phone0": [(1, 0, 10_000)]})


def test_fused_lines_score_alone_and_fused_under_their_own_calibration():
    lines, _ = _scene(0, learned_right=False)
    assert [r.distances for r in vehicle_cross_world.learned_only(lines)] == [r.learned_distances for r in lines]
    val = [_scene(s, learned_right=s % 2 == 0) for s in range(6)]
    test = [_scene(10 + s, learned_right=False) for s in range(3)]
    alone = vehicle_cross_world.figures(test, *vehicle_cross_world.fitted(val, fuse=False))
    fused = vehicle_cross_world.figures(test, *vehicle_cross_world.fitted(val, fuse=True))
    assert alone.mean_n2_to_n5 == 0.0 and fused.mean_n2_to_n5 == 1.0
    assert fused.match_accuracy in (None, 1.0)


def test_each_method_alone_is_scored_by_its_own_nearest():
    scenes = [_scene(s, learned_right=False) for s in range(2)]
    assert vehicle_cross_world.nearest_alone(scenes, "physics_distances") == 1.0
    assert vehicle_cross_world.nearest_alone(scenes, "learned_distances") == 0.0
