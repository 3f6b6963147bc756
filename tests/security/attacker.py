"""An outsider on the Zenoh network of a ride (docs/protocol.md, "What an outsider can and cannot do").

It opens its own Zenoh session (``shared_proto.zenoh_config.session_config``, connected to the vehicle's
endpoint), runs ONE named attack and prints a JSON line for everything it did, so the tests and the
benchmark can hold the vehicle's counters against it::

    python tests/security/attacker.py --connect tcp/127.0.0.1:PORT --ride RIDE ATTACK [options]

Attacks (``--help`` of each lists its options):

- ``minted``: grants of its own making for the ride (no ticket; a ticket it signed with its own
  booking key; a real ticket of another ride copied in; a grant naming that other ride), sealed to the
  vehicle's public key, put on their grant keys, served from a queryable and announced by liveliness.
- ``flood``: many minted grants and garbage on the ride's keys the vehicle listens to.
- ``silent``: liveliness tokens naming random grant ids and queryables on the ride's grant, imu and
  clock keys that take every query and never answer (the queries are held open until Zenoh's timeout).
- ``clock-forger``: a queryable on a grant's clock key that answers every probe with forgeries: the
  probe's own bytes reflected, and a ClockReply shifting the offset by +3 s sealed under a random key.
- ``capture``: a ``**`` subscriber, a ``**`` liveliness subscriber, a ``**`` queryable (it records the
  query and drops it) and gets on the ride's grant and imu keys; every sample goes to a JSONL file.
- ``replay``: puts what ``capture`` recorded back on its keys (and serves and announces captured grants).
- ``oversized``: puts of given sizes on a key, with an egress limit raised so that they really leave.
- ``squat``: junk "sealed grants" under each grant id the moment its phone's liveliness token shows.
- ``show-forger``: show requests of its own making on a grant's show key: a well-formed request signed with
  its own Ed25519 key and sealed under a random key, and a request whose every beat is valid sealed as garbage.

Only the ride id is given: an outsider sees only the ride's tag, which it could take from the keys;
``minted`` is the one attack that needs the id itself (a grant seals it in), so it models the worst
case of a leaked ride id. The attacker holds no booking key of the ride's booking service, no ticket of
this ride, no rider's ride key and no vehicle private key.

After its attack it stays connected (so that nothing it sent is cut off and its tokens and queryables
stay up) until its stdin closes, ``quit`` arrives on stdin, or ``--hold`` seconds pass.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import random
import sys
import threading
import time
from pathlib import Path

import zenoh
from phone_sdk.consent import DeviceKey, create_grant, parse_ticket, parse_vehicle_key
from shared_proto.zenoh_config import session_config
from rendezvous.v1 import clock_pb2, common_pb2, consent_pb2, imu_pb2, match_pb2
from shared_proto import contract
from shared_proto.booking import BookingKey
from shared_proto.keys import PREFIX, ride_tag
from shared_proto.sealing import seal_bytes, seal_grant

_print_lock = threading.Lock()
MAX_HELD_QUERIES = 20_000
MAX_CAPTURED = 200_000


def emit(**event) -> None:
    with _print_lock:
        print(json.dumps(event, sort_keys=True), flush=True)


def b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


class Ride:
    """The ride's keys as an outsider writes them: under the tag only."""

    def __init__(self, ride_id: str) -> None:
        self.ride_id = ride_id
        self.tag = ride_tag(ride_id)
        self.prefix = f"{PREFIX}/{self.tag}"

    def key(self, kind: str, item: str) -> str:
        return f"{self.prefix}/{kind}/{item}"


def open_session(args, max_message_bytes: int | None = None) -> zenoh.Session:
    extra = {} if max_message_bytes is None else {"max_message_bytes": max_message_bytes}
    return zenoh.open(session_config(connect=[args.connect], **extra))


def wait_matching(session: zenoh.Session, key: str, timeout_s: float = 15.0) -> bool:
    """Wait (bounded) until some subscriber on the network matches ``key``: the vehicle's."""
    publisher = session.declare_publisher(key)
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if publisher.matching_status.matching:
                return True
            time.sleep(0.02)
        return publisher.matching_status.matching
    finally:
        publisher.undeclare()


def hand_grant(
    vehicle: common_pb2.VehiclePublicKey,
    ride_id: str,
    device_key: DeviceKey,
    ticket,
    *,
    grant_ride_id: str | None = None,
) -> tuple[bytes, bytes]:
    """(grant id, ConsentMessage bytes) of a grant built by hand, as docs/protocol.md lays it out, for
    tickets the phone SDK's own sanity check refuses. ``grant_ride_id`` names another ride inside the
    grant while the seal still binds ``ride_id`` (so that it opens on this ride)."""
    grant_id = os.urandom(contract.GRANT_ID_BYTES)
    now = time.time_ns()
    grant = consent_pb2.ConsentGrant(
        ride_id=grant_ride_id or ride_id,
        grant_id=grant_id,
        rider_public_key_ed25519=device_key.public_bytes,
        vehicle=vehicle,
        fields=[common_pb2.IMU_FIELD_ACCELERATION, common_pb2.IMU_FIELD_ROTATION_RATE],
        not_before_utc_ns=now,
        not_after_utc_ns=now + 10 * 60 * 1_000_000_000,
        purpose=consent_pb2.PURPOSE_RENDEZVOUS,
        issued_utc_ns=now,
        batch_key=os.urandom(contract.BATCH_KEY_BYTES),
        ticket=ticket,
    )
    body = grant.SerializeToString(deterministic=True)
    signed = consent_pb2.SignedGrant(grant=body, signature=device_key.sign(contract.GRANT_CONTEXT, body))
    sealed = seal_grant(signed.SerializeToString(deterministic=True), vehicle.encryption_key_x25519, ride_id, grant_id)
    return grant_id, consent_pb2.ConsentMessage(sealed_grant=sealed).SerializeToString(deterministic=True)


def mint(variant: str, args, vehicle: common_pb2.VehiclePublicKey, own_booking: BookingKey) -> tuple[bytes, bytes]:
    """One minted grant of ``variant`` for the ride; (grant id, ConsentMessage bytes)."""
    if variant in ("no_ticket", "own_booking"):
        device_key = DeviceKey.generate()
    else:
        device_key = DeviceKey.load(Path(args.ride_key))
    if variant == "no_ticket":
        return hand_grant(vehicle, args.ride, device_key, None)
    if variant == "own_booking":
        ticket = own_booking.issue(args.ride, device_key.public_bytes, vehicle.vehicle_id)
        grant = create_grant(device_key, args.ride, vehicle, ticket)
        return grant.grant_id, grant.consent_message()
    other = parse_ticket(args.other_ticket)
    if variant == "other_ride_ticket":
        # This ride in the grant, the real booking's ticket for another ride copied in.
        return hand_grant(vehicle, args.ride, device_key, other)
    if variant == "other_ride_grant":
        # The grant the attacker could really make for its own (other) ride, put on this ride's key.
        return hand_grant(vehicle, args.ride, device_key, other, grant_ride_id=args.other_ride)
    raise SystemExit(f"unknown variant {variant}")


# -- attacks ---------------------------------------------------------------------------------------


def attack_minted(session: zenoh.Session, args, ride: Ride, keep: list) -> None:
    vehicle = parse_vehicle_key(args.vehicle_key)
    own_booking = BookingKey.generate("attacker-booking")
    minted: dict[str, bytes] = {}
    for variant in args.variants.split(","):
        for _ in range(args.count):
            grant_id, message = mint(variant, args, vehicle, own_booking)
            minted[ride.key("grant", grant_id.hex())] = message
            emit(event="minted", variant=variant, grant_id=grant_id.hex(), bytes=len(message))
    served = {"replies": 0}

    def serve(query: zenoh.Query) -> None:
        for key, message in list(minted.items()):
            try:
                query.reply(key, message)
                served["replies"] += 1
            except zenoh.ZError:
                pass

    keep.append(session.declare_queryable(ride.key("grant", "*"), serve))
    wait_matching(session, next(iter(minted)))
    for key, message in minted.items():
        session.put(key, message, congestion_control=zenoh.CongestionControl.BLOCK)
        # Spaced out, so that the vehicle's rate-limited log names every one (20 lines/s per reason).
        time.sleep(args.interval_s)
    for key in minted:
        # A phone's token makes the vehicle ask the ride's grant queryables: ours answer too.
        keep.append(session.liveliness().declare_token(key.replace("/grant/", "/alive/")))
    emit(event="attacked", attack="minted", grants=len(minted))
    keep.append(lambda: emit(event="served", replies=served["replies"]))


def attack_flood(session: zenoh.Session, args, ride: Ride, keep: list) -> None:
    vehicle = parse_vehicle_key(args.vehicle_key)
    own_booking = BookingKey.generate("attacker-booking")
    rng = random.Random(args.seed)
    started = time.monotonic()
    grants = []
    for _ in range(args.grants):
        grants.append(mint(args.variant, args, vehicle, own_booking))
    minted_s = time.monotonic() - started
    # Garbage goes only where the vehicle listens (so that every message must be counted): grant
    # keys of random grant ids, grant keys whose item is no grant id, and the honest grant's imu key.
    # Half of it is random bytes, half well-formed envelopes with random insides (a sealed grant that
    # must be opened to be refused, a sealed revocation of no held grant, a SealedBatch of the honest
    # grant that must be authenticated to be refused).
    targets = [("grant_random", None), ("grant_bad_key", None), ("grant_sealed", None), ("grant_revocation", None)]
    if args.honest_grant:
        targets += [("imu_honest", ride.key("imu", args.honest_grant)), ("imu_sealed", ride.key("imu", args.honest_grant))]
        if not wait_matching(session, ride.key("imu", args.honest_grant)):
            emit(event="warning", detail="no subscriber on the honest grant's imu key")
    wait_matching(session, ride.key("grant", "0" * 32))
    sent = {"grant_minted": 0}
    started = time.monotonic()
    block = zenoh.CongestionControl.BLOCK
    for grant_id, message in grants:
        session.put(ride.key("grant", grant_id.hex()), message, congestion_control=block)
        sent["grant_minted"] += 1
    for index in range(args.garbage):
        name, key = targets[index % len(targets)]
        if name == "grant_random":
            key = ride.key("grant", rng.randbytes(16).hex())
        elif name == "grant_bad_key":
            key = ride.key("grant", f"not-a-grant-{index}")
        elif name in ("grant_sealed", "grant_revocation"):
            key = ride.key("grant", rng.randbytes(16).hex())
        payload = rng.randbytes(rng.randint(1, args.max_garbage_bytes))
        if name == "grant_sealed":
            payload = consent_pb2.ConsentMessage(sealed_grant=payload).SerializeToString()
        elif name == "grant_revocation":
            sealed = common_pb2.Sealed(nonce=rng.randbytes(12), ciphertext=payload)
            payload = consent_pb2.ConsentMessage(sealed_revocation=sealed).SerializeToString()
        elif name == "imu_sealed":
            payload = imu_pb2.SealedBatch(grant_id=bytes.fromhex(args.honest_grant), sequence=rng.randrange(1 << 20),
                                          nonce=rng.randbytes(12), ciphertext=payload).SerializeToString()
        session.put(key, payload, congestion_control=block)
        sent[name] = sent.get(name, 0) + 1
    emit(event="attacked", attack="flood", sent=sent, total=sum(sent.values()),
         mint_s=round(minted_s, 3), put_s=round(time.monotonic() - started, 3))


def attack_silent(session: zenoh.Session, args, ride: Ride, keep: list) -> None:
    held: list[zenoh.Query] = []
    counts = {"grant": 0, "imu": 0, "clock": 0}
    lock = threading.Lock()

    def holder(kind: str):
        def take(query: zenoh.Query) -> None:
            # Never answer: keep the query object alive, so that Zenoh does not end the query early.
            with lock:
                counts[kind] += 1
                if len(held) < MAX_HELD_QUERIES:
                    held.append(query)
        return take

    for kind in counts:
        keep.append(session.declare_queryable(f"{ride.prefix}/{kind}/**", holder(kind)))
    tokens = [os.urandom(16).hex() for _ in range(args.tokens)]
    for grant_hex in tokens:
        keep.append(session.liveliness().declare_token(ride.key("alive", grant_hex)))
    emit(event="attacked", attack="silent", tokens=tokens)

    def report() -> None:
        with lock:
            emit(event="silent_queries", **counts, held=len(held))

    keep.append(report)
    keep.append(held)
    threading.Thread(target=_every, args=(1.0, report), daemon=True).start()


def attack_clock_forger(session: zenoh.Session, args, ride: Ride, keep: list) -> None:
    counts = {"probes": 0, "replies": 0}
    lock = threading.Lock()
    shift_ns = int(args.shift_s * 1e9)

    def forge(query: zenoh.Query) -> None:
        payload = b"" if query.payload is None else query.payload.to_bytes()
        key = str(query.key_expr)
        now = time.time_ns() + shift_ns
        # A ClockReply it would like the vehicle to take: phone clock +3 s. It cannot read the probe's
        # id, t1 or challenge, nor seal under the grant's key: a random key and guessed fields.
        grant_hex = key.rsplit("/", 1)[-1]
        try:
            grant_id = bytes.fromhex(grant_hex)
        except ValueError:
            grant_id = os.urandom(16)
        forged = clock_pb2.ClockReply(probe_id=counts["probes"] + 1, vehicle_send_utc_ns=now - shift_ns,
                                      phone_receive_utc_ns=now, phone_send_utc_ns=now, challenge=os.urandom(16))
        replies = [payload, seal_bytes(contract.SEAL_CLOCK_REPLY, os.urandom(32), args.ride, grant_id,
                                       forged.SerializeToString())]
        sent = 0
        for reply in replies:
            try:
                query.reply(key, reply)
                sent += 1
            except zenoh.ZError:
                pass
        with lock:
            counts["probes"] += 1
            counts["replies"] += sent

    item = args.grant or "*"
    keep.append(session.declare_queryable(ride.key("clock", item), forge))
    emit(event="attacked", attack="clock-forger", key=ride.key("clock", item))

    def report() -> None:
        with lock:
            emit(event="forged", **counts)

    keep.append(report)
    threading.Thread(target=_every, args=(1.0, report), daemon=True).start()


def attack_capture(session: zenoh.Session, args, ride: Ride, keep: list) -> None:
    out = open(args.out, "a", encoding="utf-8")
    lock = threading.Lock()
    seen: set[tuple[str, str, str]] = set()
    counts = {"records": 0}

    def record(kind: str, key: str, payload: bytes | None) -> None:
        entry = {"kind": kind, "key": key, "payload": None if payload is None else b64(payload), "t": time.time_ns()}
        identity = (kind, key, entry["payload"] or "")
        with lock:
            if counts["records"] >= MAX_CAPTURED or (kind == "reply" and identity in seen):
                return
            seen.add(identity)
            counts["records"] += 1
            out.write(json.dumps(entry) + "\n")
            out.flush()

    def on_sample(sample: zenoh.Sample) -> None:
        kind = "put" if sample.kind == zenoh.SampleKind.PUT else "delete"
        record(kind, str(sample.key_expr), sample.payload.to_bytes())

    def on_token(sample: zenoh.Sample) -> None:
        record("token" if sample.kind == zenoh.SampleKind.PUT else "token_gone", str(sample.key_expr), None)

    def on_query(query: zenoh.Query) -> None:
        record("query", str(query.selector), None if query.payload is None else query.payload.to_bytes())
        query.drop()  # seen, not answered: the querier is not kept waiting

    keep.append(session.declare_subscriber("**", on_sample))
    keep.append(session.liveliness().declare_subscriber("**", on_token, history=True))
    if args.queryable:
        keep.append(session.declare_queryable("**", on_query))

    def on_reply(reply: zenoh.Reply) -> None:
        if reply.ok is not None:
            record("reply", str(reply.ok.key_expr), reply.ok.payload.to_bytes())

    def ask() -> None:
        for kind in args.query_kinds.split(","):
            if kind:
                session.get(ride.key(kind, "*"), zenoh.handlers.Callback(on_reply, lambda: None), timeout=1.0,
                            consolidation=zenoh.ConsolidationMode.NONE)

    emit(event="attacked", attack="capture", out=str(args.out))
    if args.query_kinds:
        threading.Thread(target=_every, args=(args.query_interval_s, ask, args.query_seconds), daemon=True).start()

    def report() -> None:
        with lock:
            emit(event="captured", records=counts["records"])

    keep.append(report)
    keep.append(out.close)


def attack_replay(session: zenoh.Session, args, ride: Ride, keep: list) -> None:
    wanted = set(args.kinds.split(","))
    entries = []
    for line in Path(args.source).read_text(encoding="utf-8").splitlines():
        entry = json.loads(line)
        parts = entry["key"].split("/")
        if entry["kind"] in ("put", "reply") and entry["payload"] is not None and len(parts) == 6 \
                and parts[3] == ride.tag and parts[4] in wanted:
            entries.append((entry["key"], base64.b64decode(entry["payload"])))
    if args.consent != "all":
        entries = [(key, payload) for key, payload in entries if "/grant/" not in key or _consent_body(payload) == args.consent]
    unique = list(dict.fromkeys(entries))
    grants = {key: payload for key, payload in unique if "/grant/" in key}
    if args.serve and grants:
        def serve(query: zenoh.Query) -> None:
            for key, payload in list(grants.items()):
                try:
                    query.reply(key, payload)
                except zenoh.ZError:
                    pass

        keep.append(session.declare_queryable(ride.key("grant", "*"), serve))
        for key in grants:
            keep.append(session.liveliness().declare_token(key.replace("/grant/", "/alive/")))
    if unique:
        wait_matching(session, unique[0][0])
    puts = 0
    for _ in range(args.times):
        for key, payload in unique:
            session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
            puts += 1
    by_kind: dict[str, int] = {}
    for key, _ in unique:
        kind = key.split("/")[4]
        by_kind[kind] = by_kind.get(kind, 0) + 1
    emit(event="attacked", attack="replay", puts=puts, unique=by_kind, grants=sorted(k.rsplit("/", 1)[-1] for k in grants))


def _consent_body(payload: bytes) -> str | None:
    """``sealed_grant`` or ``sealed_revocation``: the one thing of a ConsentMessage an outsider can read."""
    try:
        return consent_pb2.ConsentMessage.FromString(payload).WhichOneof("body")
    except Exception:  # noqa: BLE001 - not a ConsentMessage at all
        return None


def attack_squat(session: zenoh.Session, args, ride: Ride, keep: list) -> None:
    """Junk under every grant id the moment its phone's token shows: put as a sealed grant that cannot
    open, and served from a queryable, so that the vehicle may see the junk before the real grant."""
    rng = random.Random(args.seed)
    squatted: dict[str, bytes] = {}
    lock = threading.Lock()

    def junk() -> bytes:
        return consent_pb2.ConsentMessage(sealed_grant=rng.randbytes(rng.randint(48, 400))).SerializeToString()

    def on_token(sample: zenoh.Sample) -> None:
        grant_hex = str(sample.key_expr).rsplit("/", 1)[-1]
        if sample.kind != zenoh.SampleKind.PUT or len(grant_hex) != 32:
            return
        with lock:
            if grant_hex in squatted or len(squatted) >= 1000:
                return
            squatted[grant_hex] = junk()
        for index in range(args.puts):
            if index:
                time.sleep(0.06)  # past the vehicle's log rate limit, so that each refusal is logged
            session.put(ride.key("grant", grant_hex), junk(), congestion_control=zenoh.CongestionControl.BLOCK)
        emit(event="squatted", grant_id=grant_hex, puts=args.puts)

    def serve(query: zenoh.Query) -> None:
        with lock:
            items = list(squatted.items())
        for grant_hex, payload in items:
            try:
                query.reply(ride.key("grant", grant_hex), payload)
            except zenoh.ZError:
                pass

    keep.append(session.declare_queryable(ride.key("grant", "*"), serve))
    keep.append(session.liveliness().declare_subscriber(ride.key("alive", "*"), on_token, history=True))
    emit(event="attacked", attack="squat")


def attack_oversized(session: zenoh.Session, args, ride: Ride, keep: list) -> None:
    key = ride.key(args.kind, args.grant)
    matched = wait_matching(session, key)
    sent = []
    for size in (int(size) for size in args.sizes.split(",")):
        payload = os.urandom(size)
        started = time.monotonic()
        try:
            session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
            sent.append({"bytes": size, "put_s": round(time.monotonic() - started, 3)})
        except zenoh.ZError as error:
            sent.append({"bytes": size, "error": str(error)})
        del payload
        time.sleep(args.pause_s)
    emit(event="attacked", attack="oversized", key=key, matched=matched, sent=sent)


def _every(interval_s: float, action, for_s: float = 3600.0) -> None:
    """Run ``action`` every ``interval_s`` for at most ``for_s`` (a bounded loop on a daemon thread)."""
    deadline = time.monotonic() + for_s
    for _ in range(int(for_s / interval_s) + 1):
        if time.monotonic() >= deadline:
            return
        try:
            action()
        except Exception as error:  # noqa: BLE001 - a report must not kill the attacker
            emit(event="error", detail=str(error))
        time.sleep(interval_s)


def attack_show_forger(session: zenoh.Session, args, ride: Ride, keep: list) -> None:
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
    from shared_proto.show import seal_show_request

    key = ride.key("show", args.grant)
    wait_matching(session, key)
    now = time.time_ns()
    puts = 0
    for index in range(args.count):
        request = match_pb2.ShowRequest(
            ride_id=args.ride, vehicle_id=args.vehicle_id, grant_id=bytes.fromhex(args.grant), nonce=os.urandom(16),
            gesture=match_pb2.Gesture(kind=match_pb2.GESTURE_KIND_RAISE, beat_offsets_ms=[0, 900, 2200]),
            start_utc_ns=now + 1_000_000_000, deadline_utc_ns=now + 9_000_000_000, sequence=now // 1000 + 10**9 + index)
        forged = seal_show_request(request, Ed25519PrivateKey.generate(), os.urandom(32))
        session.put(key, forged, congestion_control=zenoh.CongestionControl.BLOCK)
        session.put(key, os.urandom(80), congestion_control=zenoh.CongestionControl.BLOCK)
        puts += 2
    emit(event="attacked", attack="show-forger", puts=puts)


ATTACKS = {
    "show-forger": attack_show_forger,
    "minted": attack_minted,
    "flood": attack_flood,
    "silent": attack_silent,
    "clock-forger": attack_clock_forger,
    "capture": attack_capture,
    "replay": attack_replay,
    "oversized": attack_oversized,
    "squat": attack_squat,
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="attacker.py", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--connect", required=True, help="the vehicle's Zenoh endpoint (tcp/127.0.0.1:PORT)")
    parser.add_argument("--ride", required=True, help="the ride id (its tag is all most attacks use)")
    parser.add_argument("--hold", type=float, default=120.0, help="stay connected at most this long after the attack")
    attacks = parser.add_subparsers(dest="attack", required=True)

    minted = attacks.add_parser("minted", help="grants of its own making, put, served and announced")
    minted.add_argument("--vehicle-key", required=True, help="the vehicle's public key (public)")
    minted.add_argument("--variants", default="no_ticket,own_booking",
                        help="comma-separated: no_ticket, own_booking, other_ride_ticket, other_ride_grant")
    minted.add_argument("--count", type=int, default=1, help="grants per variant")
    minted.add_argument("--interval-s", type=float, default=0.1, help="pause between two puts")
    minted.add_argument("--ride-key", help="ride key file of the attacker's own booking of another ride")
    minted.add_argument("--other-ride", help="that other ride's id")
    minted.add_argument("--other-ticket", help="the real booking's ticket for that key and the other ride")

    flood = attacks.add_parser("flood", help="minted grants and garbage on the keys the vehicle listens to")
    flood.add_argument("--vehicle-key", required=True)
    flood.add_argument("--grants", type=int, default=1000)
    flood.add_argument("--variant", default="own_booking")
    flood.add_argument("--garbage", type=int, default=20_000)
    flood.add_argument("--max-garbage-bytes", type=int, default=600)
    flood.add_argument("--honest-grant", help="grant hex whose imu key also gets garbage")
    flood.add_argument("--seed", type=int, default=1)

    silent = attacks.add_parser("silent", help="tokens of random grant ids and queryables that never answer")
    silent.add_argument("--tokens", type=int, default=20)

    forger = attacks.add_parser("clock-forger", help="answer every clock probe with forged replies")
    forger.add_argument("--grant", help="the grant hex to forge for (default: every grant of the ride)")
    forger.add_argument("--shift-s", type=float, default=3.0)

    capture = attacks.add_parser("capture", help="record everything the network shows an outsider")
    capture.add_argument("--out", type=Path, required=True, help="JSONL file to append to")
    capture.add_argument("--queryable", action="store_true", help="also a ** queryable that records queries")
    capture.add_argument("--query-kinds", default="grant,imu", help="ride keys to get every interval ('' none)")
    capture.add_argument("--query-interval-s", type=float, default=0.5)
    capture.add_argument("--query-seconds", type=float, default=30.0)

    replay = attacks.add_parser("replay", help="put captured messages back on their keys")
    replay.add_argument("--source", type=Path, required=True, help="a capture JSONL file")
    replay.add_argument("--kinds", default="grant,imu", help="which of the ride's keys to replay")
    replay.add_argument("--times", type=int, default=1)
    replay.add_argument("--serve", action="store_true", help="serve captured grants and declare their tokens")
    replay.add_argument("--consent", default="all", choices=["all", "sealed_grant", "sealed_revocation"],
                        help="which captured ConsentMessages to replay (default all)")

    squat = attacks.add_parser("squat", help="junk sealed grants under each grant id as soon as its token shows")
    squat.add_argument("--puts", type=int, default=3)
    squat.add_argument("--seed", type=int, default=2)

    show_forger = attacks.add_parser("show-forger", help="forged show requests on a grant's show key")
    show_forger.add_argument("--grant", required=True, help="the grant hex (public: it is in the keys)")
    show_forger.add_argument("--vehicle-id", default="vehicle-sec-1", help="the vehicle id it claims")
    show_forger.add_argument("--count", type=int, default=3, help="forged requests (each also sent as garbage)")

    oversized = attacks.add_parser("oversized", help="puts of given sizes (the egress limit raised)")
    oversized.add_argument("--grant", required=True)
    oversized.add_argument("--kind", default="imu")
    oversized.add_argument("--sizes", default="204800,52428800,204800", help="bytes, comma-separated")
    oversized.add_argument("--pause-s", type=float, default=0.5)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    ride = Ride(args.ride)
    max_bytes = 128 << 20 if args.attack == "oversized" else None
    session = open_session(args, max_bytes)
    keep: list = []
    try:
        emit(event="ready", attack=args.attack, zid=str(session.zid()))
        ATTACKS[args.attack](session, args, ride, keep)
        done = threading.Event()

        def watch_stdin() -> None:
            for line in sys.stdin:
                if line.strip() == "quit":
                    break
                if line.strip() == "report":
                    for item in keep:
                        if callable(item) and getattr(item, "__name__", "") == "report":
                            item()
            done.set()

        threading.Thread(target=watch_stdin, daemon=True).start()
        done.wait(args.hold)
    finally:
        # Undeclare first (no more queries taken, no more samples recorded), then report what was done.
        for item in keep:
            if hasattr(item, "undeclare"):
                try:
                    item.undeclare()
                except zenoh.ZError:
                    pass
        for item in keep:
            if callable(item) and not hasattr(item, "undeclare"):
                item()
        session.close()
    emit(event="closed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
