"""The vehicle for the phone core's interop test: a VehicleReceiver (``vehicle_sdk``, its own Zenoh session
listening on loopback) driven from stdin, since ``python -m vehicle_sdk receive`` only prints counts.

    python tests/phone_core/vehicle.py --keys K --booking-key B --ride R --listen EP

Every ``--interval`` seconds it prints ``{"event": "status", "held": {grant hex: samples}}``. stdin commands:
``result`` (sign, seal and put one MatchResult for every grant held, as a vehicle does; prints ``results``),
``show`` (ask every grant's phone for a 3-beat raise gesture; prints ``shows`` with each request's sequence),
``forged`` (for every grant: a result sealed under the grant's key but signed by a key that is not the
vehicle's, and one sealed under a wrong key, both put from a second session; prints ``forged``), ``dump PATH``
(writes the samples held per grant as JSON: ``utc_ns``, ``samples`` [M, 6], ``gap``; prints ``dumped``) and
``quit`` (or end of input).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import zenoh
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from rendezvous.v1 import match_pb2
from shared_proto import contract
from shared_proto.keys import match_key
from shared_proto.sealing import seal_bytes
from shared_proto.zenoh_config import session_config
from vehicle_sdk.receiver import VehicleReceiver, VehicleReceiverOptions
from vehicle_sdk.vehicle_keys import VehicleKeys

_print_lock = threading.Lock()


def emit(**event) -> None:
    with _print_lock:
        print(json.dumps(event, sort_keys=True), flush=True)


def forged_results(ride_id: str, vehicle_id: str, grant_id: bytes, batch_key: bytes) -> list[bytes]:
    """A result signed by a stranger's key under the grant's batch key, and one sealed under a wrong key."""
    now = time.time_ns()
    result = match_pb2.MatchResult(ride_id=ride_id, vehicle_id=vehicle_id, grant_id=grant_id, decision=match_pb2.DECISION_MATCH,
                                   track_id=99, confidence=1.0, window_start_utc_ns=now - 5_000_000_000,
                                   window_end_utc_ns=now, sequence=2**62).SerializeToString(deterministic=True)
    signature = Ed25519PrivateKey.generate().sign(contract.signing_input(contract.MATCH_CONTEXT, result))
    signed = match_pb2.SignedMatchResult(result=result, signature=signature).SerializeToString(deterministic=True)
    return [seal_bytes(contract.SEAL_MATCH, key, ride_id, grant_id, signed) for key in (batch_key, os.urandom(32))]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--keys", type=Path, required=True)
    parser.add_argument("--booking-key", required=True)
    parser.add_argument("--ride", required=True)
    parser.add_argument("--listen", required=True)
    parser.add_argument("--interval", type=float, default=0.5)
    args = parser.parse_args()
    keys = VehicleKeys.load(args.keys)
    options = VehicleReceiverOptions(keys=keys, booking_keys=(args.booking_key,), rides=(args.ride,),
                                     listen_endpoints=(args.listen,), tombstones_file=args.keys.with_name("tombstones"))
    stop = threading.Event()
    with VehicleReceiver(options) as receiver:
        def report() -> None:
            while not stop.wait(args.interval):
                held = {bytes(g).hex(): len(receiver.core.buffered_samples(args.ride, g)[0]) for g in receiver.grants(args.ride)}
                emit(event="status", held=held)

        threading.Thread(target=report, daemon=True).start()
        for line in sys.stdin:
            command, _, argument = line.strip().partition(" ")
            if command == "result":
                sequences = {}
                for grant_id in receiver.grants(args.ride):
                    now = time.time_ns()
                    sent = receiver.publish_result(args.ride, grant_id, match_pb2.DECISION_MATCH, track_id=3, confidence=0.9,
                                                   window_start_utc_ns=now - 5_000_000_000, window_end_utc_ns=now)
                    sequences[bytes(grant_id).hex()] = sent.sequence
                emit(event="results", sequences=sequences)
            elif command == "show":
                shows = {}
                for grant_id in receiver.grants(args.ride):
                    sent = receiver.send_show_request(args.ride, grant_id, [0, 900, 2300], match_pb2.GESTURE_KIND_RAISE)
                    shows[bytes(grant_id).hex()] = sent.sequence
                emit(event="shows", sequences=shows)
            elif command == "forged":
                with zenoh.open(session_config(connect=[args.listen])) as forger:
                    time.sleep(0.5)  # let the forger's routes reach the phone before it puts
                    for grant in receiver.core.grants(args.ride):
                        for payload in forged_results(args.ride, keys.vehicle_id, grant.grant_id, grant.batch_key):
                            forger.put(match_key(args.ride, grant.grant_id), payload, congestion_control=zenoh.CongestionControl.BLOCK)
                    time.sleep(0.5)
                emit(event="forged")
            elif command == "dump":
                held = {}
                for grant_id in receiver.grants(args.ride):
                    utc_ns, samples, gap = receiver.core.buffered_samples(args.ride, grant_id)
                    held[bytes(grant_id).hex()] = {"utc_ns": [int(t) for t in utc_ns], "samples": samples.tolist(),
                                                   "gap": [bool(g) for g in gap]}
                Path(argument).write_text(json.dumps(held))
                emit(event="dumped")
            elif command == "quit":
                break
        stop.set()
    return 0


if __name__ == "__main__":
    sys.exit(main())
