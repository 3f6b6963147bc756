"""How the evidence fares right after the tracker moves the carrier's identity.

    .venv/bin/python benchmarks/identity_switches.py --dataset /work/cache/training/bench-f --split test

Reads each scene's ``results.jsonl`` (``python -m vehicle_sdk locate``) and ``truth.json``, and replays every
phone's windows through the committed ``matching.json`` evidence (sequential) and through evidence with no
memory (λ → 0, one window alone) fitted the same way on the validation scenes' stored lines (as
``benchmarks/matching_accuracy.py`` fits it). A window counts when the phone moved and the carrier is among two
or more candidates. It is "after an identity switch" when, within the last ``--after`` windows, the
carrier's track id changed while its previous id stayed a candidate, now on someone else (the tracker swapped
two people, or a fragment's id went on). Reports the pick (highest posterior) accuracy and the accuracy of
the windows with confidence ≥ ``--confident`` in each group. SIMULATED.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from vehicle_sdk.engine import read_calibration
from vehicle_sdk.evaluate_command import Truth, labelled_sequences
from vehicle_sdk.matching import Decision, EvidenceOptions, SequentialEvidence
from vehicle_sdk.matching.calibration import ONE_WINDOW_FORGETTING, fit_evidence
from vehicle_sdk.results_file import read_results

RULES = ("sequential", "one window alone")


def fit_one_window(dataset: Path, results: str) -> EvidenceOptions:
    """The no-memory evidence fitted on the validation scenes' stored lines, as the matching benchmark fits it."""
    sequences = [sequence for scene in sorted(dataset.glob("*val_*")) if (scene / results).is_file()
                 for sequence in labelled_sequences(read_results(scene / results), Truth.read(scene))]
    if not sequences:
        raise SystemExit(f"no validation scene in {dataset} has {results}: the one-window rule is fitted on them")
    fitted, _ = fit_evidence(sequences, forgetting_grid=(ONE_WINDOW_FORGETTING,))
    return fitted


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, required=True, help="dataset with *val_* / *test_* scene folders")
    parser.add_argument("--split", default="test", help="val or test")
    parser.add_argument("--models", type=Path, default=Path("models"), help="folder with matching.json")
    parser.add_argument("--results", default="results.jsonl", help="results file name inside each scene")
    parser.add_argument("--after", type=int, default=5, help="windows after a switch that count as 'after'")
    parser.add_argument("--confident", type=float, default=0.8, help="confidence of a 'confident' pick")
    args = parser.parse_args()
    calibration = read_calibration(args.models)
    if calibration is None:
        parser.error(f"no matching.json in {args.models}")
    sequential = calibration.evidence
    options = {"sequential": sequential, "one window alone": fit_one_window(args.dataset, args.results)}
    # group → rule → [windows, right picks, confident windows, right confident picks]
    counts: dict[str, dict[str, list[int]]] = {}
    scenes = sorted(p for p in args.dataset.glob(f"*{args.split}_*") if (p / args.results).is_file())
    for scene in scenes:
        truth = Truth.read(scene)
        by_device: dict[str, list] = {}
        for result in sorted(read_results(scene / args.results), key=lambda r: r.window_start_frame):
            if result.device in truth.spans and result.distances:
                by_device.setdefault(result.device, []).append(result)
        for results in by_device.values():
            states = {rule: SequentialEvidence(options[rule]) for rule in RULES}
            previous_carrier, since_switch = None, args.after + 1
            for result in results:
                moving = result.decision is not Decision.INSUFFICIENT_MOTION
                verdicts = {rule: states[rule].update(result.distances, sufficient_motion=moving, overlaps=result.overlaps)
                            for rule in RULES}
                carrier = truth.carrier_in(result)
                since_switch += 1
                if carrier in result.distances:
                    if previous_carrier not in (None, carrier) and previous_carrier in result.distances:
                        since_switch = 0
                    previous_carrier = carrier
                if not moving or carrier not in result.distances or len(result.distances) < 2:
                    continue
                group = "after an identity switch" if since_switch <= args.after else "elsewhere"
                for rule, verdict in verdicts.items():
                    row = counts.setdefault(group, {}).setdefault(rule, [0, 0, 0, 0])
                    right = verdict.track_id == carrier
                    confident = verdict.confidence >= args.confident
                    row[0] += 1
                    row[1] += right
                    row[2] += confident
                    row[3] += confident and right
    print(f"{len(scenes)} {args.split} scenes, evidence from {args.models / 'matching.json'} (SIMULATED)\n")
    print(f"| windows | rule | count | pick right | confidence ≥ {args.confident} | of those right |\n|---|---|---|---|---|---|")
    for group in ("elsewhere", "after an identity switch"):
        for rule in RULES:
            total, right, confident, confident_right = counts.get(group, {}).get(rule, [0, 0, 0, 0])
            print(f"| {group} | {rule} | {total} | {right / max(total, 1):.3f} | {confident} | "
                  f"{confident_right / confident if confident else float('nan'):.3f} |")


if __name__ == "__main__":
    main()
