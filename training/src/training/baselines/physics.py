"""Baseline 7, the physics cue (no training): the vehicle's own cue (:mod:`vehicle_sdk.matching.physics`) scored over a
:class:`~training.windows.WindowSet`, so the tables measure exactly what the engine fuses."""

from __future__ import annotations

import numpy as np
from vehicle_sdk.matching.physics import physics_distances

from training.baselines.handcrafted import candidate_mean_flows_px
from training.windows import WindowSet

PHYSICS_LABEL = "7) physics cue (no training)"
"""The row name of this baseline in every accuracy table."""

FPS = 30.0
"""A WindowSet's video rate (docs/contracts.md: T = 150 frames are 5 s)."""


def physics_cue(windows: WindowSet) -> list[np.ndarray]:
    """Baseline 7 distances per sample of ``windows`` (list of [N_q])."""
    out = []
    for sample in range(windows.sample_count):
        acceleration = windows.imu_window(sample)[:, :3].astype(np.float64)
        heights = [windows.box_size_px[int(t), :, 0].astype(np.float64) for t in windows.candidate_tracks(sample)]
        out.append(physics_distances(acceleration, list(zip(candidate_mean_flows_px(windows, sample), heights)), FPS))
    return out
