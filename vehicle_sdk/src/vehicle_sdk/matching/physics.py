"""The physics cue: no training, only the bounce of walking.

A walking body rises and falls once per step; the phone feels that as vertical acceleration and the camera sees it
as the vertical acceleration of the person in the image. The cue correlates the two over the window: the phone's
acceleration along its dominant axis (the windows carry device-frame acceleration with gravity removed and no
gravity estimate, so the vertical is approximated by the window's first principal axis, which is the vertical for
walking phones in hand and pocket alike; its sign is unknown, hence |r|) against the frame-to-frame change of the
person's mean superpixel flow along the image vertical, divided by the box height (so near and far people count
alike). Both are band-passed to 0.7–4 Hz, the range of walking cadence. Distance 1 − |r|: the nearest candidate
moves most like the phone.

Nothing here was fitted on any world, which is why the engine fuses it with the learned distances
(:mod:`vehicle_sdk.matching.fusion`): it is the part of the evidence no simulator taught. Training scores it as
baseline 7 through the same functions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from vehicle_sdk.features import TrackWindow

BAND_HZ = (0.7, 4.0)
"""Walking cadence: the band both signals keep, Hz."""


def per_frame(samples: np.ndarray, frames: int) -> np.ndarray:
    """Mean of consecutive groups of ``samples`` [S, ...] so there is one row per frame: [frames, ...].

    Raises:
        ValueError: when ``S`` is not a multiple of ``frames`` (the IMU window is 3 T samples for T frames).
    """
    per = samples.shape[0] // frames
    if per * frames != samples.shape[0]:
        raise ValueError(f"{samples.shape[0]} samples do not divide into {frames} frames")
    return samples.reshape(frames, per, *samples.shape[1:]).mean(axis=1)


def band_pass(signal: np.ndarray, rate_hz: float, band_hz: tuple[float, float] = BAND_HZ) -> np.ndarray:
    """``signal`` [L] with frequencies outside ``band_hz`` removed (linear trend removed, then an FFT mask)."""
    steps = np.arange(signal.shape[0], dtype=np.float64)
    slope, intercept = np.polyfit(steps, signal, 1) if signal.shape[0] > 1 else (0.0, float(signal.mean()))
    spectrum = np.fft.rfft(signal - (slope * steps + intercept))
    freqs = np.fft.rfftfreq(signal.shape[0], 1.0 / rate_hz)
    spectrum[(freqs < band_hz[0]) | (freqs > band_hz[1])] = 0.0
    return np.fft.irfft(spectrum, signal.shape[0])


def dominant_axis_acceleration(acceleration_mps2: np.ndarray) -> np.ndarray:
    """Acceleration [S] along the first principal axis of ``acceleration_mps2`` [S, 3] (m/s², mean removed)."""
    centred = acceleration_mps2 - acceleration_mps2.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    return centred @ axes[0]


def vertical_image_acceleration(flow_px: np.ndarray, box_height_px: np.ndarray) -> np.ndarray:
    """Change per frame [T] of the mean vertical flow [T, 2] px/frame over box height [T] px (1/frame²; 0 where
    no box)."""
    height = np.where(box_height_px > 1.0, box_height_px, np.nan)
    velocity = np.nan_to_num(flow_px[:, 1] / height)
    return np.gradient(velocity)


def phone_bounce(vertical_mps2: np.ndarray, frames: int, fps: float) -> np.ndarray:
    """The phone's bounce [T]: its vertical acceleration [S] m/s² (S a multiple of T) per frame, band-passed."""
    vertical = np.asarray(vertical_mps2, np.float64)
    return band_pass(per_frame(vertical - vertical.mean(), frames), fps)


def image_bounce(flow_px: np.ndarray, box_height_px: np.ndarray, fps: float) -> np.ndarray:
    """A person's bounce [T]: the vertical image acceleration of their mean flow [T, 2] px/frame over box height
    [T] px, band-passed."""
    return band_pass(vertical_image_acceleration(np.asarray(flow_px, np.float64), np.asarray(box_height_px, np.float64)),
                     fps)


def bounce_distance(phone: np.ndarray, person: np.ndarray) -> float:
    """1 − |Pearson r| of two bounces [T]; 1.0 when either has no motion in the band (nothing to correlate)."""
    norm = float(np.linalg.norm(phone) * np.linalg.norm(person))
    return 1.0 - abs(float(np.dot(phone, person))) / norm if norm > 0 else 1.0


def physics_distances(acceleration_mps2: np.ndarray, candidates: Sequence[tuple[np.ndarray, np.ndarray]],
                      fps: float) -> np.ndarray:
    """1 − |Pearson r| [N] between the phone's bounce and each candidate's.

    Args:
        acceleration_mps2: float [S, 3], the phone's device-frame user acceleration over the window, S a multiple
            of the window's T frames.
        candidates: per candidate, (mean superpixel flow float [T, 2] px/frame, box height float [T] px).
        fps: the video's frame rate (the band is in Hz).
    """
    if not candidates:
        return np.zeros(0)
    phone = phone_bounce(dominant_axis_acceleration(np.asarray(acceleration_mps2, np.float64)),
                         candidates[0][0].shape[0], fps)
    return np.array([bounce_distance(phone, image_bounce(flow, height, fps)) for flow, height in candidates])


def mean_flow_px(track: TrackWindow) -> np.ndarray:
    """The track's mean superpixel flow, float64 [T, 2] px/frame (zeros for a track without superpixels)."""
    if not track.v.shape[0]:
        return np.zeros((track.v.shape[1], 2))
    return track.v.astype(np.float64).mean(axis=0)


def track_bounces(tracks: Sequence[TrackWindow], fps: float) -> dict[int, np.ndarray]:
    """Every track's bounce [T], once per window for all its phones: id → :func:`image_bounce`."""
    return {track.track_id: image_bounce(mean_flow_px(track), track.b[:, 0], fps) for track in tracks}


def track_physics_distances(imu: np.ndarray, bounces: Mapping[int, np.ndarray], fps: float) -> dict[int, float]:
    """The cue's distance from one IMU window [S, 6] (acceleration m/s² first) to every track of ``bounces``
    (:func:`track_bounces`): id → 1 − |r|."""
    if not bounces:
        return {}
    frames = len(next(iter(bounces.values())))
    phone = phone_bounce(dominant_axis_acceleration(np.asarray(imu, np.float64)[:, :3]), frames, fps)
    return {track_id: bounce_distance(phone, person) for track_id, person in bounces.items()}
