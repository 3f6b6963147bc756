"""``python -m vehicle_sdk locate RECORDING_DIR --out results.jsonl``: who carries each phone, offline.

Runs the front end over the folder (its ``detections.txt`` / ``keypoints.csv`` when present, else the
SDK's detector, tracker and pose model; or a ``features.npz`` made by ``python -m vehicle_sdk features``
with ``--features``), runs each ``imu/<device>.csv`` through the phone SDK's pipeline, and writes one
line per device per window in DESIGN.md's results format.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from phone_sdk.pipeline import process_csv
from tqdm import tqdm

from vehicle_sdk.encoders import ModelCardError, ModelsMissingError
from vehicle_sdk.ensemble import load_models
from vehicle_sdk.engine import EngineOptions, MatchEngine, box_at
from vehicle_sdk.features import PerceptionLog, read_feature_cache, track_overlaps, window_features, window_starts
from vehicle_sdk.imu_window import ImuWindow, imu_window_of_series
from vehicle_sdk.perception.features_command import add_front_end_arguments, build_front_end
from vehicle_sdk.perception.recording import Recording, RecordingError
from vehicle_sdk.perception.sources import FrameSourceError
from vehicle_sdk.results import WindowResult, write_results


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """``--models`` and ``--precision``, shared by every command that runs the encoders."""
    parser.add_argument("--models", type=Path, default=None,
                        help="folder with model_card.json and the ONNX encoders, or an ensemble card and its member folders "
                             "(default: models/)")
    parser.add_argument("--precision", choices=["int8", "fp32"], default=None, help="default: the card's (int8)")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("locate", help="find each phone's carrier in a recording folder; write results.jsonl",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recording", type=Path, help="recording folder (DESIGN.md layout)")
    parser.add_argument("--out", type=Path, default=None, help="results file (default: RECORDING_DIR/results.jsonl)")
    parser.add_argument("--features", type=Path, default=None,
                        help="use this feature cache (python -m vehicle_sdk features) instead of running the front end")
    add_model_arguments(parser)
    add_front_end_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def perceive(recording: Recording, args: argparse.Namespace) -> PerceptionLog:
    """The recording's perception log from the front end the arguments choose."""
    front_end, _ = build_front_end(args, recording, recording.scene.fps)
    source = recording.frames()
    with source, front_end:
        for frame in tqdm(source, total=recording.frame_count, unit="frame", desc="perception", disable=args.quiet):
            front_end.process(frame)
    return front_end.log()


def locate(recording: Recording, log: PerceptionLog, engine: MatchEngine) -> list[WindowResult]:
    """Every window's decision for every ``imu/<device>.csv`` of ``recording``, window by window in time order.

    Each device starts from no evidence: an engine reused across recordings carries nothing from one
    recording's ``phone0`` into another's.
    """
    options = engine.options
    feature_options = options.feature_options()
    width, height = log.size_px
    scale = (recording.scene.width_px / width, recording.scene.height_px / height)
    series = {}
    for path in sorted((recording.path / "imu").glob("*.csv")):
        try:
            series[path.stem] = process_csv(path)
        except (OSError, ValueError) as error:
            # The device still gets its lines (every window is "uncertain"): its file says nothing usable.
            print(f"locate: {path.name} unreadable ({error}); its windows are uncertain", file=sys.stderr)
            series[path.stem] = None
    for device in series:
        engine.forget(device)
    results: list[WindowResult] = []
    samples = engine.imu_samples
    for start in window_starts(log.frame_count, feature_options):
        tracks = window_features(log, start, feature_options)
        end = start + options.window_frames - 1
        boxes = {t.track_id: box_at(log, t.track_id, end, scale) for t in tracks}
        overlaps = track_overlaps(log, start, options.window_frames)
        t0, t1 = int(log.frame_utc_ns[start]), int(log.frame_utc_ns[end])
        for device, phone in series.items():
            imu: ImuWindow | None = None
            if phone is not None and len(phone) and phone.start_utc_ns <= t0 and phone.end_utc_ns >= t1:
                imu = imu_window_of_series(phone, t0, t1, samples)
            results.append(engine.decide(device, start, tracks, imu, boxes, overlaps).result)
    return results


def load_engine(args: argparse.Namespace) -> MatchEngine:
    encoders = load_models(args.models, args.precision)
    return MatchEngine(encoders, EngineOptions.for_models(encoders))


def run(args: argparse.Namespace) -> int:
    try:
        engine = load_engine(args)
        recording = Recording.open(args.recording)
        log = read_feature_cache(args.features).log if args.features else perceive(recording, args)
    except (ModelsMissingError, ModelCardError, RecordingError, FrameSourceError, ValueError) as error:
        print(f"locate: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("locate: interrupted, nothing written", file=sys.stderr)
        return 130
    if log.frame_count != recording.frame_count:
        print(f"locate: the features cover {log.frame_count} frames, the recording {recording.frame_count}",
              file=sys.stderr)
    if not engine.options.calibrated:
        print("locate: no matching.json beside the model card: open-set decisions use default, uncalibrated "
              "parameters", file=sys.stderr)
    results = locate(recording, log, engine)
    out = args.out or recording.path / "results.jsonl"
    count = write_results(out, results)
    print(f"locate: {count} lines ({len({r.device for r in results})} devices) -> {out}")
    return 0
