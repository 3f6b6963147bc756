"""Windows from recording folders, through the vehicle SDK's feature code and the IMU pipeline (shared_proto.imu).

Nothing here computes a feature: the visual side comes from a ``vehicle_sdk.features`` cache of the
recording (its :class:`~vehicle_sdk.features.PerceptionLog` is cut into windows by
:func:`vehicle_sdk.features.window_features`, so any window length can be cut from one cache), the
IMU side from :func:`shared_proto.imu.pipeline.process_csv` and :func:`vehicle_sdk.imu_window.imu_window_of_series`.
Every phone carrier is the target in turn; what cannot be a sample is counted, never silently lost.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from shared_proto.imu.filters import DEFAULT_CUTOFF_HZ
from shared_proto.imu.motion import acceleration_magnitude_std, is_sufficient_motion
from shared_proto.imu.pipeline import process_csv
from vehicle_sdk.features import FeatureOptions, PerceptionLog, read_feature_cache, window_steps
from vehicle_sdk.imu_window import imu_window_of_series, series_covers
from vehicle_sdk.track_truth import CarrierTrack, names_identity_boxes, read_carriers, tracked_carriers

from training.config import WindowConfig
from training.windows import TrackFeatures, Window


@dataclass
class SegmentCounts:
    """What happened to every (window, phone) pair of a recording.

    Keys of ``pairs``: ``sample`` (kept; low-motion ones are kept too and flagged, because
    evaluation counts them), ``low_motion`` (of the kept, how many are insufficient motion),
    ``carrier_not_in_view``, ``imu_gap`` (coverage below ``WindowSpec.min_imu_coverage``, the vehicle's rule:
    a window whose IMU is mostly filled rather than measured would teach the model the filler), ``imu_outside``
    (the phone's series does not cover the window).
    """

    windows: int = 0
    pairs: Counter = field(default_factory=Counter)

    def add(self, other: SegmentCounts) -> None:
        self.windows += other.windows
        self.pairs.update(other.pairs)

    def to_json(self) -> dict[str, object]:
        return {"windows": self.windows, **dict(sorted(self.pairs.items()))}


def carrier_in_window(tracks: list[CarrierTrack], in_view: set[int], start: int, frames: int) -> int | None:
    """The carrier's id among the window's candidates (the longest overlap wins), None when not in view."""
    best, overlap = None, 0
    for track in tracks:
        covered = min(track.last_frame, start + frames - 1) - max(track.first_frame, start) + 1
        if track.track_id in in_view and covered > overlap:
            best, overlap = track.track_id, covered
    return best


def padded_imu_times(t0_utc_ns: int, t1_utc_ns: int, config: WindowConfig) -> tuple[int, int, int]:
    """(start, end, samples) of the IMU grid of a window widened by the clock margin on each side.

    The inner ``config.imu_samples`` points fall where :func:`vehicle_sdk.imu_window.imu_window`
    puts a window's samples (both ends included), so the unshifted crop is what the vehicle feeds.
    """
    step = (t1_utc_ns - t0_utc_ns) / (config.imu_samples - 1)
    m = config.margin_samples
    return int(round(t0_utc_ns - m * step)), int(round(t1_utc_ns + m * step)), config.imu_samples + 2 * m


def recording_windows(
    folder: Path,
    log: PerceptionLog,
    config: WindowConfig = WindowConfig(),
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    scene: str | None = None,
    tracker: str = "recorded",
) -> tuple[list[Window], SegmentCounts]:
    """Every window of one recording with the IMU of every carrier whose track is in view.

    Args:
        folder: the recording folder (``imu/<device>.csv``, ``truth.json``).
        log: the recording's perception log (from its ``vehicle_sdk.features`` cache).
        config: window length, stride, margin, low-motion threshold.
        cutoff_hz: the phone pipeline's low-pass cut-off (the low-pass ablation changes it).
        scene: the scene's name in the data set (default the folder's name).
        tracker: which tracker gave the log's ids ("recorded": the folder's own ids, which truth.json's carriers
            name; any other: ours, so carriers are found by overlap with identity boxes, see
            :mod:`vehicle_sdk.track_truth`). A folder whose truth.json names ``identity_boxes`` is always mapped.
    """
    carriers = read_carriers(folder)
    if carriers and (tracker != "recorded" or names_identity_boxes(folder)):
        carriers = tracked_carriers(folder, log, carriers)
    series = {device: process_csv(folder / "imu" / f"{device}.csv", cutoff_hz=cutoff_hz) for device in carriers
              if (folder / "imu" / f"{device}.csv").is_file()}
    counts = SegmentCounts()
    windows: list[Window] = []
    for step in window_steps(log, FeatureOptions.for_window(config)):
        start = step.start_frame
        counts.windows += 1
        tracks = tuple(TrackFeatures(t.track_id, t.v, t.k, t.b) for t in step.tracks if len(t.v))
        in_view = {t.track_id for t in tracks}
        lo, hi, samples = padded_imu_times(step.t0_utc_ns, step.t1_utc_ns, config)
        imu_by_device: dict[str, np.ndarray] = {}
        carrier_by_device: dict[str, int] = {}
        for device, spans in sorted(carriers.items()):
            track = carrier_in_window(spans, in_view, start, config.frames)
            if track is None:
                counts.pairs["carrier_not_in_view"] += 1
                continue
            phone = series.get(device)
            if not series_covers(phone, lo, hi):
                counts.pairs["imu_outside"] += 1
                continue
            window = imu_window_of_series(phone, lo, hi, samples)
            inner = slice(config.margin_samples, config.margin_samples + config.imu_samples)
            if 1.0 - window.is_gap[inner].mean() < config.min_imu_coverage:
                counts.pairs["imu_gap"] += 1
                continue
            imu_by_device[device] = window.samples
            carrier_by_device[device] = track
            counts.pairs["sample"] += 1
            if not is_sufficient_motion(acceleration_magnitude_std(window.samples[inner, :3]), config.low_motion_std_mps2):
                counts.pairs["low_motion"] += 1
        windows.append(Window(scene or folder.name, start, tracks, imu_by_device, carrier_by_device))
    return windows, counts


def feature_log(cache_path: Path) -> tuple[PerceptionLog, str]:
    """The perception log stored in a ``vehicle_sdk.features`` cache file, and the tracker that made its ids."""
    cache = read_feature_cache(cache_path)
    return cache.log, str(cache.meta.get("stages", {}).get("tracker", "recorded"))
