"""Sealing and opening the protocol's encrypted messages: one implementation for both sides.

Two constructions (docs/protocol.md, "Confidentiality"):

- a grant is sealed to its vehicle with HPKE (RFC 9180: DHKEM(X25519, HKDF-SHA256), HKDF-SHA256,
  ChaCha20-Poly1305, single-shot base mode), ``info`` = :func:`shared_proto.contract.grant_seal_info`;
- an ImuBatch travels as a ``SealedBatch``: padded to one of ``contract.PADDED_BATCH_BYTES``
  (:func:`pad_batch`), ChaCha20-Poly1305 under the grant's 32-byte batch key with a random 12-byte
  nonce, associated data :func:`shared_proto.contract.batch_associated_data` (:class:`BatchSealer`,
  :func:`open_sealed_batch`);
- everything else of a grant (revocation, clock probe and reply, match result) travels as a
  ``rendezvous.v1.Sealed`` under the batch key: ChaCha20-Poly1305 with a random
  12-byte nonce, associated data :func:`shared_proto.contract.sealed_associated_data` naming the kind.

Only the holders of the batch key (the rider's phone and the granted vehicle) can make or read them.
"""

from __future__ import annotations

import os

from cryptography.exceptions import InvalidTag
from cryptography.hazmat.primitives import hpke
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey, X25519PublicKey
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305
from google.protobuf.message import DecodeError
from rendezvous.v1 import common_pb2, imu_pb2

from shared_proto import contract

_HPKE = hpke.Suite(hpke.KEM.X25519, hpke.KDF.HKDF_SHA256, hpke.AEAD.CHACHA20_POLY1305)


class SealError(ValueError):
    """A sealed message is malformed, or does not open under this key, ride, grant and kind."""


def seal_grant(signed_grant: bytes, vehicle_encryption_key_x25519: bytes, ride_id: str, grant_id: bytes) -> bytes:
    """``enc || ciphertext`` of a serialised SignedGrant, readable only by that vehicle."""
    recipient = X25519PublicKey.from_public_bytes(vehicle_encryption_key_x25519)
    return _HPKE.encrypt(signed_grant, recipient, info=contract.grant_seal_info(ride_id, grant_id))


def open_grant(sealed: bytes, vehicle_private_key: X25519PrivateKey, ride_id: str, grant_id: bytes) -> bytes:
    """The SignedGrant bytes of :func:`seal_grant`'s output; :class:`SealError` if it does not open."""
    try:
        return _HPKE.decrypt(sealed, vehicle_private_key, info=contract.grant_seal_info(ride_id, grant_id))
    except (InvalidTag, ValueError) as error:
        raise SealError("the sealed grant does not open with this vehicle's key for this ride and grant") from error


def seal(kind: bytes, batch_key: bytes, ride_id: str, grant_id: bytes, plaintext: bytes) -> common_pb2.Sealed:
    """A ``Sealed`` of ``plaintext`` under the grant's batch key, ``kind`` bound in."""
    nonce = os.urandom(contract.NONCE_BYTES)
    associated = contract.sealed_associated_data(kind, ride_id, grant_id)
    return common_pb2.Sealed(nonce=nonce, ciphertext=ChaCha20Poly1305(batch_key).encrypt(nonce, plaintext, associated))


def seal_bytes(kind: bytes, batch_key: bytes, ride_id: str, grant_id: bytes, plaintext: bytes) -> bytes:
    """:func:`seal`'s message, serialised (what goes on the wire)."""
    return seal(kind, batch_key, ride_id, grant_id, plaintext).SerializeToString()


def open_sealed(
    kind: bytes, batch_key: bytes, ride_id: str, grant_id: bytes, sealed: bytes | common_pb2.Sealed
) -> bytes:
    """The plaintext of a ``Sealed`` (message or its bytes); :class:`SealError` otherwise."""
    if not isinstance(sealed, common_pb2.Sealed):
        if len(sealed) > contract.MAX_MESSAGE_BYTES:
            raise SealError("sealed message larger than MAX_MESSAGE_BYTES")
        try:
            sealed = common_pb2.Sealed.FromString(bytes(sealed))
        except (DecodeError, ValueError) as error:
            raise SealError(f"not a Sealed message: {error}") from error
    if len(sealed.nonce) != contract.NONCE_BYTES or len(sealed.ciphertext) < contract.TAG_BYTES:
        raise SealError("sealed message has a malformed nonce or ciphertext")
    associated = contract.sealed_associated_data(kind, ride_id, grant_id)
    try:
        return ChaCha20Poly1305(batch_key).decrypt(sealed.nonce, sealed.ciphertext, associated)
    except InvalidTag as error:
        raise SealError("sealed message does not authenticate under this key, ride, grant and kind") from error


def _filler_bytes(gap: int) -> int | None:
    """Length L >= 1 of a ``padding`` field that adds exactly ``gap`` bytes (1 tag byte + varint(L) + L), or None.

    Gaps of 1, 2 and 130 bytes have no such field (an empty bytes field is not serialised at all).
    """
    for varint_bytes in (1, 2, 3):
        length = gap - 1 - varint_bytes
        if length >= 1 and max(1, (length.bit_length() + 6) // 7) == varint_bytes:
            return length
    return None


def pad_batch(batch: imu_pb2.ImuBatch) -> bytes:
    """``batch`` serialised with zero ``padding`` to exactly one of :data:`shared_proto.contract.PADDED_BATCH_BYTES`.

    The smallest size that the batch lands on exactly, with a padding field or without one, is
    chosen; a batch that lands on none (larger than the largest size, or in one of its few holes) goes
    unpadded.
    """
    padded = imu_pb2.ImuBatch()
    padded.CopyFrom(batch)
    padded.ClearField("padding")
    size = padded.ByteSize()
    for target in contract.PADDED_BATCH_BYTES:
        if target == size:
            break
        filler = _filler_bytes(target - size) if target > size else None
        if filler is not None:
            padded.padding = bytes(filler)
            break
    return padded.SerializeToString(deterministic=True)


class BatchSealer:
    """Seals the ImuBatches of one grant for its vehicle (a random 12-byte nonce per batch)."""

    def __init__(self, batch_key: bytes, ride_id: str, grant_id: bytes) -> None:
        self.ride_id = ride_id
        self.grant_id = bytes(grant_id)
        self._aead = ChaCha20Poly1305(batch_key)

    def seal(self, batch: imu_pb2.ImuBatch) -> imu_pb2.SealedBatch:
        """The SealedBatch of ``batch``, padded (its ``sequence`` goes outside too and into the AAD)."""
        nonce = os.urandom(contract.NONCE_BYTES)
        associated = contract.batch_associated_data(self.ride_id, self.grant_id, batch.sequence)
        ciphertext = self._aead.encrypt(nonce, pad_batch(batch), associated)
        return imu_pb2.SealedBatch(grant_id=self.grant_id, sequence=batch.sequence, nonce=nonce, ciphertext=ciphertext)


def open_sealed_batch(sealed: bytes | imu_pb2.SealedBatch, batch_key: bytes, ride_id: str) -> imu_pb2.ImuBatch:
    """The inverse of :meth:`BatchSealer.seal`: decrypt, authenticate, check the inner sequence.

    Raises :class:`SealError` for anything that is not an intact batch of this grant.
    """
    if isinstance(sealed, (bytes, bytearray, memoryview)):
        if len(sealed) > contract.MAX_MESSAGE_BYTES:
            raise SealError("sealed batch larger than MAX_MESSAGE_BYTES")
        try:
            sealed = imu_pb2.SealedBatch.FromString(bytes(sealed))
        except DecodeError as error:
            raise SealError(f"not a SealedBatch: {error}") from error
    if len(sealed.nonce) != contract.NONCE_BYTES or len(sealed.grant_id) != contract.GRANT_ID_BYTES:
        raise SealError("sealed batch has a malformed nonce or grant id")
    associated = contract.batch_associated_data(ride_id, sealed.grant_id, sealed.sequence)
    try:
        plaintext = ChaCha20Poly1305(batch_key).decrypt(sealed.nonce, sealed.ciphertext, associated)
        batch = imu_pb2.ImuBatch.FromString(plaintext)
    except InvalidTag as error:
        raise SealError("sealed batch does not authenticate under this key, ride and sequence") from error
    except DecodeError as error:
        raise SealError(f"sealed batch holds no ImuBatch: {error}") from error
    if batch.sequence != sealed.sequence:
        raise SealError("inner sequence differs from the outer one")
    return batch
