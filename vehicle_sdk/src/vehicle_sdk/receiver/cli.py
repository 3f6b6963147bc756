"""``python -m vehicle_sdk keygen | public-key | receive``: the vehicle's identity and a live receiver."""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
from pathlib import Path

from vehicle_sdk.receiver.vehicle_receiver import VehicleReceiver, VehicleReceiverOptions
from vehicle_sdk.vehicle_keys import VehicleKeyFileError, VehicleKeys


def register(subparsers: argparse._SubParsersAction) -> None:
    keygen = subparsers.add_parser(
        "keygen",
        help="generate the vehicle's keys and print its public key text",
        description="Generate a vehicle's X25519 + Ed25519 keys into a 0600 key file and print the "
        "VehiclePublicKey text form (rdzv-vehicle-v1:...) that the booking hands to riders' phones.",
    )
    keygen.add_argument("--vehicle-id", required=True, help="1-128 characters of [A-Za-z0-9_-]")
    keygen.add_argument("--out", type=Path, required=True, help="key file to create (secret)")
    keygen.add_argument("--force", action="store_true", help="replace an existing key file")
    keygen.set_defaults(run=_keygen)

    public = subparsers.add_parser("public-key", help="print the public key text of a key file")
    public.add_argument("key_file", type=Path)
    public.set_defaults(run=_public_key)

    receive = subparsers.add_parser(
        "receive",
        help="follow rides and log what arrives (grants, batches, rejections) until Ctrl-C",
        description="Run a VehicleReceiver: follow the given rides over Zenoh and print one JSON "
        "line per second with what is held (per grant: samples, the phone's clock offset) and what was refused.",
    )
    receive.add_argument("--keys", type=Path, required=True, help="key file from keygen")
    add_trust_arguments(receive)
    receive.add_argument("--ride", action="append", required=True, help="ride id (repeatable)")
    receive.add_argument("--connect", action="append", default=[], help="Zenoh endpoint to connect to")
    receive.add_argument("--listen", action="append", default=[], help="Zenoh endpoint to listen on")
    receive.add_argument("--zenoh-config", type=Path, help="Zenoh JSON5 config to start from (TLS, ACL users)")
    receive.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    receive.set_defaults(run=_receive)


def add_trust_arguments(parser: argparse.ArgumentParser) -> None:
    """``--booking-key`` (required, repeatable) and ``--tombstones``: whom the vehicle trusts, what it remembers."""
    parser.add_argument("--booking-key", action="append", required=True, metavar="rdzv-booking-v1:...",
                        help="public key of a booking service whose ride tickets this vehicle trusts (repeatable); "
                             "a grant without a valid ticket is refused")
    parser.add_argument("--tombstones", type=Path, metavar="FILE",
                        help="where deleted grants are remembered across restarts (default: KEYS.tombstones beside "
                             "the key file)")


def tombstones_path(args: argparse.Namespace) -> Path:
    """``--tombstones``, or the key file's path with ``.tombstones`` appended."""
    return args.tombstones or args.keys.with_name(args.keys.name + ".tombstones")


def start_receiver(options: VehicleReceiverOptions, command: str) -> VehicleReceiver | None:
    """The receiver of ``options``, or None after a one-line error (a bad tombstones file, Zenoh refusing an endpoint)."""
    import zenoh

    try:
        return VehicleReceiver(options)
    except (ValueError, OSError, zenoh.ZError) as error:
        print(f"{command}: error: {error}", file=sys.stderr)
        return None


def _held(receiver: VehicleReceiver) -> dict[str, dict[str, int | None]]:
    """Per grant held (hex): samples buffered, and the phone's clock offset and its uncertainty (ns, None before a probe)."""
    held: dict[str, dict[str, int | None]] = {}
    for ride_id in receiver.rides():
        for grant_id in receiver.grants(ride_id):
            clock = receiver.clock_offset(ride_id, grant_id)
            held[grant_id.hex()] = {
                "samples": len(receiver.core.buffered_samples(ride_id, grant_id)[0]),
                "clock_offset_ns": None if clock is None else clock.offset_ns,
                "clock_uncertainty_ns": None if clock is None else clock.uncertainty_ns,
            }
    return held


def _keygen(args: argparse.Namespace) -> int:
    try:
        keys = VehicleKeys.generate(args.vehicle_id)
        keys.save(args.out, overwrite=args.force)
    except (ValueError, VehicleKeyFileError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(keys.public_text)
    return 0


def _public_key(args: argparse.Namespace) -> int:
    try:
        print(VehicleKeys.load(args.key_file).public_text)
    except VehicleKeyFileError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


def _receive(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        options = VehicleReceiverOptions(
            keys=VehicleKeys.load(args.keys),
            booking_keys=tuple(args.booking_key),
            tombstones_file=tombstones_path(args),
            rides=tuple(args.ride),
            connect_endpoints=tuple(args.connect),
            listen_endpoints=tuple(args.listen),
            zenoh_config_file=args.zenoh_config,
        )
    except ValueError as error:
        print(f"receive: error: {error}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    receiver = start_receiver(options, "receive")
    if receiver is None:
        return 2
    with receiver:
        elapsed_s = 0.0
        while not stop.wait(1.0):
            elapsed_s += 1.0
            status = {
                "event": "status",
                "grants": {ride: [g.hex() for g in receiver.grants(ride)] for ride in receiver.rides()},
                "held": _held(receiver),
                "pending_queries": receiver.pending_queries(),
                "rejected": receiver.rejection_counts(),
            }
            print(json.dumps(status, sort_keys=True), flush=True)
            if args.seconds is not None and elapsed_s >= args.seconds:
                break
    return 0
