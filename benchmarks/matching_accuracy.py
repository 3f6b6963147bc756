"""Matching decisions on simulated scenes: calibrate on validation, score test, rider-absent, engine cost.

    .venv/bin/python benchmarks/matching_accuracy.py --dataset /work/cache/training/sim-a --models models

For every scene of the dataset's ``val_*`` and ``test_*`` folders (or prefixed ones, ``a_val_00000``, in a combined set) that has a ``features.npz``
(``python -m training features`` made them with the vehicle SDK's front end), runs the matching engine
(``vehicle_sdk.locate.locate``) with the given encoders. Then:

1. fits the evidence (τ_m, τ_g, δ and λ by sequential NLL, then the match threshold) on the validation scenes' distances (``evaluate --fit-calibration``'s
   fit), and decides the test scenes with them (``vehicle_sdk.engine.replay``);
2. scores the test decisions with the evaluation protocol (docs/contracts.md): nearest-candidate accuracy per N, coverage and
   accuracy of ``match`` decisions, false matches in windows where the carrier is out of view, expected
   calibration error, seconds from the carrier's first sighting to the first correct match;
3. one window alone, on the same windows: the evidence fitted on validation the same way but without memory
   (λ → 0), with its own match threshold, its decisions; the evidence's pick (highest posterior) per window,
   sequential (the fitted λ, and λ = 0.8) against one window alone; and (``--curves``) both decision rules' coverage,
   match accuracy and share of rider-absent rides with any false match at every threshold, and both rules' rates
   (per window and per ride, and how often a ride's first match is right): what following track identities buys;
4. rider absent: the same test windows with the carrier's tracks removed from the candidates (what the
   camera shows when the rider is not there), replayed: every ``match`` is a false match;
5. engine cost per window and phone (IMU + every candidate through the encoders, evidence), int8 and fp32.

Everything here is SIMULATED (training.sim scenes).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import asdict, replace
from pathlib import Path

from vehicle_sdk.encoders import Encoders
from vehicle_sdk.ensemble import EncoderEnsemble, load_models
from vehicle_sdk.engine import EngineOptions, MatchEngine, replay
from vehicle_sdk.evaluate_command import Truth, labelled_sequences, score_folder, seconds_to_first_match
from vehicle_sdk.evaluation import Score, format_table
from vehicle_sdk.features import read_feature_cache, window_steps
from vehicle_sdk.locate import locate
from vehicle_sdk.matching import Decision, EvidenceOptions, SequentialEvidence
from vehicle_sdk.matching.calibration import (
    MATCH_THRESHOLDS,
    ONE_WINDOW_FORGETTING,
    LabelledWindow,
    Outcome,
    absent_sequences,
    someone_in_view,
    decision_rates,
    expected_calibration_error,
    fit_evidence,
    outcomes,
    reliability,
    sequence_outcomes,
)
from vehicle_sdk.perception.recording import Recording
from vehicle_sdk.results_file import read_results


def scenes(dataset: Path, split: str) -> list[Path]:
    return sorted(p for p in dataset.glob(f"*{split}_*") if (p / "features.npz").is_file())


def distances_of(folders: list[Path], engine: MatchEngine, stored: str | None = None) -> dict[Path, list]:
    """Each folder's results lines: ``locate`` run now with ``engine``, or (``stored``) the folder's file of that name
    decided again with the engine's evidence (``replay``: the same distances, so the same lines)."""
    out = {}
    for folder in folders:
        if stored is not None:
            out[folder] = replay(read_results(folder / stored), engine.options.evidence)
            continue
        recording = Recording.open(folder)
        out[folder] = locate(recording, read_feature_cache(folder / "features.npz").log, engine)
    return out


def sequences_of(results_by_scene: dict[Path, list]) -> list[list[LabelledWindow]]:
    """Per scene and phone, its windows with candidates in time order, labelled with the carrier (or None)."""
    return [sequence for folder, results in results_by_scene.items()
            for sequence in labelled_sequences(results, Truth.read(folder))]


def pick_accuracy(tested: dict[Path, list], evidence: EvidenceOptions) -> tuple[float, int]:
    """Share of windows (carrier among ≥ 2 candidates, phone moving) whose highest-posterior track is the carrier,
    each phone's windows fed in time order to one SequentialEvidence with ``evidence``."""
    hits = total = 0
    for folder, results in tested.items():
        truth = Truth.read(folder)
        states: dict[str, SequentialEvidence] = {}
        for result in sorted(results, key=lambda r: (r.window_start_frame, r.device)):
            if not result.distances or result.device not in truth.spans:
                continue
            moving = result.decision is not Decision.INSUFFICIENT_MOTION
            verdict = states.setdefault(result.device, SequentialEvidence(evidence)).update(
                result.distances, sufficient_motion=moving)
            carrier = truth.carrier_in(result)
            if moving and carrier in result.distances and len(result.distances) >= 2:
                total += 1
                hits += verdict.track_id == carrier
    return (hits / total if total else float("nan")), total


def first_match_seconds(tested: dict[Path, list]) -> dict[tuple[Path, str], float | None]:
    """Per (scene, phone): seconds from the carrier's first sighting to the first correct ``match`` (None: never)."""
    return {(folder, device): seconds for folder, results in tested.items()
            for device, seconds in seconds_to_first_match(results, Truth.read(folder),
                                                          Recording.open(folder).scene.fps).items()}


def one_window_decisions(tested: dict[Path, list], options: EvidenceOptions) -> tuple[dict[str, object], dict[Path, list]]:
    """Decisions of the test windows replayed with ``options`` (one window alone): coverage, accuracy, rider-absent
    false matches, phones with a correct match and the median seconds to it; and the replayed lines."""
    total, absent, again = Score(), Score(), {}
    for folder, results in tested.items():
        truth = Truth.read(folder)
        again[folder] = replay(results, options)
        total.add(score_folder(again[folder], truth))
        dropped = {device: [t for t, _, _ in spans] for device, spans in truth.spans.items()}
        absent.add(score_folder(replay(results, options, dropped), truth))
    first = [s for s in first_match_seconds(again).values() if s is not None]
    return {"match_probability": options.match_probability, "coverage": total.to_json()["coverage"],
            "match_accuracy": total.to_json()["match_accuracy"],
            "rider_absent_false_match_rate": absent.false_match_rate_when_absent(),
            "phones_with_a_correct_match": len(first),
            "median_seconds_to_first_correct_match": statistics.median(first) if first else None}, again


def sooner(sequential: dict[tuple[Path, str], float | None], alone: dict[tuple[Path, str], float | None],
           within_s: tuple[float, ...] = (5.0, 10.0, 15.0, 20.0)) -> dict[str, object]:
    """Phone by phone, which rule's first correct match came first; and how many phones each had matched by each
    time after the rider came into view. A phone one rule never matched counts as later for that rule."""
    never = float("inf")
    pairs = [(sequential[key] if sequential[key] is not None else never,
              alone.get(key) if alone.get(key) is not None else never) for key in sequential]
    both = [(a, b) for a, b in pairs if a < never and b < never]
    return {
        "phones": len(pairs),
        "sequential_first": sum(a < b for a, b in pairs),
        "same_window": sum(a == b < never for a, b in pairs),
        "one_window_first": sum(b < a for a, b in pairs),
        "matched_by_both": len(both),
        "median_seconds_when_both_matched": ([statistics.median(a for a, _ in both), statistics.median(b for _, b in both)]
                                             if both else None),
        "phones_matched_within_seconds": {f"{t:g}": [sum(a <= t for a, _ in pairs), sum(b <= t for _, b in pairs)]
                                          for t in within_s},
    }


def engine_cost_ms(encoders: Encoders | EncoderEnsemble, folder: Path, repeats: int = 3) -> float:
    """Median wall time of one engine decision (one phone, all candidates of a window), ms."""
    log = read_feature_cache(folder / "features.npz").log
    engine = MatchEngine(encoders, EngineOptions.from_card(encoders.card))
    import numpy as np

    from vehicle_sdk.imu_window import ImuWindow

    imu = ImuWindow(np.arange(450, dtype=np.int64), np.random.default_rng(0).normal(size=(450, 6)).astype(np.float32),
                    np.zeros(450, bool))
    timings = []
    for step in window_steps(log, engine.options.feature_options()):
        for _ in range(repeats):
            began = time.perf_counter()
            engine.decide_window(step, {"bench": imu})
            timings.append((time.perf_counter() - began) * 1e3)
    return statistics.median(timings)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, required=True, help="simulated dataset with val_* and test_* folders")
    parser.add_argument("--models", type=Path, default=Path("models"))
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    parser.add_argument("--png", type=Path, help="write the reliability plot of the test confidences here")
    parser.add_argument("--results", default=None, metavar="NAME",
                        help="decide each scene's stored results file NAME (written by `vehicle_sdk locate` with the "
                             "same --models) instead of running locate again: the same distances, minutes sooner")
    parser.add_argument("--curves", type=Path,
                        help="write coverage against match accuracy and rider-absent false matches, sequential and one "
                             "window alone, over every threshold, here (PNG)")
    args = parser.parse_args()
    encoders = load_models(args.models)
    engine = MatchEngine(encoders, EngineOptions.from_card(encoders.card))
    validation, test = scenes(args.dataset, "val"), scenes(args.dataset, "test")
    print(f"models: {encoders.describe()}")
    print(f"scenes with features: validation {len(validation)}, test {len(test)} (SIMULATED)")
    validation_sequences = sequences_of(distances_of(validation, engine, args.results))
    evidence, nll = fit_evidence(validation_sequences)
    print(f"calibration on validation: {evidence} sequential nll={nll:.3f} nats/window")
    one_window, one_window_nll = fit_evidence(validation_sequences, forgetting_grid=(ONE_WINDOW_FORGETTING,))
    print(f"one window alone, fitted the same way: {one_window} sequential nll={one_window_nll:.3f} nats/window")
    tested = distances_of(test, MatchEngine(encoders, replace(engine.options, evidence=evidence, calibrated=True)),
                          args.results)
    total, absent_total = Score(), Score()
    confidences, correct, first, absent_confidences = [], [], [], []
    for folder, results in tested.items():
        truth = Truth.read(folder)
        total.add(score_folder(results, truth))
        fps = Recording.open(folder).scene.fps
        first += [s for s in seconds_to_first_match(results, truth, fps).values() if s is not None]
        for result in results:
            carrier = truth.carrier_in(result)
            if carrier in result.distances and len(result.distances) >= 2 and result.decision is not Decision.INSUFFICIENT_MOTION:
                confidences.append(result.confidence)
                correct.append(result.track_id == carrier)
        dropped = {device: [t for t, _, _ in spans] for device, spans in truth.spans.items()}
        hidden = replay(results, evidence, dropped)
        absent_total.add(score_folder(hidden, truth))
        # With the rider hidden, whatever track a window names is wrong: its confidence should be low.
        absent_confidences += [r.confidence for r in hidden if r.device in truth.spans and r.distances
                               and r.decision is not Decision.INSUFFICIENT_MOTION]
    devices = sum(len({r.device for r in results if r.device in Truth.read(f).spans}) for f, results in tested.items())
    alone_summary, alone_results = one_window_decisions(tested, one_window)
    summary = {
        "test": total.to_json(),
        "expected_calibration_error_rider_present": (expected_calibration_error(reliability(confidences, correct))
                                                     if confidences else None),
        "expected_calibration_error_present_and_absent": (
            expected_calibration_error(reliability(confidences + absent_confidences,
                                                   correct + [False] * len(absent_confidences)))
            if confidences else None),
        "phones_with_a_correct_match": f"{len(first)} of {devices}",
        "median_seconds_to_first_correct_match": statistics.median(first) if first else None,
        "rider_absent_false_match_rate": absent_total.false_match_rate_when_absent(),
        "rider_absent_windows": absent_total.carrier_absent_windows,
        "engine_ms_per_window_int8": engine_cost_ms(encoders, test[0]) if test else None,
        "engine_ms_per_window_fp32": engine_cost_ms(load_models(args.models, "fp32"), test[0]) if test else None,
        "one_window_alone": alone_summary,
        "first_correct_match_sequential_against_one_window": sooner(first_match_seconds(tested),
                                                                   first_match_seconds(alone_results)),
        "pick_accuracy_sequential": pick_accuracy(tested, evidence),
        "pick_accuracy_single_window": pick_accuracy(tested, one_window),
        "pick_accuracy_sequential_lambda_0.8": pick_accuracy(tested, replace(evidence, forgetting=0.8)),
        "calibration": asdict(evidence),
    }
    test_sequences = sequences_of(tested)
    summary["decision_rates_sequential"] = asdict(decision_rates(test_sequences, evidence))
    summary["decision_rates_one_window_alone"] = asdict(decision_rates(test_sequences, one_window))
    print(format_table({"engine (nearest candidate)": total}))
    print(json.dumps({k: v for k, v in summary.items() if k != "test"}, indent=2))
    print(json.dumps({k: total.to_json()[k] for k in ("coverage", "match_accuracy", "false_match_rate_when_absent", "low_motion_excluded",
                                                "single_candidate_excluded", "carrier_not_in_view")}))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    if args.curves:
        plot_curves({"sequential": (evidence, decision_curve(test_sequences, evidence)),
                     "one window alone": (one_window, decision_curve(test_sequences, one_window))},
                    args.curves, encoders.describe())
    if args.png and confidences:
        plot_reliability(reliability(confidences, correct),
                         reliability(confidences + absent_confidences, correct + [False] * len(absent_confidences)),
                         args.png, encoders.describe())


def decision_curve(sequences: list[list[LabelledWindow]], options: EvidenceOptions) -> dict[str, list[float]]:
    """At every :data:`MATCH_THRESHOLDS` value: coverage and accuracy of MATCH over the windows with the carrier in
    view, and the share of the rider-absent copies (rides) with any window decided MATCH (the other parameters as in
    ``options``)."""
    import numpy as np

    def matchable(o: Outcome) -> float:
        """The outcome's confidence where its track may be named MATCH at all (no crossing, no still phone), else 0."""
        return 0.0 if options.crossed(o.track_overlap_iou) or o.still_phone else o.confidence

    present = [o for o in outcomes(sequences, options) if o.carrier_track_id is not None]
    confidence = np.array([matchable(o) for o in present])
    right = np.array([o.track_id == o.carrier_track_id for o in present])
    absent_rides = someone_in_view(sequence_outcomes(absent_sequences(sequences), options))
    ride_peak = np.array([max(matchable(o) for o in ride) for ride in absent_rides])
    curve: dict[str, list[float]] = {"threshold": [], "coverage": [], "match_accuracy": [],
                                     "absent_ride_false_match_rate": []}
    for threshold in MATCH_THRESHOLDS:
        matched = confidence >= threshold
        curve["threshold"].append(float(threshold))
        curve["coverage"].append(float(matched.mean()))
        curve["match_accuracy"].append(float(right[matched].mean()) if matched.any() else float("nan"))
        curve["absent_ride_false_match_rate"].append(float((ride_peak >= threshold).mean()))
    return curve


def plot_curves(curves: dict[str, tuple[EvidenceOptions, dict[str, list[float]]]], path: Path, title: str) -> None:
    """Coverage against match accuracy (left) and against rider-absent false matches (right), one line per decision
    rule, its fitted threshold marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(1, 2, figsize=(9.6, 4.2))
    for (name, (options, curve)), colour in zip(curves.items(), ("tab:blue", "tab:orange")):
        at = curve["threshold"].index(round(options.match_probability, 3))
        for axes, key in ((left, "match_accuracy"), (right, "absent_ride_false_match_rate")):
            axes.plot(curve["coverage"], curve[key], color=colour, label=name)
            axes.plot(curve["coverage"][at], curve[key][at], "o", color=colour,
                      label=f"{name}: fitted threshold {options.match_probability:.3f}")
    left.set(xlabel="coverage (windows with the rider in view decided MATCH)", ylabel="accuracy of MATCH decisions",
             ylim=(0.8, 1.005), title="Rider in view")
    right.set(xlabel="coverage (windows with the rider in view decided MATCH)",
              ylabel="rides with any MATCH while the rider is hidden", title="Rider hidden (false matches)")
    for axes in (left, right):
        axes.set_xlim(0, 0.7)
        axes.grid(alpha=0.3)
        axes.legend(fontsize=7)
    figure.suptitle("Match decisions on SIMULATED test windows: each point is one threshold", fontsize=10)
    figure.text(0.5, 0.01, title[:110], ha="center", fontsize=6, color="grey")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def plot_reliability(present, mixed, path: Path, title: str) -> None:
    """Observed accuracy against mean confidence per bin: rider in view, and rider in view or hidden (the mixture
    the evidence is fitted on); the windows per bin written on each bar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.0, 4.6))
    axes.plot([0, 1], [0, 1], color="grey", linestyle="--", label="confidence means what it says")
    for table, offset, label in ((present, -0.022, "rider in view"), (mixed, 0.022, "rider in view or hidden")):
        used = [b for b in table if b.count]
        centres = [(b.low + b.high) / 2 + offset for b in used]
        axes.bar(centres, [b.accuracy for b in used], width=0.042, alpha=0.75, label=f"accuracy of the named track: {label}")
        for x, b in zip(centres, used):
            axes.annotate(str(b.count), (x, b.accuracy), ha="center", va="bottom", fontsize=6)
    axes.set(xlim=(0, 1), ylim=(0, 1.05), xlabel="confidence (posterior of the named track)", ylabel="accuracy",
             title="Reliability on SIMULATED test windows")
    axes.legend(loc="lower right", fontsize=7)
    figure.text(0.5, 0.01, title[:90], ha="center", fontsize=6, color="grey")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
