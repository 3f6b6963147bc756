"""The exported encoders (``models/``, what the vehicle runs) on each world's test split, alone and fused with the
physics cue, beside the baselines.

    .venv/bin/python benchmarks/exported_cross_world.py --models models \\
        --world street=/work/cache/worlds/street-test --world studio=/work/cache/worlds/studio-test \\
        --cache /work/cache/worlds/exported --report /work/cache/worlds/exported/report.md

Each ``--world NAME=FOLDER`` is a simulated data set of one world (``python -m training.sim dataset --world NAME``;
its test split is scored). Features are made first where missing, through **our own ByteTrack** (recorded ids never
trusted; carriers by overlap) with ``--camera-motion`` (default ``none``, as the committed models were trained). The
committed models were trained on studio-world scenes only, so on every other world their figure is a
leave-one-world-out one. Everything is SIMULATED.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from training.baselines.handcrafted import METHODS
from training.baselines.physics import PHYSICS_LABEL, physics_cue
from training.commands import DataPaths, load_splits
from training.config import WindowConfig
from training.ensemble import exported_distances
from training.evaluation import random_guess, score
from training.fusion import FUSED_LABEL
from vehicle_sdk.encoders import PRECISIONS, read_card
from vehicle_sdk.ensemble import ENSEMBLE_FORMAT, read_models_card
from vehicle_sdk.evaluation import AccuracyTable
from vehicle_sdk.matching.fusion import fuse

from cross_world import finish_report, front_end, world_section  # benchmarks/, beside this file


def window_config(models: Path) -> WindowConfig:
    """The window the models folder was trained on (an ensemble's members share one)."""
    card = read_models_card(models)
    member = models / card["members"][0] if card.get("format") == ENSEMBLE_FORMAT else models
    return WindowConfig.from_card(read_card(member))


def world_rows(paths: DataPaths, models: Path, precision: str) -> tuple[dict[str, AccuracyTable], dict[str, object]]:
    """Random guess, baselines 1–4 and 7, the exported models and their fusion with the cue, on the test split."""
    windows, counts = load_splits(paths, window_config(models), progress=False, which=("test",))["test"]
    physics = physics_cue(windows)
    ours = exported_distances(models, windows, precision)
    rows = {"random guess": random_guess(windows)}
    rows.update({name: score(windows, method(windows)) for name, method in METHODS.items()})
    rows[PHYSICS_LABEL] = score(windows, physics)
    rows[f"ours ({models.name}, {precision})"] = score(windows, ours)
    rows[f"{FUSED_LABEL} ({models.name}, {precision})"] = score(windows, fuse(ours, physics))
    return rows, counts.to_json()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, default=Path("models"), help="exported models folder (default models)")
    parser.add_argument("--world", action="append", required=True, metavar="NAME=FOLDER", help="one world's data set")
    parser.add_argument("--cache", type=Path, required=True, help="window cache (outside the repository)")
    parser.add_argument("--precision", choices=PRECISIONS, default="int8", help="encoder files to run (default int8)")
    parser.add_argument("--camera-motion", choices=["none", "subtract-background"], default="none",
                        help="the front end's --camera-motion for caches still to make (default none)")
    parser.add_argument("--workers", type=int, default=1, help="scenes through the front end at once")
    parser.add_argument("--report", type=Path, default=None, help="markdown report (and .json beside)")
    args = parser.parse_args()
    worlds = {name: Path(folder) for name, folder in (item.split("=", 1) for item in args.world)}
    started = time.perf_counter()
    text = f"# Exported models `{args.models}` across worlds (SIMULATED)\n\n"
    results: dict[str, object] = {"simulated": True, "models": str(args.models), "precision": args.precision}
    for name, folder in worlds.items():
        front_end(folder, args.camera_motion, args.workers)
        section, results[name] = world_section(name, folder, *world_rows(DataPaths(folder, None, args.cache),
                                                                         args.models, args.precision))
        text += section
    finish_report(text, results, started, args.report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
