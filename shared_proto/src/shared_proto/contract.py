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
TICKET_CONTEXT = b"rendezvous/v1/ticket"
SHOW_CONTEXT = b"rendezvous/v1/show"

# Kinds of message sealed under a grant's batch key (``rendezvous.v1.Sealed``): the kind is bound into
# the associated data, so a sealed revocation never opens as a clock reply, nor a probe as a reply.
SEAL_REVOCATION = b"rendezvous/v1/sealed/revocation"
SEAL_CLOCK_PROBE = b"rendezvous/v1/sealed/clock-probe"
SEAL_CLOCK_REPLY = b"rendezvous/v1/sealed/clock-reply"
SEAL_MATCH = b"rendezvous/v1/sealed/match"
SEAL_SHOW = b"rendezvous/v1/sealed/show"
SEAL_KINDS = frozenset({SEAL_REVOCATION, SEAL_CLOCK_PROBE, SEAL_CLOCK_REPLY, SEAL_MATCH, SEAL_SHOW})

BATCH_KEY_BYTES = 32
GRANT_ID_BYTES = 16
NONCE_BYTES = 12
ED25519_KEY_BYTES = 32
X25519_KEY_BYTES = 32
CHALLENGE_BYTES = 16
TAG_BYTES = 16
SHOW_NONCE_BYTES = 16

# An ImuBatch is padded (its ``padding`` field) to the smallest of these serialised sizes that holds
# it, so that an observer sees a few sizes, not one that follows the rider's motion. 512 holds every
# 40-sample batch (``batch.BATCH_SAMPLES``) of the real recordings (unpadded 277-452 bytes, median 297; the
# partial ones at gaps and ends from 61), 264 the short partial ones (benchmarks/batch_lengths.py). A batch
# 130 bytes short of a size cannot land on it (no padding field adds exactly 130 bytes: sealing._filler_bytes)
# and takes the next one: 3 of the 1 250 real 40-sample batches (382 bytes) go to 1024.
PADDED_BATCH_BYTES = (264, 512, 1024, 4096, 16384, 65536 - 1024)

# No Rendezvous message needs more: a receiver drops anything larger unread.
MAX_MESSAGE_BYTES = 64 * 1024
# How far the phone's and the vehicle's clocks may disagree when either checks the other's validity
# windows (grants, tickets, results): both run NTP; a few seconds covers what is left.
CLOCK_TOLERANCE_NS = 5_000_000_000
# Longest validity a grant may ask for ("minutes, not hours").
MAX_GRANT_VALIDITY_NS = 30 * 60 * 1_000_000_000

# Show requests (docs/protocol.md, "Show requests"): a gesture is 1 to MAX_SHOW_BEATS beats within
# MAX_SHOW_SPAN_MS of its start; its first beat lies at most MAX_SHOW_LEAD_NS after the phone received it
# (beyond the clock tolerance), and its deadline at most MAX_SHOW_WINDOW_NS after its start.
MAX_SHOW_BEATS = 8
MAX_SHOW_SPAN_MS = 8_000
MAX_SHOW_LEAD_NS = 10_000_000_000
MAX_SHOW_WINDOW_NS = 20_000_000_000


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


def grant_seal_info(ride_id: str, grant_id: bytes) -> bytes:
    """HPKE ``info`` when a SignedGrant is sealed to its vehicle (``ConsentMessage.sealed_grant``)."""
    return _length_prefixed(b"rendezvous/v1/grant-seal", ride_id.encode("utf-8"), grant_id)


def sealed_associated_data(kind: bytes, ride_id: str, grant_id: bytes) -> bytes:
    """AEAD associated data of a ``Sealed`` message of ``kind`` (one of :data:`SEAL_KINDS`).

    Layout: ``u32 len || kind || u32 len || ride_id (UTF-8) || u32 len || grant_id``.
    """
    if kind not in SEAL_KINDS:
        raise ValueError(f"unknown sealed kind {kind!r}")
    return _length_prefixed(kind, ride_id.encode("utf-8"), grant_id)


def padded_batch_bytes(size: int) -> int:
    """The serialised size an ImuBatch of ``size`` bytes is padded to (its own size past the last)."""
    return next((bucket for bucket in PADDED_BATCH_BYTES if bucket >= size), size)
