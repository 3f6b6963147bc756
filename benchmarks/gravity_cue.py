"""What the phone's gravity estimate would buy the physics cue, before it is on the wire (issue #20 item 4).

The cue today takes the vertical as each window's first principal axis of acceleration
(``vehicle_sdk.matching.physics.dominant_axis_acceleration``): the wire carries device-frame user acceleration and
rotation rate, no gravity. The simulated recordings' ``imu/*.csv`` also hold Core Motion's ``gravity`` (the phone's
own, slightly wrong, estimate), so the cue can be measured with the true vertical of the phone's estimate instead:
acceleration projected on the unit gravity (interpolated at each window sample by the app's receive time), the
rest of the cue unchanged (band-passed, |r| against each candidate's vertical image acceleration). Each world's
lines of ``locate --fusion physics`` (``RESULTS`` in every scene: they hold the encoders' distances) get their
physics distances recomputed so, and both cues are then scored as ``benchmarks/vehicle_cross_world.py`` scores
the fusion: calibrated on the validation scenes named by ``--calibrate-on``, replayed on each world's test scenes.
Each cue alone (its nearest candidate, no fusion, no calibration) is scored on every split beside.

    .venv/bin/python benchmarks/gravity_cue.py --world studio=/work/cache/worlds/studio \\
        --world street=/work/cache/worlds/street-train,/work/cache/worlds/street-test --calibrate-on studio

A projection, SIMULATED: a real phone's gravity estimate errs in its own ways (the street world's is a
complementary filter fed a biased gyroscope).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
from shared_proto.imu.pipeline import process_csv
from shared_proto.imu.recording import read_recording_csv
from tqdm import tqdm
from vehicle_sdk.ensemble import read_models_card
from vehicle_sdk.evaluate_command import Truth
from vehicle_sdk.features import FeatureOptions, TrackWindow, read_feature_cache, window_steps
from vehicle_sdk.imu_window import imu_window_of_series
from vehicle_sdk.matching.physics import bounce_distance, phone_bounce, track_bounces
from vehicle_sdk.results_file import WindowResult, read_results
from vehicle_sdk.window import WindowSpec

from cross_world import finish_report  # benchmarks/, beside this file
from vehicle_cross_world import Located, figures, fitted, nearest_alone


def gravity_physics_distances(down_mps2: np.ndarray, tracks: list[TrackWindow], fps: float) -> dict[int, float]:
    """1 − |r| between the phone's acceleration along its gravity estimate [S] m/s² and each track's bounce (the
    cue of ``vehicle_sdk.matching.physics`` with the vertical known instead of guessed)."""
    if not tracks:
        return {}
    phone = phone_bounce(down_mps2, tracks[0].v.shape[1], fps)
    return {track_id: bounce_distance(phone, person) for track_id, person in track_bounces(tracks, fps).items()}


def with_gravity_cue(folder: Path, results_name: str, spec: WindowSpec) -> list[WindowResult]:
    """The folder's fused lines with their physics distances recomputed along each phone's gravity estimate."""
    steps = {step.start_frame: step for step in window_steps(read_feature_cache(folder / "features.npz").log,
                                                              FeatureOptions.for_window(spec))}
    phones = {}
    for csv in sorted((folder / "imu").glob("*.csv")):
        recording = read_recording_csv(csv)
        if recording.gravity_g is None or recording.received_utc_ns is None:
            raise ValueError(f"{csv}: no gravity or receive times to align it by")
        unit = recording.gravity_g / np.linalg.norm(recording.gravity_g, axis=1, keepdims=True)
        phones[csv.stem] = (process_csv(csv), recording.received_utc_ns, unit)
    out = []
    for line in read_results(folder / results_name):
        if not line.learned_distances:
            out.append(line)
            continue
        step = steps[line.window_start_frame]
        series, received_utc_ns, unit = phones[line.device]
        imu = imu_window_of_series(series, step.t0_utc_ns, step.t1_utc_ns, spec.imu_samples)
        gravity = np.stack([np.interp(imu.utc_ns, received_utc_ns, unit[:, axis]) for axis in range(3)], axis=1)
        down_mps2 = np.sum(imu.samples[:, :3].astype(np.float64) * gravity, axis=1)
        tracks = [t for t in step.tracks if t.track_id in line.learned_distances]
        out.append(replace(line, physics_distances=gravity_physics_distances(down_mps2, tracks, spec.fps)))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, default=Path("models"), help="the models the lines were located with")
    parser.add_argument("--world", action="append", required=True, metavar="NAME=FOLDER[,FOLDER...]",
                        help="one world's data set(s), every scene located with --fusion physics into RESULTS")
    parser.add_argument("--calibrate-on", action="append", required=True, metavar="NAME", help="worlds to fit on")
    parser.add_argument("--val-results", default="r-fused.jsonl", help="results file name in validation scenes")
    parser.add_argument("--test-results", default="t-fused.jsonl", help="results file name in test scenes")
    parser.add_argument("--report", type=Path, default=None, help="markdown report (and .json beside)")
    args = parser.parse_args()
    started = time.perf_counter()
    spec = WindowSpec.from_card(read_models_card(args.models))
    worlds = {name: [Path(f) for f in folders.split(",")] for name, folders in (w.split("=", 1) for w in args.world)}
    cues: dict[str, dict[str, dict[str, Located]]] = {"dominant axis": {}, "gravity estimate": {}}
    for split, name_of in (("val", args.val_results), ("test", args.test_results)):
        for world, folders in worlds.items():
            scenes = sorted(p for f in folders for p in f.glob(f"{split}_*"))
            cues["dominant axis"].setdefault(split, {})[world] = [(read_results(s / name_of), Truth.read(s))
                                                                  for s in scenes]
            cues["gravity estimate"].setdefault(split, {})[world] = [
                (with_gravity_cue(s, name_of, spec), Truth.read(s)) for s in tqdm(scenes, desc=f"{world} {split}",
                                                                                  unit="scene", leave=False)]
    text = (f"# The physics cue along the phone's gravity estimate, fused (SIMULATED projection), calibrated on "
            f"{'+'.join(args.calibrate_on)}\n\n| cue | test world | mean N=2..5 | match coverage | match accuracy | "
            "rider-absent rides fooled | not_visible with the rider in view |\n|---|---|---|---|---|---|---|\n")
    results: dict[str, object] = {"simulated": True, "calibrated_on": args.calibrate_on, "rows": {}}
    for cue, splits in cues.items():
        evidence, fusion = fitted([scene for world in args.calibrate_on for scene in splits["val"][world]], fuse=True)
        for world, scenes in splits["test"].items():
            row = figures(scenes, evidence, fusion)
            results["rows"][f"{cue} / {world}"] = asdict(row)
            accuracy = "—" if row.match_accuracy is None else f"{row.match_accuracy:.3f}"
            text += (f"| {cue} | {world} | {row.mean_n2_to_n5:.3f} | {row.match_coverage:.3f} | {accuracy} | "
                     f"{row.absent_rides_fooled:.3f} | {row.not_visible_in_view:.3f} |\n")
    text += "\nEach cue alone, mean N=2..5:\n\n| cue | " + " | ".join(
        f"{world} {split}" for split in ("val", "test") for world in worlds) + " |\n|---|" + "---|" * (2 * len(worlds)) + "\n"
    for cue, splits in cues.items():
        alone = {f"{world} {split}": nearest_alone(splits[split][world], "physics_distances") for split in ("val", "test") for world in worlds}
        results["rows"][f"{cue} alone"] = alone
        text += f"| {cue} | " + " | ".join("—" if v is None else f"{v:.3f}" for v in alone.values()) + " |\n"
    finish_report(text, results, started, args.report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
