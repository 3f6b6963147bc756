"""Sealing and opening the protocol's encrypted messages: one implementation for both sides.

Two constructions (docs/protocol.md, "Confidentiality"):

- a grant is sealed to its vehicle with HPKE (RFC 9180: DHKEM(X25519, HKDF-SHA256), HKDF-SHA256,
  ChaCha20-Poly1305, single-shot base mode), ``info`` = :func:`shared_proto.contract.grant_seal_info`;
- everything else of a grant (revocation, clock probe and reply, match result) travels as a
  ``rendezvous.v1.Sealed`` under the grant's 32-byte batch key: ChaCha20-Poly1305 with a random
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
from rendezvous.v1 import common_pb2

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
