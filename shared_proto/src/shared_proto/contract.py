"""Byte layouts that signatures and encryption bind, and the limits both sides enforce.

These are part of the wire contract exactly as the protobuf messages are: a phone SDK in another
language must build the same bytes. The golden vectors pin them (``vectors/contract.json``).
"""

from __future__ import annotations

import struct

PROTOCOL_VERSION = "rendezvous/v1"

# Domain-separation contexts: a signature made for one kind of message never verifies as another.
GRANT_CONTEXT = b"rendezvous/v1/grant"
REVOCATION_CONTEXT = b"rendezvous/v1/revocation"
MATCH_CONTEXT = b"rendezvous/v1/match"

BATCH_KEY_BYTES = 32
GRANT_ID_BYTES = 16
NONCE_BYTES = 12
ED25519_KEY_BYTES = 32
X25519_KEY_BYTES = 32

# No Rendezvous message needs more: a receiver drops anything larger unread.
MAX_MESSAGE_BYTES = 64 * 1024
# Longest validity a grant may ask for ("minutes, not hours").
MAX_GRANT_VALIDITY_NS = 30 * 60 * 1_000_000_000


def _length_prefixed(*parts: bytes) -> bytes:
    return b"".join(struct.pack("<I", len(part)) + part for part in parts)


def signing_input(context: bytes, message: bytes) -> bytes:
    """What Ed25519 signs: ``len(context) || context || len(message) || message`` (u32 LE lengths)."""
    return _length_prefixed(context, message)


def batch_associated_data(ride_id: str, grant_id: bytes, sequence: int) -> bytes:
    """AEAD associated data of a SealedBatch: ride id, grant id and sequence number bound in.

    Layout: ``u32 len || "rendezvous/v1/imu" || u32 len || ride_id (UTF-8) || u32 len || grant_id
    || u64 LE sequence``.
    """
    if not 0 <= sequence < 2**64:
        raise ValueError(f"sequence {sequence} outside u64")
    return _length_prefixed(b"rendezvous/v1/imu", ride_id.encode("utf-8"), grant_id) + struct.pack(
        "<Q", sequence
    )


def batch_key_info(ride_id: str, grant_id: bytes) -> bytes:
    """HPKE ``info`` when the grant's batch key is sealed to the vehicle."""
    return _length_prefixed(b"rendezvous/v1/batch-key", ride_id.encode("utf-8"), grant_id)
