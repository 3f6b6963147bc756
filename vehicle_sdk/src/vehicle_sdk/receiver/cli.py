"""``python -m vehicle_sdk keygen | public-key | receive``: the vehicle's identity and a live receiver."""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
from pathlib import Path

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
        "line per second with what is held and what was refused.",
    )
    receive.add_argument("--keys", type=Path, required=True, help="key file from keygen")
    receive.add_argument("--ride", action="append", required=True, help="ride id (repeatable)")
    receive.add_argument("--connect", action="append", default=[], help="Zenoh endpoint to connect to")
    receive.add_argument("--listen", action="append", default=[], help="Zenoh endpoint to listen on")
    receive.add_argument("--zenoh-config", type=Path, help="Zenoh JSON5 config to start from (TLS, ACL users)")
    receive.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    receive.set_defaults(run=_receive)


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
    from vehicle_sdk.receiver.vehicle_receiver import VehicleReceiver, VehicleReceiverOptions

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        options = VehicleReceiverOptions(
            key_file=args.keys,
            rides=tuple(args.ride),
            connect_endpoints=tuple(args.connect),
            listen_endpoints=tuple(args.listen),
            zenoh_config_file=args.zenoh_config,
        )
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with VehicleReceiver(options) as receiver:
        elapsed_s = 0.0
        while not stop.wait(1.0):
            elapsed_s += 1.0
            status = {
                "event": "status",
                "grants": {ride: [g.hex() for g in receiver.grants(ride)] for ride in receiver.rides()},
                "rejected": receiver.rejection_counts(),
            }
            print(json.dumps(status, sort_keys=True), flush=True)
            if args.seconds is not None and elapsed_s >= args.seconds:
                break
    return 0
