"""Baseline 5 of the paper, "3D orientation" (after Henschel et al. 2019), rebuilt WITHOUT ImageNet weights.

The paper puts two fully connected layers on a VGG16 backbone, feeds two adjacent crops of a
person and regresses the orientation change, trained on the IMU's angular velocity; at test time
each candidate's predicted sequence is matched to the phone's rotation rate. No pretrained VGG16
can be had here, so this is a SMALL CNN TRAINED FROM SCRATCH on our simulated crops (grey 64x32
crops of frames t and t+1 stacked as two channels, three strided convolutions, two fully
connected layers, output ω (rad/s, 3)); matching is by cosine distance, like baselines 1-4.
Tables label it as such.

Crops come from the recording's video and the boxes of its vehicle-SDK perception log.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn
from tqdm import tqdm
from vehicle_sdk.perception.recording import Recording

from training.windows import WindowSet

CROP_HEIGHT_PX, CROP_WIDTH_PX = 64, 32
LABEL = "5) 3D orientation (small CNN from scratch, not VGG16)"


def person_crops(folder: Path, track_frame: np.ndarray, track_xyxy_px: np.ndarray, log_size_px: tuple[int, int]) -> np.ndarray:
    """Grey crops of every (track, frame) row of a perception log, uint8 [R, 64, 32].

    Boxes are in the log's pixels; they are scaled to the video's size before cropping.
    """
    crops = np.zeros((len(track_frame), CROP_HEIGHT_PX, CROP_WIDTH_PX), np.uint8)
    rows_by_frame: dict[int, list[int]] = {}
    for row, frame in enumerate(track_frame.tolist()):
        rows_by_frame.setdefault(frame, []).append(row)
    with Recording.open(folder).frames() as frames:
        for frame in frames:
            rows = rows_by_frame.get(frame.index)
            if not rows:
                continue
            grey = cv2.cvtColor(frame.image_bgr, cv2.COLOR_BGR2GRAY)
            sx, sy = grey.shape[1] / log_size_px[0], grey.shape[0] / log_size_px[1]
            for row in rows:
                x0, y0, x1, y1 = track_xyxy_px[row] * np.array([sx, sy, sx, sy])
                x0, y0 = int(max(0, np.floor(x0))), int(max(0, np.floor(y0)))
                x1, y1 = int(min(grey.shape[1], np.ceil(x1))), int(min(grey.shape[0], np.ceil(y1)))
                if x1 - x0 >= 2 and y1 - y0 >= 2:
                    crops[row] = cv2.resize(grey[y0:y1, x0:x1], (CROP_WIDTH_PX, CROP_HEIGHT_PX), interpolation=cv2.INTER_AREA)
    return crops


class PairNet(nn.Module):
    """[B, 2, 64, 32] crops of frames t and t+1 (scaled to [0, 1]) -> [B, 3] rotation rate, rad/s."""

    def __init__(self) -> None:
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(2, 16, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv2d(16, 32, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.ReLU(),
            nn.AdaptiveAvgPool2d(1), nn.Flatten(),
        )
        self.head = nn.Sequential(nn.Linear(64, 64), nn.ReLU(), nn.Linear(64, 3))

    def forward(self, pairs: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(pairs))


@dataclass
class SceneCrops:
    """One scene's crops and where each (track id, frame) sits in them."""

    crops: np.ndarray
    row_of: dict[tuple[int, int], int]

    @classmethod
    def from_log(cls, crops: np.ndarray, track_id: np.ndarray, track_frame: np.ndarray) -> SceneCrops:
        return cls(crops, {(int(t), int(f)): r for r, (t, f) in enumerate(zip(track_id.tolist(), track_frame.tolist()))})

    def pair(self, track: int, frame: int) -> np.ndarray | None:
        """[2, 64, 32] float32 crops of frames ``frame`` and ``frame + 1``, None when either is missing."""
        a, b = self.row_of.get((track, frame)), self.row_of.get((track, frame + 1))
        if a is None or b is None:
            return None
        return np.stack([self.crops[a], self.crops[b]]).astype(np.float32) / 255.0


def gyro_per_frame(windows: WindowSet, sample: int) -> np.ndarray:
    """The sample's rotation rate averaged over each frame's 3 IMU samples, [T, 3] rad/s."""
    return windows.imu_window(sample)[:, 3:].reshape(windows.frames, -1, 3).mean(axis=1)


@dataclass
class OrientationBaseline:
    """A trained :class:`PairNet`; scores windows by cosine distance of ω sequences."""

    model: PairNet
    crops_by_scene: dict[str, SceneCrops]

    def predict_track(self, scene: str, track: int, start_frame: int, frames: int) -> np.ndarray:
        """Predicted ω per frame of one track in one window, [T, 3] (zero where a crop is missing)."""
        crops = self.crops_by_scene[scene]
        out = np.zeros((frames, 3), np.float32)
        pairs, at = [], []
        for t in range(frames):
            pair = crops.pair(track, start_frame + t)
            if pair is not None:
                pairs.append(pair)
                at.append(t)
        if pairs:
            with torch.no_grad():
                out[at] = self.model.eval()(torch.from_numpy(np.stack(pairs))).numpy()
        return out

    def distances(self, windows: WindowSet) -> list[np.ndarray]:
        """Per sample, 1 − cosine similarity between the phone's ω and each candidate's predicted ω, [N]."""
        cache: dict[int, np.ndarray] = {}
        out = []
        for q in range(windows.sample_count):
            w = int(windows.sample_window[q])
            gyro = gyro_per_frame(windows, q).reshape(-1)
            row = []
            for track in windows.candidate_tracks(q):
                if track not in cache:
                    cache[track] = self.predict_track(str(windows.window_scene[w]), int(windows.track_id[track]),
                                                      int(windows.window_start_frame[w]), windows.frames).reshape(-1)
                predicted = cache[track]
                norm = np.linalg.norm(gyro) * np.linalg.norm(predicted)
                row.append(1.0 - float(gyro @ predicted) / norm if norm > 0 else 1.0)
            out.append(np.asarray(row))
        return out


def train_orientation(
    windows: WindowSet,
    crops_by_scene: dict[str, SceneCrops],
    pairs: int = 20_000,
    epochs: int = 5,
    batch_size: int = 128,
    learning_rate: float = 1e-3,
    seed: int = 0,
    progress: bool = True,
) -> OrientationBaseline:
    """Fit :class:`PairNet` on up to ``pairs`` random (carrier crop pair, phone ω) examples."""
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    available = []
    for q in np.flatnonzero(~windows.sample_low_motion):
        w = int(windows.sample_window[q])
        crops = crops_by_scene.get(str(windows.window_scene[w]))
        track = int(windows.track_id[windows.sample_target_track[q]])
        start = int(windows.window_start_frame[w])
        if crops is not None:
            available += [(int(q), t) for t in range(windows.frames - 1) if (track, start + t) in crops.row_of
                          and (track, start + t + 1) in crops.row_of]
    chosen = rng.choice(len(available), size=min(pairs, len(available)), replace=False) if available else []
    inputs, labels = [], []
    for index in chosen:
        q, t = available[int(index)]
        w = int(windows.sample_window[q])
        track = int(windows.track_id[windows.sample_target_track[q]])
        inputs.append(crops_by_scene[str(windows.window_scene[w])].pair(track, int(windows.window_start_frame[w]) + t))
        labels.append(gyro_per_frame(windows, q)[t])
    model = PairNet()
    if not inputs:
        return OrientationBaseline(model.eval(), crops_by_scene)
    x = torch.from_numpy(np.stack(inputs))
    y = torch.from_numpy(np.stack(labels).astype(np.float32))
    optimiser = torch.optim.Adam(model.parameters(), lr=learning_rate)
    for _ in tqdm(range(epochs), desc="baseline 5 (pair CNN)", disable=not progress, leave=False):
        model.train()
        order = torch.randperm(len(x))
        for start in range(0, len(x), batch_size):
            batch = order[start : start + batch_size]
            loss = torch.mean((model(x[batch]) - y[batch]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return OrientationBaseline(model.eval(), crops_by_scene)


def load_scene_crops(folder: Path, features_cache: Path, cache_dir: Path, scene: str | None = None) -> SceneCrops:
    """The crops of one recording, cut once and kept in ``cache_dir/<scene>.crops.npz``."""
    from vehicle_sdk.features import read_feature_cache

    log = read_feature_cache(features_cache).log
    path = cache_dir / f"{scene or folder.name}.crops.npz"
    if path.is_file() and path.stat().st_mtime_ns >= features_cache.stat().st_mtime_ns:
        with np.load(path) as data:
            crops = data["crops"]
    else:
        crops = person_crops(folder, log.track_frame, log.track_xyxy_px, log.size_px)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, crops=crops)
    return SceneCrops.from_log(crops, log.track_id, log.track_frame)
