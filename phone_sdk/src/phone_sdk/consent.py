"""Selective consent, exactly as docs/protocol.md fixes it: ride keys, grants, revocations, sealing.

Pure functions over keys and messages (no Zenoh). The rider's *ride key* (Ed25519, fresh for every ride,
so rides do not link) signs a grant for one ride, one vehicle, a chosen set of fields and a few
minutes; the grant carries the booking service's ticket for that ride key and a fresh 32-byte batch
key, and travels only sealed to the vehicle (HPKE). Batches, revocations, clock replies and match
results are sealed under the batch key by :mod:`shared_proto.sealing`, the one implementation both
sides use.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PublicKey
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305
from google.protobuf.message import DecodeError

from rendezvous.v1 import booking_pb2, clock_pb2, common_pb2, consent_pb2, match_pb2
from shared_proto import contract
from shared_proto.booking import TicketError, ticket_from_text
from shared_proto.grant_id import GrantId
from shared_proto.identity import InvalidVehicleKeyError, check_vehicle_key, vehicle_key_from_text
from shared_proto.key_files import KeyFileError, b64, read_key_file, unb64, write_key_file
from shared_proto.keys import check_id
from shared_proto.sealing import SealError, open_sealed, seal, seal_bytes, seal_grant

FIELD_NAMES = {
    "acceleration": common_pb2.IMU_FIELD_ACCELERATION,
    "rotation_rate": common_pb2.IMU_FIELD_ROTATION_RATE,
}
"""The fields a rider may share, by name (nothing else is ever sent)."""

RIDE_KEY_FORMAT = "rendezvous-ride-key/1"

__all__ = [
    "FIELD_NAMES",
    "ConsentError",
    "DeviceKey",
    "Grant",
    "InvalidVehicleKeyError",
    "MatchResultError",
    "MatchResultGate",
    "answer_clock_probe",
    "check_ticket",
    "create_grant",
    "create_revocation",
    "parse_fields",
    "parse_ticket",
    "parse_vehicle_key",
]


class ConsentError(ValueError):
    """A grant cannot be made as asked, or a sealed message does not open."""


class MatchResultError(ValueError):
    """A SignedMatchResult is malformed, not signed by the granted vehicle, or not for this grant."""


def _now_utc_ns() -> int:
    return time.time_ns()


class DeviceKey:
    """The rider's Ed25519 ride key: make a fresh one for every ride (:meth:`generate`), have the booking
    sign a ticket for its :attr:`public_bytes`, and keep :meth:`private_bytes` securely for that ride."""

    def __init__(self, private_key: Ed25519PrivateKey) -> None:
        self._private_key = private_key
        self.public_bytes = private_key.public_key().public_bytes(
            serialization.Encoding.Raw, serialization.PublicFormat.Raw
        )

    @classmethod
    def generate(cls) -> DeviceKey:
        """A fresh random device key."""
        return cls(Ed25519PrivateKey.generate())

    @classmethod
    def from_private_bytes(cls, raw: bytes) -> DeviceKey:
        """A device key from its 32 raw private bytes; raises :class:`ConsentError` otherwise."""
        if not isinstance(raw, (bytes, bytearray)) or len(raw) != contract.ED25519_KEY_BYTES:
            raise ConsentError("a device key is 32 raw Ed25519 private bytes")
        return cls(Ed25519PrivateKey.from_private_bytes(bytes(raw)))

    def private_bytes(self) -> bytes:
        """The 32 raw private bytes (secret)."""
        return self._private_key.private_bytes(
            serialization.Encoding.Raw, serialization.PrivateFormat.Raw, serialization.NoEncryption()
        )

    def sign(self, context: bytes, message: bytes) -> bytes:
        """Ed25519 over ``signing_input(context, message)``."""
        return self._private_key.sign(contract.signing_input(context, message))

    @property
    def public_text(self) -> str:
        """The public key as unpadded base64url: what the app sends the booking to get its ticket."""
        return b64(self.public_bytes)

    def save(self, path: Path) -> None:
        """Write the key to a new file with mode 0600 (``{"format": "rendezvous-ride-key/1", ...}``)."""
        try:
            write_key_file(path, {"format": RIDE_KEY_FORMAT, "ed25519_private": b64(self.private_bytes())})
        except KeyFileError as error:
            raise ConsentError(str(error)) from error

    @classmethod
    def load(cls, path: Path) -> DeviceKey:
        """Read :meth:`save`'s file; :class:`ConsentError` with a one-line reason otherwise."""
        try:
            document = read_key_file(path, RIDE_KEY_FORMAT)
            return cls.from_private_bytes(unb64(str(document["ed25519_private"])))
        except KeyFileError as error:
            raise ConsentError(str(error)) from error
        except (KeyError, ValueError) as error:
            raise ConsentError(f"key file {path}: no usable ed25519_private ({error})") from error

    def __repr__(self) -> str:
        return f"DeviceKey(public={self.public_bytes.hex()})"


def parse_vehicle_key(vehicle_key: str | common_pb2.VehiclePublicKey) -> common_pb2.VehiclePublicKey:
    """A vehicle key from its text form or message; raises :class:`InvalidVehicleKeyError`.

    Both public keys must also be valid curve points, not just 32 bytes.
    """
    if isinstance(vehicle_key, str):
        key = vehicle_key_from_text(vehicle_key)
    elif isinstance(vehicle_key, common_pb2.VehiclePublicKey):
        key = check_vehicle_key(vehicle_key)
    else:
        raise InvalidVehicleKeyError(f"a vehicle key is text or a VehiclePublicKey, not {type(vehicle_key).__name__}")
    try:
        X25519PublicKey.from_public_bytes(key.encryption_key_x25519)
        Ed25519PublicKey.from_public_bytes(key.signing_key_ed25519)
    except ValueError as error:
        raise InvalidVehicleKeyError(f"vehicle key does not hold usable public keys: {error}") from error
    return key


def parse_fields(fields) -> frozenset[int]:
    """Field names (``"acceleration"``, ``"rotation_rate"``) or ImuField values as a non-empty set."""
    parsed = set()
    for item in fields:
        if isinstance(item, str):
            if item not in FIELD_NAMES:
                raise ConsentError(f"unknown field {item!r}; known: {sorted(FIELD_NAMES)}")
            parsed.add(FIELD_NAMES[item])
        elif item in FIELD_NAMES.values():
            parsed.add(int(item))
        else:
            raise ConsentError(f"unknown field {item!r}")
    if not parsed:
        raise ConsentError("a grant shares at least one field")
    return frozenset(parsed)


def parse_ticket(ticket: str | booking_pb2.SignedRideTicket) -> booking_pb2.SignedRideTicket:
    """A SignedRideTicket from its ``rdzv-ticket-v1:`` text or message; :class:`ConsentError` otherwise."""
    if isinstance(ticket, booking_pb2.SignedRideTicket):
        return ticket
    try:
        return ticket_from_text(ticket)
    except TicketError as error:
        raise ConsentError(f"ride ticket: {error}") from error


def check_ticket(
    ticket: booking_pb2.SignedRideTicket, rider_key: bytes, ride_id: str, vehicle_id: str
) -> booking_pb2.RideTicket:
    """The phone's own sanity check: the ticket names this ride key, ride and vehicle (the vehicle verifies
    its signature); :class:`ConsentError` otherwise."""
    try:
        body = booking_pb2.RideTicket.FromString(ticket.ticket)
    except DecodeError as error:
        raise ConsentError(f"ride ticket holds no RideTicket: {error}") from error
    if body.rider_public_key_ed25519 != rider_key:
        raise ConsentError("the ride ticket is for another ride key: sign the grant with the key the booking vouched for")
    if body.ride_id != ride_id or body.vehicle_id != vehicle_id:
        raise ConsentError("the ride ticket is for another ride or vehicle")
    return body


@dataclass(frozen=True)
class Grant:
    """A signed grant and the secrets the phone keeps for it.

    Attributes:
        ride_id: the booking's ride id.
        grant_id: 16 random bytes.
        vehicle: the one vehicle allowed to read the stream.
        fields: the ImuField values shared.
        not_before_utc_ns, not_after_utc_ns: validity, UTC ns.
        signed_grant: the SignedGrant (it travels only sealed to the vehicle).
        batch_key: the 32-byte ChaCha20-Poly1305 key of this grant's messages (secret).
    """

    ride_id: str
    grant_id: bytes
    vehicle: common_pb2.VehiclePublicKey
    fields: frozenset[int]
    not_before_utc_ns: int
    not_after_utc_ns: int
    signed_grant: consent_pb2.SignedGrant
    batch_key: bytes = field(repr=False)

    def consent_message(self) -> bytes:
        """The ConsentMessage bytes published on ``grant/{grant_id}``: the SignedGrant sealed to the vehicle."""
        sealed = seal_grant(
            self.signed_grant.SerializeToString(deterministic=True),
            self.vehicle.encryption_key_x25519,
            self.ride_id,
            self.grant_id,
        )
        return consent_pb2.ConsentMessage(sealed_grant=sealed).SerializeToString(deterministic=True)

    def is_valid_at(self, utc_ns: int) -> bool:
        """Whether ``utc_ns`` lies within the validity window."""
        return self.not_before_utc_ns <= utc_ns <= self.not_after_utc_ns


def create_grant(
    device_key: DeviceKey,
    ride_id: str,
    vehicle_key: str | common_pb2.VehiclePublicKey,
    ticket: str | booking_pb2.SignedRideTicket,
    *,
    fields=("acceleration", "rotation_rate"),
    validity_minutes: float = 10.0,
    now_utc_ns: int | None = None,
) -> Grant:
    """Make and sign a grant for one ride and one vehicle (docs/protocol.md, "Consent").

    ``ticket`` is the booking's SignedRideTicket (or its ``rdzv-ticket-v1:`` text) for
    ``device_key``'s public key, this ride and this vehicle.

    Raises:
        InvalidVehicleKeyError: ``vehicle_key`` is not a vehicle key.
        ConsentError: bad ride id, ticket, fields or validity (positive, at most MAX_GRANT_VALIDITY_NS).
    """
    try:
        check_id(ride_id, "ride id")
    except ValueError as error:
        raise ConsentError(str(error)) from error
    vehicle = parse_vehicle_key(vehicle_key)
    signed_ticket = parse_ticket(ticket)
    ticket_body = check_ticket(signed_ticket, device_key.public_bytes, ride_id, vehicle.vehicle_id)
    shared = parse_fields(fields)
    minutes = float(validity_minutes)
    validity_ns = int(round(minutes * 60e9)) if math.isfinite(minutes) else 0
    if not 0 < validity_ns <= contract.MAX_GRANT_VALIDITY_NS:
        raise ConsentError(
            f"validity of {validity_minutes} minutes outside (0, {contract.MAX_GRANT_VALIDITY_NS / 60e9:g}] minutes"
        )
    now = _now_utc_ns() if now_utc_ns is None else int(now_utc_ns)
    # A grant never outlives the booking's ticket: the vehicle would refuse it.
    not_after = min(now + validity_ns, ticket_body.not_after_utc_ns)
    if not_after <= now:
        raise ConsentError("the ride ticket has expired: ask the booking for a new one")
    grant_id = bytes(GrantId.generate())
    batch_key = ChaCha20Poly1305.generate_key()
    message = consent_pb2.ConsentGrant(
        ride_id=ride_id,
        grant_id=grant_id,
        rider_public_key_ed25519=device_key.public_bytes,
        vehicle=vehicle,
        fields=sorted(shared),
        not_before_utc_ns=now,
        not_after_utc_ns=not_after,
        purpose=consent_pb2.PURPOSE_RENDEZVOUS,
        issued_utc_ns=now,
        batch_key=batch_key,
        ticket=signed_ticket,
    ).SerializeToString(deterministic=True)
    signed = consent_pb2.SignedGrant(grant=message, signature=device_key.sign(contract.GRANT_CONTEXT, message))
    return Grant(ride_id, grant_id, vehicle, shared, now, not_after, signed, batch_key)


def create_revocation(device_key: DeviceKey, grant: Grant, *, now_utc_ns: int | None = None) -> bytes:
    """The ConsentMessage bytes that withdraw ``grant`` (signed by the same device key)."""
    if device_key.public_bytes != consent_pb2.ConsentGrant.FromString(grant.signed_grant.grant).rider_public_key_ed25519:
        raise ConsentError("only the device key that signed a grant can revoke it")
    revocation = consent_pb2.Revocation(
        ride_id=grant.ride_id,
        grant_id=grant.grant_id,
        revoked_utc_ns=_now_utc_ns() if now_utc_ns is None else int(now_utc_ns),
    ).SerializeToString(deterministic=True)
    signed = consent_pb2.SignedRevocation(
        revocation=revocation, signature=device_key.sign(contract.REVOCATION_CONTEXT, revocation)
    ).SerializeToString(deterministic=True)
    sealed = seal(contract.SEAL_REVOCATION, grant.batch_key, grant.ride_id, grant.grant_id, signed)
    return consent_pb2.ConsentMessage(sealed_revocation=sealed).SerializeToString(deterministic=True)


class MatchResultGate:
    """The phone's check of what arrives on ``match/{grant_id}`` for one grant.

    A result is delivered only if it opens under the grant's key, the granted vehicle signed it, it
    names this ride, vehicle and grant, its window ends within the grant's validity, and its
    ``sequence`` is above the last one delivered (so a replayed or reordered old result is dropped).
    """

    def __init__(self, grant: Grant, clock_tolerance_ns: int = contract.CLOCK_TOLERANCE_NS) -> None:
        self.grant = grant
        self.clock_tolerance_ns = clock_tolerance_ns
        self.last_sequence: int | None = None
        self._vehicle_key = Ed25519PublicKey.from_public_bytes(grant.vehicle.signing_key_ed25519)

    def accept(self, payload: bytes) -> match_pb2.MatchResult:
        """The MatchResult of ``payload``; :class:`MatchResultError` (its reason) otherwise."""
        grant = self.grant
        try:
            signed_bytes = open_sealed(contract.SEAL_MATCH, grant.batch_key, grant.ride_id, grant.grant_id, payload)
            signed = match_pb2.SignedMatchResult.FromString(signed_bytes)
        except SealError as error:
            raise MatchResultError("unsealed") from error
        except DecodeError as error:
            raise MatchResultError("malformed") from error
        try:
            self._vehicle_key.verify(signed.signature, contract.signing_input(contract.MATCH_CONTEXT, signed.result))
        except InvalidSignature as error:
            raise MatchResultError("bad_signature") from error
        try:
            result = match_pb2.MatchResult.FromString(signed.result)
        except DecodeError as error:
            raise MatchResultError("malformed") from error
        if result.ride_id != grant.ride_id or result.vehicle_id != grant.vehicle.vehicle_id:
            raise MatchResultError("other_ride_or_vehicle")
        if result.grant_id != grant.grant_id:
            raise MatchResultError("other_grant")
        tolerance = self.clock_tolerance_ns
        if not grant.not_before_utc_ns - tolerance <= result.window_end_utc_ns <= grant.not_after_utc_ns + tolerance:
            raise MatchResultError("outside_grant")
        if self.last_sequence is not None and result.sequence <= self.last_sequence:
            raise MatchResultError("stale")
        self.last_sequence = result.sequence
        return result


def answer_clock_probe(grant: Grant, payload: bytes, receive_utc_ns: int, send_utc_ns: int) -> bytes:
    """The sealed ClockReply to a sealed ClockProbe of this grant's vehicle (t2, t3 on the phone's clock).

    Raises :class:`ConsentError` when ``payload`` is not a probe sealed under this grant's key.
    """
    try:
        plaintext = open_sealed(contract.SEAL_CLOCK_PROBE, grant.batch_key, grant.ride_id, grant.grant_id, payload)
        probe = clock_pb2.ClockProbe.FromString(plaintext)
    except (SealError, DecodeError) as error:
        raise ConsentError(f"not a clock probe of this grant's vehicle: {error}") from error
    if len(probe.challenge) != contract.CHALLENGE_BYTES:
        raise ConsentError("clock probe without a 16-byte challenge")
    reply = clock_pb2.ClockReply(
        probe_id=probe.probe_id,
        vehicle_send_utc_ns=probe.vehicle_send_utc_ns,
        phone_receive_utc_ns=receive_utc_ns,
        phone_send_utc_ns=send_utc_ns,
        challenge=probe.challenge,
    ).SerializeToString(deterministic=True)
    return seal_bytes(contract.SEAL_CLOCK_REPLY, grant.batch_key, grant.ride_id, grant.grant_id, reply)
