"""What ``python -m training windows|train|evaluate|export|ensemble`` do, as plain functions over paths.

All results written here are on simulated data and say so.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from shared_proto.imu.filters import DEFAULT_CUTOFF_HZ
from tqdm import tqdm
from vehicle_sdk.encoders import read_card
from vehicle_sdk.evaluation import AccuracyTable, format_table
from vehicle_sdk.matching.fusion import fuse

from training.augment import AugmentConfig
from training.baselines import orientation_cnn
from training.baselines.flow_regression import train_flow_regression
from training.baselines.handcrafted import METHODS as HANDCRAFTED_METHODS
from training.baselines.physics import PHYSICS_LABEL, physics_cue
from training.config import EncoderConfig, TrainConfig, WindowConfig
from training.dataset import SPLITS, compute_features, feature_cache_path, load_split, scene_split
from training.ensemble import build_ensemble
from training.evaluation import random_guess, score
from training.export import export, git_commit
from training.fusion import FUSED_LABEL
from training.segments import SegmentCounts
from training.train import Checkpoint, evaluate_torch, torch_distances, train
from training.windows import WindowSet

# Above it the 100 Hz pipeline's low-pass passes practically everything (Nyquist is 50 Hz).
NO_LOW_PASS_CUTOFF_HZ = 45.0
WINDOW_ABLATION_FRAMES = (100, 150, 180, 200)
# Cutting person crops decodes every video (seconds per scene); baseline 5's 20 000 training pairs
# need only a part of the training scenes.
ORIENTATION_TRAIN_SCENES = 16


@dataclass(frozen=True)
class DataPaths:
    """Where recordings, their vehicle-SDK feature caches and the window cache live."""

    recordings: Path
    features: Path | None
    cache: Path


def load_splits(
    paths: DataPaths, window: WindowConfig, cutoff_hz: float = DEFAULT_CUTOFF_HZ, which: tuple[str, ...] = SPLITS,
    progress: bool = True,
) -> dict[str, tuple[WindowSet, SegmentCounts]]:
    """The window set and counts of each split, by scene."""
    split = scene_split(paths.recordings)
    return {
        name: load_split(paths.recordings, split[name], paths.features, paths.cache, window, cutoff_hz, progress,
                         allow_missing=True)
        for name in which
    }


def run_features(paths: DataPaths, progress: bool = True, tracker: str = "auto", workers: int = 1,
                 camera_motion: str = "none", detector: str = "auto") -> dict[str, object]:
    """Feature caches for every scene that lacks one, through the vehicle SDK; failures listed."""
    split = scene_split(paths.recordings)
    scenes = [s for name in SPLITS for s in split[name]]
    started = time.monotonic()
    failures = compute_features(paths.recordings, scenes, paths.features, progress, tracker, workers, camera_motion,
                                detector)
    return {"scenes": len(scenes), "failed": failures, "seconds": round(time.monotonic() - started, 1)}


def describe_windows(paths: DataPaths, window: WindowConfig, progress: bool = True) -> dict[str, object]:
    """Scenes, windows, samples and exclusions per split."""
    split = scene_split(paths.recordings)
    out: dict[str, object] = {}
    for name, (windows, counts) in load_splits(paths, window, progress=progress).items():
        out[name] = {"scenes": len(split[name]), "samples_by_candidates": _samples_by_n(windows), **counts.to_json()}
    return out


def _samples_by_n(windows: WindowSet) -> dict[str, int]:
    table = score(windows, [[0.0] * len(windows.candidate_tracks(q)) for q in range(windows.sample_count)])
    return {**table.total, "1": table.single_candidate_excluded}


def training_provenance(paths: DataPaths, counts: dict[str, SegmentCounts], seconds: float | None = None) -> dict[str, object]:
    """The model card's ``training`` section."""
    split = scene_split(paths.recordings)
    return {
        "data": f"simulated scenes from training.sim under {paths.recordings}",
        "simulated": True,
        "commit": git_commit(Path(__file__).resolve().parents[3]),
        "scenes": {name: len(split[name]) for name in SPLITS},
        "counts": {name: c.to_json() for name, c in counts.items()},
        "train_seconds": seconds,
    }


def run_train(
    paths: DataPaths, out_dir: Path, window: WindowConfig, encoder: EncoderConfig, config: TrainConfig,
    augment: AugmentConfig, cutoff_hz: float = DEFAULT_CUTOFF_HZ, progress: bool = True,
) -> dict[str, object]:
    """Train on the train split, select on val; returns a summary (also written as ``summary.json``)."""
    data = load_splits(paths, window, cutoff_hz, ("train", "val"), progress)
    (train_windows, train_counts), (val_windows, val_counts) = data["train"], data["val"]
    provenance = training_provenance(paths, {"train": train_counts, "val": val_counts})
    result = train(train_windows, val_windows, out_dir, window, encoder, config, augment,
                   {"training": provenance, "cutoff_hz": cutoff_hz}, progress)
    summary = {
        "checkpoint": str(result.checkpoint),
        "best_epoch": result.best_epoch,
        "val": result.best_val.to_json(),
        "train_seconds": result.seconds,
        "epochs": len(result.history),
        "budget": None if result.plan is None else result.plan.to_json(),
        "stopped_for_budget": result.stopped_for_budget,
        "train_samples": int(train_windows.sample_count),
        "simulated": True,
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def run_evaluate(
    paths: DataPaths, checkpoint_path: Path, baselines: bool, ablations: tuple[str, ...], ablation_epochs: int,
    baseline_epochs: int = 10, progress: bool = True, other_worlds: tuple[DataPaths, ...] = (),
) -> tuple[str, dict[str, object]]:
    """Table II on the test split for the model and the baselines, plus the requested ablations.

    Baselines 5 and 6 are trained on the train split for ``baseline_epochs`` passes first. Each of
    ``other_worlds`` (recordings of a world the checkpoint was not trained on) gets the same table on its own test
    split, with the same trained model and baselines: the cross-world figure that chooses models.
    Returns (markdown, JSON-ready results).
    """
    checkpoint = Checkpoint.load(checkpoint_path)
    cutoff = float(checkpoint.extra.get("cutoff_hz", DEFAULT_CUTOFF_HZ))
    # The train split is only needed to train baselines 5 and 6: a held-out test set can be scored alone.
    data = load_splits(paths, checkpoint.window, cutoff, ("train", "test") if baselines else ("test",), progress)
    test_windows = data["test"][0]
    trained: dict[str, object] = {}
    if baselines:
        train_windows = data["train"][0]
        trained["6) 2D optical flow (IMU regressed to flow)"] = train_flow_regression(
            train_windows, checkpoint.window, checkpoint.encoder, replace(checkpoint.train, epochs=baseline_epochs),
            progress=progress)
        trained[orientation_cnn.LABEL] = _orientation_baseline(paths, train_windows, baseline_epochs, progress)

    def table(windows: WindowSet) -> dict[str, AccuracyTable]:
        rows: dict[str, AccuracyTable] = {"random guess": random_guess(windows)}
        physics = physics_cue(windows)
        if baselines:
            rows.update({name: score(windows, method(windows)) for name, method in HANDCRAFTED_METHODS.items()})
            rows[PHYSICS_LABEL] = score(windows, physics)
            rows.update({name: score(windows, method.distances(windows)) for name, method in trained.items()})  # type: ignore[attr-defined]
        ours = torch_distances(checkpoint.imu_encoder, checkpoint.visual_encoder, windows, checkpoint.normalisation,
                               checkpoint.distance_rule)
        rows["ours (torch fp32)"] = score(windows, ours)
        rows[FUSED_LABEL] = score(windows, fuse(ours, physics))
        return rows

    rows = table(test_windows)
    counts = data["test"][1]
    text = (
        f"### Table II layout (SIMULATED test split: {len(scene_split(paths.recordings)['test'])} scenes, "
        f"{sum(rows['random guess'].total.values())} samples with N ≥ 2)\n\n" + format_table(rows)
        + f"\nExcluded and counted: {json.dumps(counts.to_json())}\n"
    )
    results: dict[str, object] = {"simulated": True, "table": {name: t.to_json() for name, t in rows.items()},
                                  "test_counts": data["test"][1].to_json()}
    for world in other_worlds:
        world_windows, world_counts = load_splits(world, checkpoint.window, cutoff, ("test",), progress)["test"]
        world_rows = table(world_windows)
        text += (f"\n### Cross-world (SIMULATED): trained on {paths.recordings}, tested on the test split of "
                 f"{world.recordings} ({sum(world_rows['random guess'].total.values())} samples with N ≥ 2)\n\n"
                 + format_table(world_rows) + f"\nExcluded and counted: {json.dumps(world_counts.to_json())}\n")
        results.setdefault("cross_world", {})[str(world.recordings)] = {  # type: ignore[union-attr]
            "table": {name: t.to_json() for name, t in world_rows.items()}, "test_counts": world_counts.to_json()}
    for ablation in ablations:
        ablation_rows = _ablation(paths, checkpoint, ablation, ablation_epochs, progress)
        text += f"\n### Ablation: {ablation} (each row retrained for {ablation_epochs} epochs, simulated test split)\n\n"
        text += format_table(ablation_rows)
        results[f"ablation_{ablation}"] = {name: t.to_json() for name, t in ablation_rows.items()}
    return text, results


def _orientation_baseline(
    paths: DataPaths, train_windows: WindowSet, epochs: int, progress: bool
) -> orientation_cnn.OrientationBaseline:
    split = scene_split(paths.recordings)
    with_features = [s for s in split["train"] + split["test"]
                     if feature_cache_path(paths.features, paths.recordings, s).is_file()]
    wanted = [s for s in with_features if s in split["train"]][:ORIENTATION_TRAIN_SCENES]
    wanted += [s for s in with_features if s in split["test"]]
    crops = {
        scene: orientation_cnn.load_scene_crops(
            paths.recordings / scene, feature_cache_path(paths.features, paths.recordings, scene), paths.cache / "crops", scene
        )
        for scene in tqdm(wanted, desc="crops", unit="scene", disable=not progress, leave=False)
    }
    return orientation_cnn.train_orientation(train_windows, crops, epochs=epochs, progress=progress)


def _ablation(paths: DataPaths, checkpoint: Checkpoint, ablation: str, epochs: int, progress: bool) -> dict[str, AccuracyTable]:
    config = replace(checkpoint.train, epochs=epochs)
    rows: dict[str, AccuracyTable] = {}
    if ablation == "window":
        settings = [(f"T = {frames} frames", replace(checkpoint.window, frames=frames), DEFAULT_CUTOFF_HZ)
                    for frames in WINDOW_ABLATION_FRAMES]
    elif ablation == "lowpass":
        settings = [(f"low-pass {DEFAULT_CUTOFF_HZ:g} Hz (a_LPF, ω_LPF)", checkpoint.window, DEFAULT_CUTOFF_HZ),
                    (f"no low-pass (cut-off {NO_LOW_PASS_CUTOFF_HZ:g} Hz) (a, ω)", checkpoint.window, NO_LOW_PASS_CUTOFF_HZ)]
    else:
        raise ValueError(f"unknown ablation {ablation!r} (window, lowpass)")
    for name, window, cutoff in settings:
        data = load_splits(paths, window, cutoff, SPLITS, progress)
        out_dir = paths.cache / "ablations" / f"{ablation}-{window.frames}-{cutoff:g}"
        result = train(data["train"][0], data["val"][0], out_dir, window, checkpoint.encoder, config,
                       AugmentConfig(), {"cutoff_hz": cutoff}, progress)
        trained = Checkpoint.load(result.checkpoint)
        rows[name] = evaluate_torch(trained.imu_encoder, trained.visual_encoder, data["test"][0], trained.normalisation,
                                    trained.distance_rule)
    return rows


def run_export(paths: DataPaths, checkpoint_path: Path, out_dir: Path, progress: bool = True) -> dict:
    """Export fp32 + int8 into ``out_dir`` with a card measured on the test split."""
    checkpoint = Checkpoint.load(checkpoint_path)
    cutoff = float(checkpoint.extra.get("cutoff_hz", DEFAULT_CUTOFF_HZ))
    test_windows, test_counts = load_splits(paths, checkpoint.window, cutoff, ("test",), progress)["test"]
    training = dict(checkpoint.extra.get("training", {}))
    training.setdefault("data", "simulated")
    training.setdefault("simulated", True)
    training.setdefault("commit", "unknown")
    training["checkpoint_epoch"] = checkpoint.extra.get("epoch")
    # best.pt is written before training ends; the run's summary.json beside it knows how long it took.
    run_summary = checkpoint_path.parent / "summary.json"
    if training.get("train_seconds") is None and run_summary.is_file():
        training["train_seconds"] = json.loads(run_summary.read_text()).get("train_seconds")
    training["train_config"] = asdict(checkpoint.train)
    training["test_counts"] = test_counts.to_json()
    started = time.monotonic()
    card = export(checkpoint_path, out_dir, test_windows, training)
    card["export_seconds"] = time.monotonic() - started
    return card


def run_ensemble(paths: DataPaths, members: list[Path], out_dir: Path, progress: bool = True) -> dict:
    """Join exported ``members`` into ``out_dir`` with an ensemble card measured on the test split."""
    test_windows, test_counts = load_splits(paths, WindowConfig.from_card(read_card(members[0])), DEFAULT_CUTOFF_HZ,
                                            ("test",), progress)["test"]
    scenes = len(scene_split(paths.recordings)["test"])
    return build_ensemble(members, out_dir, test_windows,
                          f"simulated test split of {paths.recordings}; test scenes: {scenes}; counts {test_counts.to_json()}")
