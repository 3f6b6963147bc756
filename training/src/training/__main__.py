"""``python -m training``: features (via the vehicle SDK), windows, train, evaluate (Table II + ablations), export ONNX + card,
ensemble (exported sets joined into one models folder).

Typical run on simulated recordings (feature caches from the vehicle SDK beside them)::

    python -m training.sim dataset --out /work/cache/sim          # the simulator's recordings
    python -m training features --recordings /work/cache/sim
    python -m training windows  --recordings /work/cache/sim
    python -m training train    --recordings /work/cache/sim --out /work/cache/run
    python -m training evaluate --recordings /work/cache/sim --checkpoint /work/cache/run/best.pt \\
        --baselines --ablations window lowpass --report docs/training_results.md
    python -m training export   --recordings /work/cache/sim --checkpoint /work/cache/run/best.pt --out /work/cache/run/models
    python -m training ensemble --recordings /work/cache/sim --members /work/cache/run/models /work/cache/run2/models --out models

Feature caches come from the vehicle SDK (python -m vehicle_sdk features RECORDING_DIR writes
RECORDING_DIR/features.npz); --features names a folder of <scene>.npz instead.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vehicle_sdk.perception.config import TRACKERS
from vehicle_sdk.perception.pipeline import CAMERA_MOTION

from training.augment import AugmentConfig
from training.config import EncoderConfig, TrainConfig, WindowConfig

DEFAULT_CACHE = Path("/work/cache/training")


def _data_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--recordings", type=Path, required=True,
                        help="folder of recording folders (scene.json, frames.csv, imu/, truth.json), up to two "
                             "levels deep; the simulator's manifest.json or a splits.json fixes the split")
    parser.add_argument("--features", type=Path, default=None,
                        help="folder of vehicle_sdk feature caches, <scene>.npz per recording (scene = path "
                             "relative to --recordings); default: features.npz inside each recording folder")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE,
                        help=f"where window sets are cached, outside the repository (default {DEFAULT_CACHE})")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m training", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    window, encoder, config = WindowConfig(), EncoderConfig(), TrainConfig()

    features = commands.add_parser("features", help="run the vehicle SDK's front end on every scene without a cache")
    _data_arguments(features)
    features.add_argument("--tracker", choices=TRACKERS, default="auto",
                          help="the front end's tracker; bytetrack (or botsort) links every scene's boxes with ours "
                               "(carriers are then found by overlap with identity boxes)")
    features.add_argument("--workers", type=int, default=1, help="scenes processed at once")
    features.add_argument("--camera-motion", choices=CAMERA_MOTION, default="none",
                          help="the front end's --camera-motion (take the background's flow out of each person's)")
    features.add_argument("--detector", default="auto",
                          help="the front end's --detector: auto uses the folder's boxes; a detector name (e.g. movenet) "
                               "runs it on the pixels, the end-to-end path (use --features to keep both caches)")

    windows = commands.add_parser("windows", help="cut every split into windows and print the counts")
    _data_arguments(windows)
    windows.add_argument("--frames", type=int, default=window.frames, help="window length T in frames")

    training = commands.add_parser("train", help="train both encoders; best checkpoint, history, curve PNG")
    _data_arguments(training)
    training.add_argument("--out", type=Path, required=True, help="run folder (best.pt, history.json, training_curve.png)")
    training.add_argument("--frames", type=int, default=window.frames, help="window length T in frames")
    training.add_argument("--epochs", type=int, default=config.epochs, help=f"epochs (default {config.epochs}); "
                          "with --budget-minutes, the most")
    training.add_argument("--budget-minutes", type=float, default=None, metavar="MINUTES",
                          help="fit the training loop into this many minutes: time a few steps and one validation "
                               "pass, then plan the epochs that fit (the issue's bound for a full run is 60)")
    training.add_argument("--batch-size", type=int, default=config.batch_size)
    training.add_argument("--learning-rate", type=float, default=config.learning_rate)
    training.add_argument("--margin", type=float, default=config.margin_kappa, help="triplet margin κ")
    training.add_argument("--positive-weight", type=float, default=config.positive_weight,
                          help="weight of the positive-pair L2 term")
    training.add_argument("--hidden", type=int, default=encoder.hidden_size, help="LSTM width = embedding size per step")
    training.add_argument("--alpha", type=float, default=encoder.alpha, help="weight of the shoulder branch")
    training.add_argument("--beta", type=float, default=encoder.beta, help="weight of the box-size branch")
    training.add_argument("--imu-magnitudes", action="store_true",
                          help="the IMU Conv1D also sees |a| and |ω| (8 channels instead of the paper's 6)")
    training.add_argument("--hard-negatives", action="store_true", help="nearest other person as the negative")
    training.add_argument("--hard-negatives-from", type=int, default=config.hard_negatives_from_epoch, metavar="EPOCH",
                          help="with --hard-negatives: first epoch (1-based) that mines them; random negatives before")
    training.add_argument("--hard-fraction", type=float, default=config.hard_negative_fraction,
                          help="with --hard-negatives: share of samples given the hardest negative (the rest random)")
    training.add_argument("--negatives", choices=["one", "window"], default=config.negatives,
                          help="one other person per sample (the paper) or every other person of the window, "
                               "through a soft minimum")
    training.add_argument("--softmin-temperature", type=float, default=config.softmin_temperature, metavar="TAU",
                          help="with --negatives window: temperature of the soft minimum over negatives")
    training.add_argument("--normalisation", choices=["body-height", "pixels"], default=config.normalisation,
                          help="flow and shoulders in box heights (scale-free) or in pixels, before the per-channel divisors")
    training.add_argument("--distance", choices=["in-view", "all-steps"], default=config.distance,
                          help="the distance's mean over the steps the candidate is in view, or over every step (the paper)")
    training.add_argument("--no-augment", action="store_true", help="train without any augmentation")
    training.add_argument("--cutoff-hz", type=float, default=None, help="phone low-pass cut-off (default the phone SDK's)")
    training.add_argument("--threads", type=int, default=config.threads, help="torch CPU threads (shared machine: 1-2)")
    training.add_argument("--seed", type=int, default=config.seed)

    evaluate = commands.add_parser("evaluate", help="Table II on the test split for the model and baselines; ablations")
    _data_arguments(evaluate)
    evaluate.add_argument("--checkpoint", type=Path, required=True)
    evaluate.add_argument("--baselines", action="store_true", help="also score baselines 1-4 and train and score 6")
    evaluate.add_argument("--ablations", nargs="*", default=[], choices=["window", "lowpass"],
                          help="retrain and score per window length (100/150/180/200) or with/without low-pass")
    evaluate.add_argument("--ablation-epochs", type=int, default=10, help="epochs of each ablation retraining")
    evaluate.add_argument("--baseline-epochs", type=int, default=10, help="epochs of baselines 5 and 6")
    evaluate.add_argument("--report", type=Path, default=None, help="write the markdown tables here (and .json beside)")
    evaluate.add_argument("--cross-world", type=Path, nargs="*", default=[], metavar="RECORDINGS",
                          help="recordings of worlds the checkpoint was not trained on: the same tables on each one's "
                               "test split (feature caches inside each recording folder)")

    exporting = commands.add_parser("export", help="ONNX fp32 + int8 and the model card, measured on the test split")
    _data_arguments(exporting)
    exporting.add_argument("--checkpoint", type=Path, required=True)
    exporting.add_argument("--out", type=Path, default=Path("models"), help="destination folder (default models/)")

    joining = commands.add_parser("ensemble", help="join exported encoder sets into one models folder, measured on the test split")
    _data_arguments(joining)
    joining.add_argument("--members", type=Path, nargs="+", required=True,
                         help="folders `export` wrote; each is copied under --out by its folder name")
    joining.add_argument("--out", type=Path, default=Path("models"), help="destination folder (default models/)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    import torch

    from training import commands

    torch.set_num_threads(getattr(args, "threads", 1))
    paths = commands.DataPaths(args.recordings, args.features, args.cache)
    progress = not args.quiet
    if args.command == "features":
        print(json.dumps(commands.run_features(paths, progress, args.tracker, args.workers, args.camera_motion,
                                             args.detector), indent=1))
    elif args.command == "windows":
        print(json.dumps(commands.describe_windows(paths, WindowConfig(frames=args.frames), progress), indent=1))
    elif args.command == "train":
        from shared_proto.imu.filters import DEFAULT_CUTOFF_HZ

        summary = commands.run_train(
            paths, args.out, WindowConfig(frames=args.frames),
            EncoderConfig(hidden_size=args.hidden, alpha=args.alpha, beta=args.beta,
                          imu_magnitudes=args.imu_magnitudes),
            TrainConfig(margin_kappa=args.margin, positive_weight=args.positive_weight, epochs=args.epochs,
                        batch_size=args.batch_size, learning_rate=args.learning_rate, seed=args.seed,
                        threads=args.threads, hard_negatives=args.hard_negatives,
                        hard_negatives_from_epoch=args.hard_negatives_from, hard_negative_fraction=args.hard_fraction,
                        negatives=args.negatives, softmin_temperature=args.softmin_temperature,
                        normalisation=args.normalisation, distance=args.distance,
                        budget_s=None if args.budget_minutes is None else args.budget_minutes * 60),
            AugmentConfig.off() if args.no_augment else AugmentConfig(),
            args.cutoff_hz if args.cutoff_hz is not None else DEFAULT_CUTOFF_HZ,
            progress,
        )
        print(json.dumps(summary, indent=1))
    elif args.command == "evaluate":
        text, results = commands.run_evaluate(paths, args.checkpoint, args.baselines, tuple(args.ablations),
                                              args.ablation_epochs, args.baseline_epochs, progress,
                                              tuple(commands.DataPaths(r, None, args.cache) for r in args.cross_world))
        print(text)
        if args.report is not None:
            args.report.parent.mkdir(parents=True, exist_ok=True)
            args.report.write_text(text)
            args.report.with_suffix(".json").write_text(json.dumps(results, indent=1) + "\n")
    elif args.command == "export":
        card = commands.run_export(paths, args.checkpoint, args.out, progress)
        print(json.dumps({"out": str(args.out), "accuracy": card["accuracy"]}, indent=1))
    elif args.command == "ensemble":
        card = commands.run_ensemble(paths, args.members, args.out, progress)
        print(json.dumps({"out": str(args.out), "accuracy": card["accuracy"]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
