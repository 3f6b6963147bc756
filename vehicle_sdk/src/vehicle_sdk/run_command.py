"""``python -m vehicle_sdk run``: the live vehicle — receiver, camera, perception and matching in one process.

Follows the given rides (``--ride``, and those listed in ``--rides-file``, which is polled while running so
a booking agent can add and remove rides without a restart), takes every frame from the camera (or a video file, or a recording folder
played in real time), tracks the people in it, and at every stride decides for each phone that granted
this vehicle its IMU which person carries it. Each decision is signed and published back to the phone
and printed as one JSON line. Optional outputs: the results lines (DESIGN.md format), an annotated MP4
(boxes, track ids, distances to the phone, the chosen person highlighted) and a PNG timeline.

A recording folder's stamps are in the past: with ``--align-to DEVICE`` (simulations only) its frames are
moved onto the clock of that phone's replay (``python -m phone_sdk replay`` of ``imu/DEVICE.csv``, which
moves the phone's clock to the moment it starts), so camera and phone agree as they would live.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np
from phone_sdk.pipeline import process_csv

from vehicle_sdk.encoders import Encoders, ModelCardError, ModelsMissingError
from vehicle_sdk.ensemble import EncoderEnsemble, load_models
from vehicle_sdk.engine import MatchEngine
from vehicle_sdk.live import LiveDecision, LiveMatcher, device_name, paced
from vehicle_sdk.locate import add_model_arguments
from vehicle_sdk.matching import EvidenceOptions
from vehicle_sdk.perception.features_command import add_front_end_arguments, build_front_end
from vehicle_sdk.perception.recording import Recording, RecordingError
from vehicle_sdk.perception.sources import CameraSource, FrameSourceError, VideoFileSource
from vehicle_sdk.receiver import CoreLimits, DeletionReason, VehicleReceiver, VehicleReceiverOptions
from vehicle_sdk.receiver.cli import add_trust_arguments, start_receiver, tombstones_path
from vehicle_sdk.results import WindowResult, write_results
from vehicle_sdk.rides_file import RidesChange, RidesFile
from vehicle_sdk.vehicle_keys import VehicleKeys
from vehicle_sdk.visualize import AnnotatedVideoWriter, draw_overlay, draw_timeline, write_png


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("run", help="live: receive phones, track people, decide and publish matches",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--keys", type=Path, required=True, help="vehicle key file (python -m vehicle_sdk keygen)")
    add_trust_arguments(parser)
    parser.add_argument("--ride", action="append", default=[], help="ride id to follow all along (repeatable)")
    parser.add_argument("--rides-file", type=Path, metavar="PATH",
                        help="text file of ride ids, one per line, re-read while running: rides added are followed, "
                             "rides removed are unfollowed (replace it whole: write a temporary file, then rename)")
    parser.add_argument("--rides-poll-s", type=float, default=1.0, metavar="S", help="how often to check --rides-file")
    parser.add_argument("--connect", action="append", default=[], help="Zenoh endpoint to connect to (repeatable)")
    parser.add_argument("--listen", action="append", default=[], help="Zenoh endpoint to listen on (repeatable)")
    parser.add_argument("--zenoh-config", type=Path, help="Zenoh JSON5 config to start from (TLS, ACL users)")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--camera", help="camera device index or GStreamer/URL string")
    source.add_argument("--video", type=Path, help="video file, played in real time from now")
    source.add_argument("--recording", type=Path, help="recording folder (DESIGN.md), played in real time")
    parser.add_argument("--align-to", metavar="DEVICE",
                        help="with --recording: put its frames on the clock of the replay of imu/DEVICE.csv")
    parser.add_argument("--wait-for-phone", type=float, default=30.0, metavar="S",
                        help="with --align-to: how long to wait for that phone's first samples")
    add_model_arguments(parser)
    parser.add_argument("--allow-missing-models", action="store_true",
                        help="without exported encoders, run everything else and report every window uncertain")
    add_front_end_arguments(parser)
    parser.add_argument("--retain-after-match-s", type=float, default=30.0, metavar="S",
                        help="delete a rider's IMU this long after the vehicle's first match for them (default 30)")
    parser.add_argument("--settle-ms", type=float, default=500.0,
                        help="wait after a window's last frame for the phones' last batches of it")
    parser.add_argument("--seconds", type=float, help="stop after this long (default: end of the source or Ctrl-C)")
    parser.add_argument("--results-out", type=Path, help="write the results lines (JSONL) here at the end")
    parser.add_argument("--annotated-out", type=Path, help="write an annotated MP4 of what the vehicle saw")
    parser.add_argument("--timeline-png", type=Path, help="write the decision timeline as PNG at the end")
    parser.add_argument("--quiet", action="store_true", help="print only decisions (no status lines)")
    parser.set_defaults(run=run)


def _apply_rides(receiver: VehicleReceiver, change: RidesChange, fixed: set[str]) -> None:
    """Follow the rides the file added, unfollow those it removed (but never a ``--ride`` one); print the event."""
    for ride_id in change.added:
        receiver.follow(ride_id)
    unfollowed = [ride_id for ride_id in change.removed if ride_id not in fixed]
    for ride_id in unfollowed:
        receiver.unfollow(ride_id)
    line: dict[str, object] = {"event": "rides", "followed": list(change.added), "unfollowed": unfollowed,
                               "now": sorted(receiver.rides())}
    if change.invalid_lines:
        line["invalid_lines"] = list(change.invalid_lines)
    if change.error:
        line["error"] = change.error
    print(json.dumps(line), flush=True)


def _clock_shift_ns(receiver: VehicleReceiver, recording: Recording, device: str, wait_s: float,
                    stop: threading.Event, while_waiting: Callable[[], None]) -> int | None:
    """Live minus recorded UTC of the first sample of ``device``'s replay, once its first batch is in
    (``while_waiting`` runs between checks: the rides file may name the ride only now)."""
    recorded = process_csv(recording.path / "imu" / f"{device}.csv")
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline and not stop.is_set():
        for ride_id in receiver.rides():
            for grant_id in receiver.grants(ride_id):
                utc_ns = receiver.core.buffered_samples(ride_id, grant_id)[0]
                if len(utc_ns):
                    return int(utc_ns[0]) - int(recorded.start_utc_ns)
        while_waiting()
        time.sleep(0.05)
    return None


def _forget(engine: MatchEngine, ride_id: str, grant_id: bytes, reason: DeletionReason) -> None:
    """A grant's IMU was deleted (revoked, expired, rendezvous complete): drop its evidence and say so."""
    engine.forget(device_name(ride_id, grant_id))
    print(json.dumps({"event": "deleted", "device": device_name(ride_id, grant_id), "reason": reason.value}), flush=True)


def _decision_line(decision: LiveDecision, frame_rate: float, evidence: EvidenceOptions) -> str:
    """The decision as one JSON line; ``crossing`` says the named track overlapped another and ``still_phone`` that the
    phone was still among several candidates (the two reasons a sure pick can be ``uncertain``)."""
    result = decision.decided.result
    line = {
        "event": "decision",
        "device": result.device,
        "window_frames": [result.window_start_frame, result.window_end_frame],
        "t_s": round(result.window_end_frame / frame_rate, 2),
        "decision": result.decision.value,
        "track_id": result.track_id,
        "confidence": round(result.confidence, 3),
        "distances": {str(t): round(d, 3) for t, d in sorted(result.distances.items())},
        "crossing": result.track_id is not None and evidence.crossed(result.overlaps.get(result.track_id, 0.0)),
        "still_phone": decision.decided.verdict is not None and decision.decided.verdict.still_phone,
        "latency_ms": round(decision.latency_s * 1e3, 1),
        "published": decision.published,
    }
    return json.dumps(line)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    if args.align_to and not args.recording:
        print("run: --align-to needs --recording", file=sys.stderr)
        return 2
    if not args.ride and args.rides_file is None:
        print("run: give --ride or --rides-file", file=sys.stderr)
        return 2
    try:
        keys = VehicleKeys.load(args.keys)
        rides_file = RidesFile(args.rides_file) if args.rides_file is not None else None
        first_rides = rides_file.first_poll() if rides_file is not None else None
        try:
            encoders: Encoders | EncoderEnsemble | None = load_models(args.models, args.precision)
        except ModelsMissingError:
            if not args.allow_missing_models:
                raise
            encoders = None
        engine = MatchEngine(encoders)
        recording = Recording.open(args.recording) if args.recording else None
        front_end, _ = build_front_end(args, recording, recording.scene.fps if recording else 30.0)
        limits = CoreLimits(retain_after_final_match_ns=int(args.retain_after_match_s * 1e9))
        receiver_options = VehicleReceiverOptions(keys=keys, booking_keys=tuple(args.booking_key),
                                                  tombstones_file=tombstones_path(args), limits=limits,
                                                  rides=tuple(args.ride),
                                                  connect_endpoints=tuple(args.connect),
                                                  listen_endpoints=tuple(args.listen),
                                                  zenoh_config_file=args.zenoh_config,
                                                  on_deleted=lambda ride, grant, reason: _forget(engine, ride, grant, reason))
    except (ModelsMissingError, ModelCardError) as error:
        print(f"run: error: {error}", file=sys.stderr)
        return 3
    except (RecordingError, FrameSourceError, ValueError, OSError) as error:
        print(f"run: error: {error}", file=sys.stderr)
        return 2
    loaded = encoders.describe() if encoders is not None else "none: no exported encoders, every window is uncertain"
    print(json.dumps({"event": "models", "loaded": loaded, "calibrated": engine.options.calibrated}), flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    started = time.monotonic()
    started_receiver = start_receiver(receiver_options, "run")
    if started_receiver is None:
        return 2
    with started_receiver as receiver:
        print(json.dumps({"event": "listening", "endpoints": list(args.listen), "rides": list(args.ride)}), flush=True)
        if first_rides is not None:
            _apply_rides(receiver, first_rides, set(args.ride))
        next_poll = time.monotonic()

        def poll_rides() -> None:
            nonlocal next_poll
            if rides_file is None or time.monotonic() < next_poll:
                return
            next_poll = time.monotonic() + args.rides_poll_s
            change = rides_file.poll()
            if change is not None:
                _apply_rides(receiver, change, set(args.ride))

        poll_rides()
        fps = recording.scene.fps if recording else 30.0
        latest: dict[str, WindowResult] = {}

        def on_decision(decision: LiveDecision) -> None:
            latest[decision.decided.result.device] = decision.decided.result
            print(_decision_line(decision, fps, engine.options.evidence), flush=True)

        matcher = LiveMatcher(receiver, front_end, engine, settle_ms=args.settle_ms, on_decision=on_decision)
        if recording is not None:
            shift_ns = 0
            if args.align_to:
                shift = _clock_shift_ns(receiver, recording, args.align_to, args.wait_for_phone, stop, poll_rides)
                if shift is None:
                    print(f"run: no samples from {args.align_to}'s phone within {args.wait_for_phone} s", file=sys.stderr)
                    return 4
                shift_ns = shift
            else:
                shift_ns = time.time_ns() - int(recording.frame_utc_ns[0])
            source = recording.frames()
            matcher.box_scale_xy = (recording.scene.width_px / front_end.options.size_px[0],
                                    recording.scene.height_px / front_end.options.size_px[1])
            frames = paced(source, shift_ns)
        elif args.video:
            source = VideoFileSource(args.video)
            fps = source.fps
            frames = paced(source, time.time_ns())
        else:
            source = CameraSource(int(args.camera) if args.camera.isdigit() else args.camera)
            frames = iter(source)
        writer = None
        try:
            with source, front_end:
                for frame in frames:
                    if stop.is_set() or (args.seconds is not None and time.monotonic() - started > args.seconds):
                        break
                    poll_rides()
                    processed = matcher.process(frame)
                    if args.annotated_out is not None:
                        if writer is None:
                            height, width = processed.image_bgr.shape[:2]
                            writer = AnnotatedVideoWriter(args.annotated_out, fps, (width, height))
                        # The overlay shows the first phone's latest decision (the demo's rider).
                        rider = min(latest) if latest else None
                        writer.write(draw_overlay(processed.image_bgr, processed.tracks,
                                                  latest[rider] if rider else None))
                if not stop.is_set():
                    matcher.finish()
        finally:
            if writer is not None:
                writer.close()
        rejected = receiver.rejection_counts()
    results = matcher.results()
    if args.results_out is not None:
        write_results(args.results_out, results)
    if args.timeline_png is not None:
        by_device: dict[str, list] = {}
        for result in results:
            by_device.setdefault(result.device, []).append(result)
        frame_count = recording.frame_count if recording else max((r.window_end_frame for r in results), default=1) + 1
        write_png(args.timeline_png, draw_timeline(by_device, frame_count))
    latencies = [d.latency_s * 1e3 for d in matcher.decisions]
    wall_s = time.monotonic() - started
    print(json.dumps({"event": "done", "frames": matcher.frames_processed, "wall_s": round(wall_s, 2),
                      "decisions": len(results), "rejected": rejected,
                      "median_latency_ms": float(np.median(latencies)) if latencies else None}), flush=True)
    return 0
