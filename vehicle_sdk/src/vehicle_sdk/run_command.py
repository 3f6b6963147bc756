"""``python -m vehicle_sdk run``: the live vehicle — receiver, camera, perception and matching in one process.

A thin wrapper over :class:`vehicle_sdk.Vehicle` in LIVE mode (:func:`vehicle_options` maps the arguments onto
:class:`vehicle_sdk.VehicleOptions`); what the command adds is the frame source, the JSON lines and the optional
outputs.

Follows the given rides (``--ride``, and those listed in ``--rides-file``, which is polled while running so
a booking agent can add and remove rides without a restart), takes every frame from the camera (or a video file, or a recording folder
played in real time), tracks the people in it, and at every stride decides for each phone that granted
this vehicle its IMU which person carries it. Each decision is signed and published back to the phone
and printed as one JSON line. Optional outputs: the results lines (docs/contracts.md, "Offline results"), an annotated MP4
(boxes, track ids, distances to the phone, the chosen person highlighted) and a PNG timeline.

A recording folder's stamps are in the past: with ``--align-to DEVICE`` (simulations only) its frames are
moved onto the clock of that phone's replay (``python -m phone_sdk replay`` of ``imu/DEVICE.csv``, which
moves the phone's clock to the moment it starts), so camera and phone agree as they would live; the show
requests the folder recorded for DEVICE (``requests.jsonl``) are sent again at their moved times, as the
phone's replayed IMU holds the answers.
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
from shared_proto.grant_id import GrantId
from shared_proto.imu.pipeline import process_csv

from vehicle_sdk.encoders import ModelCardError, ModelsMissingError
from vehicle_sdk.live import LiveDecision, device_name, paced
from vehicle_sdk.locate import add_model_arguments
from vehicle_sdk.matching import EvidenceOptions
from vehicle_sdk.perception.config import FrontEndConfig
from vehicle_sdk.perception.features_command import add_front_end_arguments
from vehicle_sdk.perception.recording import Recording, RecordingError
from vehicle_sdk.perception.sources import CameraSource, FrameSourceError, VideoFileSource
from vehicle_sdk.receiver import DeletionReason
from vehicle_sdk.receiver.cli import add_trust_arguments, tombstones_path
from vehicle_sdk.results_file import WindowResult, write_results
from vehicle_sdk.rides_file import RidesChange
from vehicle_sdk.show_policy import ShowPolicyOptions
from vehicle_sdk.show_requests_file import ShowRequestsFormatError, read_show_requests
from vehicle_sdk.vehicle import RidesCallback, RunningMode, Vehicle, VehicleOptions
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
    source.add_argument("--recording", type=Path, help="recording folder (docs/contracts.md), played in real time")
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
    parser.add_argument("--ask", action="store_true",
                        help="ask a phone for a gesture (a show request) when it lies still among people in view or "
                             "has had people in view for --ask-after-s without a match; decision lines then say "
                             "'asked' and 'answer'")
    parser.add_argument("--ask-after-s", type=float, default=ShowPolicyOptions.unmatched_s, metavar="S",
                        help="with --ask: seconds with people in view and no match before a moving phone is asked "
                             "(default %(default)s)")
    parser.add_argument("--ask-min-height-px", type=float, default=ShowPolicyOptions.min_person_height_px,
                        metavar="PX", help="with --ask: ask only once someone in view is this tall in the front end's "
                                           "frames, near enough for a raised arm to show (default %(default)s)")
    parser.add_argument("--settle-ms", type=float, default=500.0,
                        help="wait after a window's last frame for the phones' last batches of it")
    parser.add_argument("--seconds", type=float, help="stop after this long (default: end of the source or Ctrl-C)")
    parser.add_argument("--results-out", type=Path, help="write the results lines (JSONL) here at the end")
    parser.add_argument("--annotated-out", type=Path, help="write an annotated MP4 of what the vehicle saw")
    parser.add_argument("--timeline-png", type=Path, help="write the decision timeline as PNG at the end")
    parser.add_argument("--quiet", action="store_true", help="print only decisions (no status lines)")
    parser.set_defaults(run=run)


def _rides_line(change: RidesChange, now: list[str]) -> str:
    """The ``rides`` JSON line of a change the vehicle made from the rides file (``now``: the rides followed after)."""
    line: dict[str, object] = {"event": "rides", "followed": list(change.added), "unfollowed": list(change.removed),
                               "now": sorted(now)}
    if change.invalid_lines:
        line["invalid_lines"] = list(change.invalid_lines)
    if change.error:
        line["error"] = change.error
    return json.dumps(line)


def _clock_shift_ns(vehicle: Vehicle, recording: Recording, device: str, wait_s: float,
                    stop: threading.Event, while_waiting: Callable[[], None]) -> int | None:
    """Live minus recorded UTC of the first sample of ``device``'s replay, once its first batch is in
    (``while_waiting`` runs between checks: the rides file may name the ride only now)."""
    recorded = process_csv(recording.path / "imu" / f"{device}.csv")
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline and not stop.is_set():
        first_utc_ns = vehicle.first_imu_utc_ns()
        if first_utc_ns is not None:
            return first_utc_ns - int(recorded.start_utc_ns)
        while_waiting()
        time.sleep(0.05)
    return None


def _print_deleted(ride_id: str, grant_id: GrantId, reason: DeletionReason) -> None:
    """A grant's IMU was deleted (revoked, expired, rendezvous complete; the vehicle forgot its evidence): say so."""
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
        "asked": None if decision.asked is None else {
            "sequence": decision.asked.sequence, "beats_ms": list(decision.asked.gesture.beat_offsets_ms),
            "start_utc_ns": decision.asked.start_utc_ns, "because": decision.asked_because.reason.value},
        "answer": None if decision.answer is None else {
            "phone_score": round(decision.answer.phone.score, 3), "phone_lag_s": round(decision.answer.phone.lag_s, 2),
            "phone_followed": decision.answer.phone.matches, "track_id": decision.answer.track_id},
    }
    return json.dumps(line)


def vehicle_options(args: argparse.Namespace, on_decision: Callable[[LiveDecision], None] | None = None,
                    on_rides: RidesCallback | None = None) -> VehicleOptions:
    """The :class:`VehicleOptions` of ``run``'s arguments (the command is a thin wrapper over :class:`Vehicle`)."""
    return VehicleOptions(
        models=args.models, precision=args.precision, allow_missing_models=args.allow_missing_models,
        running_mode=RunningMode.LIVE, front_end=FrontEndConfig.from_args(args), key_file=args.keys,
        booking_keys=tuple(args.booking_key), tombstones_file=tombstones_path(args), rides=tuple(args.ride),
        rides_file=args.rides_file, rides_poll_s=args.rides_poll_s, connect_endpoints=tuple(args.connect),
        listen_endpoints=tuple(args.listen), zenoh_config_file=args.zenoh_config, recording=args.recording,
        settle_ms=args.settle_ms, retain_after_match_s=args.retain_after_match_s, on_decision=on_decision,
        on_deleted=_print_deleted, on_rides=on_rides,
        show_requests=(ShowPolicyOptions(unmatched_s=args.ask_after_s, min_person_height_px=args.ask_min_height_px)
                       if args.ask else None))


def run(args: argparse.Namespace) -> int:
    import zenoh

    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    if args.align_to and not args.recording:
        print("run: --align-to needs --recording", file=sys.stderr)
        return 2
    if not args.ride and args.rides_file is None:
        print("run: give --ride or --rides-file", file=sys.stderr)
        return 2
    latest: dict[str, WindowResult] = {}
    fps = 30.0

    def on_decision(decision: LiveDecision) -> None:
        latest[decision.device] = decision.decided.result
        print(_decision_line(decision, fps, vehicle.engine.options.evidence), flush=True)

    def on_rides(change: RidesChange) -> None:
        print(_rides_line(change, vehicle.rides()), flush=True)

    try:
        vehicle = Vehicle.create_from_options(vehicle_options(args, on_decision, on_rides))
    except (ModelsMissingError, ModelCardError) as error:
        print(f"run: error: {error}", file=sys.stderr)
        return 3
    except (RecordingError, FrameSourceError, ValueError, OSError, zenoh.ZError) as error:
        print(f"run: error: {error}", file=sys.stderr)
        return 2
    print(json.dumps({"event": "models", "loaded": vehicle.describe_models(), "calibrated": vehicle.calibrated}),
          flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    started = time.monotonic()
    recording = vehicle.recording
    with vehicle:
        print(json.dumps({"event": "listening", "endpoints": list(args.listen), "rides": list(args.ride)}), flush=True)
        vehicle.poll_rides()
        if recording is not None:
            fps = recording.scene.fps
            if args.align_to:
                shift = _clock_shift_ns(vehicle, recording, args.align_to, args.wait_for_phone, stop, vehicle.poll_rides)
                if shift is None:
                    print(f"run: no samples from {args.align_to}'s phone within {args.wait_for_phone} s", file=sys.stderr)
                    return 4
                shift_ns = shift
                # The phone replays the recording's IMU, answers included: ask what the recorded vehicle asked.
                try:
                    recorded = read_show_requests(recording.path)
                except ShowRequestsFormatError as error:
                    print(f"run: {error}; its show requests are not sent", file=sys.stderr)
                    recorded = []
                for request in recorded:
                    if request.device == args.align_to:
                        vehicle.schedule_show_request(request.start_utc_ns + shift_ns,
                                                      [offset / 1000.0 for offset in request.beats_ms])
            else:
                shift_ns = time.time_ns() - int(recording.frame_utc_ns[0])
            source = recording.frames()
            frames = paced(source, shift_ns)
        else:
            try:
                if args.video:
                    source = VideoFileSource(args.video)
                    fps = source.fps
                    frames = paced(source, time.time_ns())
                else:
                    source = CameraSource(int(args.camera) if args.camera.isdigit() else args.camera)
                    frames = iter(source)
            except (FrameSourceError, OSError) as error:
                print(f"run: error: {error}", file=sys.stderr)
                return 2
        writer = None
        try:
            with source:
                for frame in frames:
                    if stop.is_set() or (args.seconds is not None and time.monotonic() - started > args.seconds):
                        break
                    processed = vehicle.process(frame)
                    if args.annotated_out is not None:
                        if writer is None:
                            height, width = processed.image_bgr.shape[:2]
                            writer = AnnotatedVideoWriter(args.annotated_out, fps, (width, height))
                        # The overlay shows the first phone's latest decision (the demo's rider).
                        rider = min(latest) if latest else None
                        writer.write(draw_overlay(processed.image_bgr, processed.tracks,
                                                  latest[rider] if rider else None))
                if not stop.is_set():
                    vehicle.finish()
        finally:
            if writer is not None:
                writer.close()
        rejected = vehicle.rejection_counts()
        results = vehicle.results()
        latencies = [d.latency_s * 1e3 for d in vehicle.decisions]
        frames_processed = vehicle.frames_processed
    if args.results_out is not None:
        write_results(args.results_out, results)
    if args.timeline_png is not None:
        by_device: dict[str, list] = {}
        for result in results:
            by_device.setdefault(result.device, []).append(result)
        frame_count = recording.frame_count if recording else max((r.window_end_frame for r in results), default=1) + 1
        write_png(args.timeline_png, draw_timeline(by_device, frame_count))
    wall_s = time.monotonic() - started
    print(json.dumps({"event": "done", "frames": frames_processed, "wall_s": round(wall_s, 2),
                      "decisions": len(results), "rejected": rejected,
                      "median_latency_ms": float(np.median(latencies)) if latencies else None}), flush=True)
    return 0

