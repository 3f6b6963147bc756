"""``python -m vehicle_sdk locate RECORDING_DIR --out results.jsonl``: who carries each phone, offline.

Runs the front end over the folder (its ``detections.txt`` / ``keypoints.csv`` when present, else the
SDK's detector, tracker and pose model; or a ``features.npz`` made by ``python -m vehicle_sdk features``
with ``--features``), runs each ``imu/<device>.csv`` through the phone SDK's pipeline, and writes one
line per device per window in the results format (docs/contracts.md, "Offline results").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shared_proto.imu.grid import UniformImuSeries
from shared_proto.imu.pipeline import process_csv

from vehicle_sdk.encoders import ModelCardError, ModelsMissingError
from vehicle_sdk.engine import MatchEngine
from vehicle_sdk.features import PerceptionLog, WindowStep, read_feature_cache, window_steps
from vehicle_sdk.imu_window import ImuWindow, imu_window_of_series, series_covers
from vehicle_sdk.perception.features_command import add_front_end_arguments
from vehicle_sdk.perception.recording import Recording, RecordingError
from vehicle_sdk.perception.sources import FrameSourceError
from vehicle_sdk.results_file import WindowResult, write_results
from vehicle_sdk.show_answer import ShowAnswer, answer_end_utc_ns, answer_imu_span, answer_of, matched_by, phone_fit
from vehicle_sdk.show_requests_file import RecordedShowRequest, ShowRequestsFormatError, read_show_requests


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """``--models`` and ``--precision``, shared by every command that runs the encoders."""
    parser.add_argument("--models", type=Path, default=None,
                        help="folder with model_card.json and the ONNX encoders, or an ensemble card and its member folders "
                             "(default: models/)")
    parser.add_argument("--precision", choices=["int8", "fp32"], default=None, help="default: the card's (int8)")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("locate", help="find each phone's carrier in a recording folder; write results.jsonl",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recording", type=Path, help="recording folder (docs/contracts.md layout)")
    parser.add_argument("--out", type=Path, default=None, help="results file (default: RECORDING_DIR/results.jsonl)")
    parser.add_argument("--features", type=Path, default=None,
                        help="use this feature cache (python -m vehicle_sdk features) instead of running the front end")
    add_model_arguments(parser)
    parser.add_argument("--fusion", choices=["calibrated", "physics", "none"], default="calibrated",
                        help="calibrated: fuse the physics cue when matching.json says so (default); physics: fuse "
                             "(what a first calibration run needs); none: the encoders' distances alone")
    add_front_end_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def locate(recording: Recording, log: PerceptionLog, engine: MatchEngine) -> list[WindowResult]:
    """Every window's decision for every ``imu/<device>.csv`` of ``recording``, window by window in time order.

    Each device starts from no evidence: an engine reused across recordings carries nothing from one
    recording's ``phone0`` into another's. The show requests the folder's ``requests.jsonl`` recorded are replayed
    as live: the first window that ends once a request's answer time is over gets its answer
    (:func:`vehicle_sdk.show_answer.answer_of`), and an answer that names a candidate makes that window a
    ``match`` for them.
    """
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
    try:
        pending = sorted(read_show_requests(recording.path), key=lambda r: r.start_utc_ns)
    except (OSError, ShowRequestsFormatError) as error:
        print(f"locate: {error}; the requests are not replayed", file=sys.stderr)
        pending = []
    results: list[WindowResult] = []
    samples = engine.imu_samples
    for step in window_steps(log, engine.options.feature_options()):
        imu: dict[str, ImuWindow | None] = {
            device: imu_window_of_series(phone, step.t0_utc_ns, step.t1_utc_ns, samples)
            if series_covers(phone, step.t0_utc_ns, step.t1_utc_ns) else None
            for device, phone in series.items()
        }
        decided = engine.decide_window(step, imu, scale)
        for request in [r for r in pending if answer_end_utc_ns(r.start_utc_ns, _beats_s(r)) <= step.t1_utc_ns]:
            pending.remove(request)
            answer = _answer(request, series.get(request.device), log, step)
            if answer is not None and request.device in decided:
                decided[request.device] = matched_by(decided[request.device], answer, step.boxes(scale))
        results.extend(d.result for d in decided.values())
    return results


def _beats_s(request: RecordedShowRequest) -> list[float]:
    return [offset / 1000.0 for offset in request.beats_ms]


def _answer(request: RecordedShowRequest, phone: UniformImuSeries | None, log: PerceptionLog,
            step: WindowStep) -> ShowAnswer | None:
    """A recorded request's answer among the step's candidates; None when the phone's file does not cover it."""
    beats_s = _beats_s(request)
    if phone is None:
        return None
    t0_utc_ns, t1_utc_ns, samples = answer_imu_span(request.start_utc_ns, beats_s, phone.start_utc_ns)
    if not series_covers(phone, t0_utc_ns, t1_utc_ns):
        return None
    window = imu_window_of_series(phone, t0_utc_ns, t1_utc_ns, samples)
    return answer_of(phone_fit(window, request.start_utc_ns, beats_s), log, request.start_utc_ns, beats_s,
                     [track.track_id for track in step.tracks])


_FUSION_CHOICES = {"calibrated": None, "physics": True, "none": False}


def run(args: argparse.Namespace) -> int:
    """A thin wrapper over an OFFLINE :class:`~vehicle_sdk.vehicle.Vehicle`."""
    from vehicle_sdk.perception.config import FrontEndConfig
    from vehicle_sdk.vehicle import RunningMode, Vehicle, VehicleOptions

    try:
        vehicle = Vehicle.create_from_options(VehicleOptions(models=args.models, precision=args.precision,
                                                             running_mode=RunningMode.OFFLINE,
                                                             front_end=FrontEndConfig.from_args(args),
                                                             physics_fusion=_FUSION_CHOICES[args.fusion]))
        recording = Recording.open(args.recording)
        log = read_feature_cache(args.features).log if args.features else vehicle.perceive(recording, not args.quiet)
    except (ModelsMissingError, ModelCardError, RecordingError, FrameSourceError, ValueError) as error:
        print(f"locate: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("locate: interrupted, nothing written", file=sys.stderr)
        return 130
    if log.frame_count != recording.frame_count:
        print(f"locate: the features cover {log.frame_count} frames, the recording {recording.frame_count}",
              file=sys.stderr)
    if not vehicle.calibrated:
        print("locate: no matching.json fitted for these distances beside the model card: open-set decisions use "
              "default, uncalibrated parameters", file=sys.stderr)
    with vehicle:
        results = locate(recording, log, vehicle.engine)
    out = args.out or recording.path / "results.jsonl"
    count = write_results(out, results)
    print(f"locate: {count} lines ({len({r.device for r in results})} devices) -> {out}")
    return 0
