"""A simulated data set: recording folders split by scene into train / validation / test.

Layout under ``out`` (what :mod:`training.dataset` reads: recording folders side by side and a
``splits.json`` that fixes the split by scene)::

    splits.json                   {"train": [...], "val": [...], "test": [...]} scene folder names
    manifest.json                 options, scene seeds, per-scene people/devices/timings
    train_00000/ ...              one recording folder per scene
    val_00000/ ...
    test_00000/ ...

Scene seeds are derived from the data set seed, the split name and the scene number, so every
scene can be regenerated alone and the folder is the same whatever the worker count. A rerun into the same
folder keeps the scenes an interrupted run finished (their truth.json is written last).
"""

from __future__ import annotations

import json
import time
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

from tqdm import tqdm

from training.dataset import SPLITS
from training.sim.scene import GENERATOR, SceneOptions, simulate_scene


@dataclass(frozen=True)
class DatasetOptions:
    """How many scenes of what length, and from which seed."""

    seed: int = 0
    train: int = 200
    validation: int = 20
    test: int = 40
    seconds: float = 30.0
    workers: int = 1
    world: str = "studio"


def scene_seed(dataset_seed: int, split: str, index: int) -> int:
    """The seed of scene ``index`` of ``split`` (stable across runs, platforms and worker counts)."""
    return zlib.crc32(f"{dataset_seed}/{split}/{index}".encode()) ^ (dataset_seed << 32)


WORLDS = ("studio", "street")
"""The simulator's worlds: ``studio`` (training.sim's scene) and ``street`` (training.sim.street)."""


def simulate_world_scene(world: str, seed: int, seconds: float, folder: str | Path, people: int | None = None):  # noqa: ANN201
    """One scene of ``world`` into ``folder``; returns its summary (folder, people, devices, frames, timings_s)."""
    if world == "studio":
        return simulate_scene(SceneOptions(seed=seed, seconds=seconds, people=people), folder)
    if world == "street":
        from training.sim.street.scene import simulate_street_scene  # noqa: PLC0415

        return simulate_street_scene(seed, folder, people=people, seconds=seconds)
    raise ValueError(f"unknown world {world!r} (known: {', '.join(WORLDS)})")


def _made_before(split: str, index: int, seed: int, seconds: float, folder: Path) -> dict[str, object] | None:
    """The manifest entry of a scene an interrupted run already finished (truth.json is written last)."""
    truth_path = folder / "truth.json"
    if not truth_path.is_file():
        return None
    truth = json.loads(truth_path.read_text())
    simulation = truth.get("simulation", {})
    if simulation.get("seed") != seed or simulation.get("seconds") != seconds:
        return None
    frames = sum(1 for _ in (folder / "frames.csv").open()) - 1
    return {"split": split, "index": index, "seed": seed, "folder": folder.name, "people": len(truth["people"]),
            "devices": sorted(truth["devices"]), "frames": frames, "timings_s": {}, "resumed": True}


def _make(job: tuple[str, int, int, float, str, str]) -> dict[str, object]:
    split, index, seed, seconds, folder, world = job
    done = _made_before(split, index, seed, seconds, Path(folder))
    if done is not None:
        return done
    summary = simulate_world_scene(world, seed, seconds, folder)
    return {
        "split": split,
        "index": index,
        "seed": seed,
        "folder": Path(folder).name,
        "people": summary.people,
        "devices": summary.devices,
        "frames": summary.frames,
        "timings_s": {k: round(v, 3) for k, v in summary.timings_s.items()},
    }


def make_dataset(options: DatasetOptions, out: str | Path, progress: bool = True) -> dict[str, object]:
    """Generate every scene of ``options`` under ``out`` and write ``manifest.json``; returns it."""
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    counts = {"train": options.train, "val": options.validation, "test": options.test}
    jobs = [
        (split, index, scene_seed(options.seed, split, index), options.seconds, str(root / f"{split}_{index:05d}"), options.world)
        for split in SPLITS
        for index in range(counts[split])
    ]
    started = time.perf_counter()
    scenes: list[dict[str, object]] = []
    bar = tqdm(total=len(jobs), unit="scene", disable=not progress, desc="simulating")
    if options.workers > 1:
        with ProcessPoolExecutor(options.workers) as pool:
            for result in pool.map(_make, jobs):
                scenes.append(result)
                bar.update()
    else:
        for job in jobs:
            scenes.append(_make(job))
            bar.update()
    bar.close()
    wall_s = time.perf_counter() - started
    splits = {split: [str(s["folder"]) for s in scenes if s["split"] == split] for split in SPLITS}
    (root / "splits.json").write_text(json.dumps(splits, indent=1) + "\n")
    manifest = {
        "generator": GENERATOR if options.world == "studio" else f"training.sim/{options.world}",
        "world": options.world,
        "simulated": True,
        "options": asdict(options),
        "splits": splits,
        "scenes": scenes,
        "wall_s": round(wall_s, 1),
        "scene_seconds_total": round(sum(float(s["frames"]) for s in scenes) / 30.0, 1),
    }
    (root / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest
