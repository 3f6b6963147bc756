"""Selective consent, exactly as docs/protocol.md fixes it: device key, grants, revocations, sealing.

Pure functions over keys and messages (no Zenoh). The rider's device key (Ed25519) signs a grant
for one ride, one vehicle, a chosen set of fields and a few minutes; the grant carries a fresh
32-byte batch key sealed to that vehicle's X25519 key with HPKE; every batch is encrypted under
it with ChaCha20-Poly1305, ride, grant and sequence bound in as associated data. The inverse
operations (:func:`open_batch_key`, :func:`open_sealed_batch`) are here too, so both ends use
one implementation of the layout.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

from cryptography.exceptions import InvalidSignature, InvalidTag
from cryptography.hazmat.primitives import hpke, serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey, X25519PublicKey
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305
from google.protobuf.message import DecodeError

from rendezvous.v1 import common_pb2, consent_pb2, imu_pb2, match_pb2
from shared_proto import contract
from shared_proto.identity import InvalidVehicleKeyError, check_vehicle_key, vehicle_key_from_text
from shared_proto.keys import check_id

FIELD_NAMES = {
    "acceleration": common_pb2.IMU_FIELD_ACCELERATION,
    "rotation_rate": common_pb2.IMU_FIELD_ROTATION_RATE,
}
"""The fields a rider may share, by name (nothing else is ever sent)."""

_HPKE = hpke.Suite(hpke.KEM.X25519, hpke.KDF.HKDF_SHA256, hpke.AEAD.CHACHA20_POLY1305)

__all__ = [
    "FIELD_NAMES",
    "ConsentError",
    "DeviceKey",
    "Grant",
    "InvalidVehicleKeyError",
    "MatchResultError",
    "BatchSealer",
    "create_grant",
    "create_revocation",
    "open_batch_key",
    "open_sealed_batch",
    "parse_fields",
    "parse_vehicle_key",
    "verify_match_result",
]


class ConsentError(ValueError):
    """A grant cannot be made as asked, or a sealed message does not open."""


class MatchResultError(ValueError):
    """A SignedMatchResult is malformed, not signed by the granted vehicle, or not for this grant."""


def _now_utc_ns() -> int:
    return time.time_ns()


class DeviceKey:
    """The rider device's Ed25519 key pair; the app stores :meth:`private_bytes` securely."""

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


@dataclass(frozen=True)
class Grant:
    """A signed grant and the secrets the phone keeps for it.

    Attributes:
        ride_id: the booking's ride id.
        grant_id: 16 random bytes.
        vehicle: the one vehicle allowed to read the stream.
        fields: the ImuField values shared.
        not_before_utc_ns, not_after_utc_ns: validity, UTC ns.
        signed_grant: the SignedGrant as published.
        batch_key: the 32-byte ChaCha20-Poly1305 key of this grant's batches (secret).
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
        """The ConsentMessage bytes published on ``grant/{grant_id}``."""
        return consent_pb2.ConsentMessage(grant=self.signed_grant).SerializeToString(deterministic=True)

    def is_valid_at(self, utc_ns: int) -> bool:
        """Whether ``utc_ns`` lies within the validity window."""
        return self.not_before_utc_ns <= utc_ns <= self.not_after_utc_ns


def create_grant(
    device_key: DeviceKey,
    ride_id: str,
    vehicle_key: str | common_pb2.VehiclePublicKey,
    *,
    fields=("acceleration", "rotation_rate"),
    validity_minutes: float = 10.0,
    now_utc_ns: int | None = None,
) -> Grant:
    """Make and sign a grant for one ride and one vehicle (docs/protocol.md, "Consent").

    Raises:
        InvalidVehicleKeyError: ``vehicle_key`` is not a vehicle key.
        ConsentError: bad ride id, fields or validity (positive, at most MAX_GRANT_VALIDITY_NS).
    """
    try:
        check_id(ride_id, "ride id")
    except ValueError as error:
        raise ConsentError(str(error)) from error
    vehicle = parse_vehicle_key(vehicle_key)
    shared = parse_fields(fields)
    minutes = float(validity_minutes)
    validity_ns = int(round(minutes * 60e9)) if math.isfinite(minutes) else 0
    if not 0 < validity_ns <= contract.MAX_GRANT_VALIDITY_NS:
        raise ConsentError(
            f"validity of {validity_minutes} minutes outside (0, {contract.MAX_GRANT_VALIDITY_NS / 60e9:g}] minutes"
        )
    now = _now_utc_ns() if now_utc_ns is None else int(now_utc_ns)
    grant_id = os.urandom(contract.GRANT_ID_BYTES)
    batch_key = ChaCha20Poly1305.generate_key()
    sealed_key = _HPKE.encrypt(
        batch_key,
        X25519PublicKey.from_public_bytes(vehicle.encryption_key_x25519),
        info=contract.batch_key_info(ride_id, grant_id),
    )
    message = consent_pb2.ConsentGrant(
        ride_id=ride_id,
        grant_id=grant_id,
        rider_public_key_ed25519=device_key.public_bytes,
        vehicle=vehicle,
        fields=sorted(shared),
        not_before_utc_ns=now,
        not_after_utc_ns=now + validity_ns,
        purpose=consent_pb2.PURPOSE_RENDEZVOUS,
        sealed_batch_key=sealed_key,
        issued_utc_ns=now,
    ).SerializeToString(deterministic=True)
    signed = consent_pb2.SignedGrant(grant=message, signature=device_key.sign(contract.GRANT_CONTEXT, message))
    return Grant(ride_id, grant_id, vehicle, shared, now, now + validity_ns, signed, batch_key)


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
    )
    return consent_pb2.ConsentMessage(revocation=signed).SerializeToString(deterministic=True)


class BatchSealer:
    """Seals ImuBatches of one grant for its vehicle (a random 12-byte nonce per batch)."""

    def __init__(self, grant: Grant) -> None:
        self.grant = grant
        self._aead = ChaCha20Poly1305(grant.batch_key)

    def seal(self, batch: imu_pb2.ImuBatch) -> imu_pb2.SealedBatch:
        """The SealedBatch of ``batch`` (its ``sequence`` goes outside too and into the AAD)."""
        nonce = os.urandom(contract.NONCE_BYTES)
        associated = contract.batch_associated_data(self.grant.ride_id, self.grant.grant_id, batch.sequence)
        ciphertext = self._aead.encrypt(nonce, batch.SerializeToString(deterministic=True), associated)
        return imu_pb2.SealedBatch(grant_id=self.grant.grant_id, sequence=batch.sequence, nonce=nonce, ciphertext=ciphertext)


def open_batch_key(grant: consent_pb2.ConsentGrant, vehicle_private_key_x25519: X25519PrivateKey) -> bytes:
    """The vehicle's side: the grant's batch key, opened with its X25519 private key.

    Raises :class:`ConsentError` if it does not open (sealed to another vehicle, tampered).
    """
    try:
        key = _HPKE.decrypt(
            grant.sealed_batch_key, vehicle_private_key_x25519, info=contract.batch_key_info(grant.ride_id, grant.grant_id)
        )
    except (InvalidTag, ValueError) as error:
        raise ConsentError("the sealed batch key does not open with this vehicle's key") from error
    if len(key) != contract.BATCH_KEY_BYTES:
        raise ConsentError("the sealed batch key is not 32 bytes")
    return key


def open_sealed_batch(sealed: bytes | imu_pb2.SealedBatch, batch_key: bytes, ride_id: str) -> imu_pb2.ImuBatch:
    """The inverse of :meth:`BatchSealer.seal`: decrypt, authenticate, check the inner sequence.

    Raises :class:`ConsentError` for anything that is not an intact batch of this grant.
    """
    if isinstance(sealed, (bytes, bytearray, memoryview)):
        if len(sealed) > contract.MAX_MESSAGE_BYTES:
            raise ConsentError("sealed batch larger than MAX_MESSAGE_BYTES")
        try:
            sealed = imu_pb2.SealedBatch.FromString(bytes(sealed))
        except DecodeError as error:
            raise ConsentError(f"not a SealedBatch: {error}") from error
    if len(sealed.nonce) != contract.NONCE_BYTES or len(sealed.grant_id) != contract.GRANT_ID_BYTES:
        raise ConsentError("sealed batch has a malformed nonce or grant id")
    associated = contract.batch_associated_data(ride_id, sealed.grant_id, sealed.sequence)
    try:
        plaintext = ChaCha20Poly1305(batch_key).decrypt(sealed.nonce, sealed.ciphertext, associated)
        batch = imu_pb2.ImuBatch.FromString(plaintext)
    except InvalidTag as error:
        raise ConsentError("sealed batch does not authenticate under this key, ride and sequence") from error
    except DecodeError as error:
        raise ConsentError(f"sealed batch holds no ImuBatch: {error}") from error
    if batch.sequence != sealed.sequence:
        raise ConsentError("inner sequence differs from the outer one")
    return batch


def verify_match_result(payload: bytes, grant: Grant) -> match_pb2.MatchResult:
    """A SignedMatchResult's MatchResult if the granted vehicle signed it for this grant.

    Raises :class:`MatchResultError` with the reason otherwise.
    """
    if len(payload) > contract.MAX_MESSAGE_BYTES:
        raise MatchResultError("too_large")
    try:
        signed = match_pb2.SignedMatchResult.FromString(bytes(payload))
    except DecodeError as error:
        raise MatchResultError("malformed") from error
    try:
        Ed25519PublicKey.from_public_bytes(grant.vehicle.signing_key_ed25519).verify(
            signed.signature, contract.signing_input(contract.MATCH_CONTEXT, signed.result)
        )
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
    return result
