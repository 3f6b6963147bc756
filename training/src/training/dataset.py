"""Splitting recordings by scene and caching each split's :class:`~training.windows.WindowSet` on disk.

Splits are by scene, never by window (docs/contracts.md). A scene is named by its folder's path relative to
the recordings root. The split comes from, in order: the simulator's ``manifest.json``
(``{"splits": {"train": [...], "validation": [...], "test": [...]}}``, written by
``training.sim.dataset``), a ``splits.json`` (``{"train": [...], "val": [...], "test": [...]}``), or a
seeded 70 / 10 / 20 shuffle of the recording folders. Window sets are cached under the cache folder
(outside the repository) keyed by the scene list, every setting that changes them, and the source of the
modules that cut and pack windows (:data:`WINDOW_CODE_MODULES`): a set cached by other code is built again.
The recordings and feature caches themselves are files this key does not look into.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np
from shared_proto.imu.filters import DEFAULT_CUTOFF_HZ
from tqdm import tqdm
from vehicle_sdk.features import read_feature_cache_meta

from training.config import WindowConfig
from training.segments import SegmentCounts, feature_log, recording_windows
from training.windows import WindowSet

SPLITS = ("train", "val", "test")
DEFAULT_FRACTIONS = (0.7, 0.1, 0.2)
# Whose code decides what a cached window set holds: the carrier rule, cutting, IMU pipeline and packing.
WINDOW_CODE_MODULES = ("training.segments", "vehicle_sdk.track_truth", "training.windows", "training.config", "vehicle_sdk.features",
                       "vehicle_sdk.imu_window", "shared_proto.imu.pipeline", "shared_proto.imu.filters")


def window_code_digest() -> str:
    """sha256 (16 hex digits) over the source files of :data:`WINDOW_CODE_MODULES`."""
    digest = hashlib.sha256()
    for name in WINDOW_CODE_MODULES:
        digest.update(Path(importlib.import_module(name).__file__).read_bytes())
    return digest.hexdigest()[:16]


class DatasetError(ValueError):
    """Recordings or their feature caches are missing or inconsistent."""


def recording_folders(root: Path) -> list[str]:
    """Scene names (paths relative to ``root``) of the recording folders up to two levels below it."""
    found = [p.parent for p in root.glob("*/scene.json")] + [p.parent for p in root.glob("*/*/scene.json")]
    return sorted(str(p.relative_to(root)) for p in found)


def _named_split(root: Path) -> dict[str, list[str]] | None:
    manifest, splits = root / "manifest.json", root / "splits.json"
    if manifest.is_file():
        named = json.loads(manifest.read_text()).get("splits", {})
        return {"train": list(named.get("train", [])), "val": list(named.get("validation", named.get("val", []))),
                "test": list(named.get("test", []))}
    if splits.is_file():
        named = json.loads(splits.read_text())
        return {name: list(named.get(name, [])) for name in SPLITS}
    return None


def scene_split(root: Path, seed: int = 0, fractions: tuple[float, float, float] = DEFAULT_FRACTIONS) -> dict[str, list[str]]:
    """Scene names per split (see the module docstring for where the split comes from).

    Raises:
        DatasetError: when a named split puts a scene twice or names a scene that does not exist.
    """
    scenes = recording_folders(root)
    split = _named_split(root)
    if split is not None:
        named = [s for names in split.values() for s in names]
        if len(named) != len(set(named)):
            raise DatasetError(f"the split in {root} puts a scene in more than one split")
        unknown = sorted(set(named) - set(scenes))
        if unknown:
            raise DatasetError(f"the split in {root} names scenes that are not there: {unknown[:5]}")
        return split
    order = [scenes[i] for i in np.random.default_rng(seed).permutation(len(scenes))]
    n_val = max(1, int(round(fractions[1] * len(order)))) if len(order) >= 3 else 0
    n_test = max(1, int(round(fractions[2] * len(order)))) if len(order) >= 3 else 0
    return {
        "test": sorted(order[:n_test]),
        "val": sorted(order[n_test : n_test + n_val]),
        "train": sorted(order[n_test + n_val :]),
    }


def feature_cache_path(features_dir: Path | None, root: Path, scene: str) -> Path:
    """A scene's vehicle-SDK feature cache: ``features_dir/<scene>.npz`` when a folder is given,
    else ``features.npz`` inside the recording folder (``python -m vehicle_sdk features``'s default)."""
    if features_dir is not None:
        return features_dir / f"{scene}.npz"
    return root / scene / "features.npz"


def _key(scenes: list[str], config: WindowConfig, cutoff_hz: float, features_dir: Path | None, root: Path) -> str:
    stamps = []
    for scene in scenes:
        cache = feature_cache_path(features_dir, root, scene)
        stamps.append(f"{scene}:{cache.stat().st_mtime_ns if cache.is_file() else 0}")
    text = json.dumps({"scenes": stamps, "window": asdict(config), "cutoff_hz": cutoff_hz, "format": 2,
                       "code": window_code_digest()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_split(
    root: Path,
    scenes: list[str],
    features_dir: Path | None,
    cache_dir: Path,
    config: WindowConfig = WindowConfig(),
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    progress: bool = True,
    allow_missing: bool = False,
) -> tuple[WindowSet, SegmentCounts]:
    """The window set of the given scenes (from the cache when it is current) and its counts.

    With ``allow_missing`` scenes without a feature cache are left out and counted
    (``SegmentCounts.pairs["scenes_without_features"]``) instead of failing.

    Raises:
        DatasetError: when a scene has no feature cache (and ``allow_missing`` is false), or no
            scene is left.
    """
    missing = [s for s in scenes if not feature_cache_path(features_dir, root, s).is_file()]
    if missing and allow_missing:
        scenes = [s for s in scenes if s not in missing]
    elif missing:
        raise DatasetError(
            f"no feature cache for {len(missing)} scene(s) (first expected at "
            f"{feature_cache_path(features_dir, root, missing[0])}); compute them with the vehicle SDK: "
            "python -m vehicle_sdk features RECORDING_DIR"
        )
    cache_dir.mkdir(parents=True, exist_ok=True)
    key = _key(scenes, config, cutoff_hz, features_dir, root)
    windows_path = cache_dir / f"windows-{key}.npz"
    counts_path = cache_dir / f"windows-{key}.json"
    if not scenes:
        raise DatasetError("no scene of this split has a feature cache")
    if windows_path.is_file() and counts_path.is_file():
        counts_json = json.loads(counts_path.read_text())
        counts = SegmentCounts(windows=counts_json.pop("windows"))
        counts.pairs.update(counts_json)
        return WindowSet.load(windows_path), counts
    parts: list[WindowSet] = []
    counts = SegmentCounts()
    if missing:
        counts.pairs["scenes_without_features"] = len(missing)
    for scene in tqdm(scenes, desc="windows", unit="scene", disable=not progress, leave=False):
        try:
            log, tracker = feature_log(feature_cache_path(features_dir, root, scene))
            windows, scene_counts = recording_windows(root / scene, log, config, cutoff_hz, scene, tracker)
        except (ValueError, OSError) as error:
            # A broken recording costs its own windows only; the count says how many were lost.
            counts.pairs["scenes_unreadable"] += 1
            tqdm.write(f"skipping {scene}: {error}")
            continue
        counts.add(scene_counts)
        parts.append(WindowSet.from_windows(windows, config))
    if not parts:
        raise DatasetError("no scene of this split could be read")
    windows = WindowSet.concatenate(parts)
    windows.save(windows_path)
    counts_path.write_text(json.dumps(counts.to_json()) + "\n")
    return windows, counts


def _features_of(job: tuple[Path, Path, str, str, str]) -> str | None:
    folder, out, tracker, camera_motion, detector = job
    out.parent.mkdir(parents=True, exist_ok=True)
    done = subprocess.run([sys.executable, "-m", "vehicle_sdk", "features", str(folder), "--out", str(out), "--quiet",
                           "--tracker", tracker, "--camera-motion", camera_motion, "--detector", detector],
                          capture_output=True, text=True)
    if done.returncode != 0:
        return (done.stderr.strip().splitlines() or ["exit status %d" % done.returncode])[-1]
    return None


def cache_fits(path: Path, asked: dict[str, str]) -> bool:
    """Whether the feature cache at ``path`` exists and was made by the front end ``asked`` for.

    ``asked`` maps front-end stages (``tracker``, ``camera_motion``, ``detector``) to the names given on the command
    line; "auto" accepts whatever the front end chose. A cache whose meta does not say how it was made (written by
    :func:`vehicle_sdk.features.write_feature_cache` directly) is taken as it is; one that says otherwise is stale.
    """
    if not path.is_file():
        return False
    try:
        stages = read_feature_cache_meta(path).get("stages")
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return False
    if not isinstance(stages, dict):
        return True
    return all(name == "auto" or stages.get(stage) == name for stage, name in asked.items())


def compute_features(root: Path, scenes: list[str], features_dir: Path | None, progress: bool = True,
                     tracker: str = "auto", workers: int = 1, camera_motion: str = "none",
                     detector: str = "auto") -> dict[str, str]:
    """Run the vehicle SDK's front end (``python -m vehicle_sdk features``) on scenes without a cache that fits.

    One process per scene (``workers`` at a time), so a scene that fails is reported and the rest go on.
    ``tracker`` is the front end's ``--tracker`` ("bytetrack" links every scene's detections with our tracker,
    whatever ids the folder has); ``camera_motion`` its ``--camera-motion``; ``detector`` its ``--detector`` (a
    detector that runs on the pixels instead of the folder's boxes: the end-to-end path, with ByteTrack and the pose
    model). A cache made with other choices is made again (:func:`cache_fits`), so one folder's caches never mix
    front ends. Returns {scene: error text} for the failures.
    """
    asked = {"tracker": tracker, "camera_motion": camera_motion, "detector": detector}
    todo = [s for s in scenes if not cache_fits(feature_cache_path(features_dir, root, s), asked)]
    jobs = [(root / s, feature_cache_path(features_dir, root, s), tracker, camera_motion, detector) for s in todo]
    bar = tqdm(total=len(jobs), desc="features", unit="scene", disable=not progress)
    failures: dict[str, str] = {}
    with ThreadPoolExecutor(max(1, workers)) as pool:
        for scene, error in zip(todo, pool.map(_features_of, jobs)):
            bar.update()
            if error is not None:
                failures[scene] = error
    bar.close()
    return failures
