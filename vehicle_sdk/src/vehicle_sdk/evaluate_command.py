"""``python -m vehicle_sdk evaluate FOLDER...``: score ``locate``'s results against each folder's truth.

Scores with the evaluation protocol (docs/contracts.md; ``vehicle_sdk.evaluation``): nearest-candidate accuracy per number of
candidates, coverage and accuracy of ``match`` decisions, the false-match rate in windows where the
carrier is out of view; beside them the calibration of confidences (expected calibration error) and the
time from the carrier's first sighting to the first correct ``match``. With ``--fit-calibration DIR`` the
folders are validation data: the evidence's parameters and the match threshold are fitted on their distances and written to
``DIR/matching.json`` (beside the model card), where ``locate`` and ``run`` read them. Where the results carry both
methods' distances (``locate --fusion physics``), the fusion's prior spreads are those pooled over the folders, the
distances are fused again under them (:func:`vehicle_sdk.engine.replay`), and the evidence is fitted on the fusion.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Iterable, Sequence

from vehicle_sdk.encoders import ModelCardError, ModelsMissingError
from vehicle_sdk.ensemble import read_models_card
from vehicle_sdk.engine import replay, write_calibration
from vehicle_sdk.evaluation import Score, format_table, score
from vehicle_sdk.features import read_feature_cache, read_feature_cache_meta
from vehicle_sdk.matching import Decision, EvidenceOptions
from vehicle_sdk.matching.calibration import LabelledWindow, expected_calibration_error, fit_evidence, reliability
from vehicle_sdk.matching.fusion import PHYSICS_WEIGHT, FusionOptions, pooled_scale
from vehicle_sdk.results_file import ResultsFormatError, WindowResult, read_results
from vehicle_sdk.track_truth import names_identity_boxes, read_carriers, tracked_carriers


# The carrier's "track id" in a window it is not in: no candidate has it.
NOT_IN_VIEW = -1

# How many distances the fitted levels and spreads count as in a vehicle's pooled scale: about 50 windows of four
# candidates, so a new world's own distances outweigh them after a minute or two of one phone (and keep pooling).
PRIOR_DISTANCES = 200


def fitted_fusion(results: Sequence[WindowResult], physics_weight: float = PHYSICS_WEIGHT) -> FusionOptions | None:
    """The fusion with each method's level and spread pooled over ``results``' lines that carry both (None: none
    does)."""
    fused = [r for r in results if r.learned_distances and r.decision is not Decision.INSUFFICIENT_MOTION]
    if not fused:
        return None
    tracks = [sorted(t for t in r.learned_distances
                     if math.isfinite(r.learned_distances[t]) and math.isfinite(r.physics_distances[t])) for r in fused]
    learned = pooled_scale([[r.learned_distances[t] for t in ids] for r, ids in zip(fused, tracks)])
    physics = pooled_scale([[r.physics_distances[t] for t in ids] for r, ids in zip(fused, tracks)])
    return FusionOptions(physics_weight, learned.level, learned.spread, physics.level, physics.spread, PRIOR_DISTANCES)


@dataclass(frozen=True)
class Truth:
    """Per device, the carrier's track ids with the frames each covers (a re-entry gets a new id)."""

    spans: dict[str, list[tuple[int, int, int]]]

    @classmethod
    def read(cls, folder: Path) -> Truth:
        """From ``truth.json``: ``carrier_tracks`` when present, else ``carriers`` (one id, all frames).

        When the folder's ``features.npz`` was made by our tracker (or ``truth.json`` names identity boxes), its
        track ids are not the recorded ones: the carrier's tracks are then found by overlap
        (:mod:`vehicle_sdk.track_truth`), as training labels them.
        """
        carriers = read_carriers(folder)
        if not carriers and not (folder / "truth.json").is_file():
            raise ValueError(f"{folder / 'truth.json'}: missing")
        cache = folder / "features.npz"
        if carriers and cache.is_file():
            tracker = read_feature_cache_meta(cache).get("stages", {}).get("tracker", "recorded")
            if tracker != "recorded" or names_identity_boxes(folder):
                carriers = tracked_carriers(folder, read_feature_cache(cache).log, carriers)
        return cls({device: [(t.track_id, t.first_frame, t.last_frame) for t in tracks] for device, tracks in carriers.items()})

    def carrier_in(self, result: WindowResult) -> int | None:
        """The carrier's id in this window, as training labels it.

        Tracker identities switch, so one id may belong to the carrier in one span and to someone else in
        another: of the carrier's spans that overlap the window and whose id is a candidate, the one
        overlapping most; else (carrier not among the candidates) the span overlapping most; with no span
        in the window, :data:`NOT_IN_VIEW` (never a candidate). None for a device without truth.
        """
        spans = self.spans.get(result.device)
        if not spans:
            return None
        overlaps = [(min(last, result.window_end_frame) - max(first, result.window_start_frame) + 1, track)
                    for track, first, last in spans]
        overlaps = [(covered, track) for covered, track in overlaps if covered > 0]
        visible = [(covered, track) for covered, track in overlaps if track in result.distances]
        if visible:
            return max(visible)[1]
        return max(overlaps)[1] if overlaps else NOT_IN_VIEW

    def first_sighting(self, device: str, candidates_from: Sequence[WindowResult]) -> int | None:
        """First frame the carrier is a candidate of any window (the start of its span in that window)."""
        for result in candidates_from:
            carrier = self.carrier_in(result)
            if carrier in result.distances:
                first = max(f for t, f, last in self.spans[device]
                            if t == carrier and f <= result.window_end_frame and last >= result.window_start_frame)
                return max(first, result.window_start_frame)
        return None


def score_folder(results: Iterable[WindowResult], truth: Truth) -> Score:
    """:func:`vehicle_sdk.evaluation.score`, each window scored against the carrier id of that window."""
    total = Score()
    for result in results:
        carrier = truth.carrier_in(result)
        if carrier is not None:
            total.add(score([result], {result.device: carrier}))
    return total


def labelled_sequences(results: Sequence[WindowResult], truth: Truth) -> list[list[LabelledWindow]]:
    """Per device with truth, its moving windows with candidates in time order, labelled with the carrier.

    The label is ``None`` where the carrier is not among the candidates (out of view): what calibration
    needs to learn "not in view".
    """
    per_device: dict[str, list[LabelledWindow]] = {}
    for result in sorted(results, key=lambda r: (r.device, r.window_start_frame)):
        carrier = truth.carrier_in(result)
        if carrier is None or result.decision is Decision.INSUFFICIENT_MOTION or not result.distances:
            continue
        per_device.setdefault(result.device, []).append(
            LabelledWindow(result.distances, carrier if carrier in result.distances else None, result.overlaps,
                           result.acceleration_std_mps2))
    return list(per_device.values())


def seconds_to_first_match(results: Sequence[WindowResult], truth: Truth, fps: float) -> dict[str, float | None]:
    """Per device: from the carrier's first sighting to the end frame of the first correct ``match``, s."""
    out: dict[str, float | None] = {}
    for device in sorted({r.device for r in results} & set(truth.spans)):
        mine = sorted((r for r in results if r.device == device), key=lambda r: r.window_start_frame)
        seen = truth.first_sighting(device, mine)
        hit = next((r for r in mine if r.decision is Decision.MATCH and r.track_id == truth.carrier_in(r)), None)
        out[device] = None if seen is None or hit is None else (hit.window_end_frame - seen + 1) / fps
    return out


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("evaluate", help="score locate's results against truth.json (docs/contracts.md protocol)",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folders", type=Path, nargs="+", help="recording folders with results and truth.json")
    parser.add_argument("--results", default="results.jsonl", help="results file name inside each folder")
    parser.add_argument("--fit-calibration", type=Path, default=None, metavar="MODELS_DIR",
                        help="fit the open-set parameters on these folders; write MODELS_DIR/matching.json")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    total = Score()
    confidences: list[float] = []
    correct: list[bool] = []
    sequences: list[list[LabelledWindow]] = []
    first_match: dict[str, float | None] = {}
    skipped: list[str] = []
    read: list[tuple[list[WindowResult], Truth]] = []
    for folder in args.folders:
        try:
            results = read_results(folder / args.results)
            truth = Truth.read(folder)
            fps = float(json.loads((folder / "scene.json").read_text()).get("fps", 30.0))
        except (OSError, ValueError, ResultsFormatError) as error:
            skipped.append(f"{folder}: {error}")
            continue
        total.add(score_folder(results, truth))
        for device, seconds in seconds_to_first_match(results, truth, fps).items():
            first_match[f"{folder.name}/{device}"] = seconds
        for result in results:
            carrier = truth.carrier_in(result)
            if (carrier in result.distances and len(result.distances) >= 2
                    and result.decision is not Decision.INSUFFICIENT_MOTION):
                confidences.append(result.confidence)
                correct.append(result.track_id == carrier)
        read.append((results, truth))
    fusion = fitted_fusion([r for results, _ in read for r in results]) if args.fit_calibration else None
    if fusion is not None and any(r.distances and not r.learned_distances for results, _ in read for r in results):
        print("evaluate: some results are fused and some are not: one calibration cannot fit both kinds of distance "
              "(locate every folder with the same --fusion)", file=sys.stderr)
        return 2
    for results, truth in read:
        sequences += labelled_sequences(replay(results, EvidenceOptions(), fusion=fusion) if fusion else results, truth)
    for line in skipped:
        print(f"evaluate: skipped {line}", file=sys.stderr)
    table = reliability(confidences, correct) if confidences else []
    summary = total.to_json()
    summary["expected_calibration_error"] = expected_calibration_error(table) if table else None
    summary["seconds_to_first_correct_match"] = first_match
    summary["phones_with_correct_match"] = f"{sum(v is not None for v in first_match.values())} of {len(first_match)}"
    summary["folders"] = len(args.folders) - len(skipped)
    if args.fit_calibration is not None:
        windows = sum(len(s) for s in sequences)
        if not windows:
            print("evaluate: no window with candidates to calibrate on", file=sys.stderr)
            return 2
        evidence, nll = fit_evidence(sequences)
        meta: dict[str, object] = {"fitted_on": [str(f) for f in args.folders], "windows": windows,
                                   "sequential_nll_nats_per_window": nll}
        try:
            meta["model_files_sha256"] = read_models_card(args.fit_calibration)["files"]["sha256"]
        except (ModelsMissingError, ModelCardError):
            print(f"evaluate: no valid model card in {args.fit_calibration}: the calibration is not tied to encoder "
                  "files", file=sys.stderr)
        path = write_calibration(args.fit_calibration, evidence, meta, fusion)
        summary["calibration"] = {"path": str(path), **asdict(evidence), "windows": windows,
                                  "fusion": None if fusion is None else asdict(fusion)}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_table({"this model": total}))
        print(json.dumps({k: v for k, v in summary.items() if k not in ("accuracy", "samples")}, indent=2))
    return 0 if summary["folders"] else 2
