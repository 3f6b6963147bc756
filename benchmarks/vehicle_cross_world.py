"""The vehicle's own decisions across worlds: the exported models as ``locate`` runs them, the encoders' distances
alone or fused with the physics cue (``vehicle_sdk.matching.fusion``), calibrated on some worlds and tested on all.

    .venv/bin/python benchmarks/vehicle_cross_world.py --models models \\
        --world studio=/work/cache/worlds/studio \\
        --world street=/work/cache/worlds/street-train,/work/cache/worlds/street-test \\
        --report /work/cache/worlds/vehicle/report.md

Each ``--world NAME=FOLDER[,FOLDER...]`` is one world's simulated data set(s) (``python -m training.sim dataset``):
its ``val_*`` scenes are what a calibration may be fitted on, its ``test_*`` scenes are scored. Features come from
the folders' ``features.npz``, made first where missing through **our own ByteTrack** (``benchmarks/cross_world.py``'s
front end). Every scene is located once with the cue fused (``locate --fusion physics``: the lines keep both methods'
distances); each row is then that run replayed (``vehicle_sdk.engine.replay``) under one calibration:

- ``as committed``: the models folder's own ``matching.json``;
- ``encoders alone`` and ``fused (w = 1)``: the evidence (and for the fusion its levels and spreads) fitted, as
  ``vehicle_sdk evaluate --fit-calibration`` fits them, on the validation scenes of each world alone and of all
  worlds together. A world's figures under a calibration fitted without it are its leave-one-world-out figures.

Columns per test world: nearest-candidate mean accuracy N = 2..5, ``match`` coverage (windows with the rider in
view decided ``match``), ``match`` accuracy, rider-absent rides with any false ``match`` (each ride replayed with
its rider removed), the share of windows with the rider in view decided ``not_visible``, and the phones that got a
correct ``match``. SIMULATED.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from tqdm import tqdm
from vehicle_sdk.engine import MatchEngine, read_calibration, replay
from vehicle_sdk.evaluate_command import Truth, fitted_fusion, labelled_sequences, score_folder, seconds_to_first_match
from vehicle_sdk.evaluation import Score
from vehicle_sdk.features import read_feature_cache
from vehicle_sdk.locate import locate
from vehicle_sdk.matching import Decision, EvidenceOptions
from vehicle_sdk.matching.calibration import decision_rates, fit_evidence
from vehicle_sdk.matching.fusion import PHYSICS_WEIGHT, FusionOptions
from vehicle_sdk.perception.recording import Recording
from vehicle_sdk.results_file import WindowResult
from vehicle_sdk.vehicle import RunningMode, Vehicle, VehicleOptions

from cross_world import finish_report, front_end  # benchmarks/, beside this file

Located = list[tuple[list[WindowResult], Truth]]
FPS = 30.0
"""The rate seconds to a first match are counted at (the card's; only which phones got one is reported)."""


def located(vehicle: Vehicle, folders: list[Path], desc: str) -> Located:
    """Every scene of ``folders`` located with the cue fused (a fresh engine per scene, as ``locate`` runs)."""
    out = []
    for folder in tqdm(folders, desc=desc, unit="scene", leave=False):
        engine = MatchEngine(vehicle.encoders, vehicle.engine.options)
        results = locate(Recording.open(folder), read_feature_cache(folder / "features.npz").log, engine)
        out.append((results, Truth.read(folder)))
    return out


def learned_only(results: list[WindowResult]) -> list[WindowResult]:
    """The lines with the encoders' distances as their distances (what an unfused engine would have stored)."""
    return [replace(r, distances=dict(r.learned_distances)) if r.learned_distances else r for r in results]


@dataclass(frozen=True)
class Row:
    """One test world's figures under one calibration."""

    mean_n2_to_n5: float | None
    pooled: float | None
    scored_pairs: int
    share_six_or_more_candidates: float
    match_coverage: float
    match_accuracy: float | None
    absent_rides_fooled: float
    not_visible_in_view: float
    phones_matched: int
    phones: int


def figures(scenes: Located, evidence: EvidenceOptions, fusion: FusionOptions | None) -> Row:
    """The replay of ``scenes`` under ``evidence`` (and ``fusion``; None: the encoders alone), scored."""
    total, decisions, sequences, firsts = Score(), collections.Counter(), [], []
    for results, truth in scenes:
        out = replay(results if fusion is not None else learned_only(results), evidence, fusion=fusion)
        total.add(score_folder(out, truth))
        firsts += list(seconds_to_first_match(out, truth, FPS).values())
        sequences += labelled_sequences(out, truth)
        decisions.update(r.decision.value for r in out if truth.carrier_in(r) in r.distances)
    rates = decision_rates(sequences, evidence)
    scored = total.to_json()
    windows = sum(scored["samples"].values())
    return Row(scored["mean_n2_to_n5"], scored["pooled"], windows, scored["samples"]["6+"] / max(windows, 1), rates.coverage, rates.match_accuracy,
               rates.absent_ride_false_match_rate, decisions[Decision.NOT_VISIBLE.value] / max(sum(decisions.values()), 1),
               sum(s is not None for s in firsts), len(firsts))


def fitted(scenes: Located, fuse: bool) -> tuple[EvidenceOptions, FusionOptions | None]:
    """The calibration ``evaluate --fit-calibration`` fits on ``scenes`` (validation), fused or not."""
    fusion = fitted_fusion([r for results, _ in scenes for r in results], PHYSICS_WEIGHT) if fuse else None
    sequences = [s for results, truth in scenes
                 for s in labelled_sequences(replay(results if fuse else learned_only(results), EvidenceOptions(),
                                                    fusion=fusion), truth)]
    return fit_evidence(sequences)[0], fusion


def nearest_alone(scenes: Located, part: str) -> float | None:
    """Mean accuracy N = 2..5 of one method's distances alone, each fused line's nearest by them (``part``:
    ``learned_distances`` or ``physics_distances``; no calibration)."""
    total = Score()
    for lines, truth in scenes:
        total.add(score_folder([replace(r, distances=dict(getattr(r, part)),
                                        track_id=min(getattr(r, part), key=getattr(r, part).__getitem__))
                                for r in lines if getattr(r, part)], truth))
    return total.to_json()["mean_n2_to_n5"]


def _cell(value: float | None) -> str:
    return "—" if value is None else f"{value:.3f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, default=Path("models"), help="exported models folder (default models)")
    parser.add_argument("--world", action="append", required=True, metavar="NAME=FOLDER[,FOLDER...]",
                        help="one world's data set(s): val_* scenes to calibrate on, test_* scenes to score")
    parser.add_argument("--report", type=Path, default=None, help="markdown report (and .json beside)")
    args = parser.parse_args()
    started = time.perf_counter()
    worlds = {name: [Path(f) for f in folders.split(",")] for name, folders in (w.split("=", 1) for w in args.world)}
    for folders in worlds.values():
        for folder in folders:
            front_end(folder, "none", 1)
    vehicle = Vehicle.create_from_options(VehicleOptions(models=args.models, running_mode=RunningMode.OFFLINE,
                                                         physics_fusion=True))
    val = {name: located(vehicle, sorted(p for f in folders for p in f.glob("val_*")), f"{name} val")
           for name, folders in worlds.items()}
    test = {name: located(vehicle, sorted(p for f in folders for p in f.glob("test_*")), f"{name} test")
            for name, folders in worlds.items()}
    calibrations: dict[str, tuple[EvidenceOptions, FusionOptions | None]] = {}
    committed = read_calibration(args.models)
    if committed is not None:
        calibrations["as committed"] = (committed.evidence, committed.fusion)
    for fit_on in [[name] for name in worlds] + ([list(worlds)] if len(worlds) > 1 else []):
        scenes = [scene for name in fit_on for scene in val[name]]
        for fuse, label in ((False, "encoders alone"), (True, f"fused (w = {PHYSICS_WEIGHT:g})")):
            calibrations[f"{label}, calibrated on {'+'.join(fit_on)}"] = fitted(scenes, fuse)
    text = (f"# The vehicle's decisions across worlds, models `{args.models}` (SIMULATED)\n\n"
            "| calibration | test world | mean N=2..5 | match coverage | match accuracy | rider-absent rides fooled "
            "| not_visible with the rider in view | phones with a correct match |\n|---|---|---|---|---|---|---|---|\n")
    results: dict[str, object] = {"simulated": True, "models": str(args.models), "rows": {}}
    for label, (evidence, fusion) in calibrations.items():
        for name, scenes in test.items():
            row = figures(scenes, evidence, fusion)
            results["rows"][f"{label} / {name}"] = asdict(row)
            text += (f"| {label} | {name} | {_cell(row.mean_n2_to_n5)} | {row.match_coverage:.3f} | "
                     f"{_cell(row.match_accuracy)} | {row.absent_rides_fooled:.3f} | {row.not_visible_in_view:.3f} | "
                     f"{row.phones_matched} of {row.phones} |\n")
    text += f"\nScenes (validation, test): { {name: (len(val[name]), len(test[name])) for name in worlds} }.\n"
    finish_report(text, results, started, args.report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
