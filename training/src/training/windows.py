"""Windows of per-track features and IMU, one type for the whole training side.

A :class:`Window` is what the vehicle computes for one 150-frame window of one scene (the docs/contracts.md
feature contract) plus the IMU of every phone in it; a :class:`WindowSet` packs many windows into
flat arrays, one row per superpixel, per track and per (window, target phone) sample, so that
training, evaluation and the baselines index the same rows without copying. Values are raw
(pixels, m/s², rad/s); normalisation happens where the encoders are fed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from shared_proto.imu.motion import acceleration_magnitude_std, is_sufficient_motion

from training.config import WindowConfig


@dataclass(frozen=True)
class TrackFeatures:
    """One track's features in one window (docs/contracts.md, "Per-window features").

    Attributes:
        track_id: the track's id (detections.txt id when the recording has one).
        flow_px: ``v``, mean optical flow (dx, dy) of each temporal superpixel per frame,
            pixels per frame, [K, T, 2].
        shoulders_px: ``k``, left and right shoulder (x, y) relative to the box centre, pixels, [T, 4].
        box_size_px: ``b``, box height and width, pixels, [T, 2].
    """

    track_id: int
    flow_px: np.ndarray
    shoulders_px: np.ndarray
    box_size_px: np.ndarray


@dataclass(frozen=True)
class Window:
    """One window of one scene.

    Attributes:
        scene: the recording folder's name.
        start_frame: 0-based index of the window's first frame.
        tracks: the candidates present in the window.
        imu_by_device: per phone, the filtered IMU (a_x, a_y, a_z in m/s², ω_x, ω_y, ω_z in rad/s)
            over the window plus ``WindowConfig.margin_samples`` on each side,
            [3 T + 2 M, 6] on the window's uniform 3-samples-per-frame grid.
        carrier_by_device: per phone, the ``track_id`` of the person carrying it; phones whose
            carrier is not among ``tracks`` are left out.
    """

    scene: str
    start_frame: int
    tracks: tuple[TrackFeatures, ...]
    imu_by_device: dict[str, np.ndarray]
    carrier_by_device: dict[str, int]


@dataclass(frozen=True)
class WindowSet:
    """Many windows as flat arrays (all float32 values raw, all indexes int64).

    Superpixel rows ``r``: ``flow_px`` [R, T, 2], ``superpixel_track`` [R] (track row).
    Track rows ``p``: ``shoulders_px`` [P, T, 4], ``box_size_px`` [P, T, 2], ``track_window`` [P],
    ``track_id`` [P], ``track_superpixels`` [P, 2] (first superpixel row, count); the tracks of a
    window are contiguous, and so are the superpixels of a track.
    Sample rows ``q`` (one per window and phone carrier as target): ``imu`` [Q, 3 T + 2 M, 6],
    ``sample_window`` [Q], ``sample_target_track`` [Q] (track row), ``sample_device`` [Q] (str),
    ``sample_low_motion`` [Q] (bool).
    Window rows ``w``: ``window_scene`` [W] (str), ``window_start_frame`` [W], ``window_tracks``
    [W, 2] (first track row, count).
    ``margin_samples`` is M, the IMU kept on either side of each window.
    """

    flow_px: np.ndarray
    superpixel_track: np.ndarray
    shoulders_px: np.ndarray
    box_size_px: np.ndarray
    track_window: np.ndarray
    track_id: np.ndarray
    track_superpixels: np.ndarray
    imu: np.ndarray
    sample_window: np.ndarray
    sample_target_track: np.ndarray
    sample_device: np.ndarray
    sample_low_motion: np.ndarray
    window_scene: np.ndarray
    window_start_frame: np.ndarray
    window_tracks: np.ndarray
    margin_samples: int

    @property
    def frames(self) -> int:
        """Window length T in frames."""
        return int(self.shoulders_px.shape[1])

    @property
    def sample_count(self) -> int:
        return int(self.imu.shape[0])

    def imu_window(self, sample: int, shift_samples: int = 0) -> np.ndarray:
        """The IMU of one sample, [3 T, 6], moved ``shift_samples`` (|shift| ≤ M) later in time."""
        start = self.margin_samples + shift_samples
        return self.imu[sample, start : start + 3 * self.frames]

    def candidate_tracks(self, sample: int) -> np.ndarray:
        """Track rows of the candidates in the sample's window, [N]."""
        first, count = self.window_tracks[self.sample_window[sample]]
        return np.arange(first, first + count)

    def candidate_count(self) -> np.ndarray:
        """N, the number of candidates, for every sample, [Q]."""
        return self.window_tracks[self.sample_window, 1]

    def superpixel_rows(self, track: int) -> np.ndarray:
        """Superpixel rows of one track, [K]."""
        first, count = self.track_superpixels[track]
        return np.arange(first, first + count)

    def subset_samples(self, keep: np.ndarray) -> WindowSet:
        """The same windows with only the samples where ``keep`` [Q] (bool) is true."""
        return WindowSet(
            **{
                **self.__dict__,
                "imu": self.imu[keep],
                "sample_window": self.sample_window[keep],
                "sample_target_track": self.sample_target_track[keep],
                "sample_device": self.sample_device[keep],
                "sample_low_motion": self.sample_low_motion[keep],
            }
        )

    def save(self, path: Path) -> None:
        """Write as one uncompressed .npz (fast to load; the cache lives outside the repository)."""
        arrays = {name: value for name, value in self.__dict__.items() if name != "margin_samples"}
        np.savez(path, margin_samples=np.int64(self.margin_samples), **arrays)

    @classmethod
    def load(cls, path: Path) -> WindowSet:
        with np.load(path) as data:
            fields = {name: data[name] for name in data.files}
        fields["margin_samples"] = int(fields["margin_samples"])
        return cls(**fields)

    @classmethod
    def from_windows(cls, windows: list[Window], config: WindowConfig) -> WindowSet:
        """Pack windows; tracks without superpixels cannot be embedded and are dropped.

        Raises:
            ValueError: when a window's arrays do not have the configured shapes.
        """
        builder = _Packer(config)
        for window in windows:
            builder.add(window)
        return builder.finish()

    @classmethod
    def concatenate(cls, parts: list[WindowSet]) -> WindowSet:
        """Join sets cut with the same window settings, renumbering every index."""
        if not parts:
            raise ValueError("nothing to concatenate")
        margins = {part.margin_samples for part in parts}
        if len(margins) != 1:
            raise ValueError(f"window sets with different IMU margins: {sorted(margins)}")
        out: dict[str, list[np.ndarray]] = {name: [] for name in parts[0].__dict__ if name != "margin_samples"}
        rows = {"superpixel": 0, "track": 0, "window": 0}
        for part in parts:
            shifted = {
                "superpixel_track": part.superpixel_track + rows["track"],
                "track_window": part.track_window + rows["window"],
                "track_superpixels": part.track_superpixels + np.array([rows["superpixel"], 0]),
                "sample_window": part.sample_window + rows["window"],
                "sample_target_track": part.sample_target_track + rows["track"],
                "window_tracks": part.window_tracks + np.array([rows["track"], 0]),
            }
            for name in out:
                out[name].append(shifted.get(name, getattr(part, name)))
            rows["superpixel"] += part.flow_px.shape[0]
            rows["track"] += part.shoulders_px.shape[0]
            rows["window"] += part.window_scene.shape[0]
        return cls(margin_samples=margins.pop(), **{name: np.concatenate(values) for name, values in out.items()})


class _Packer:
    def __init__(self, config: WindowConfig) -> None:
        self.config = config
        self.frames = config.frames
        self.imu_length = config.imu_samples + 2 * config.margin_samples
        self.flow: list[np.ndarray] = []
        self.superpixel_track: list[np.ndarray] = []
        self.shoulders: list[np.ndarray] = []
        self.box: list[np.ndarray] = []
        self.track_window: list[int] = []
        self.track_id: list[int] = []
        self.track_superpixels: list[tuple[int, int]] = []
        self.imu: list[np.ndarray] = []
        self.sample_window: list[int] = []
        self.sample_target: list[int] = []
        self.sample_device: list[str] = []
        self.sample_low: list[bool] = []
        self.window_scene: list[str] = []
        self.window_start: list[int] = []
        self.window_tracks: list[tuple[int, int]] = []
        self.superpixel_rows = 0

    def add(self, window: Window) -> None:
        w = len(self.window_scene)
        first_track = len(self.track_id)
        row_by_id: dict[int, int] = {}
        for track in window.tracks:
            k = track.flow_px.shape[0]
            if k == 0:
                continue
            self._check(track.flow_px.shape[1:], (self.frames, 2), "flow_px")
            self._check(track.shoulders_px.shape, (self.frames, 4), "shoulders_px")
            self._check(track.box_size_px.shape, (self.frames, 2), "box_size_px")
            row_by_id[track.track_id] = len(self.track_id)
            self.flow.append(track.flow_px.astype(np.float32))
            self.superpixel_track.append(np.full(k, len(self.track_id), dtype=np.int64))
            self.shoulders.append(track.shoulders_px.astype(np.float32))
            self.box.append(track.box_size_px.astype(np.float32))
            self.track_window.append(w)
            self.track_id.append(track.track_id)
            self.track_superpixels.append((self.superpixel_rows, k))
            self.superpixel_rows += k
        self.window_scene.append(window.scene)
        self.window_start.append(window.start_frame)
        self.window_tracks.append((first_track, len(self.track_id) - first_track))
        for device, carrier in sorted(window.carrier_by_device.items()):
            if carrier not in row_by_id:
                continue
            imu = window.imu_by_device[device]
            self._check(imu.shape, (self.imu_length, 6), f"imu of {device}")
            m = self.config.margin_samples
            core = imu[m : m + self.config.imu_samples]
            self.imu.append(imu.astype(np.float32))
            self.sample_window.append(w)
            self.sample_target.append(row_by_id[carrier])
            self.sample_device.append(device)
            # The vehicle's rule (shared_proto.imu.motion): rows that are not finite are not measurements.
            self.sample_low.append(not is_sufficient_motion(acceleration_magnitude_std(core[:, :3]),
                                                            self.config.low_motion_std_mps2))

    @staticmethod
    def _check(shape: tuple[int, ...], expected: tuple[int, ...], name: str) -> None:
        if tuple(shape) != expected:
            raise ValueError(f"{name} has shape {tuple(shape)}, expected {expected}")

    def finish(self) -> WindowSet:
        t = self.frames

        def stack(parts: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
            return np.concatenate(parts).astype(np.float32) if parts else np.zeros((0, *shape), np.float32)

        return WindowSet(
            flow_px=stack(self.flow, (t, 2)),
            superpixel_track=np.concatenate(self.superpixel_track) if self.superpixel_track else np.zeros(0, np.int64),
            shoulders_px=np.stack(self.shoulders) if self.shoulders else np.zeros((0, t, 4), np.float32),
            box_size_px=np.stack(self.box) if self.box else np.zeros((0, t, 2), np.float32),
            track_window=np.asarray(self.track_window, dtype=np.int64),
            track_id=np.asarray(self.track_id, dtype=np.int64),
            track_superpixels=np.asarray(self.track_superpixels, dtype=np.int64).reshape(-1, 2),
            imu=np.stack(self.imu) if self.imu else np.zeros((0, self.imu_length, 6), np.float32),
            sample_window=np.asarray(self.sample_window, dtype=np.int64),
            sample_target_track=np.asarray(self.sample_target, dtype=np.int64),
            sample_device=np.asarray(self.sample_device, dtype=str),
            sample_low_motion=np.asarray(self.sample_low, dtype=bool),
            window_scene=np.asarray(self.window_scene, dtype=str),
            window_start_frame=np.asarray(self.window_start, dtype=np.int64),
            window_tracks=np.asarray(self.window_tracks, dtype=np.int64).reshape(-1, 2),
            margin_samples=self.config.margin_samples,
        )
