"""Splitting recordings by scene and caching each split's :class:`~training.windows.WindowSet` on disk.

Splits are by scene, never by window (DESIGN.md). A ``splits.json`` beside the recordings
(``{"train": [...], "val": [...], "test": [...]}``, scene folder names) fixes the split; without one
the scenes are shuffled with a fixed seed and cut 70 / 10 / 20. Window sets are cached under the
cache folder (outside the repository) keyed by the scene list and every setting that changes them.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
from phone_sdk.filters import DEFAULT_CUTOFF_HZ
from tqdm import tqdm

from training.config import WindowConfig
from training.segments import SegmentCounts, feature_log, recording_windows
from training.windows import WindowSet

SPLITS = ("train", "val", "test")
DEFAULT_FRACTIONS = (0.7, 0.1, 0.2)


class DatasetError(ValueError):
    """Recordings or their feature caches are missing or inconsistent."""


def recording_folders(root: Path) -> list[Path]:
    """Recording folders (those with a scene.json) directly under ``root``, sorted by name."""
    return sorted(p for p in root.iterdir() if (p / "scene.json").is_file())


def scene_split(root: Path, seed: int = 0, fractions: tuple[float, float, float] = DEFAULT_FRACTIONS) -> dict[str, list[str]]:
    """Scene names per split: from ``root/splits.json`` when present, else a seeded shuffle.

    Raises:
        DatasetError: when splits.json names a scene twice or a scene that does not exist.
    """
    scenes = [p.name for p in recording_folders(root)]
    path = root / "splits.json"
    if path.is_file():
        split = {name: list(json.loads(path.read_text()).get(name, [])) for name in SPLITS}
        named = [s for names in split.values() for s in names]
        if len(named) != len(set(named)):
            raise DatasetError(f"{path} puts a scene in more than one split")
        unknown = sorted(set(named) - set(scenes))
        if unknown:
            raise DatasetError(f"{path} names scenes that are not in {root}: {unknown[:5]}")
        return split
    order = [scenes[i] for i in np.random.default_rng(seed).permutation(len(scenes))]
    n_val = max(1, int(round(fractions[1] * len(order)))) if len(order) >= 3 else 0
    n_test = max(1, int(round(fractions[2] * len(order)))) if len(order) >= 3 else 0
    return {
        "test": sorted(order[:n_test]),
        "val": sorted(order[n_test : n_test + n_val]),
        "train": sorted(order[n_test + n_val :]),
    }


def feature_cache_path(features_dir: Path, scene: str) -> Path:
    """Where the vehicle SDK's feature cache of one scene is expected."""
    return features_dir / f"{scene}.npz"


def _key(scenes: list[str], config: WindowConfig, cutoff_hz: float, features_dir: Path) -> str:
    stamps = []
    for scene in scenes:
        cache = feature_cache_path(features_dir, scene)
        stamps.append(f"{scene}:{cache.stat().st_mtime_ns if cache.is_file() else 0}")
    text = json.dumps({"scenes": stamps, "window": asdict(config), "cutoff_hz": cutoff_hz}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_split(
    root: Path,
    scenes: list[str],
    features_dir: Path,
    cache_dir: Path,
    config: WindowConfig = WindowConfig(),
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    progress: bool = True,
) -> tuple[WindowSet, SegmentCounts]:
    """The window set of the given scenes (from the cache when it is current) and its counts.

    Raises:
        DatasetError: when a scene has no feature cache.
    """
    missing = [s for s in scenes if not feature_cache_path(features_dir, s).is_file()]
    if missing:
        raise DatasetError(
            f"no feature cache for {len(missing)} scene(s) in {features_dir} (first: {missing[0]}); "
            "compute them with the vehicle SDK (python -m vehicle_sdk features)"
        )
    cache_dir.mkdir(parents=True, exist_ok=True)
    key = _key(scenes, config, cutoff_hz, features_dir)
    windows_path = cache_dir / f"windows-{key}.npz"
    counts_path = cache_dir / f"windows-{key}.json"
    if windows_path.is_file() and counts_path.is_file():
        counts_json = json.loads(counts_path.read_text())
        counts = SegmentCounts(windows=counts_json.pop("windows"))
        counts.pairs.update(counts_json)
        return WindowSet.load(windows_path), counts
    parts: list[WindowSet] = []
    counts = SegmentCounts()
    for scene in tqdm(scenes, desc="windows", unit="scene", disable=not progress, leave=False):
        windows, scene_counts = recording_windows(
            root / scene, feature_log(feature_cache_path(features_dir, scene)), config, cutoff_hz
        )
        counts.add(scene_counts)
        parts.append(WindowSet.from_windows(windows, config))
    if not parts:
        raise DatasetError("no scenes in this split")
    windows = WindowSet.concatenate(parts)
    windows.save(windows_path)
    counts_path.write_text(json.dumps(counts.to_json()) + "\n")
    return windows, counts
