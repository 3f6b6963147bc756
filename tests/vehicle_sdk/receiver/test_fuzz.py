"""Every decoder that the vehicle and the phone run on network input, fed deterministic fuzz.

The decoders: ``ReceiverCore.handle_consent``, ``handle_batch`` and ``handle_clock_reply`` (vehicle);
``MatchResultGate.accept`` and ``answer_clock_probe`` (phone); ``shared_proto.sealing.open_sealed`` and
``open_grant``; ``shared_proto.booking.ticket_from_text`` and ``booking_key_from_text``;
``vehicle_sdk.receiver.core.parse_key``. Each gets random bytes, every byte of a valid message
mutated, truncations, and valid envelopes (sealed with the real keys) around hostile plaintexts.

For every input the test asserts the outcome the module documents, not only "no crash":

- the receiver core never raises; an input is either accepted (and then it is one the protocol
  accepts: an oracle written out here says which) or refused and counted exactly once under a
  known ``RejectReason`` (for built faults: under one of the reasons those faults map to);
- the phone's and shared_proto's decoders return, or raise only their one documented error type;
- an honest stream interleaved with the fuzz arrives intact: the vehicle holds sample for sample
  what the phone SDK sent, the clock estimate is exactly the estimator's over the exchanges accepted,
  the phone gets every honest result.

Deterministic: one seeded ``numpy`` generator per test draws every choice (which input, which byte,
which value, which fault) and the keys it can (ride keys, grant ids); HPKE's ephemeral keys and the
AEAD nonces are the crypto library's own randomness, so ciphertext bytes differ between runs while
the plan does not. A failing input is printed in hex.

``quick`` runs a few thousand inputs in all (the default run); ``full`` (marked slow) runs more than
50 000 (``FULL_BUDGET``; the minimum sweeps add some). Measured on the 2-core dev machine: quick, about
7 900 inputs in 3.5 s; full, about 57 700 inputs in 17 s (``pytest -s`` prints one line per decoder).
"""

from __future__ import annotations

import base64
import re
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat
from shared_proto.batch import ACCELERATION, ACCELERATION_SCALE_MPS2, MAX_BATCH_SAMPLES, decode_batch, encode_batch
from shared_proto.sealing import BatchSealer
from phone_sdk.consent import (
    ConsentError,
    DeviceKey,
    Grant,
    MatchResultError,
    MatchResultGate,
    answer_clock_probe,
    create_grant,
    create_revocation,
)
from shared_proto.imu.grid import UniformImuSeries
from rendezvous.v1 import booking_pb2, clock_pb2, common_pb2, consent_pb2, imu_pb2, match_pb2
from shared_proto import contract
from shared_proto.booking import (
    BookingKey,
    TicketError,
    booking_key_from_text,
    booking_key_to_text,
    ticket_from_text,
    ticket_to_text,
    verify_ticket,
)
from shared_proto.keys import (
    PREFIX,
    clock_key,
    grant_key,
    imu_key,
    match_key,
    phone_alive_key,
    ride_tag,
    ride_wildcard,
    vehicle_alive_key,
)
from shared_proto.sealing import SealError, open_grant, open_sealed, seal, seal_bytes, seal_grant

from vehicle_sdk.imu_window import ImuWindowError, imu_window
from vehicle_sdk.receiver.clock_offset import ClockExchange, ClockExchangeError, ClockOffsetEstimator
from vehicle_sdk.receiver.core import ClockProbeSent, CoreLimits, ReceiverCore, parse_key
from vehicle_sdk.receiver.rejections import RejectionLog, RejectReason
from vehicle_sdk.receiver.result_signing import sign_match_result
from vehicle_sdk.vehicle_keys import VehicleKeyFileError, VehicleKeys

RIDE = "ride-A"
NOW = 1_780_000_000_000_000_000  # the grants' not-before (a multiple of the sample period)
SECOND = 1_000_000_000
PERIOD = 10_000_000
CORE_NOW = NOW + SECOND  # the vehicle's clock while it handles the fuzz
LIMITS = CoreLimits()
TOLERANCE = LIMITS.clock_tolerance_ns
KNOWN_REASONS = frozenset(reason.value for reason in RejectReason)
MATCH_REASONS = frozenset(
    {"unsealed", "malformed", "bad_signature", "other_ride_or_vehicle", "other_grant", "outside_grant", "stale"}
)
R = RejectReason

# Inputs per decoder: (quick, full). The full run is the one that must exceed 50 000 inputs in all.
BUDGETS = {
    "consent": (1500, 10_000),
    "batch": (1300, 14_000),
    "clock_reply": (450, 6_000),
    "clock_probe": (350, 4_000),
    "match": (500, 6_000),
    "sealing": (500, 5_000),
    "booking": (800, 5_000),
    "key": (400, 4_000),
}
FULL_BUDGET = sum(full for _, full in BUDGETS.values())
SCALES = [pytest.param("quick", id="quick"), pytest.param("full", id="full", marks=pytest.mark.slow)]


def _budget(name: str, scale: str) -> int:
    quick, full = BUDGETS[name]
    return quick if scale == "quick" else full


def test_the_full_run_is_at_least_50_000_inputs():
    assert FULL_BUDGET >= 50_000
    assert sum(quick for quick, _ in BUDGETS.values()) < 10_000  # the default run stays quick


# -- fuzz machinery -----------------------------------------------------------------------------------

def _report(test: str, inputs: int, **details) -> None:
    """One line per fuzz run (shown with ``pytest -s``): what ran and what it reached."""
    print(f"fuzz {test}: {inputs} inputs; " + "; ".join(f"{k}={v}" for k, v in details.items()))


def _show(payload) -> str:
    raw = payload if isinstance(payload, (bytes, bytearray)) else str(payload).encode("utf-8", "replace")
    return raw[:160].hex() + ("..." if len(raw) > 160 else "")


class Plan:
    """A shuffled, seeded schedule of ``n`` inputs over named sources, with at least ``minimum`` of some."""

    def __init__(self, rng: np.random.Generator, n: int, shares: dict[str, float], minimum: dict[str, int] | None = None):
        minimum = minimum or {}
        total = sum(shares.values())
        self.counts = {name: max(int(round(n * share / total)), minimum.get(name, 0)) for name, share in shares.items()}
        kinds = [name for name, count in self.counts.items() for _ in range(count)]
        self.kinds = [kinds[i] for i in rng.permutation(len(kinds))]

    def __iter__(self):
        return iter(self.kinds)

    def __len__(self) -> int:
        return len(self.kinds)


class Sweep:
    """Byte positions of a message in shuffled order, each once before any repeats (``complete``: all hit)."""

    def __init__(self, rng: np.random.Generator, length: int):
        self.rng, self.length, self.order, self.hit = rng, length, [], set()

    def next(self) -> int:
        if not self.order:
            self.order = [int(p) for p in self.rng.permutation(self.length)]
        position = self.order.pop()
        self.hit.add(position)
        return position

    @property
    def complete(self) -> bool:
        return len(self.hit) == self.length


def _flip(rng, message: bytes, position: int) -> bytes:
    mutated = bytearray(message)
    mutated[position % len(mutated)] ^= int(rng.integers(1, 256))
    return bytes(mutated)


def _scramble(rng, message: bytes) -> bytes:
    """Several random edits at once: overwrite, insert, delete, cut or extend."""
    mutated = bytearray(message)
    for _ in range(int(rng.integers(1, 6))):
        edit = int(rng.integers(5))
        at = int(rng.integers(0, len(mutated) + 1))
        if edit == 0 and mutated:
            mutated[min(at, len(mutated) - 1)] = int(rng.integers(256))
        elif edit == 1:
            mutated[at:at] = rng.bytes(int(rng.integers(1, 9)))
        elif edit == 2:
            del mutated[at : at + int(rng.integers(1, 9))]
        elif edit == 3:
            del mutated[at:]
        else:
            mutated += rng.bytes(int(rng.integers(1, 40)))
    return bytes(mutated)


def _random_bytes(rng, longest: int = 700) -> bytes:
    length = int(rng.integers(0, 16)) if rng.random() < 0.3 else int(rng.integers(0, longest))
    return rng.bytes(length)


def _oversized(rng) -> bytes:
    return rng.bytes(contract.MAX_MESSAGE_BYTES + int(rng.integers(1, 200)))


def _pick(rng, options: list):
    """One of ``options`` (by index: ``rng.choice`` would pass large ints through float64)."""
    return options[int(rng.integers(len(options)))]


def _fresh_hex(rng) -> str:
    return rng.bytes(16).hex()


def _bad_key_text(rng) -> str:
    return _pick(rng, ["zz", "", "AB" * 16, "ab" * 15, "ab" * 17, "ab" * 15 + "g0", "**", "ab/" * 8])


class Ledger:
    """The core's counters, checked after every input: a refusal adds exactly one count, under a known
    reason (and, where the input's faults are known, under one of theirs); an acceptance adds none."""

    def __init__(self, core: ReceiverCore):
        self.core = core
        self.seen = Counter(core.rejections.counts())
        self.reasons: Counter = Counter()
        self.inputs = 0

    def _delta(self) -> Counter:
        now = Counter(self.core.rejections.counts())
        delta = now - self.seen
        assert not (self.seen - now), "a counter went down"
        self.seen = now
        return delta

    def refused(self, payload, allowed: frozenset | set | None = None, what: str = "") -> str:
        self.inputs += 1
        delta = self._delta()
        assert sum(delta.values()) == 1, (what, dict(delta), _show(payload))
        (reason,) = delta
        assert reason in KNOWN_REASONS, (what, reason)
        if allowed is not None:
            assert reason in {r.value if isinstance(r, RejectReason) else r for r in allowed}, (
                what, reason, sorted(allowed), _show(payload))
        self.reasons[reason] += 1
        return reason

    def uncounted(self, payload, what: str = "") -> None:
        self.inputs += 1
        delta = self._delta()
        assert not delta, (what, dict(delta), _show(payload))


def _core(wire, vehicle, **limits) -> ReceiverCore:
    # Counted but silent: the fuzz would otherwise write thousands of log lines.
    core = ReceiverCore(vehicle, wire.BOOKING_KEYS, CoreLimits(**limits), RejectionLog(log_lines_per_second=0))
    core.follow(RIDE)
    return core


@dataclass
class Rider:
    """One rider's phone, made with the phone SDK itself: ride key, the booking's ticket, grant, sealer."""

    device: DeviceKey
    grant: Grant
    sealer: BatchSealer

    @classmethod
    def book(cls, rng, vehicle: VehicleKeys, booking: BookingKey, fields=("acceleration", "rotation_rate")) -> Rider:
        device = DeviceKey.from_private_bytes(rng.bytes(32))
        ticket = booking.issue(RIDE, device.public_bytes, vehicle.vehicle_id, now_utc_ns=NOW - SECOND)
        grant = create_grant(device, RIDE, vehicle.public_key, ticket, fields=fields, now_utc_ns=NOW)
        return cls(device, grant, BatchSealer(grant.batch_key, grant.ride_id, grant.grant_id))

    @property
    def hex(self) -> str:
        return self.grant.grant_id.hex()

    def join(self, core: ReceiverCore) -> bytes:
        message = self.grant.consent_message()
        assert core.handle_consent(RIDE, self.hex, message, CORE_NOW) == "granted"
        return message

    def revocation(self) -> bytes:
        return create_revocation(self.device, self.grant, now_utc_ns=CORE_NOW)


class HeldModel:
    """What a grant's ImuBuffer must hold after the batches it took: the ring written out independently
    (slot = grid index mod capacity; a sample older than the newest minus the capacity is not stored)."""

    def __init__(self, capacity: int = LIMITS.buffer_capacity_samples):
        self.capacity, self.slots, self.newest = capacity, {}, None

    def insert(self, first_grid: int, samples: np.ndarray, gaps: np.ndarray) -> None:
        grid = first_grid + np.arange(len(samples))
        newest = int(grid[-1]) if self.newest is None else max(self.newest, int(grid[-1]))
        for index, row, gap in zip(grid.tolist(), samples, gaps):
            if index > newest - self.capacity:
                self.slots[index % self.capacity] = (index, row.copy(), bool(gap))
        self.newest = newest

    def assert_held_by(self, core: ReceiverCore, grant_id: bytes) -> int:
        utc_ns, samples, is_gap = core.buffered_samples(RIDE, grant_id)
        entries = sorted(self.slots.values(), key=lambda entry: entry[0])
        np.testing.assert_array_equal(utc_ns, np.array([e[0] * PERIOD for e in entries], dtype=np.int64))
        np.testing.assert_array_equal(samples, np.array([e[1] for e in entries]).reshape(-1, 6))
        np.testing.assert_array_equal(is_gap, np.array([e[2] for e in entries], dtype=bool))
        return len(entries)


def _decoded_rows(batch: imu_pb2.ImuBatch) -> tuple[np.ndarray, np.ndarray]:
    """[n, 6] samples and [n] gaps of a batch through the phone SDK's codec (absent fields are zero)."""
    decoded = decode_batch(batch)
    rows = np.zeros((batch.sample_count, 6))
    if decoded.acceleration_mps2 is not None:
        rows[:, :3] = decoded.acceleration_mps2
    if decoded.rotation_rate_radps is not None:
        rows[:, 3:] = decoded.rotation_rate_radps
    return rows, np.asarray(decoded.gap, dtype=bool)


class HonestStream:
    """A rider's batches in order, as the phone SDK encodes and seals them (with a few gaps); ``deliver``
    hands the next one to the core, which must take it, and records what the vehicle must then hold."""

    def __init__(self, rng, rider: Rider, core: ReceiverCore, batch_samples: int = 20):
        self.rng, self.rider, self.core, self.batch_samples = rng, rider, core, batch_samples
        self.model = HeldModel()
        self.sequence = 0
        self.delivered: list[tuple[int, bytes]] = []
        self.pending = self._make()
        self.taken_early = False  # a fuzz input that carried exactly the pending batch was accepted

    def _make(self) -> tuple[bytes, imu_pb2.ImuBatch]:
        n = self.batch_samples
        series = UniformImuSeries(
            NOW + self.sequence * PERIOD, PERIOD, self.rng.normal(0, 3, (n, 3)), self.rng.normal(0, 1, (n, 3)),
            self.rng.random(n) < 0.05,
        )
        batch, _ = encode_batch(series, self.sequence, self.rider.grant.fields)
        return self.rider.sealer.seal(batch).SerializeToString(), batch

    @property
    def payload(self) -> bytes:
        return self.pending[0]

    def take_early(self) -> None:
        """The pending batch's exact content was accepted from a (benignly) mutated copy."""
        assert not self.taken_early
        self.taken_early = True
        self._record()

    def _record(self) -> None:
        batch = self.pending[1]
        rows, gaps = _decoded_rows(batch)
        self.model.insert(NOW // PERIOD + batch.sequence, rows, gaps)

    def deliver(self, ledger: Ledger) -> None:
        payload, batch = self.pending
        accepted = self.core.handle_batch(RIDE, self.rider.hex, payload, CORE_NOW)
        if self.taken_early:
            assert not accepted
            ledger.refused(payload, {R.REPLAYED}, "honest batch already taken from a benign copy")
        else:
            assert accepted, f"honest batch {batch.sequence} refused: {self.core.rejections.counts()}"
            ledger.uncounted(payload, "honest batch")
            self._record()
        self.delivered.append((batch.sequence, payload))
        self.sequence += self.batch_samples
        self.pending = self._make()
        self.taken_early = False


def _same_sealed_batch(payload: bytes, original: bytes) -> bool:
    """Whether ``payload`` parses to the same authenticated batch as ``original`` (a benign mutation)."""
    try:
        parsed = imu_pb2.SealedBatch.FromString(payload)
    except Exception:  # noqa: BLE001 - any parse failure means "not the same"
        return False
    reference = imu_pb2.SealedBatch.FromString(original)
    return (parsed.grant_id, parsed.sequence, parsed.nonce, parsed.ciphertext) == (
        reference.grant_id, reference.sequence, reference.nonce, reference.ciphertext)


def _same_sealed(payload: bytes, original: bytes) -> bool:
    """Whether ``payload`` parses to a Sealed with the nonce and ciphertext of ``original`` (a benign mutation)."""
    try:
        parsed = common_pb2.Sealed.FromString(payload)
    except Exception:  # noqa: BLE001 - any parse failure means "not the same"
        return False
    reference = common_pb2.Sealed.FromString(original)
    return (parsed.nonce, parsed.ciphertext) == (reference.nonce, reference.ciphertext)


def _parts(sealed: common_pb2.Sealed | None):
    return None if sealed is None else (sealed.nonce, sealed.ciphertext)


def _public(key: Ed25519PrivateKey) -> bytes:
    return key.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)


# -- handle_consent ------------------------------------------------------------------------------------

@dataclass
class HostileGrant:
    key_hex: str
    message: bytes
    reasons: set  # where it may be refused; empty: a valid grant the vehicle must take
    grant_id: bytes
    batch_key: bytes
    rider: Ed25519PrivateKey


def _hostile_grant(rng, vehicle: VehicleKeys, other_vehicle: VehicleKeys, booking: BookingKey) -> HostileGrant:
    """A SignedGrant built field by field, each field right or (with some chance) wrong in a known way,
    sealed to the vehicle with the real HPKE; ``reasons`` collects what its wrong fields map to."""
    reasons: set = set()

    def fault(p: float = 0.07) -> bool:
        return rng.random() < p

    rider = Ed25519PrivateKey.from_private_bytes(rng.bytes(32))
    rider_public = _public(rider)
    grant_id = rng.bytes(16)
    ride = RIDE
    if fault():
        ride = _pick(rng, ["ride-B", "", "ride-A ", "RIDE-A", "ride-\u00c4", "ride-A\u0000"])
        reasons.add(R.WRONG_RIDE)
    named = common_pb2.VehiclePublicKey()
    named.CopyFrom(vehicle.public_key)
    if fault():
        choice = int(rng.integers(5))
        if choice == 0:
            named.CopyFrom(other_vehicle.public_key)
        elif choice == 1:
            named.vehicle_id = "vehicle-9"
        elif choice == 2:
            named.encryption_key_x25519 = other_vehicle.public_key.encryption_key_x25519
        elif choice == 3:
            named.signing_key_ed25519 = other_vehicle.public_key.signing_key_ed25519
        else:
            named = common_pb2.VehiclePublicKey()
        reasons.add(R.FOREIGN)
    id_field = grant_id
    if fault():
        if rng.random() < 0.5:
            id_field = rng.bytes(_pick(rng, [0, 1, 15, 17, 32]))
            reasons.add(R.GARBAGE)
        else:
            id_field = rng.bytes(16)
            reasons.add(R.BAD_KEY)
    rider_field = rider_public
    if fault():
        rider_field = rng.bytes(_pick(rng, [0, 31, 32, 33]))
        reasons |= {R.GARBAGE, R.FORGED_SIGNATURE, R.UNBOOKED}
    fields = [[1], [2], [1, 2], [2, 1]][int(rng.integers(4))]
    if fault():
        fields = [[], [1, 1], [3], [0], [1, 2, 5], [-1]][int(rng.integers(6))]
        reasons.add(R.BAD_FIELDS)
    purpose = consent_pb2.PURPOSE_RENDEZVOUS
    if fault():
        purpose = _pick(rng, [0, 2, 99, -5])
        reasons.add(R.BAD_PURPOSE)
    not_before = CORE_NOW - int(rng.integers(0, 60)) * SECOND
    not_after = CORE_NOW + int(rng.integers(1, 20 * 60)) * SECOND
    if fault(0.12):
        choice = int(rng.integers(4))
        if choice == 0:
            not_after = not_before - int(rng.integers(0, 10)) * SECOND
            reasons.add(R.VALIDITY_TOO_LONG)
        elif choice == 1:
            not_after = not_before + contract.MAX_GRANT_VALIDITY_NS + int(rng.integers(1, 10**12))
            reasons.add(R.VALIDITY_TOO_LONG)
        elif choice == 2:
            not_after = CORE_NOW - TOLERANCE - int(rng.integers(1, 100)) * SECOND
            not_before = not_after - 60 * SECOND
            reasons.add(R.EXPIRED)
        else:
            not_before = CORE_NOW + TOLERANCE + int(rng.integers(1, 100)) * SECOND
            not_after = not_before + 60 * SECOND
            reasons.add(R.NOT_YET_VALID)
    ticket = booking.issue(RIDE, rider_public, vehicle.vehicle_id, now_utc_ns=NOW - SECOND)
    if fault(0.12):
        choice = int(rng.integers(8))
        if choice == 0:
            ticket = None
        elif choice == 1:
            ticket = BookingKey.generate(booking.booking_id).issue(RIDE, rider_public, vehicle.vehicle_id, now_utc_ns=NOW)
        elif choice == 2:
            ticket = booking.issue("ride-B", rider_public, vehicle.vehicle_id, now_utc_ns=NOW)
        elif choice == 3:
            ticket = booking.issue(RIDE, rng.bytes(32), vehicle.vehicle_id, now_utc_ns=NOW)
        elif choice == 4:
            ticket = booking.issue(RIDE, rider_public, "vehicle-9", now_utc_ns=NOW)
        elif choice == 5:
            ticket = booking.issue(RIDE, rider_public, vehicle.vehicle_id, validity_minutes=30, now_utc_ns=NOW - 3600 * SECOND)
        elif choice == 6:
            ticket = booking_pb2.SignedRideTicket(ticket=ticket.ticket, signature=rng.bytes(64))
        else:
            ticket = booking_pb2.SignedRideTicket(ticket=rng.bytes(int(rng.integers(0, 80))), signature=ticket.signature)
        reasons.add(R.UNBOOKED)
    batch_key = rng.bytes(32)
    if fault():
        batch_key = rng.bytes(_pick(rng, [0, 16, 31, 33, 64]))
        reasons.add(R.GARBAGE)
    body = consent_pb2.ConsentGrant(
        ride_id=ride, grant_id=id_field, rider_public_key_ed25519=rider_field, vehicle=named, fields=fields,
        not_before_utc_ns=not_before, not_after_utc_ns=not_after, purpose=purpose,
        issued_utc_ns=not_before, batch_key=batch_key, ticket=ticket,
    ).SerializeToString()
    signature = rider.sign(contract.signing_input(contract.GRANT_CONTEXT, body))
    if fault():
        choice = int(rng.integers(4))
        signature = [rng.bytes(64), b"", Ed25519PrivateKey.generate().sign(contract.signing_input(contract.GRANT_CONTEXT, body)),
                     rider.sign(contract.signing_input(contract.REVOCATION_CONTEXT, body))][choice]
        reasons.add(R.FORGED_SIGNATURE)
    signed = consent_pb2.SignedGrant(grant=body, signature=signature).SerializeToString()
    seal_to, seal_ride, seal_id, key_hex = vehicle.public_key.encryption_key_x25519, RIDE, grant_id, grant_id.hex()
    if fault():
        choice = int(rng.integers(5))
        if choice == 0:
            seal_to = other_vehicle.public_key.encryption_key_x25519
        elif choice == 1:
            seal_ride = "ride-B"
        elif choice == 2:
            seal_id = rng.bytes(16)
        elif choice == 3:
            key_hex = _fresh_hex(rng)
        if choice == 4:
            key_hex = grant_id.hex().upper()
            reasons.add(R.BAD_KEY)
        else:
            reasons.add(R.FOREIGN)
    message = consent_pb2.ConsentMessage(sealed_grant=seal_grant(signed, seal_to, seal_ride, seal_id)).SerializeToString()
    return HostileGrant(key_hex, message, reasons, grant_id, batch_key, rider)


def _hostile_revocation(rng, rider: Rider) -> tuple[bytes, set]:
    """A SignedRevocation for ``rider``'s grant, right or wrong in known ways, sealed under its batch key."""
    reasons: set = set()

    def fault(p: float = 0.12) -> bool:
        return rng.random() < p

    ride, grant_id = RIDE, rider.grant.grant_id
    if fault():
        ride = _pick(rng, ["ride-B", "", "ride-A "])
        reasons.add(R.WRONG_RIDE)
    if fault():
        grant_id = rng.bytes(_pick(rng, [0, 16, 16, 17]))
        reasons.add(R.WRONG_RIDE)
    body = consent_pb2.Revocation(ride_id=ride, grant_id=grant_id,
                                  revoked_utc_ns=int(rng.integers(-(2**62), 2**62))).SerializeToString()
    if fault(0.06):
        body = rng.bytes(int(rng.integers(0, 60)))
        reasons |= {R.GARBAGE, R.WRONG_RIDE, R.FORGED_SIGNATURE}
    signature = rider.device.sign(contract.REVOCATION_CONTEXT, body)
    if fault():
        signature = [rng.bytes(64), b"", rider.device.sign(contract.GRANT_CONTEXT, body),
                     Ed25519PrivateKey.generate().sign(contract.signing_input(contract.REVOCATION_CONTEXT, body))][
            int(rng.integers(4))]
        reasons.add(R.FORGED_SIGNATURE)
    plaintext = consent_pb2.SignedRevocation(revocation=body, signature=signature).SerializeToString()
    if fault(0.06):
        plaintext = rng.bytes(int(rng.integers(0, 120)))
        reasons |= {R.GARBAGE, R.WRONG_RIDE, R.FORGED_SIGNATURE}
    kind, seal_id = contract.SEAL_REVOCATION, rider.grant.grant_id
    if fault(0.06):
        kind = [contract.SEAL_CLOCK_REPLY, contract.SEAL_MATCH, contract.SEAL_CLOCK_PROBE][int(rng.integers(3))]
        reasons.add(R.TAMPERED)
    if fault(0.06):
        seal_id = rng.bytes(16)
        reasons.add(R.TAMPERED)
    sealed = seal(kind, rider.grant.batch_key, RIDE, seal_id, plaintext)
    return consent_pb2.ConsentMessage(sealed_revocation=sealed).SerializeToString(), reasons


def _sealed_grant_of(payload: bytes) -> bytes | None:
    try:
        message = consent_pb2.ConsentMessage.FromString(payload)
    except Exception:  # noqa: BLE001
        return None
    return message.sealed_grant if message.WhichOneof("body") == "sealed_grant" else None


def _sealed_revocation_of(payload: bytes) -> common_pb2.Sealed | None:
    try:
        message = consent_pb2.ConsentMessage.FromString(payload)
    except Exception:  # noqa: BLE001
        return None
    return message.sealed_revocation if message.WhichOneof("body") == "sealed_revocation" else None


@pytest.mark.parametrize("scale", SCALES)
def test_consent_messages(scale, wire, vehicle, other_vehicle):
    rng = np.random.default_rng(22_001)
    # The honest grant, a revocable one, the next one and a valid hostile one can be held at once.
    core = _core(wire, vehicle, max_grants_per_ride=8)
    ledger = Ledger(core)
    honest = Rider.book(rng, vehicle, wire.BOOKING)
    honest_message = honest.join(core)
    honest_sealed = _sealed_grant_of(honest_message)
    stream = HonestStream(rng, honest, core)
    revocable = Rider.book(rng, vehicle, wire.BOOKING)
    revocable.join(core)
    revocation = revocable.revocation()
    upcoming = Rider.book(rng, vehicle, wire.BOOKING)
    upcoming_message, upcoming_taken, upcoming_tries = upcoming.grant.consent_message(), False, 0
    sweeps = {"honest": Sweep(rng, len(honest_message)), "upcoming": Sweep(rng, len(upcoming_message)),
              "revocation": Sweep(rng, len(revocation))}
    cuts = Sweep(rng, len(honest_message))
    outcomes: Counter = Counter()

    def next_revocable():
        nonlocal revocable, revocation
        revocable = Rider.book(rng, vehicle, wire.BOOKING)
        revocable.join(core)
        revocation = revocable.revocation()

    def next_upcoming():
        """The upcoming grant, after its fuzz: the real one is still taken, then revoked."""
        nonlocal upcoming, upcoming_message, upcoming_taken, upcoming_tries
        outcome = core.handle_consent(RIDE, upcoming.hex, upcoming_message, CORE_NOW)
        if upcoming_taken:
            assert outcome is None
            ledger.uncounted(upcoming_message, "the upcoming grant again")
        else:
            assert outcome == "granted", "fuzz under a grant id kept its real grant out"
            ledger.uncounted(upcoming_message, "the upcoming grant")
        assert core.handle_consent(RIDE, upcoming.hex, upcoming.revocation(), CORE_NOW) == "revoked"
        ledger.uncounted(b"", "its revocation")
        upcoming = Rider.book(rng, vehicle, wire.BOOKING)
        upcoming_message, upcoming_taken, upcoming_tries = upcoming.grant.consent_message(), False, 0

    n = _budget("consent", scale)
    plan = Plan(rng, n, {"random": 8, "oversized": 1, "bad_key": 2, "flip_honest": 14, "flip_upcoming": 14,
                         "truncate": 8, "scramble": 8, "hostile_grant": 22, "sealed_junk": 4, "crossed": 4,
                         "flip_revocation": 6, "hostile_revocation": 9},
                minimum={"flip_honest": len(honest_message), "flip_upcoming": len(upcoming_message),
                         "flip_revocation": len(revocation)})
    hostile_granted = 0
    for step, kind in enumerate(plan):
        if step % 25 == 0:
            stream.deliver(ledger)
        if kind == "random":
            grant_hex = [honest.hex, revocable.hex, _fresh_hex(rng)][int(rng.integers(3))]
            payload = _random_bytes(rng)
            assert core.handle_consent(RIDE, grant_hex, payload, CORE_NOW) is None
            ledger.refused(payload, what=kind)
        elif kind == "oversized":
            payload = _oversized(rng)
            assert core.handle_consent(RIDE, honest.hex, payload, CORE_NOW) is None
            ledger.refused(payload, {R.OVERSIZED}, kind)
        elif kind == "bad_key":
            payload = [honest_message, revocation, _random_bytes(rng)][int(rng.integers(3))]
            assert core.handle_consent(RIDE, _bad_key_text(rng), payload, CORE_NOW) is None
            ledger.refused(payload, {R.BAD_KEY}, kind)
        elif kind in ("flip_honest", "truncate", "scramble") and (kind != "scramble" or rng.random() < 0.5):
            if kind == "flip_honest":
                payload = _flip(rng, honest_message, sweeps["honest"].next())
            elif kind == "truncate":
                payload = honest_message[: cuts.next()]
            else:
                payload = _scramble(rng, honest_message)
            assert core.handle_consent(RIDE, honest.hex, payload, CORE_NOW) is None, _show(payload)
            if _sealed_grant_of(payload) == honest_sealed:
                ledger.uncounted(payload, "the held grant delivered again")  # documented: idempotent
            else:
                ledger.refused(payload, what=kind)
        elif kind in ("flip_upcoming", "scramble"):
            if upcoming_tries >= 60:
                next_upcoming()
            upcoming_tries += 1
            if kind == "scramble":
                payload = _scramble(rng, upcoming_message)
            else:
                payload = _flip(rng, upcoming_message, sweeps["upcoming"].next())
            outcome = core.handle_consent(RIDE, upcoming.hex, payload, CORE_NOW)
            same = _sealed_grant_of(payload) == _sealed_grant_of(upcoming_message)
            if same and not upcoming_taken:
                assert outcome == "granted", _show(payload)  # a benign change (an unknown field, say)
                ledger.uncounted(payload, kind)
                upcoming_taken = True
            elif same:
                assert outcome is None
                ledger.uncounted(payload, kind)
            else:
                assert outcome is None, _show(payload)
                ledger.refused(payload, what=kind)
        elif kind == "hostile_grant":
            hostile = _hostile_grant(rng, vehicle, other_vehicle, wire.BOOKING)
            outcome = core.handle_consent(RIDE, hostile.key_hex, hostile.message, CORE_NOW)
            if not hostile.reasons:
                assert outcome == "granted", core.rejections.counts()
                ledger.uncounted(hostile.message, "a valid built grant")
                hostile_granted += 1
                body = consent_pb2.Revocation(ride_id=RIDE, grant_id=hostile.grant_id, revoked_utc_ns=NOW).SerializeToString()
                signed = consent_pb2.SignedRevocation(
                    revocation=body, signature=hostile.rider.sign(contract.signing_input(contract.REVOCATION_CONTEXT, body)))
                sealed = seal(contract.SEAL_REVOCATION, hostile.batch_key, RIDE, hostile.grant_id, signed.SerializeToString())
                revoke = consent_pb2.ConsentMessage(sealed_revocation=sealed).SerializeToString()
                assert core.handle_consent(RIDE, hostile.key_hex, revoke, CORE_NOW) == "revoked"
                ledger.uncounted(revoke, "its revocation")
            else:
                assert outcome is None, (sorted(hostile.reasons), _show(hostile.message))
                outcomes[ledger.refused(hostile.message, hostile.reasons, "hostile grant")] += 1
        elif kind == "sealed_junk":
            grant_id = rng.bytes(16)
            plaintext = _random_bytes(rng, 500)
            sealed = seal_grant(plaintext, vehicle.public_key.encryption_key_x25519, RIDE, grant_id)
            payload = consent_pb2.ConsentMessage(sealed_grant=sealed).SerializeToString()
            assert core.handle_consent(RIDE, grant_id.hex(), payload, CORE_NOW) is None
            ledger.refused(payload, what=kind)
        elif kind == "crossed":
            choice = int(rng.integers(4))
            if choice == 0:  # the honest grant under another grant's id, the upcoming one's included
                grant_hex, payload, allowed = [_fresh_hex(rng), upcoming.hex][int(rng.integers(2))], honest_message, {R.FOREIGN}
            elif choice == 1:  # the honest grant under the revocable grant's id (held)
                grant_hex, payload, allowed = revocable.hex, honest_message, {R.FOREIGN}
            elif choice == 2:  # a revocation under another held grant's id
                grant_hex, payload, allowed = honest.hex, revocation, {R.TAMPERED}
            else:  # another vehicle's grant (the common case in a busy zone)
                other = Rider.book(rng, other_vehicle, wire.BOOKING)
                grant_hex, payload, allowed = other.hex, other.grant.consent_message(), {R.FOREIGN}
            assert core.handle_consent(RIDE, grant_hex, payload, CORE_NOW) is None
            ledger.refused(payload, allowed, kind)
        elif kind == "flip_revocation":
            payload = _flip(rng, revocation, sweeps["revocation"].next())
            outcome = core.handle_consent(RIDE, revocable.hex, payload, CORE_NOW)
            if _parts(_sealed_revocation_of(payload)) == _parts(_sealed_revocation_of(revocation)):
                assert outcome == "revoked"  # the same sealed revocation in a changed wrapper
                ledger.uncounted(payload, kind)
                next_revocable()
            else:
                assert outcome is None, _show(payload)
                ledger.refused(payload, what=kind)
        elif kind == "hostile_revocation":
            payload, reasons = _hostile_revocation(rng, revocable)
            outcome = core.handle_consent(RIDE, revocable.hex, payload, CORE_NOW)
            if not reasons:
                assert outcome == "revoked", core.rejections.counts()
                ledger.uncounted(payload, "a valid built revocation")
                next_revocable()
            else:
                assert outcome is None, (sorted(reasons), _show(payload))
                ledger.refused(payload, reasons, "hostile revocation")
    next_upcoming()
    stream.deliver(ledger)

    _report("consent", ledger.inputs, plan=plan.counts, refused=dict(ledger.reasons), hostile_granted=hostile_granted)
    assert ledger.inputs >= n
    assert all(sweep.complete for sweep in sweeps.values()), "a byte of a valid message was never mutated"
    assert honest.grant.grant_id in [g.grant_id for g in core.grants(RIDE)]
    assert stream.model.assert_held_by(core, honest.grant.grant_id) > 0
    assert hostile_granted > 0, "no built grant was valid: the oracle's accepting side went untested"
    reached = set(outcomes)
    for reason in ("wrong_ride", "foreign", "garbage", "bad_key", "forged_signature", "bad_fields", "bad_purpose",
                   "validity_too_long", "expired", "not_yet_valid", "unbooked"):
        assert reason in reached, (reason, outcomes)


def test_junk_under_a_grant_id_does_not_keep_its_real_grant_out(wire, vehicle):
    """Found by the fuzz above: a sealed grant that does not open (anyone's junk, put under a rider's
    grant id before the rider's grant came) made the vehicle refuse that grant id for good as foreign."""
    core = _core(wire, vehicle)
    rider = Rider.book(np.random.default_rng(7), vehicle, wire.BOOKING)
    junk = consent_pb2.ConsentMessage(sealed_grant=b"\x00" * 80).SerializeToString()
    assert core.handle_consent(RIDE, rider.hex, junk, CORE_NOW) is None
    assert core.handle_consent(RIDE, rider.hex, junk, CORE_NOW) is None  # the same bytes: not opened again
    assert core.handle_consent(RIDE, rider.hex, rider.grant.consent_message(), CORE_NOW) == "granted"
    assert core.rejections.counts() == {"foreign": 2}


# -- handle_batch --------------------------------------------------------------------------------------

def _hostile_imu_batch(rng, not_before_utc_ns: int) -> imu_pb2.ImuBatch:
    """An ImuBatch as the phone encodes it (sometimes with fields the grant lacks), or one built
    field by field with values from a list of edge cases."""
    if rng.random() < 0.3:
        count = int(rng.integers(1, 41))
        sequence = int(rng.integers(0, 3000))
        series = UniformImuSeries(not_before_utc_ns + sequence * PERIOD, PERIOD, rng.normal(0, 5, (count, 3)),
                                  rng.normal(0, 1, (count, 3)), rng.random(count) < 0.1)
        fields = [frozenset({1}), frozenset({1}), frozenset({2}), frozenset({1, 2})][int(rng.integers(4))]
        return encode_batch(series, sequence, fields)[0]
    count = _pick(rng, [1, 2, 5, 10, 20, 40, 0, MAX_BATCH_SAMPLES, MAX_BATCH_SAMPLES + 1, 2**32 - 1])
    sequence = int(rng.integers(0, 3000)) if rng.random() < 0.8 else _pick(rng, [2**63, 2**64 - 1, 60_600, 10**9])
    first = (not_before_utc_ns // PERIOD + sequence) * PERIOD
    first_choice = rng.random()
    if first_choice < 0.1:
        first = int(rng.integers(-(2**63), 2**63 - 1))
    elif first_choice < 0.2:
        first += _pick(rng, [-PERIOD, PERIOD, 1, -1, PERIOD // 2])
    if not -(2**63) <= first < 2**63:
        first = 0
    fields = [1] if rng.random() < 0.6 else [int(f) for f in rng.choice([0, 1, 2, 3, -1], int(rng.integers(0, 4)))]
    real = min(count, 40)
    length = 3 * real if rng.random() < 0.8 else int(rng.integers(0, 130))
    deltas = rng.integers(-(2**31), 2**31, length) if rng.random() < 0.2 else rng.integers(-300, 300, length)
    rotation = [] if rng.random() < 0.8 else rng.integers(-300, 300, 3 * real).tolist()
    scales = [ACCELERATION_SCALE_MPS2] * 6 + [0.0, -1.0, float("nan"), float("inf"), 1e-30, 3e38]
    return imu_pb2.ImuBatch(
        sequence=sequence,
        first_sample_utc_ns=first,
        sample_period_ns=_pick(rng, [PERIOD] * 6 + [0, -1, 1, 2 * PERIOD, 2**62]),
        sample_count=count,
        fields=fields,
        acceleration_scale=float(rng.choice(scales)),
        rotation_rate_scale=float(rng.choice(scales)),
        acceleration_delta_counts=deltas.tolist(),
        rotation_rate_delta_counts=rotation,
        gap_mask=rng.bytes(int(rng.integers(0, 7))) if rng.random() < 0.3 else b"",
        clock_uncertainty_ns=int(rng.integers(-(2**63), 2**63 - 1)),
        padding=rng.bytes(int(rng.integers(0, 100))) if rng.random() < 0.3 else b"",
    )


def _admissible(batch: imu_pb2.ImuBatch, outer: int, grant: Grant) -> bool:
    """The receiver's documented conditions on an authentic batch (docs/protocol.md, "The IMU stream"),
    written out for an accelerometer-only grant."""
    count = batch.sample_count
    if not (outer == batch.sequence and batch.sample_period_ns == PERIOD and 0 < count <= MAX_BATCH_SAMPLES):
        return False
    if batch.first_sample_utc_ns // PERIOD - grant.not_before_utc_ns // PERIOD != batch.sequence:
        return False
    if list(batch.fields) != [ACCELERATION] or batch.rotation_rate_delta_counts:
        return False
    if len(batch.acceleration_delta_counts) != 3 * count:
        return False
    if batch.first_sample_utc_ns + (count - 1) * PERIOD > grant.not_after_utc_ns + TOLERANCE:
        return False
    scale = batch.acceleration_scale
    if not (np.isfinite(scale) and scale > 0) or len(batch.gap_mask) > (count + 7) // 8:
        return False
    return bool(np.isfinite(_decoded_rows(batch)[0]).all())


class WindowModel:
    """The replay and reorder rules of docs/protocol.md for one grant's sequence numbers."""

    def __init__(self, tolerance: int = LIMITS.reorder_tolerance_steps):
        self.tolerance, self.accepted, self.newest = tolerance, set(), None

    def verdict(self, sequence: int) -> RejectReason | None:
        if sequence in self.accepted and (self.newest is None or sequence >= self.newest - self.tolerance):
            return R.REPLAYED
        if self.newest is not None and sequence < self.newest - self.tolerance:
            return R.REORDERED_BEYOND_TOLERANCE
        return None

    def accept(self, sequence: int) -> None:
        self.accepted.add(sequence)
        self.newest = sequence if self.newest is None else max(self.newest, sequence)


@pytest.mark.parametrize("scale", SCALES)
def test_sealed_batches(scale, wire, vehicle):
    rng = np.random.default_rng(22_002)
    core = _core(wire, vehicle)
    ledger = Ledger(core)
    honest = Rider.book(rng, vehicle, wire.BOOKING)
    target = Rider.book(rng, vehicle, wire.BOOKING, fields=("acceleration",))  # hostile plaintexts' grant
    honest.join(core)
    target.join(core)
    stream = HonestStream(rng, honest, core)
    target_model, target_window = HeldModel(), WindowModel()
    sweep, cuts = Sweep(rng, len(stream.payload)), Sweep(rng, len(stream.payload))
    duplicates = core.history_duplicates

    def handle(grant_hex, payload, from_history=False):
        nonlocal duplicates
        accepted = core.handle_batch(RIDE, grant_hex, payload, CORE_NOW, from_history=from_history)
        if not accepted and from_history and core.history_duplicates > duplicates:
            duplicates = core.history_duplicates
            ledger.uncounted(payload, "a repeat from the history (counted apart)")
            return None
        return accepted

    n = _budget("batch", scale)
    plan = Plan(rng, n, {"random": 8, "unknown": 4, "oversized": 1, "flip": 20, "truncate": 8, "scramble": 8,
                         "replay": 5, "crossed": 4, "renumbered": 4, "hostile": 30, "hostile_misbound": 4},
                minimum={"flip": len(stream.payload)})
    accepted_hostile = 0
    for step, kind in enumerate(plan):
        if step % 25 == 0:
            stream.deliver(ledger)
        from_history = rng.random() < 0.1
        if kind == "random":
            grant_hex, payload = [honest.hex, target.hex][int(rng.integers(2))], _random_bytes(rng)
            outcome = handle(grant_hex, payload, from_history)
            assert not outcome, _show(payload)
            if outcome is False:
                ledger.refused(payload, what=kind)
        elif kind == "unknown":
            payload = [_random_bytes(rng), stream.payload, b"\xff" * 64][int(rng.integers(3))]
            assert not core.handle_batch(RIDE, _fresh_hex(rng), payload, CORE_NOW)
            ledger.refused(payload, {R.UNKNOWN_GRANT}, "a batch of a grant not held is never opened")
        elif kind == "oversized":
            payload = _oversized(rng)
            assert not core.handle_batch(RIDE, honest.hex, payload, CORE_NOW)
            ledger.refused(payload, {R.OVERSIZED}, kind)
        elif kind in ("flip", "truncate", "scramble"):
            original = stream.payload
            if kind == "flip":
                payload = _flip(rng, original, sweep.next())
            elif kind == "truncate":
                payload = original[: cuts.next() % len(original)]
            else:
                payload = _scramble(rng, original)
            outcome = handle(honest.hex, payload, from_history)
            if outcome:
                assert _same_sealed_batch(payload, original) and not stream.taken_early, _show(payload)
                ledger.uncounted(payload, "the pending batch in a changed wrapper")
                stream.take_early()
            elif outcome is False:
                ledger.refused(payload, what=kind)
        elif kind == "replay":
            sequence, payload = stream.delivered[int(rng.integers(len(stream.delivered)))]
            outcome = handle(honest.hex, payload, from_history)
            assert not outcome
            if outcome is False:
                ledger.refused(payload, {R.REPLAYED, R.REORDERED_BEYOND_TOLERANCE}, kind)
        elif kind == "crossed":
            if rng.random() < 0.5:
                grant_hex, payload = target.hex, stream.payload
            else:
                series = UniformImuSeries(NOW, PERIOD, np.zeros((5, 3)), np.zeros((5, 3)), np.zeros(5, bool))
                grant_hex, payload = honest.hex, target.sealer.seal(encode_batch(series, 0, frozenset({1}))[0]).SerializeToString()
            assert not core.handle_batch(RIDE, grant_hex, payload, CORE_NOW)
            ledger.refused(payload, {R.BAD_KEY}, kind)
        elif kind == "renumbered":
            sealed = imu_pb2.SealedBatch.FromString(stream.payload)
            sealed.sequence = _pick(rng, [sealed.sequence + 1, sealed.sequence + 2, sealed.sequence + 500,
                                              sealed.sequence - 1, 2**64 - 1])
            payload = sealed.SerializeToString()
            assert not core.handle_batch(RIDE, honest.hex, payload, CORE_NOW)
            ledger.refused(payload, {R.TAMPERED, R.REPLAYED, R.REORDERED_BEYOND_TOLERANCE}, kind)
        elif kind in ("hostile", "hostile_misbound"):
            batch = _hostile_imu_batch(rng, target.grant.not_before_utc_ns)
            outer = batch.sequence if rng.random() < 0.9 else int(rng.integers(0, 3000))
            nonce = rng.bytes(contract.NONCE_BYTES)
            ride, grant_id = RIDE, target.grant.grant_id
            if kind == "hostile_misbound":  # sealed with the grant's key, bound to another ride or grant
                ride, grant_id = [("ride-B", grant_id), (RIDE, honest.grant.grant_id), (RIDE, rng.bytes(16))][int(rng.integers(3))]
            ciphertext = ChaCha20Poly1305(target.grant.batch_key).encrypt(
                nonce, batch.SerializeToString(), contract.batch_associated_data(ride, grant_id, outer))
            payload = imu_pb2.SealedBatch(grant_id=target.grant.grant_id, sequence=outer, nonce=nonce,
                                          ciphertext=ciphertext).SerializeToString()
            window = target_window.verdict(outer)
            outcome = handle(target.hex, payload, from_history)
            if outcome:
                assert kind == "hostile" and window is None and _admissible(batch, outer, target.grant), batch
                ledger.uncounted(payload, "an authentic valid batch")
                rows, gaps = _decoded_rows(batch)
                target_model.insert(batch.first_sample_utc_ns // PERIOD, rows, gaps)
                target_window.accept(outer)
                accepted_hostile += 1
            elif outcome is False:
                if kind == "hostile" and window is None and _admissible(batch, outer, target.grant):
                    pytest.fail(f"a valid authentic batch was refused: {core.rejections.counts()} {batch}")
                allowed = {window} if window else (
                    {R.TAMPERED} if kind == "hostile_misbound" else
                    {R.MALFORMED_BATCH, R.SEQUENCE_MISMATCH, R.OUT_OF_GRANT, R.TAMPERED})
                ledger.refused(payload, allowed, kind)
            else:
                assert window == R.REPLAYED
    stream.deliver(ledger)

    _report("batch", ledger.inputs, plan=plan.counts, refused=dict(ledger.reasons), accepted_hostile=accepted_hostile,
            history_duplicates=core.history_duplicates, honest_batches=len(stream.delivered))
    assert ledger.inputs >= n and sweep.complete
    assert stream.model.assert_held_by(core, honest.grant.grant_id) == min(
        LIMITS.buffer_capacity_samples, len(stream.delivered) * stream.batch_samples)
    target_model.assert_held_by(core, target.grant.grant_id)
    assert accepted_hostile > 0
    for reason in ("garbage", "tampered", "bad_key", "replayed", "unknown_grant", "oversized", "malformed_batch",
                   "sequence_mismatch", "out_of_grant"):
        assert ledger.reasons[reason] > 0, (reason, ledger.reasons)


# -- handle_clock_reply and answer_clock_probe ---------------------------------------------------------------

class ClockRig:
    """Probes of the core to a rider's phone and the phone SDK's honest answers (phone 30 ms ahead)."""

    def __init__(self, rng, core: ReceiverCore, rider: Rider):
        self.rng, self.core, self.rider = rng, core, rider
        self.probe_ids = iter(range(1, 10**9))
        self.t1 = CORE_NOW
        self.reference = ClockOffsetEstimator(LIMITS.clock_history)

    def probe(self) -> tuple[bytes, ClockProbeSent]:
        self.t1 += int(self.rng.integers(1, 3)) * SECOND // 2
        return self.core.clock_probe(RIDE, self.rider.hex, next(self.probe_ids), self.t1)

    def honest_reply(self, payload: bytes, sent: ClockProbeSent) -> tuple[bytes, ClockExchange]:
        out, back = (int(d) for d in self.rng.integers(50_000, 3_000_000, 2))
        t2 = sent.vehicle_send_utc_ns + 30_000_000 + out
        t3 = t2 + int(self.rng.integers(10_000, 200_000))
        t4 = t3 - 30_000_000 + back
        return answer_clock_probe(self.rider.grant, payload, t2, t3), ClockExchange(sent.vehicle_send_utc_ns, t2, t3, t4)

    def exchange(self, ledger: Ledger) -> None:
        payload, sent = self.probe()
        reply, exchange = self.honest_reply(payload, sent)
        assert self.core.handle_clock_reply(reply, sent, exchange.vehicle_receive_utc_ns)
        ledger.uncounted(reply, "honest clock reply")
        self.reference.add(exchange)


def _hostile_reply(rng, sent: ClockProbeSent) -> tuple[clock_pb2.ClockReply, bool, int]:
    """A ClockReply to ``sent``, each field echoed or not, its times consistent or not; whether the vehicle
    must take it, and t4."""
    echo = rng.random() < 0.7
    reply = clock_pb2.ClockReply(
        probe_id=sent.probe_id if rng.random() < 0.9 else int(rng.integers(0, 2**63)),
        vehicle_send_utc_ns=sent.vehicle_send_utc_ns if rng.random() < 0.9 else int(rng.integers(-(2**62), 2**62)),
        challenge=sent.challenge if echo else [b"", rng.bytes(16), sent.challenge[:15], sent.challenge + b"\x00"][int(rng.integers(4))],
    )
    t1 = sent.vehicle_send_utc_ns
    if rng.random() < 0.7:
        offset = int(rng.integers(-(10**12), 10**12))
        t2 = t1 + offset + int(rng.integers(0, 10**8))
        t3 = t2 + int(rng.integers(0, 10**7))
        t4 = t1 + (t3 - t2) + int(rng.integers(0, 2 * 10**9))  # delays up to 2 s: some over the limit
        if rng.random() < 0.1:
            t2, t3 = t3 + 1, t2  # the phone answering before it was asked
    else:
        t2, t3 = (int(t) for t in rng.integers(-(2**62), 2**62, 2))
        t4 = t1 + int(rng.integers(-(10**9), 10**9))
    reply.phone_receive_utc_ns, reply.phone_send_utc_ns = t2, t3
    exchange = ClockExchange(t1, t2, t3, t4)
    consistent = t4 >= t1 and t3 >= t2 and 0 <= exchange.delay_ns <= 1_000_000_000
    echoed = (reply.probe_id, reply.vehicle_send_utc_ns, reply.challenge) == (sent.probe_id, t1, sent.challenge)
    return reply, echoed and consistent, t4


@pytest.mark.parametrize("scale", SCALES)
def test_clock_replies(scale, wire, vehicle):
    rng = np.random.default_rng(22_003)
    core = _core(wire, vehicle)
    ledger = Ledger(core)
    honest, other = Rider.book(rng, vehicle, wire.BOOKING), Rider.book(rng, vehicle, wire.BOOKING)
    honest.join(core)
    other.join(core)
    rig = ClockRig(rng, core, honest)
    payload, sent = rig.probe()
    reply, exchange = rig.honest_reply(payload, sent)
    sweep, cuts = Sweep(rng, len(reply)), Sweep(rng, len(reply))
    taken = False

    def renew():
        nonlocal payload, sent, reply, exchange, taken
        if not taken:  # the pending honest reply arrives after its fuzz
            assert core.handle_clock_reply(reply, sent, exchange.vehicle_receive_utc_ns)
            ledger.uncounted(reply, "honest reply")
            rig.reference.add(exchange)
        else:  # taken from a benign copy already: the reply itself is now a replay
            assert not core.handle_clock_reply(reply, sent, exchange.vehicle_receive_utc_ns)
            ledger.refused(reply, {R.BAD_CLOCK_REPLY}, "a reply taken twice")
        payload, sent = rig.probe()
        reply, exchange = rig.honest_reply(payload, sent)
        taken = False

    n = _budget("clock_reply", scale)
    plan = Plan(rng, n, {"random": 10, "oversized": 1, "flip": 22, "truncate": 8, "scramble": 8, "hostile": 30,
                         "reflected": 3, "wrong_key": 4, "sealed_junk": 5, "unknown_grant": 3, "old_reply": 4},
                minimum={"flip": len(reply)})
    accepted_hostile = 0
    for step, kind in enumerate(plan):
        if step % 12 == 0:
            renew()
        t4 = exchange.vehicle_receive_utc_ns
        if kind in ("random", "oversized", "reflected", "wrong_key", "sealed_junk"):
            payload_in = {
                "random": lambda: _random_bytes(rng, 200),
                "oversized": lambda: _oversized(rng),
                "reflected": lambda: payload,  # the vehicle's own sealed probe sent back
                "wrong_key": lambda: seal_bytes(contract.SEAL_CLOCK_REPLY, other.grant.batch_key, RIDE, honest.grant.grant_id,
                                                clock_pb2.ClockReply.FromString(open_sealed(contract.SEAL_CLOCK_REPLY, honest.grant.batch_key,
                                                                                            RIDE, honest.grant.grant_id, reply)).SerializeToString()),
                "sealed_junk": lambda: seal_bytes(contract.SEAL_CLOCK_REPLY, honest.grant.batch_key, RIDE, honest.grant.grant_id,
                                                  _random_bytes(rng, 80)),
            }[kind]()
            assert not core.handle_clock_reply(payload_in, sent, t4)
            allowed = {"oversized": {R.OVERSIZED}, "sealed_junk": {R.GARBAGE, R.BAD_CLOCK_REPLY}}.get(kind, {R.BAD_CLOCK_REPLY})
            ledger.refused(payload_in, allowed, kind)
        elif kind in ("flip", "truncate", "scramble"):
            mutated = {"flip": lambda: _flip(rng, reply, sweep.next()), "truncate": lambda: reply[: cuts.next()],
                       "scramble": lambda: _scramble(rng, reply)}[kind]()
            if core.handle_clock_reply(mutated, sent, t4):
                assert _same_sealed(mutated, reply) and not taken, _show(mutated)
                ledger.uncounted(mutated, "the pending reply in a changed wrapper")
                rig.reference.add(exchange)
                taken = True
            else:
                ledger.refused(mutated, {R.BAD_CLOCK_REPLY, R.GARBAGE}, kind)
        elif kind == "hostile":  # authentic (sealed with the grant's key) replies to a probe of their own
            probe_payload, probe = rig.probe()
            built, must_take, hostile_t4 = _hostile_reply(rng, probe)
            sealed = seal_bytes(contract.SEAL_CLOCK_REPLY, honest.grant.batch_key, RIDE, honest.grant.grant_id,
                                built.SerializeToString())
            outcome = core.handle_clock_reply(sealed, probe, hostile_t4)
            assert outcome == must_take, (built, hostile_t4, core.rejections.counts())
            if outcome:
                ledger.uncounted(sealed, "an authentic consistent reply")
                rig.reference.add(ClockExchange(probe.vehicle_send_utc_ns, built.phone_receive_utc_ns,
                                                built.phone_send_utc_ns, hostile_t4))
                accepted_hostile += 1
                assert not core.handle_clock_reply(sealed, probe, hostile_t4)  # and only once
                ledger.refused(sealed, {R.BAD_CLOCK_REPLY}, "a replayed reply")
            else:
                ledger.refused(sealed, {R.BAD_CLOCK_REPLY}, kind)
        elif kind == "unknown_grant":
            stranger = ClockProbeSent(RIDE, _fresh_hex(rng), sent.probe_id, sent.vehicle_send_utc_ns, sent.challenge)
            assert not core.handle_clock_reply(reply, stranger, t4)
            ledger.refused(reply, {R.UNKNOWN_GRANT}, kind)
        elif kind == "old_reply":  # an honest reply to an earlier probe, answered already
            old_payload, old_sent = rig.probe()
            old_reply, old_exchange = rig.honest_reply(old_payload, old_sent)
            assert core.handle_clock_reply(old_reply, old_sent, old_exchange.vehicle_receive_utc_ns)
            ledger.uncounted(old_reply, "honest reply")
            rig.reference.add(old_exchange)
            for target in (sent, old_sent):  # again to its own probe, and to the pending one
                assert not core.handle_clock_reply(old_reply, target, t4)
                ledger.refused(old_reply, {R.BAD_CLOCK_REPLY}, kind)
    renew()

    _report("clock_reply", ledger.inputs, plan=plan.counts, refused=dict(ledger.reasons), accepted_hostile=accepted_hostile)
    assert ledger.inputs >= n and sweep.complete and accepted_hostile > 0
    assert core.clock_offset(RIDE, honest.grant.grant_id) == rig.reference.estimate()
    assert core.clock_offset(RIDE, other.grant.grant_id) is None  # per grant: nothing leaked across


def test_a_clock_reply_counts_once(wire, vehicle):
    """Found by the fuzz above: one authentic reply delivered again (a copy put back on the path) was a new
    exchange each time, so one bad exchange, repeated, filled the history and outvoted the good ones."""
    core = _core(wire, vehicle)
    rig = ClockRig(np.random.default_rng(9), core, Rider.book(np.random.default_rng(8), vehicle, wire.BOOKING))
    rig.rider.join(core)
    payload, sent = rig.probe()
    reply, exchange = rig.honest_reply(payload, sent)
    outcomes = [core.handle_clock_reply(reply, sent, exchange.vehicle_receive_utc_ns) for _ in range(16)]
    assert outcomes == [True] + [False] * 15
    assert core.clock_offset(RIDE, rig.rider.grant.grant_id).exchanges == 1
    assert core.rejections.counts() == {"bad_clock_reply": 15}


@pytest.mark.parametrize("scale", SCALES)
def test_clock_probes_answered_by_the_phone(scale, wire, vehicle):
    rng = np.random.default_rng(22_004)
    core = _core(wire, vehicle)
    ledger = Ledger(core)
    honest, other = Rider.book(rng, vehicle, wire.BOOKING), Rider.book(rng, vehicle, wire.BOOKING)
    honest.join(core)
    rig = ClockRig(rng, core, honest)
    grant, key, gid = honest.grant, honest.grant.batch_key, honest.grant.grant_id
    probe_payload, _ = rig.probe()
    sweep, cuts = Sweep(rng, len(probe_payload)), Sweep(rng, len(probe_payload))
    inputs = answered = 0

    def answer(payload: bytes, expected: clock_pb2.ClockProbe | None) -> None:
        """``answer_clock_probe`` on ``payload``: a reply echoing ``expected`` exactly, else ConsentError."""
        nonlocal inputs, answered
        inputs += 1
        t2 = int(rng.integers(0, 2**62))
        try:
            sealed_reply = answer_clock_probe(grant, payload, t2, t2 + 5)
        except ConsentError:
            assert expected is None, _show(payload)
            return
        assert expected is not None, _show(payload)
        echoed = clock_pb2.ClockReply.FromString(open_sealed(contract.SEAL_CLOCK_REPLY, key, RIDE, gid, sealed_reply))
        assert (echoed.probe_id, echoed.vehicle_send_utc_ns, echoed.challenge) == (
            expected.probe_id, expected.vehicle_send_utc_ns, expected.challenge)
        assert (echoed.phone_receive_utc_ns, echoed.phone_send_utc_ns) == (t2, t2 + 5)
        answered += 1

    original = clock_pb2.ClockProbe.FromString(open_sealed(contract.SEAL_CLOCK_PROBE, key, RIDE, gid, probe_payload))
    n = _budget("clock_probe", scale)
    plan = Plan(rng, n, {"random": 12, "oversized": 1, "flip": 25, "truncate": 10, "scramble": 10, "hostile": 30,
                         "reflected": 4, "wrong_key": 4, "sealed_junk": 4},
                minimum={"flip": len(probe_payload)})
    for step, kind in enumerate(plan):
        if step % 20 == 0:
            rig.exchange(ledger)  # the honest exchanges go on
        if kind == "random":
            answer(_random_bytes(rng, 200), None)
        elif kind == "oversized":
            answer(_oversized(rng), None)
        elif kind in ("flip", "truncate", "scramble"):
            mutated = {"flip": lambda: _flip(rng, probe_payload, sweep.next()), "truncate": lambda: probe_payload[: cuts.next()],
                       "scramble": lambda: _scramble(rng, probe_payload)}[kind]()
            answer(mutated, original if _same_sealed(mutated, probe_payload) else None)
        elif kind == "hostile":
            probe = clock_pb2.ClockProbe(
                probe_id=int(rng.integers(0, 2**63)) * int(rng.integers(1, 3)),
                vehicle_send_utc_ns=int(rng.integers(-(2**63), 2**63 - 1)),
                challenge=rng.bytes(_pick(rng, [16, 16, 16, 0, 1, 15, 17, 32, 1000])),
            )
            plaintext = probe.SerializeToString() + (b"\x98\x06\x01" if rng.random() < 0.2 else b"")  # unknown field 99
            answer(seal_bytes(contract.SEAL_CLOCK_PROBE, key, RIDE, gid, plaintext),
                   probe if len(probe.challenge) == contract.CHALLENGE_BYTES else None)
        elif kind == "reflected":  # a reply, a match result or a revocation of this grant offered as a probe
            kinds = [contract.SEAL_CLOCK_REPLY, contract.SEAL_MATCH, contract.SEAL_REVOCATION]
            answer(seal_bytes(kinds[int(rng.integers(3))], key, RIDE, gid, original.SerializeToString()), None)
        elif kind == "wrong_key":  # a probe for another grant (or ride), or under another grant's key
            choice = int(rng.integers(3))
            sealed = seal_bytes(contract.SEAL_CLOCK_PROBE, other.grant.batch_key if choice == 0 else key,
                                "ride-B" if choice == 1 else RIDE, other.grant.grant_id if choice == 2 else gid,
                                original.SerializeToString())
            answer(sealed, None)
        elif kind == "sealed_junk":
            junk = _random_bytes(rng, 80)
            try:
                parsed = clock_pb2.ClockProbe.FromString(junk)
            except Exception:  # noqa: BLE001
                parsed = None
            expected = parsed if parsed is not None and len(parsed.challenge) == contract.CHALLENGE_BYTES else None
            answer(seal_bytes(contract.SEAL_CLOCK_PROBE, key, RIDE, gid, junk), expected)
    rig.exchange(ledger)

    _report("clock_probe", inputs, plan=plan.counts, answered=answered)
    assert inputs >= n and sweep.complete and answered > 0
    assert core.clock_offset(RIDE, gid) == rig.reference.estimate()  # the honest exchanges, all of them
    assert core.rejections.counts() == {}


# -- MatchResultGate.accept -------------------------------------------------------------------------------

@pytest.mark.parametrize("scale", SCALES)
def test_match_results_at_the_phone(scale, wire, vehicle, other_vehicle):
    rng = np.random.default_rng(22_005)
    core = _core(wire, vehicle)
    honest = Rider.book(rng, vehicle, wire.BOOKING)
    honest.join(core)
    grant, key, gid = honest.grant, honest.grant.batch_key, honest.grant.grant_id
    gate = MatchResultGate(grant)
    last = None  # the sequence the gate must have delivered last
    clock = CORE_NOW
    inputs = delivered_honest = accepted_built = 0
    refusals: Counter = Counter()

    def offer(payload: bytes, expected: match_pb2.MatchResult | None, reasons: set | None = None) -> None:
        """``gate.accept``: ``expected`` (a result it must deliver) or MatchResultError with a known reason."""
        nonlocal inputs, last
        inputs += 1
        try:
            result = gate.accept(payload)
        except MatchResultError as error:
            assert expected is None, (str(error), expected)
            assert str(error) in (reasons or MATCH_REASONS), (str(error), reasons, _show(payload))
            refusals[str(error)] += 1
            return
        assert expected is not None and result == expected, (result, _show(payload))
        last = result.sequence

    def next_honest() -> tuple[match_pb2.MatchResult, bytes]:
        nonlocal clock
        clock += 10_000_000  # result sequences step by 10 000 µs; built ones stay in between
        result = match_pb2.MatchResult(ride_id=RIDE, grant_id=gid, decision=match_pb2.DECISION_MATCH,
                                       track_id=int(rng.integers(0, 100)), confidence=float(rng.random()),
                                       window_start_utc_ns=clock - 5 * SECOND, window_end_utc_ns=clock)
        return core.next_result(result, clock, final=False)

    pending, pending_payload = next_honest()
    sweep, cuts = Sweep(rng, len(pending_payload)), Sweep(rng, len(pending_payload))
    taken = False
    sent_before: list[bytes] = []
    honest_sent = 0

    def deliver_pending():
        """The pending honest result reaches the phone (or did already, from a benign copy)."""
        nonlocal pending, pending_payload, taken, delivered_honest, honest_sent
        offer(pending_payload, None if taken else pending, {"stale"})
        delivered_honest += 1
        honest_sent += 1
        sent_before.append(pending_payload)
        pending, pending_payload = next_honest()
        taken = False

    n = _budget("match", scale)
    plan = Plan(rng, n, {"random": 10, "oversized": 1, "flip": 20, "truncate": 8, "scramble": 8, "built": 35,
                         "misbound": 5, "sealed_junk": 5, "stale": 4},
                minimum={"flip": len(pending_payload)})
    for step, kind in enumerate(plan):
        if step % 15 == 0:
            deliver_pending()
        if kind == "random":
            offer(_random_bytes(rng, 300), None)
        elif kind == "oversized":
            offer(_oversized(rng), None, {"unsealed"})
        elif kind in ("flip", "truncate", "scramble"):
            mutated = {"flip": lambda: _flip(rng, pending_payload, sweep.next()),
                       "truncate": lambda: pending_payload[: cuts.next()],
                       "scramble": lambda: _scramble(rng, pending_payload)}[kind]()
            same = _same_sealed(mutated, pending_payload)
            offer(mutated, pending if same and not taken else None, {"stale"} if same else None)
            taken = taken or same
        elif kind == "built":  # results signed with the vehicle's real key, each field right or wrong
            reasons = set()
            ride, vehicle_id, result_gid = RIDE, vehicle.vehicle_id, gid
            if rng.random() < 0.1:
                ride = _pick(rng, ["ride-B", "", "ride-A "])
                reasons.add("other_ride_or_vehicle")
            if rng.random() < 0.1:
                vehicle_id = _pick(rng, ["vehicle-9", "", "vehicle-77"])
                reasons.add("other_ride_or_vehicle")
            if rng.random() < 0.1:
                result_gid = rng.bytes(_pick(rng, [16, 0, 15]))
                reasons.add("other_grant")
            window_end = grant.not_before_utc_ns + int(rng.integers(0, grant.not_after_utc_ns - grant.not_before_utc_ns))
            if rng.random() < 0.1:
                window_end = _pick(rng, [grant.not_before_utc_ns - 6 * SECOND, grant.not_after_utc_ns + 6 * SECOND,
                                             -(2**62), 2**62, 0])
                reasons.add("outside_grant")
            # Between the last delivered and the pending honest result, so the honest stream is never stale.
            sequence = last + int(rng.integers(1, max(2, (pending.sequence - last) // 8)))
            if rng.random() < 0.1:
                sequence = _pick(rng, [0, 1, last or 0, max((last or 0) - 1, 0)])
                if last is not None:
                    reasons.add("stale")
            result = match_pb2.MatchResult(ride_id=ride, vehicle_id=vehicle_id, grant_id=result_gid, sequence=sequence,
                                           decision=int(rng.integers(0, 6)), window_end_utc_ns=window_end,
                                           confidence=float(rng.random()))
            signed = sign_match_result(result, vehicle) if vehicle_id == vehicle.vehicle_id else _signed_as(result, vehicle)
            signed_message = match_pb2.SignedMatchResult.FromString(signed)
            if rng.random() < 0.1:
                signed_message.signature = [rng.bytes(64), b"", rng.bytes(63), _signed_as(result, other_vehicle, raw=True)][int(rng.integers(4))]
                reasons = {"bad_signature"}
            elif rng.random() < 0.05:
                signed_message.result = signed_message.result + b"\x00"  # signed bytes changed
                reasons = {"bad_signature"}
            payload = seal_bytes(contract.SEAL_MATCH, key, RIDE, gid, signed_message.SerializeToString())
            offer(payload, result if not reasons else None, reasons or None)
            accepted_built += not reasons
        elif kind == "misbound":  # the honest result sealed as another kind, or under another key / grant / ride
            signed = open_sealed(contract.SEAL_MATCH, key, RIDE, gid, pending_payload)
            choice = int(rng.integers(4))
            payload = seal_bytes([contract.SEAL_CLOCK_REPLY, contract.SEAL_MATCH, contract.SEAL_MATCH, contract.SEAL_MATCH][choice],
                                 rng.bytes(32) if choice == 1 else key, "ride-B" if choice == 2 else RIDE,
                                 rng.bytes(16) if choice == 3 else gid, signed)
            offer(payload, None, {"unsealed"})
        elif kind == "sealed_junk":
            offer(seal_bytes(contract.SEAL_MATCH, key, RIDE, gid, _random_bytes(rng, 200)), None,
                  {"malformed", "bad_signature"})
        elif kind == "stale":  # an honest result delivered before, put back
            offer(sent_before[int(rng.integers(len(sent_before)))], None, {"stale"})
    deliver_pending()

    _report("match", inputs, plan=plan.counts, refused=dict(refusals), accepted_built=accepted_built, honest=delivered_honest)
    assert inputs >= n and sweep.complete and accepted_built > 0
    assert set(refusals) == MATCH_REASONS, refusals  # every documented refusal was reached
    assert delivered_honest == honest_sent == -(-len(plan) // 15) + 1  # every honest result reached the phone


def _signed_as(result: match_pb2.MatchResult, signer: VehicleKeys, raw: bool = False) -> bytes:
    """A SignedMatchResult of ``result`` signed by ``signer`` whatever vehicle it names (or its bare signature)."""
    body = result.SerializeToString(deterministic=True)
    signature = signer.signing_private_key.sign(contract.signing_input(contract.MATCH_CONTEXT, body))
    return signature if raw else match_pb2.SignedMatchResult(result=body, signature=signature).SerializeToString()


# -- open_sealed and open_grant ---------------------------------------------------------------------------

@pytest.mark.parametrize("scale", SCALES)
def test_sealed_envelopes(scale, vehicle, other_vehicle):
    rng = np.random.default_rng(22_006)
    kinds = sorted(contract.SEAL_KINDS)
    key, gid = rng.bytes(32), rng.bytes(16)
    private = vehicle.encryption_private_key
    inputs = 0
    refused: Counter = Counter()

    def opens(call, expected: bytes | None, what: str, payload) -> None:
        nonlocal inputs
        inputs += 1
        try:
            plaintext = call()
        except SealError:
            assert expected is None, (what, _show(payload))
            refused[what] += 1
            return
        assert plaintext == expected, (what, _show(payload))

    def fresh():
        kind = kinds[int(rng.integers(len(kinds)))]
        plaintext = _random_bytes(rng, 300)
        return kind, plaintext, seal_bytes(kind, key, RIDE, gid, plaintext)

    kind, plaintext, sealed = fresh()
    grant_plain = _random_bytes(rng, 400)
    sealed_grant = seal_grant(grant_plain, vehicle.public_key.encryption_key_x25519, RIDE, gid)
    sweeps = {"sealed": Sweep(rng, len(sealed)), "grant": Sweep(rng, len(sealed_grant))}
    n = _budget("sealing", scale)
    plan = Plan(rng, n, {"random": 10, "oversized": 1, "flip": 20, "truncate": 8, "scramble": 8, "context": 8,
                         "message": 6, "grant_random": 6, "grant_flip": 18, "grant_truncate": 6, "grant_context": 6},
                minimum={"flip": 2 * len(sealed), "grant_flip": len(sealed_grant)})
    for step, source in enumerate(plan):
        if step % 50 == 0:
            kind, plaintext, sealed = fresh()
            opens(lambda: open_sealed(kind, key, RIDE, gid, sealed), plaintext, "honest", sealed)
        if source == "random":
            payload = _random_bytes(rng, 400)
            opens(lambda: open_sealed(kind, key, RIDE, gid, payload), None, source, payload)
        elif source == "oversized":
            payload = _oversized(rng)
            opens(lambda: open_sealed(kind, key, RIDE, gid, payload), None, source, payload)
        elif source in ("flip", "truncate", "scramble"):
            payload = {"flip": lambda: _flip(rng, sealed, sweeps["sealed"].next()), "truncate": lambda: sealed[: int(rng.integers(len(sealed)))],
                       "scramble": lambda: _scramble(rng, sealed)}[source]()
            opens(lambda: open_sealed(kind, key, RIDE, gid, payload), plaintext if _same_sealed(payload, sealed) else None,
                  source, payload)
        elif source == "context":  # the right bytes opened as another kind, ride, grant or key
            choice = int(rng.integers(4))
            other_kind = kinds[(kinds.index(kind) + 1 + int(rng.integers(len(kinds) - 1))) % len(kinds)]
            args = [(other_kind, key, RIDE, gid), (kind, key, "ride-B", gid), (kind, key, RIDE, rng.bytes(16)),
                    (kind, rng.bytes(32), RIDE, gid)][choice]
            opens(lambda: open_sealed(*args, sealed), None, source, sealed)
        elif source == "message":  # a Sealed message object with hostile parts
            good = common_pb2.Sealed.FromString(sealed)
            message = common_pb2.Sealed(
                nonce=[good.nonce, rng.bytes(int(rng.integers(0, 30)))][int(rng.integers(2))],
                ciphertext=[good.ciphertext, good.ciphertext[: int(rng.integers(0, 17))], rng.bytes(int(rng.integers(0, 64)))][int(rng.integers(3))],
            )
            opens(lambda: open_sealed(kind, key, RIDE, gid, message),
                  plaintext if _parts(message) == _parts(good) else None, source, b"")
        elif source == "grant_random":
            payload = _random_bytes(rng, 600)
            opens(lambda: open_grant(payload, private, RIDE, gid), None, source, payload)
        elif source in ("grant_flip", "grant_truncate"):
            payload = (_flip(rng, sealed_grant, sweeps["grant"].next()) if source == "grant_flip"
                       else sealed_grant[: int(rng.integers(len(sealed_grant)))])
            opens(lambda: open_grant(payload, private, RIDE, gid), None, source, payload)  # raw HPKE: no benign change
        elif source == "grant_context":
            choice = int(rng.integers(3))
            args = [(other_vehicle.encryption_private_key, RIDE, gid), (private, "ride-B", gid), (private, RIDE, rng.bytes(16))][choice]
            opens(lambda: open_grant(sealed_grant, *args), None, source, sealed_grant)
    opens(lambda: open_grant(sealed_grant, private, RIDE, gid), grant_plain, "honest grant", sealed_grant)

    _report("sealing", inputs, plan=plan.counts, refused=dict(refused))
    assert inputs >= n and all(sweep.complete for sweep in sweeps.values())


# -- ticket_from_text and booking_key_from_text ------------------------------------------------------------

_ID = re.compile(r"^[A-Za-z0-9_-]{1,128}$")
_TEXT_ALPHABET = list("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_=+/ :\n\t\u00e9\u2603\u0000")


def _valid_point(raw: bytes) -> bool:
    try:
        Ed25519PublicKey.from_public_bytes(raw)
    except ValueError:
        return False
    return True


def _b64(raw: bytes) -> str:
    return base64.urlsafe_b64encode(raw).rstrip(b"=").decode("ascii")


@pytest.mark.parametrize("scale", SCALES)
def test_ticket_and_booking_key_texts(scale, wire, vehicle):
    rng = np.random.default_rng(22_007)
    rider = DeviceKey.from_private_bytes(rng.bytes(32))
    ticket = wire.BOOKING.issue(RIDE, rider.public_bytes, vehicle.vehicle_id, now_utc_ns=NOW)
    texts = {"ticket": ticket_to_text(ticket), "key": wire.BOOKING.public_text}
    sweeps = {name: Sweep(rng, len(text)) for name, text in texts.items()}
    inputs = 0
    refused: Counter = Counter()
    parsed_ok: Counter = Counter()

    def verifies(parsed: booking_pb2.SignedRideTicket) -> bool:
        try:
            verify_ticket(parsed, wire.BOOKING_KEYS, ride_id=RIDE, rider_public_key_ed25519=rider.public_bytes,
                          vehicle_id=vehicle.vehicle_id, now_utc_ns=CORE_NOW, clock_tolerance_ns=TOLERANCE)
        except TicketError:
            return False
        return True

    def parse(name: str, text, must: bool | None = None) -> None:
        """The decoder returns a message or raises TicketError (malformed); what it returns is checked."""
        nonlocal inputs
        inputs += 1
        decoder = ticket_from_text if name == "ticket" else booking_key_from_text
        try:
            parsed = decoder(text)
        except TicketError as error:
            assert error.reason == "malformed" and must is not True, (name, _show(text))
            refused[name] += 1
            return
        parsed_ok[name] += 1
        assert must is not False, (name, _show(text))
        if name == "ticket":
            assert isinstance(parsed, booking_pb2.SignedRideTicket)
            # A changed text never verifies as a ticket other than the one the booking signed.
            assert not verifies(parsed) or (parsed.ticket, parsed.signature) == (ticket.ticket, ticket.signature), _show(text)
        else:
            assert isinstance(parsed, booking_pb2.BookingPublicKey)
            assert _ID.match(parsed.booking_id) and _valid_point(parsed.signing_key_ed25519), parsed

    n = _budget("booking", scale)
    plan = Plan(rng, n, {"random": 10, "prefixed_random": 10, "flip": 30, "truncate": 10, "scramble": 8,
                         "hostile_key": 15, "hostile_ticket": 8, "long": 2, "not_text": 2},
                minimum={"flip": sum(len(text) for text in texts.values())})
    for source in plan:
        name = "ticket" if rng.random() < 0.5 else "key"
        text = texts[name]
        prefix = text.split(":", 1)[0] + ":"
        if source == "random":
            parse(name, "".join(rng.choice(_TEXT_ALPHABET, int(rng.integers(0, 120)))))
        elif source == "prefixed_random":
            parse(name, prefix + "".join(rng.choice(_TEXT_ALPHABET[:64], int(rng.integers(0, 200)))))
        elif source == "flip":
            name = "ticket" if not sweeps["ticket"].complete else ("key" if not sweeps["key"].complete else name)
            text = texts[name]
            position = sweeps[name].next()
            parse(name, text[:position] + str(rng.choice(_TEXT_ALPHABET)) + text[position + 1 :])
        elif source == "truncate":
            parse(name, text[: int(rng.integers(len(text)))])
        elif source == "scramble":
            raw = _scramble(rng, text.encode("utf-8")).decode("utf-8", "replace")
            parse(name, raw)
        elif source == "hostile_key":  # a valid envelope around a hostile BookingPublicKey
            booking_id = _pick(rng, ["test-booking", "", "a/b", "x" * 129, "ok_id", "\u00e9", "a b", "-"])
            raw_key = [wire.BOOKING.public_key.signing_key_ed25519, rng.bytes(32), rng.bytes(31), b"", b"\x00" * 32,
                       b"\xff" * 32][int(rng.integers(6))]
            message = booking_pb2.BookingPublicKey(booking_id=booking_id, signing_key_ed25519=raw_key)
            parse("key", booking_key_to_text(message), bool(_ID.match(booking_id)) and _valid_point(raw_key))
        elif source == "hostile_ticket":  # a valid envelope around hostile ticket bytes
            raw = [_random_bytes(rng, 300),
                   booking_pb2.SignedRideTicket(ticket=ticket.ticket, signature=rng.bytes(64)).SerializeToString(),
                   booking_pb2.SignedRideTicket(ticket=rng.bytes(40), signature=ticket.signature).SerializeToString()][int(rng.integers(3))]
            parse("ticket", "rdzv-ticket-v1:" + _b64(raw))
        elif source == "long":
            parse(name, prefix + "A" * int(rng.integers(2048, 5000)), False)
        elif source == "not_text":
            parse(name, [None, 7, text.encode(), ["x"], 3.5][int(rng.integers(5))], False)
    for name, text in texts.items():
        parse(name, text, True)

    _report("booking", inputs, plan=plan.counts, refused=dict(refused), parsed=dict(parsed_ok))
    assert inputs >= n and all(sweep.complete for sweep in sweeps.values())


# -- parse_key ---------------------------------------------------------------------------------------------

_KEY = re.compile(r"rendezvous/v1/ride/([^/]+)/([^/]+)/([^/]+)", re.DOTALL)
_KEY_ALPHABET = list("rendezvous/v1/ride/") + list("0123456789abcdef") + ["/", "*", "**", "$*", "?", "#", " ", "\u00e9", "\u0000", "//"]


@pytest.mark.parametrize("scale", SCALES)
def test_key_expressions(scale):
    rng = np.random.default_rng(22_008)
    gid = rng.bytes(16)
    valid = [grant_key(RIDE, gid), imu_key(RIDE, gid), match_key(RIDE, gid), clock_key(RIDE, gid),
             phone_alive_key(RIDE, gid), vehicle_alive_key(RIDE, "vehicle-7")]
    for key in valid:  # the keys the protocol makes parse back to their parts
        parsed = parse_key(key)
        assert parsed.ride_tag == ride_tag(RIDE) and parsed.kind in key and parsed.item == key.rsplit("/", 1)[1]
    assert parse_key(ride_wildcard(RIDE, "imu")).item == "*"  # a wildcard is an item like any: callers check kinds
    sweeps = [Sweep(rng, len(key)) for key in valid]
    inputs = 0
    outcomes: Counter = Counter()

    def check(key: str) -> None:
        nonlocal inputs
        inputs += 1
        parsed = parse_key(key)
        match = _KEY.fullmatch(key)
        outcomes["parsed" if parsed else "none"] += 1
        if match is None:
            assert parsed is None, key
        else:
            assert (parsed.ride_tag, parsed.kind, parsed.item) == match.groups(), key
            assert f"{PREFIX}/{parsed.ride_tag}/{parsed.kind}/{parsed.item}" == key

    n = _budget("key", scale)
    plan = Plan(rng, n, {"random": 20, "prefixed": 20, "flip": 35, "truncate": 10, "insert": 15},
                minimum={"flip": sum(len(key) for key in valid)})
    for source in plan:
        index = int(rng.integers(len(valid)))
        key = valid[index]
        if source == "random":
            check("".join(rng.choice(_KEY_ALPHABET, int(rng.integers(0, 60)))))
        elif source == "prefixed":
            check(PREFIX + "/" + "".join(rng.choice(_KEY_ALPHABET, int(rng.integers(0, 60)))))
        elif source == "flip":
            index = next((i for i, sweep in enumerate(sweeps) if not sweep.complete), index)
            key = valid[index]
            position = sweeps[index].next()
            check(key[:position] + str(rng.choice(_KEY_ALPHABET)) + key[position + 1 :])
        elif source == "truncate":
            check(key[: int(rng.integers(len(key) + 1))])
        else:
            position = int(rng.integers(len(key) + 1))
            check(key[:position] + _pick(rng, ["/", "//", "/x", "x/"]) + key[position:])

    _report("key", inputs, plan=plan.counts, outcomes=dict(outcomes))
    assert inputs >= n and all(sweep.complete for sweep in sweeps) and outcomes["parsed"] > 0


# -- local inputs (not network input: files, buffers, arithmetic), kept from the earlier fuzz ----------------

def test_clock_exchanges():
    rng = np.random.default_rng(22_009)
    estimator = ClockOffsetEstimator()
    kept = []
    for _ in range(3000):
        times = [int(t) for t in rng.integers(-(2**62), 2**62, 4)] if rng.random() < 0.3 else sorted(
            int(t) for t in rng.integers(0, 3 * 10**9, 4))
        exchange = ClockExchange(*times)
        valid = (exchange.vehicle_receive_utc_ns >= exchange.vehicle_send_utc_ns
                 and exchange.phone_send_utc_ns >= exchange.phone_receive_utc_ns
                 and 0 <= exchange.delay_ns <= 1_000_000_000)
        try:
            estimator.add(exchange)
        except ClockExchangeError:
            assert not valid, exchange
            continue
        assert valid, exchange
        kept = (kept + [exchange])[-16:]
        estimate = estimator.estimate()
        assert estimate.exchanges == len(kept)
        assert estimate.uncertainty_ns == (estimate.delay_ns + 1) // 2 and 0 <= estimate.delay_ns <= 1_000_000_000
        assert (estimate.offset_ns, estimate.delay_ns) in {(e.offset_ns, e.delay_ns) for e in kept}
    assert kept, "no exchange was valid"


def test_imu_window_on_hostile_arrays():
    rng = np.random.default_rng(22_010)
    shaped = 0
    for _ in range(1500):
        times = np.unique(rng.integers(-(10**12), 10**12, int(rng.integers(0, 30))))
        values = rng.choice([0.0, 1.5, -3.0, np.nan, np.inf, -np.inf, 1e39, -1e300], (times.size, 6))  # 1e39: not float32
        t0 = int(rng.integers(-(10**12), 10**12))
        length = int(rng.integers(-10, 10**11))
        n = int(rng.integers(-2, 500))
        try:
            window = imu_window(times, values, rng.random(times.size) < 0.2, t0, t0 + length, n)
        except ImuWindowError:
            assert n < 2 or length <= 0
            continue
        shaped += 1
        assert window.samples.shape == (n, 6) and window.is_gap.shape == (n,) and np.isfinite(window.samples).all()
        # Filled or measured, a value comes from the representable inputs (finite, within float32), never beyond.
        assert ((window.samples >= -3.0) & (window.samples <= 1.5)).all()
    assert shaped > 0


def test_vehicle_key_files(vehicle):
    rng = np.random.default_rng(22_011)
    text = vehicle.to_json()
    sweep = Sweep(rng, len(text))
    alphabet = list('{}[]":,0123456789abcdefABCDEF-_=+/ \n\\') + ["\u00e9", "\u0000"]
    for step in range(3 * len(text)):
        if step < len(text) or rng.random() < 0.4:
            position = sweep.next()
            mutated = text[:position] + str(rng.choice(alphabet)) + text[position + 1 :]
        elif rng.random() < 0.5:
            mutated = text[: int(rng.integers(len(text)))]
        else:
            mutated = "".join(rng.choice(alphabet, int(rng.integers(0, 200))))
        try:
            keys = VehicleKeys.from_json(mutated)
        except VehicleKeyFileError:
            continue
        # What parses is a whole, consistent identity (a changed key byte gives another valid key).
        assert isinstance(keys, VehicleKeys) and keys.public_key.vehicle_id == keys.vehicle_id
    assert sweep.complete
    assert VehicleKeys.from_json(text).public_key == vehicle.public_key
