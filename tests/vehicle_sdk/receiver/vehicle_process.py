"""A real vehicle for the two-process test: a VehicleReceiver listening on loopback, trusting the
booking keys given (``--booking-key``, repeatable) and keeping its deletions in ``--tombstones`` if given.
Prints one JSON line per event (``ready``, phone ``presence``); on stdin ``grants`` it prints the grants
held, ``result`` publishes a sealed, signed MatchResult for every grant held, ``clock GRANT_HEX`` prints
that grant's clock estimate, ``held GRANT_HEX`` the number of samples held for it, ``rejections`` the
rejection counters, and ``dump PATH`` writes every buffer to PATH (npz) and exits."""

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import numpy as np
from rendezvous.v1 import match_pb2

from vehicle_sdk.receiver import VehicleReceiver, VehicleReceiverOptions

_print_lock = threading.Lock()


def emit(**event) -> None:
    with _print_lock:
        print(json.dumps(event), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--keys", type=Path, required=True)
    parser.add_argument("--booking-key", action="append", required=True)
    parser.add_argument("--ride", required=True)
    parser.add_argument("--listen", required=True)
    parser.add_argument("--tombstones", type=Path)
    args = parser.parse_args()
    options = VehicleReceiverOptions(
        key_file=args.keys,
        booking_keys=tuple(args.booking_key),
        rides=(args.ride,),
        listen_endpoints=(args.listen,),
        tombstones_file=args.tombstones,
        on_presence=lambda ride, grant_id, present: emit(event="presence", grant=grant_id.hex(), present=present),
    )
    with VehicleReceiver(options) as receiver:
        emit(event="ready")
        for line in sys.stdin:
            command, _, argument = line.strip().partition(" ")
            if command == "grants":
                emit(event="grants", grants=[g.hex() for g in receiver.grants(args.ride)])
            elif command == "clock":
                clock = receiver.clock_offset(args.ride, bytes.fromhex(argument))
                emit(event="clock", grant=argument, offset_ns=clock and clock.offset_ns,
                     uncertainty_ns=clock and clock.uncertainty_ns)
            elif command == "result":
                # A phone takes only results about a window within its grant: the last 5 s, here.
                now = time.time_ns()
                for grant_id in receiver.grants(args.ride):
                    receiver.publish_result(args.ride, grant_id, match_pb2.DECISION_MATCH, track_id=4, confidence=0.8,
                                            window_start_utc_ns=now - 5_000_000_000, window_end_utc_ns=now)
                emit(event="results_sent")
            elif command == "held":
                held = receiver.core.buffered_samples(args.ride, bytes.fromhex(argument))[0]
                emit(event="held", grant=argument, samples=len(held))
            elif command == "rejections":
                emit(event="rejections", rejections=receiver.rejection_counts())
            elif command == "dump":
                arrays = {}
                for grant_id in receiver.grants(args.ride):
                    utc_ns, samples, is_gap = receiver.core.buffered_samples(args.ride, grant_id)
                    arrays[f"{grant_id.hex()}_utc_ns"] = utc_ns
                    arrays[f"{grant_id.hex()}_samples"] = samples
                    arrays[f"{grant_id.hex()}_is_gap"] = is_gap
                np.savez(argument, **arrays)
                emit(event="dumped", rejections=receiver.rejection_counts())
                break
    return 0


if __name__ == "__main__":
    sys.exit(main())
