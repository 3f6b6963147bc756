"""What the vehicle's front end costs or buys: the same test scenes through our usual front end and through variants of
it, decided by the committed models as ``locate`` runs them (issue #20: "through our own ByteTrack on detector-like
boxes: within 3 points of the same scenes with true ids"; the working size for far people).

The usual front end is the folder's ``features.npz``: the detector-like boxes linked by our ByteTrack at the paper's
691x389 (made first where missing, as ``benchmarks/cross_world.py`` makes them). Each ``--variant`` is a copy of every
test scene under ``--out/VARIANT`` (links to the folder's files, its own ``detections.txt`` or ``features.npz``):

- ``true-ids``: the same detector-like boxes, each given the identity of the person it covers (greedy IoU ≥ 0.5 per
  frame against ``truth.json``'s identity boxes, else the recorded ids), its id-less false positives dropped, the
  ids kept (``--tracker recorded``). The boxes' jitter, misses and truncation stay; only the linking is perfect.
- ``OPTION=VALUE[,OPTION=VALUE...]`` of ``features``' ``working-size``, ``flow-preset``, ``flow-scale`` and
  ``flow-scale-below``: our ByteTrack as usual, every stage at another size, the dense flow with another DIS preset,
  computed on frames enlarged S times, or enlarged only around people shorter than PX.

Each is scored with the cue fused and ``models/matching.json``'s calibration (as ``benchmarks/vehicle_cross_world.py``
scores the committed row), plus each method's nearest candidate alone. The windows scored can differ: a window
counts where the carrier is tracked in it.

    .venv/bin/python benchmarks/front_end_variants.py --world studio=/work/cache/worlds/studio \\
        --world street=/work/cache/worlds/street-test,/work/cache/worlds/street-test2 \\
        --variant true-ids --variant working-size=1280x720 --variant flow-preset=fast --variant flow-scale=2 \\
        --variant flow-scale=2,flow-scale-below=150 --out /work/cache/worlds/variants \\
        --report /work/cache/worlds/variants/report.md

SIMULATED.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections import Counter
from dataclasses import asdict
from pathlib import Path

import numpy as np
from tqdm import tqdm
from vehicle_sdk.boxes import pairwise_iou
from vehicle_sdk.engine import read_calibration
from vehicle_sdk.perception.recording import Recording, read_mot_detections, write_mot_detections
from vehicle_sdk.perception.track_metrics import MIN_IOU, greedy_pairs
from vehicle_sdk.perception.types import Detections
from vehicle_sdk.vehicle import RunningMode, Vehicle, VehicleOptions

from cross_world import finish_report, front_end  # benchmarks/, beside this file
from vehicle_cross_world import _cell, figures, located, nearest_alone

USUAL = "ours (ByteTrack, 691x389)"
OPTIONS = {"working-size", "flow-preset", "flow-scale", "flow-scale-below"}
"""The ``features`` options a variant may set."""


def with_true_ids(detections: dict[int, Detections], identities: dict[int, Detections]) -> dict[int, Detections]:
    """Each frame's detector boxes given the identity of the identity box they overlap most (greedy, IoU ≥
    ``MIN_IOU``); boxes that cover nobody (false positives) are dropped."""
    out = {}
    for frame, found in detections.items():
        people = identities.get(frame)
        if people is None or not len(people.track_id) or not len(found.track_id):
            continue
        pairs = greedy_pairs(pairwise_iou(found.xyxy_px, people.xyxy_px), MIN_IOU)
        if not pairs:
            continue
        rows = np.array([row for row, _ in pairs])
        ids = np.array([people.track_id[column] for _, column in pairs], dtype=np.int64)
        out[frame] = Detections(found.xyxy_px[rows], found.confidence[rows], ids, found.shoulders_px[rows])
    return out


def variant_copy(scene: Path, out: Path, variant: str) -> Path:
    """The copy of ``scene`` under ``out/variant`` with that variant's features (made once)."""
    copy = out / variant / scene.parent.name / scene.name
    if (copy / "features.npz").is_file():
        return copy
    copy.mkdir(parents=True, exist_ok=True)
    true_ids = variant == "true-ids"
    own = {"features.npz"} | ({"detections.txt"} if true_ids else set())
    for entry in scene.iterdir():
        if entry.name not in own and entry.suffix != ".jsonl" and not (copy / entry.name).exists():
            os.symlink(entry.resolve(), copy / entry.name)
    command = [sys.executable, "-m", "vehicle_sdk", "features", str(copy), "--camera-motion", "none", "--quiet"]
    if true_ids:
        frames = Recording.open(scene).frame_count
        rejected: Counter = Counter()
        truth = json.loads((scene / "truth.json").read_text())
        identities = read_mot_detections(scene / str(truth.get("identity_boxes", "detections.txt")), frames, rejected)
        detections = read_mot_detections(scene / "detections.txt", frames, rejected)
        write_mot_detections(copy / "detections.txt", with_true_ids(detections, identities))
        command += ["--tracker", "recorded"]
    else:
        command += ["--tracker", "bytetrack"]
        for option, value in (part.split("=", 1) for part in variant.split(",")):
            command += [f"--{option}", value]
    subprocess.run(command, check=True, capture_output=True)
    return copy


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, default=Path("models"), help="exported models folder (default models)")
    parser.add_argument("--world", action="append", required=True, metavar="NAME=FOLDER[,FOLDER...]",
                        help="one world's data set(s); their test_* scenes are scored")
    parser.add_argument("--variant", action="append", required=True,
                        metavar="true-ids|OPTION=VALUE[,OPTION=VALUE...]",
                        help="a front-end variant to score beside the usual one")
    parser.add_argument("--out", type=Path, required=True, help="folder for the variants' copies (outside the repository)")
    parser.add_argument("--report", type=Path, default=None, help="markdown report (and .json beside)")
    args = parser.parse_args()
    for variant in args.variant:
        options = [part.split("=", 1)[0] for part in variant.split(",")]
        if variant != "true-ids" and not (all("=" in part for part in variant.split(",")) and set(options) <= OPTIONS):
            parser.error(f"unknown variant {variant!r}: true-ids, or OPTION=VALUE of {', '.join(sorted(OPTIONS))}")
    started = time.perf_counter()
    calibration = read_calibration(args.models)
    if calibration is None:
        parser.error(f"{args.models} has no usable matching.json")
    vehicle = Vehicle.create_from_options(VehicleOptions(models=args.models, running_mode=RunningMode.OFFLINE,
                                                         physics_fusion=calibration.fusion is not None))
    text = (f"# The front end's variants, models `{args.models}` as committed (SIMULATED)\n\n"
            "| test world | front end | scenes | mean N=2..5 fused | pooled N ≥ 2 | (window, phone) pairs scored, share "
            "with ≥ 6 candidates | encoders alone | cue alone | match coverage | "
            "match accuracy | rider-absent rides fooled | not_visible with the rider in view | phones with a correct "
            "match |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    results: dict[str, object] = {"simulated": True, "models": str(args.models), "rows": {}}
    for name, folders in ((n, [Path(f) for f in fs.split(",")]) for n, fs in (w.split("=", 1) for w in args.world)):
        for folder in folders:
            front_end(folder, "none", 1)
        scenes = sorted(p for f in folders for p in f.glob("test_*"))
        for label in (USUAL, *args.variant):
            chosen = scenes if label == USUAL else [
                variant_copy(s, args.out, label) for s in tqdm(scenes, desc=f"{name} {label}", unit="scene", leave=False)]
            decided = located(vehicle, chosen, f"{name} {label}")
            row = figures(decided, calibration.evidence, calibration.fusion)
            alone = {part: nearest_alone(decided, part) for part in ("learned_distances", "physics_distances")}
            results["rows"][f"{name} / {label}"] = {**asdict(row), **alone}
            text += (f"| {name} | {label} | {len(chosen)} | {_cell(row.mean_n2_to_n5)} | {_cell(row.pooled)} | "
                     f"{row.scored_pairs}, {row.share_six_or_more_candidates:.2f} | "
                     f"{_cell(alone['learned_distances'])} | {_cell(alone['physics_distances'])} | "
                     f"{row.match_coverage:.3f} | {_cell(row.match_accuracy)} | {row.absent_rides_fooled:.3f} | "
                     f"{row.not_visible_in_view:.3f} | {row.phones_matched} of {row.phones} |\n")
    finish_report(text + "\n", results, started, args.report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
