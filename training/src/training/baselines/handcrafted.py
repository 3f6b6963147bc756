"""The paper's hand-crafted baselines 1–4 (Table II): match motion magnitudes by cosine distance.

1. velocity magnitude: the IMU's acceleration integrated to a velocity, its magnitude per frame,
   against the magnitude of the person's mean optical flow per frame;
2. velocity magnitude histogram: 150-bin histograms of those two magnitudes;
3. acceleration magnitude: the IMU's acceleration magnitude against the magnitude of the flow's
   frame-to-frame change (the flow's temporal gradient);
4. acceleration magnitude histogram: 150-bin histograms of those two.

Every method compares the two signals by cosine distance and picks the nearest candidate. The
signals live in different units (m/s or m/s² against px/frame), which is why only their shape
(or histogram shape, each scaled to its own maximum) is compared. A person's flow is the mean of
their temporal superpixels' flows (``v``, docs/contracts.md), so these baselines see exactly the features
the learned method sees.

The core functions work on arrays; :data:`METHODS` wraps them for a
:class:`~training.windows.WindowSet` (what :mod:`training.commands` scores).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from vehicle_sdk.matching.physics import per_frame

from training.windows import WindowSet

HISTOGRAM_BINS = 150
"""Bins of the histogram baselines (the paper's 150)."""

WINDOW_IMU_PERIOD_S = 1.0 / 90.0
"""Spacing of a WindowSet's IMU samples: 3 T samples over T frames at 30 fps (docs/contracts.md)."""


def cosine_distance(a: np.ndarray, b: np.ndarray) -> float:
    """1 − cos(angle) between vectors ``a`` [L] and ``b`` [L]; 1.0 when either is all zeros."""
    norm = float(np.linalg.norm(a) * np.linalg.norm(b))
    return 1.0 - float(np.dot(a, b)) / norm if norm > 0 else 1.0


def imu_velocity_magnitude(acceleration_mps2: np.ndarray, sample_period_s: float) -> np.ndarray:
    """|v| [S], m/s, of the acceleration [S, 3] integrated over the window (mean removed first, so a
    constant bias does not grow into a ramp; the integration constant is the window's mean velocity
    removed, as nothing tells the IMU its absolute speed)."""
    centred = acceleration_mps2 - acceleration_mps2.mean(axis=0)
    velocity = np.cumsum(centred, axis=0) * sample_period_s
    return np.linalg.norm(velocity - velocity.mean(axis=0), axis=-1)


def imu_acceleration_magnitude(acceleration_mps2: np.ndarray) -> np.ndarray:
    """|a| [S], m/s², of the acceleration [S, 3]."""
    return np.linalg.norm(acceleration_mps2, axis=-1)


def flow_velocity_magnitude(flow_px: np.ndarray) -> np.ndarray:
    """|flow| [T], px/frame, of a person's mean flow [T, 2]."""
    return np.linalg.norm(flow_px, axis=-1)


def flow_acceleration_magnitude(flow_px: np.ndarray) -> np.ndarray:
    """|d flow / dt| [T], px/frame², by central differences of the mean flow [T, 2]."""
    return np.linalg.norm(np.gradient(flow_px, axis=0), axis=-1)


def magnitude_histogram(magnitude: np.ndarray, bins: int = HISTOGRAM_BINS) -> np.ndarray:
    """Histogram [bins] of ``magnitude`` [L] over [0, its maximum] (shape only: the units differ
    between the two sides, so each is scaled to its own range)."""
    top = float(magnitude.max()) if magnitude.size else 0.0
    if top <= 0:
        return np.zeros(bins)
    counts, _ = np.histogram(magnitude, bins=bins, range=(0.0, top))
    return counts.astype(np.float64)


def baseline_distances(
    method: str, acceleration_mps2: np.ndarray, sample_period_s: float, candidate_flows_px: list[np.ndarray]
) -> np.ndarray:
    """Distances [N] from one IMU window to each of N candidates for baseline ``method``.

    Args:
        method: one of "velocity", "velocity_histogram", "acceleration", "acceleration_histogram".
        acceleration_mps2: [S, 3] the phone's physical acceleration over the window, S = 3 T.
        sample_period_s: seconds between IMU samples.
        candidate_flows_px: per candidate, its mean flow [T, 2] in px/frame.
    """
    frames = candidate_flows_px[0].shape[0] if candidate_flows_px else 1
    if method.startswith("velocity"):
        imu = per_frame(imu_velocity_magnitude(acceleration_mps2, sample_period_s), frames)
        visual = [flow_velocity_magnitude(flow) for flow in candidate_flows_px]
    elif method.startswith("acceleration"):
        imu = per_frame(imu_acceleration_magnitude(acceleration_mps2), frames)
        visual = [flow_acceleration_magnitude(flow) for flow in candidate_flows_px]
    else:
        raise ValueError(f"unknown baseline {method!r}")
    if method.endswith("histogram"):
        imu = magnitude_histogram(imu)
        visual = [magnitude_histogram(v) for v in visual]
    return np.array([cosine_distance(imu, v) for v in visual])


def candidate_mean_flows_px(windows: WindowSet, sample: int) -> list[np.ndarray]:
    """Each candidate of ``sample``'s mean superpixel flow, float64 [T, 2] px/frame (zeros for a track without any)."""
    flows = []
    for track in windows.candidate_tracks(sample):
        rows = windows.superpixel_rows(int(track))
        flow = windows.flow_px[rows].mean(axis=0) if len(rows) else np.zeros((windows.frames, 2))
        flows.append(flow.astype(np.float64))
    return flows


def _window_set_method(method: str) -> Callable[[WindowSet], list[np.ndarray]]:
    def distances(windows: WindowSet) -> list[np.ndarray]:
        out = []
        for sample in range(windows.sample_count):
            acceleration = windows.imu_window(sample)[:, :3].astype(np.float64)
            out.append(baseline_distances(method, acceleration, WINDOW_IMU_PERIOD_S, candidate_mean_flows_px(windows, sample)))
        return out

    distances.__doc__ = f"Baseline {method!r} distances per sample of a WindowSet (list of [N_q])."
    return distances


METHODS: dict[str, Callable[[WindowSet], list[np.ndarray]]] = {
    "1) velocity magnitude": _window_set_method("velocity"),
    "2) velocity magnitude histogram": _window_set_method("velocity_histogram"),
    "3) acceleration magnitude": _window_set_method("acceleration"),
    "4) acceleration magnitude histogram": _window_set_method("acceleration_histogram"),
}
"""Table II rows of baselines 1–4, each ``WindowSet -> distances per sample``."""
