"""Cross-world accuracy: train without a world, test on it (leave-one-world-out), beside in-world.

    .venv/bin/python benchmarks/cross_world.py --world studio=/work/cache/worlds/studio \
        --world street=/work/cache/worlds/street --runs /work/cache/worlds/runs --budget-minutes 12 \
        --report /work/cache/worlds/runs/cross_world.md

Each ``--world NAME=FOLDER`` is a simulated data set of one world (``python -m training.sim dataset --world NAME``).
1. Feature caches for every scene through the vehicle SDK with **our own ByteTrack** (``python -m training features
   --tracker bytetrack``): recorded ids are never trusted, carriers are found by overlap (``vehicle_sdk.track_truth``);
   the background's flow is taken out of each person's (``--camera-motion``, default ``subtract-background``).
2. Models: one trained on all worlds (``all``), and for each world one trained without it (``without-NAME``),
   each ``python -m training train`` with ``--budget-minutes`` and the train arguments given (a run folder that
   already has ``best.pt`` is reused). A union of worlds is a folder of links with its own ``splits.json``.
3. Scores on each world's test split: random guess, baselines 1–4, baseline 7 (the physics cue), and ours —
   ``in-world`` (the ``all`` model) and ``leave-one-world-out`` (the model that never saw that world) — each alone
   and fused with the physics cue (``vehicle_sdk.matching.fusion``, as the engine fuses): at the fixed weight, and at the weight fitted on the
   validation splits of the worlds that model was trained on.
Everything is SIMULATED.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from training.baselines.handcrafted import METHODS
from training.baselines.physics import PHYSICS_LABEL, physics_cue
from training.commands import DataPaths, load_splits
from training.dataset import SPLITS, scene_split
from training.evaluation import random_guess, score
from training.fusion import FUSED_LABEL, fit_weight
from training.train import Checkpoint, torch_distances
from training.windows import WindowSet
from vehicle_sdk.evaluation import AccuracyTable, format_table
from vehicle_sdk.matching.fusion import fuse


def _run(command: list[str]) -> None:
    print("$", " ".join(command), flush=True)
    subprocess.run(command, check=True)


def union_root(out: Path, worlds: dict[str, Path]) -> Path:
    """A folder linking ``worlds`` side by side with one splits.json naming every scene as WORLD/scene."""
    if len(worlds) == 1:
        return next(iter(worlds.values()))
    out.mkdir(parents=True, exist_ok=True)
    splits: dict[str, list[str]] = {name: [] for name in SPLITS}
    for name, folder in worlds.items():
        link = out / name
        if not link.exists():
            link.symlink_to(folder.resolve(), target_is_directory=True)
        for split, scenes in scene_split(folder).items():
            splits[split] += [f"{name}/{scene}" for scene in scenes]
    (out / "splits.json").write_text(json.dumps(splits, indent=1) + "\n")
    return out


def front_end(folder: Path, camera_motion: str, workers: int) -> None:
    """Feature caches for every scene of ``folder`` that lacks one, through our own ByteTrack."""
    _run([sys.executable, "-m", "training", "features", "--recordings", str(folder), "--tracker", "bytetrack",
          "--camera-motion", camera_motion, "--workers", str(workers), "--quiet"])


def world_section(name: str, folder: Path, rows: dict[str, AccuracyTable], counts: dict[str, object]
                  ) -> tuple[str, dict[str, object]]:
    """One world's markdown section and its JSON entry."""
    text = f"## Test split of world `{name}` ({folder})\n\n" + format_table(rows)
    text += f"\nExcluded and counted: {json.dumps(counts)}\n\n"
    return text, {"table": {row: table.to_json() for row, table in rows.items()}, "counts": counts}


def finish_report(text: str, results: dict[str, object], started: float, report: Path | None) -> None:
    """Print the report with its wall time; write it (and its JSON beside) when ``report`` is given."""
    text += f"Wall time {time.perf_counter() - started:.0f} s.\n"
    print(text)
    if report is not None:
        report.parent.mkdir(parents=True, exist_ok=True)
        report.write_text(text)
        report.with_suffix(".json").write_text(json.dumps(results, indent=1) + "\n")


def _train(root: Path, run: Path, budget_minutes: float, extra: list[str], threads: int) -> Path:
    checkpoint = run / "best.pt"
    if not checkpoint.is_file():
        _run([sys.executable, "-m", "training", "train", "--recordings", str(root), "--out", str(run), "--quiet",
              "--budget-minutes", str(budget_minutes), "--threads", str(threads), *extra])
    return checkpoint


def camera_moving(windows: WindowSet, root: Path) -> np.ndarray:
    """bool [Q]: the sample's window starts while the vehicle still drives (truth.json camera.moving_frames)."""
    moving_frames: dict[str, int] = {}
    for scene in set(windows.window_scene.tolist()):
        camera = json.loads((root / scene / "truth.json").read_text())["simulation"]["camera"]
        moving_frames[scene] = int(camera.get("moving_frames", 0))
    window = windows.sample_window
    return np.array([windows.window_start_frame[w] < moving_frames[windows.window_scene[w]] for w in window], bool)


def fitted_weight(checkpoint_path: Path, folders: list[Path], cache: Path) -> float:
    """The fusion weight fitted on the validation splits of ``folders`` (the worlds the checkpoint trained on)."""
    checkpoint = Checkpoint.load(checkpoint_path)
    parts = []
    for folder in folders:
        windows, _ = load_splits(DataPaths(folder, None, cache), checkpoint.window, progress=False, which=("val",))["val"]
        ours = torch_distances(checkpoint.imu_encoder, checkpoint.visual_encoder, windows, checkpoint.normalisation,
                               checkpoint.distance_rule)
        parts.append((windows, ours, physics_cue(windows)))
    return fit_weight(parts)


def world_rows(paths: DataPaths, checkpoints: dict[str, Path], weights: dict[str, float],
               sensitivity: tuple[float, ...] = ()) -> tuple[dict[str, AccuracyTable], dict[str, object]]:
    """Rows for one world's test split: baselines, and ours under each named checkpoint (alone, fused with the cue at
    the fixed weight, at the weight ``weights`` fitted for it, and at each ``sensitivity`` weight); with a moving
    camera in some windows, ours and the physics cue again on the moving and the still windows apart."""
    loaded = {label: Checkpoint.load(path) for label, path in checkpoints.items()}
    windows, counts = load_splits(paths, next(iter(loaded.values())).window, progress=False, which=("test",))["test"]
    physics = physics_cue(windows)
    ours = {label: torch_distances(c.imu_encoder, c.visual_encoder, windows, c.normalisation, c.distance_rule)
            for label, c in loaded.items()}
    rows: dict[str, AccuracyTable] = {"random guess": random_guess(windows)}
    rows.update({name: score(windows, method(windows)) for name, method in METHODS.items()})
    rows.update(_rows(windows, physics, ours, weights, sensitivity))
    moving = camera_moving(windows, paths.recordings)
    if moving.any() and (~moving).any():
        for label, keep in (("camera moving", moving), ("camera still", ~moving)):
            kept = np.flatnonzero(keep)
            subset = {name: [distances[q] for q in kept] for name, distances in ours.items()}
            rows.update({f"{name} [{label}]": table for name, table in
                         _rows(windows.subset_samples(keep), [physics[q] for q in kept], subset, weights).items()})
    return rows, counts.to_json()


def _rows(windows: WindowSet, physics: list[np.ndarray], ours: dict[str, list[np.ndarray]], weights: dict[str, float],
          sensitivity: tuple[float, ...] = ()) -> dict[str, AccuracyTable]:
    """The physics cue, and per checkpoint label ours alone and fused, from distances [N_q] per sample of ``windows``."""
    rows = {PHYSICS_LABEL: score(windows, physics)}
    for label, distances in ours.items():
        rows[f"ours, {label}"] = score(windows, distances)
        rows[f"{FUSED_LABEL}, {label}"] = score(windows, fuse(distances, physics))
        rows[f"{FUSED_LABEL} at weight {weights[label]:g} (fitted on its training worlds' validation), {label}"] = \
            score(windows, fuse(distances, physics, weights[label]))
        for weight in sensitivity:
            rows[f"{FUSED_LABEL} at weight {weight:g} (sensitivity on this test split, not for choosing), {label}"] = \
                score(windows, fuse(distances, physics, weight))
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", action="append", required=True, metavar="NAME=FOLDER", help="one world's data set")
    parser.add_argument("--runs", type=Path, required=True, help="where run folders and unions go (outside the repository)")
    parser.add_argument("--budget-minutes", type=float, default=12.0, help="training budget of each model")
    parser.add_argument("--train-args", default="--negatives window --distance in-view",
                        help="extra arguments for python -m training train (one string)")
    parser.add_argument("--workers", type=int, default=2, help="scenes through the front end at once")
    parser.add_argument("--camera-motion", choices=["none", "subtract-background"], default="subtract-background",
                        help="the front end's --camera-motion (a cache made with another mode is made again)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads while training")
    parser.add_argument("--sensitivity", type=float, nargs="*", default=[], metavar="WEIGHT",
                        help="also fuse at these weights on each test split (how the figure moves; never for choosing)")
    parser.add_argument("--report", type=Path, default=None, help="markdown report (and .json beside)")
    args = parser.parse_args()
    worlds = {name: Path(folder) for name, folder in (item.split("=", 1) for item in args.world)}
    started = time.perf_counter()
    for folder in worlds.values():
        front_end(folder, args.camera_motion, args.workers)
    extra = args.train_args.split()
    runs = {"all": _train(union_root(args.runs / "union-all", worlds), args.runs / "all", args.budget_minutes, extra, args.threads)}
    trained_on = {"all": list(worlds.values())}
    if len(worlds) > 1:
        for held_out in worlds:
            others = {n: f for n, f in worlds.items() if n != held_out}
            root = union_root(args.runs / f"union-without-{held_out}", others)
            runs[f"without-{held_out}"] = _train(root, args.runs / f"without-{held_out}", args.budget_minutes, extra, args.threads)
            trained_on[f"without-{held_out}"] = list(others.values())
    fitted = {run: fitted_weight(path, trained_on[run], args.runs / "windows") for run, path in runs.items()}
    text = "# Cross-world accuracy (SIMULATED)\n\n"
    text += f"Fusion weights fitted on the validation splits of each model's training worlds: {json.dumps(fitted)}\n\n"
    results: dict[str, object] = {"simulated": True, "train_args": extra, "budget_minutes": args.budget_minutes,
                                  "fitted_fusion_weights": fitted}
    for name, folder in worlds.items():
        checkpoints = {"in-world (trained on all worlds)": runs["all"]}
        weights = {"in-world (trained on all worlds)": fitted["all"]}
        if f"without-{name}" in runs:
            checkpoints["leave-one-world-out (never saw this world)"] = runs[f"without-{name}"]
            weights["leave-one-world-out (never saw this world)"] = fitted[f"without-{name}"]
        section, results[name] = world_section(name, folder, *world_rows(DataPaths(folder, None, args.runs / "windows"),
                                                                         checkpoints, weights, tuple(args.sensitivity)))
        text += section
    finish_report(text, results, started, args.report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
