"""A real vehicle for the two-process test: a VehicleReceiver listening on loopback. Prints one JSON
line per event (granted grants, phone presence); on stdin ``result`` it publishes a signed
MatchResult for every grant held, on ``clock`` it prints the clock estimate, on ``held GRANT_HEX`` the number of samples
held for that grant, on ``dump PATH`` it writes every buffer to PATH (npz) and exits."""

import argparse
import json
import sys
import threading

import numpy as np
from rendezvous.v1 import match_pb2

from vehicle_sdk.receiver import VehicleReceiver, VehicleReceiverOptions

_print_lock = threading.Lock()


def emit(**event) -> None:
    with _print_lock:
        print(json.dumps(event), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--keys", required=True)
    parser.add_argument("--ride", required=True)
    parser.add_argument("--listen", required=True)
    args = parser.parse_args()
    options = VehicleReceiverOptions(
        key_file=args.keys,
        rides=(args.ride,),
        listen_endpoints=(args.listen,),
        on_presence=lambda ride, grant_hex, present: emit(event="presence", grant=grant_hex, present=present),
    )
    with VehicleReceiver(options) as receiver:
        emit(event="ready")
        for line in sys.stdin:
            command, _, argument = line.strip().partition(" ")
            if command == "grants":
                emit(event="grants", grants=[g.hex() for g in receiver.grants(args.ride)])
            elif command == "clock":
                clock = receiver.clock_offset(args.ride)
                emit(event="clock", offset_ns=clock and clock.offset_ns, uncertainty_ns=clock and clock.uncertainty_ns)
            elif command == "result":
                for grant_id in receiver.grants(args.ride):
                    receiver.publish_result(args.ride, grant_id, match_pb2.DECISION_MATCH, track_id=4, confidence=0.8)
                emit(event="results_sent")
            elif command == "held":
                held = receiver.core.buffered_samples(args.ride, bytes.fromhex(argument))[0]
                emit(event="held", grant=argument, samples=len(held))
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
