"""``python -m phone_sdk replay``: replay a recording as a live phone would stream it.

Reads a recording CSV (``imu/<device>.csv``, docs/contracts.md) or a TyRex folder, signs a grant for
the given ride and vehicle with the ride key the booking's ticket names, and pushes the samples through a :class:`PhoneSender` paced in real
time (or ``--speed`` times faster). The recording's clock is moved to now: its first sample is
stamped as received at the moment the replay starts, so the grant (which starts now) covers it.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from shared_proto.imu.checks import ImuInputError
from phone_sdk.consent import FIELD_NAMES, ConsentError, DeviceKey, InvalidVehicleKeyError
from shared_proto.imu.filters import DEFAULT_CUTOFF_HZ
from shared_proto.imu.grid import SAMPLE_PERIOD_NS
from shared_proto.imu.recording import (
    AndroidRecording,
    CoreMotionRecording,
    RecordingFormatError,
    read_recording_csv,
    read_tyrex_android,
    read_tyrex_ios,
)
from phone_sdk.sender import PhoneSender, PhoneSenderOptions

CHUNK_SAMPLES = 10


def load(path: Path) -> CoreMotionRecording | AndroidRecording:
    """A recording CSV file, a TyRex iOS folder or a TyRex Android folder."""
    if path.is_dir():
        if (path / "linear-acceleration.txt").exists():
            return read_tyrex_android(path)
        return read_tyrex_ios(path)
    return read_recording_csv(path)


def _since_boot_s(recording: CoreMotionRecording | AndroidRecording) -> np.ndarray:
    if isinstance(recording, AndroidRecording):
        return recording.elapsed_realtime_ns / 1e9
    return recording.seconds_since_boot


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _on_grid(shift_ns: int) -> int:
    """A time shift rounded up to whole grid periods: the replayed grid then holds exactly the
    values of the offline one (``process_csv``), only later by a whole number of samples."""
    return -(-shift_ns // SAMPLE_PERIOD_NS) * SAMPLE_PERIOD_NS


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m phone_sdk replay",
        description="Replay a recording (CSV or TyRex folder) as a live phone would stream it: grant, sealed batches, history, clock.",
        epilog="example: python -m phone_sdk replay scene/imu/rider.csv --ride Qm3x... "
        "--vehicle-key rdzv-vehicle-v1:... --ride-key ride.key --ticket rdzv-ticket-v1:... "
        "--listen tcp/127.0.0.1:7450 --speed 4",
    )
    parser.add_argument("file", type=Path, help="recording CSV (imu/<device>.csv) or a TyRex recording folder")
    parser.add_argument("--ride", required=True, help="the ride id from the booking")
    parser.add_argument("--vehicle-key", required=True, help="the vehicle's public key, rdzv-vehicle-v1:...")
    parser.add_argument("--ride-key", type=Path, required=True, metavar="FILE",
                        help="this ride's key file (python -m phone_sdk ride-key)")
    parser.add_argument("--ticket", required=True, help="the booking's ride ticket for that key, rdzv-ticket-v1:...")
    parser.add_argument("--speed", type=float, default=1.0, help="replay speed: 1 = real time, 10 = ten times faster (default 1)")
    parser.add_argument("--connect", action="append", default=[], metavar="LOCATOR", help="Zenoh endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--listen", action="append", default=[], metavar="LOCATOR", help="Zenoh endpoint to listen on (repeatable)")
    parser.add_argument("--mode", default="peer", choices=["peer", "client"], help="Zenoh mode (default peer)")
    parser.add_argument("--zenoh-config", type=Path, help="a Zenoh JSON5 config file to start from (TLS, credentials)")
    parser.add_argument("--fields", default="acceleration,rotation_rate", help=f"fields to share, comma-separated from {sorted(FIELD_NAMES)}")
    parser.add_argument("--validity-minutes", type=float, default=10.0, help="grant validity (default 10, at most 30)")
    parser.add_argument("--cutoff-hz", type=float, default=DEFAULT_CUTOFF_HZ, help=f"low-pass cut-off (default {DEFAULT_CUTOFF_HZ:g} Hz)")
    parser.add_argument("--wait-for-vehicle", type=float, default=0.0, metavar="S", help="wait up to S seconds for a subscriber before starting")
    parser.add_argument("--linger", type=float, default=0.0, metavar="S", help="keep serving grant, history and clock S seconds after the end")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.speed <= 0:
        print("error: --speed must be positive", file=sys.stderr)
        return 2
    try:
        recording = load(args.file)
    except (OSError, RecordingFormatError) as error:
        print(f"error: cannot read {args.file}: {error}", file=sys.stderr)
        return 2
    if len(recording) == 0:
        print(f"error: {args.file} holds no samples", file=sys.stderr)
        return 2
    since_boot_s = _since_boot_s(recording)
    start_wall_ns = time.time_ns()
    has_receipts = isinstance(recording, CoreMotionRecording) and recording.received_utc_ns is not None
    boot_utc_ns = None if has_receipts else _on_grid(start_wall_ns - int(round(since_boot_s[0] * 1e9)))
    try:
        options = PhoneSenderOptions(
            ride_id=args.ride,
            vehicle_key=args.vehicle_key,
            device_key=DeviceKey.load(args.ride_key),
            ticket=args.ticket,
            fields=tuple(name.strip() for name in args.fields.split(",") if name.strip()),
            validity_minutes=args.validity_minutes,
            cutoff_hz=args.cutoff_hz,
            boot_utc_ns=boot_utc_ns,
            mode=args.mode,
            connect_endpoints=tuple(args.connect),
            listen_endpoints=tuple(args.listen),
            zenoh_config_file=args.zenoh_config,
        )
    except InvalidVehicleKeyError as error:
        print(f"error: --vehicle-key: {error}", file=sys.stderr)
        return 2
    except (ConsentError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    # SIGTERM closes the sender cleanly, as Ctrl-C does (liveliness token withdrawn, session closed).
    signal.signal(signal.SIGTERM, _interrupt)
    with PhoneSender(options) as sender:
        print(json.dumps({"event": "grant", "ride_id": args.ride, "grant_id": sender.grant.grant_id.hex(), "imu_key": sender.imu_key}), flush=True)
        if args.wait_for_vehicle > 0 and not sender.wait_for_subscriber(args.wait_for_vehicle):
            print("warning: no subscriber yet; streaming anyway (history serves a late vehicle)", file=sys.stderr)
        try:
            _stream(sender, recording, since_boot_s, args, has_receipts)
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
        except ImuInputError as error:
            print(f"error: {error}", file=sys.stderr)
            return 1
        if args.linger > 0:
            time.sleep(args.linger)
    summary = {
        "event": "done",
        "samples": len(recording),
        "batches_sent": sender.stats.batches_sent,
        "payload_bytes_sent": sender.stats.payload_bytes_sent,
        "rejections": dict(sender.rejections),
    }
    print(json.dumps(summary), flush=True)
    return 0


def _stream(sender: PhoneSender, recording, since_boot_s: np.ndarray, args, has_receipts: bool) -> None:
    started = time.monotonic()
    shift_ns = _on_grid(time.time_ns() - int(recording.received_utc_ns[0])) if has_receipts else 0
    progress = tqdm(total=len(recording), unit="sample", disable=args.no_progress, file=sys.stderr)
    for start in range(0, len(recording), CHUNK_SAMPLES):
        rows = slice(start, start + CHUNK_SAMPLES)
        due = (since_boot_s[min(start + CHUNK_SAMPLES, len(recording)) - 1] - since_boot_s[0]) / args.speed
        delay = due - (time.monotonic() - started)
        if delay > 0:
            time.sleep(delay)
        if isinstance(recording, AndroidRecording):
            sender.push_android(recording.elapsed_realtime_ns[rows], recording.linear_acceleration_mps2[rows], recording.gyroscope_radps[rows])
        else:
            sender.push_core_motion(
                recording.seconds_since_boot[rows],
                recording.user_acceleration_g[rows],
                recording.rotation_rate_radps[rows],
                recording.received_utc_ns[rows] + shift_ns if has_receipts else None,
                gravity_g=None if recording.gravity_g is None else recording.gravity_g[rows],
            )
        progress.update(len(recording.seconds_since_boot[rows]) if isinstance(recording, CoreMotionRecording) else len(recording.elapsed_realtime_ns[rows]))
    progress.close()


def ride_key_main(argv: list[str] | None = None) -> int:
    """``python -m phone_sdk ride-key --out FILE``: a fresh ride key; prints its public key (base64url)."""
    parser = argparse.ArgumentParser(prog="python -m phone_sdk ride-key",
                                     description="Make a fresh per-ride Ed25519 key file (mode 0600) and print its "
                                                 "public key, which the booking signs a ride ticket for.")
    parser.add_argument("--out", type=Path, required=True, help="key file to create (secret; refuses to replace one)")
    args = parser.parse_args(argv)
    key = DeviceKey.generate()
    try:
        key.save(args.out)
    except ConsentError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(key.public_text)
    return 0
