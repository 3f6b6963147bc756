"""A real vehicle for the attacks that need more than ``python -m vehicle_sdk receive`` shows: a
VehicleReceiver (its own Zenoh session, listening on loopback) that also publishes match results.

    python tests/security/vehicle.py --keys K --booking-key B --ride R --listen EP [--tombstones FILE]

Every ``--interval`` seconds it prints the CLI's status line (``grants``, ``held``, ``pending_queries``,
``rejected``) with, per grant held, ``accepted_batches`` and ``clock_exchanges`` added, and
``clock_replies_accepted``: the clock replies the core took, counted at
``ReceiverCore.handle_clock_reply``. stdin commands: ``result`` (publish one MatchResult for every grant
held; prints ``results`` with their sequences), ``show`` (send one ShowRequest with a random rhythm to every
grant held; prints ``shows`` with each grant's nonce and sequence), ``quit`` (or end of input).
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import numpy as np

from rendezvous.v1 import match_pb2

from vehicle_sdk.gesture import random_rhythm, rhythm_ms
from vehicle_sdk.receiver import VehicleReceiver, VehicleReceiverOptions
from vehicle_sdk.vehicle_keys import VehicleKeys

_print_lock = threading.Lock()


def emit(**event) -> None:
    with _print_lock:
        print(json.dumps(event, sort_keys=True), flush=True)


def status(receiver: VehicleReceiver, accepted_replies: list[int]) -> dict:
    held = {}
    for ride_id in receiver.rides():
        for grant_id in receiver.grants(ride_id):
            clock = receiver.clock_offset(ride_id, grant_id)
            held[grant_id.hex()] = {
                "samples": len(receiver.core.buffered_samples(ride_id, grant_id)[0]),
                "accepted_batches": receiver.core.accepted_batches(ride_id, grant_id),
                "clock_offset_ns": None if clock is None else clock.offset_ns,
                "clock_uncertainty_ns": None if clock is None else clock.uncertainty_ns,
                "clock_exchanges": 0 if clock is None else clock.exchanges,
            }
    return {
        "event": "status",
        "grants": {ride: [g.hex() for g in receiver.grants(ride)] for ride in receiver.rides()},
        "held": held,
        "pending_queries": receiver.pending_queries(),
        "rejected": receiver.rejection_counts(),
        "clock_replies_accepted": accepted_replies[0],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--keys", type=Path, required=True)
    parser.add_argument("--booking-key", required=True)
    parser.add_argument("--ride", required=True)
    parser.add_argument("--listen", required=True)
    parser.add_argument("--tombstones", type=Path)
    parser.add_argument("--interval", type=float, default=0.5)
    args = parser.parse_args()
    options = VehicleReceiverOptions(
        keys=VehicleKeys.load(args.keys),
        booking_keys=(args.booking_key,),
        rides=(args.ride,),
        listen_endpoints=(args.listen,),
        tombstones_file=args.tombstones,
    )
    stop = threading.Event()
    rng = np.random.default_rng()
    with VehicleReceiver(options) as receiver:
        accepted = [0]
        original = receiver.core.handle_clock_reply

        def counting(payload, probe, received_utc_ns):
            taken = original(payload, probe, received_utc_ns)
            accepted[0] += int(taken)
            return taken

        receiver.core.handle_clock_reply = counting

        def report() -> None:
            while not stop.wait(args.interval):
                emit(**status(receiver, accepted))

        threading.Thread(target=report, daemon=True).start()
        for line in sys.stdin:
            command = line.strip()
            if command == "result":
                sequences = {}
                for grant_id in receiver.grants(args.ride):
                    now = time.time_ns()
                    sent = receiver.publish_result(args.ride, grant_id, match_pb2.DECISION_MATCH, track_id=3,
                                                   confidence=0.9, window_start_utc_ns=now - 5_000_000_000,
                                                   window_end_utc_ns=now)
                    sequences[grant_id.hex()] = sent.sequence
                emit(event="results", sequences=sequences)
            elif command == "show":
                shows = {}
                for grant_id in receiver.grants(args.ride):
                    rhythm = rhythm_ms(random_rhythm(rng))
                    sent = receiver.send_show_request(args.ride, grant_id, rhythm, match_pb2.GESTURE_KIND_RAISE)
                    shows[grant_id.hex()] = {"nonce": sent.nonce.hex(), "sequence": sent.sequence, "beats_ms": rhythm}
                emit(event="shows", shows=shows)
            elif command == "quit":
                break
        stop.set()
    return 0


if __name__ == "__main__":
    sys.exit(main())
