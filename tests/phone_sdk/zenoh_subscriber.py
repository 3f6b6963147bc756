"""A vehicle-side subscriber process for the phone SDK's two-process tests (not a test module).

Listens (or connects) on loopback, follows one ride: takes the sealed grant, opens it (and so its
batch key) with the vehicle's X25519 secret, subscribes to the sealed batches, probes the phone's clock
with a sealed probe and queries the phone's history once it has the grant. Writes what it saw as
JSON: every sequence in arrival order, the decoded samples, the padded size of every batch, and
whether a wrong key could open anything. Exits when the phone's liveliness token goes away (or at
--timeout).

    python tests/phone_sdk/zenoh_subscriber.py --listen tcp/127.0.0.1:PORT --ride R --vehicle-secret HEX --out F
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time

import numpy as np
import zenoh
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey

from shared_proto.batch import decode_batch
from shared_proto.zenoh_config import session_config
from rendezvous.v1 import clock_pb2, consent_pb2, imu_pb2
from shared_proto.contract import CHALLENGE_BYTES, SEAL_CLOCK_PROBE, SEAL_CLOCK_REPLY
from shared_proto.keys import clock_key, ride_wildcard
from shared_proto.sealing import SealError, open_grant, open_sealed, open_sealed_batch, seal_bytes


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--ride", required=True)
    parser.add_argument("--vehicle-secret", required=True, help="X25519 private key, hex")
    parser.add_argument("--out", required=True)
    parser.add_argument("--timeout", type=float, default=60.0)
    parser.add_argument("--stop-after-batches", type=int, default=0, help="exit (without a clean close) after N live batches")
    args = parser.parse_args()

    secret = X25519PrivateKey.from_private_bytes(bytes.fromhex(args.vehicle_secret))
    session = zenoh.open(session_config(listen=args.listen or (), connect=args.connect or ()))

    lock = threading.Lock()
    state = {"grant": None, "key": None, "pending": [], "wrong_key_opened": None}
    alive_seen, alive_gone = threading.Event(), threading.Event()
    got_grant = threading.Event()

    def on_grant(sample: zenoh.Sample) -> None:
        message = consent_pb2.ConsentMessage.FromString(sample.payload.to_bytes())
        if message.WhichOneof("body") != "sealed_grant":
            return
        grant_id = bytes.fromhex(str(sample.key_expr).rsplit("/", 1)[1])
        signed = consent_pb2.SignedGrant.FromString(open_grant(message.sealed_grant, secret, args.ride, grant_id))
        grant = consent_pb2.ConsentGrant.FromString(signed.grant)
        with lock:
            if state["grant"] is None:
                state["grant"] = grant
                state["key"] = grant.batch_key
                try:
                    open_grant(message.sealed_grant, X25519PrivateKey.generate(), args.ride, grant_id)
                    state["wrong_key_opened"] = True
                except SealError:
                    state["wrong_key_opened"] = False
        got_grant.set()

    def on_imu(sample: zenoh.Sample) -> None:
        with lock:
            state["pending"].append(("live", time.time_ns(), sample.payload.to_bytes()))
            if args.stop_after_batches and len(state["pending"]) >= args.stop_after_batches:
                os._exit(3)

    def on_alive(sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            alive_seen.set()
        elif alive_seen.is_set():
            alive_gone.set()

    entities = [
        session.declare_subscriber(ride_wildcard(args.ride, "grant"), on_grant),
        session.declare_subscriber(ride_wildcard(args.ride, "imu"), on_imu),
        session.liveliness().declare_subscriber(ride_wildcard(args.ride, "alive"), on_alive, history=True),
    ]
    deadline = time.monotonic() + args.timeout
    while not got_grant.is_set() and time.monotonic() < deadline:
        for reply in session.get(ride_wildcard(args.ride, "grant"), timeout=1.0):
            if reply.ok is not None:
                on_grant(reply.ok)
    clock_replies = 0
    # The phone declares its liveliness token after its queryables: once the token is seen, a probe and a
    # history query reach them (a grant fetched from the grant queryable can arrive before the others are declared).
    if got_grant.is_set() and alive_seen.wait(timeout=max(0.0, deadline - time.monotonic())):
        # The clock probe first: it is answered at once, while a short replay's phone may be gone by the time the
        # history query below has collected its replies.
        grant = state["grant"]
        challenge = os.urandom(CHALLENGE_BYTES)
        probe = clock_pb2.ClockProbe(probe_id=9, vehicle_send_utc_ns=time.time_ns(), challenge=challenge).SerializeToString()
        sealed_probe = seal_bytes(SEAL_CLOCK_PROBE, grant.batch_key, args.ride, grant.grant_id, probe)
        for reply in session.get(clock_key(args.ride, grant.grant_id), payload=sealed_probe, timeout=2.0):
            if reply.ok is not None:
                plaintext = open_sealed(SEAL_CLOCK_REPLY, grant.batch_key, args.ride, grant.grant_id, reply.ok.payload.to_bytes())
                answer = clock_pb2.ClockReply.FromString(plaintext)
                clock_replies += (answer.probe_id == 9 and answer.challenge == challenge
                                  and answer.phone_send_utc_ns >= answer.phone_receive_utc_ns)
        # Every history reply carries the same key: Zenoh's default consolidation would keep one.
        for reply in session.get(ride_wildcard(args.ride, "imu"), timeout=2.0, consolidation=zenoh.ConsolidationMode.NONE):
            if reply.ok is not None:
                with lock:
                    state["pending"].append(("history", time.time_ns(), reply.ok.payload.to_bytes()))
    while not alive_gone.is_set() and time.monotonic() < deadline:
        time.sleep(0.05)
    for entity in entities:
        entity.undeclare()
    session.close()

    grant = state["grant"]
    record = {
        "live": [],
        "history": [],
        "samples": {},
        "wrong_key_opened": state["wrong_key_opened"],
        "wrong_batch_key_opened": False,
        "clock_replies": clock_replies,
        "padded_bytes": [],
    }
    for source, received_ns, payload in state["pending"]:
        sealed = imu_pb2.SealedBatch.FromString(payload)
        batch = open_sealed_batch(sealed, state["key"], args.ride)
        try:
            open_sealed_batch(sealed, os.urandom(32), args.ride)
            record["wrong_batch_key_opened"] = True
        except SealError:
            pass
        decoded = decode_batch(batch)
        record["padded_bytes"].append(batch.ByteSize())
        record[source].append({"sequence": sealed.sequence, "received_ns": received_ns, "first_sample_utc_ns": decoded.start_utc_ns})
        record["samples"][str(sealed.sequence)] = {
            "start_utc_ns": decoded.start_utc_ns,
            "acceleration_mps2": np.asarray(decoded.acceleration_mps2).tolist() if decoded.acceleration_mps2 is not None else None,
            "rotation_rate_radps": np.asarray(decoded.rotation_rate_radps).tolist() if decoded.rotation_rate_radps is not None else None,
            "gap": decoded.gap.tolist(),
        }
    record["not_before_utc_ns"] = grant.not_before_utc_ns if grant else None
    with open(args.out, "w") as handle:
        json.dump(record, handle)
    return 0


if __name__ == "__main__":
    sys.exit(main())
