"""Baseline 7, the physics cue: no training, only the bounce of walking.

A walking body rises and falls once per step; the phone feels that as vertical acceleration and the camera sees it
as the vertical acceleration of the person in the image. The cue correlates the two over the window: the phone's
acceleration along its dominant axis (our windows carry device-frame acceleration with gravity removed and no
gravity estimate, so the vertical is approximated by the window's first principal axis, which is the vertical for
walking phones in hand and pocket alike; its sign is unknown, hence |r|) against the frame-to-frame change of the
person's mean superpixel flow along the image vertical, divided by the box height (so near and far people count
alike). Both are band-passed to 0.7–4 Hz, the range of walking cadence. The nearest candidate has the largest |r|.
"""

from __future__ import annotations

import numpy as np

from training.baselines.handcrafted import candidate_mean_flows_px, per_frame
from training.windows import WindowSet

PHYSICS_LABEL = "7) physics cue (no training)"
"""The row name of this baseline in every accuracy table."""

FPS = 30.0
BAND_HZ = (0.7, 4.0)


def band_pass(signal: np.ndarray, rate_hz: float, band_hz: tuple[float, float] = BAND_HZ) -> np.ndarray:
    """``signal`` [L] with frequencies outside ``band_hz`` removed (linear trend removed, then an FFT mask)."""
    steps = np.arange(signal.shape[0], dtype=np.float64)
    slope, intercept = np.polyfit(steps, signal, 1) if signal.shape[0] > 1 else (0.0, float(signal.mean()))
    spectrum = np.fft.rfft(signal - (slope * steps + intercept))
    freqs = np.fft.rfftfreq(signal.shape[0], 1.0 / rate_hz)
    spectrum[(freqs < band_hz[0]) | (freqs > band_hz[1])] = 0.0
    return np.fft.irfft(spectrum, signal.shape[0])


def dominant_axis_acceleration(acceleration_mps2: np.ndarray) -> np.ndarray:
    """Acceleration [S] along the first principal axis of ``acceleration_mps2`` [S, 3]."""
    centred = acceleration_mps2 - acceleration_mps2.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    return centred @ axes[0]


def vertical_image_acceleration(flow_px: np.ndarray, box_height_px: np.ndarray) -> np.ndarray:
    """Change per frame [T] of the mean vertical flow [T, 2] over box height [T] (1/frame²; 0 where no box)."""
    height = np.where(box_height_px > 1.0, box_height_px, np.nan)
    velocity = np.nan_to_num(flow_px[:, 1] / height)
    return np.gradient(velocity)


def physics_distances(acceleration_mps2: np.ndarray, candidates: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """1 − |Pearson r| [N] between the phone's bounce and each candidate's (flow [T, 2], box height [T])."""
    frames = candidates[0][0].shape[0] if candidates else 1
    imu = band_pass(per_frame(dominant_axis_acceleration(acceleration_mps2), frames), FPS)
    out = []
    for flow, height in candidates:
        visual = band_pass(vertical_image_acceleration(flow, height), FPS)
        norm = float(np.linalg.norm(imu) * np.linalg.norm(visual))
        out.append(1.0 - abs(float(np.dot(imu, visual))) / norm if norm > 0 else 1.0)
    return np.array(out)


def physics_cue(windows: WindowSet) -> list[np.ndarray]:
    """Baseline 7 distances per sample of ``windows`` (list of [N_q])."""
    out = []
    for sample in range(windows.sample_count):
        acceleration = windows.imu_window(sample)[:, :3].astype(np.float64)
        heights = [windows.box_size_px[int(t), :, 0].astype(np.float64) for t in windows.candidate_tracks(sample)]
        out.append(physics_distances(acceleration, list(zip(candidate_mean_flows_px(windows, sample), heights))))
    return out
