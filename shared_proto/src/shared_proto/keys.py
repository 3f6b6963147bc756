"""Zenoh key expressions of the Rendezvous protocol (docs/protocol.md, "Key expressions").

No ride id and no vehicle id ever appears in a key: a ride's keys live under its *ride tag*, 16 bytes
of SHA-256 over the ride id (``ride_tag``), which the booking hands to both sides out of band and an
outsider cannot map back to a ride (ride ids are unguessable, at least 128 random bits). The vehicle's
liveliness token names a *vehicle tag*, SHA-256 over ride id and vehicle id, so that tokens of one
vehicle on two rides do not link, behind a ``v`` so that it never reads as a phone's grant id. Grant ids are 16 fresh random bytes per grant
(:class:`shared_proto.grant_id.GrantId`), in lowercase hex.

Every id placed in a key must be a non-empty chunk of ``[A-Za-z0-9_-]``: no ``/``, no wildcard,
so a peer cannot widen a key by choosing its id.
"""

from __future__ import annotations

import hashlib
import re
import struct

from shared_proto.grant_id import GrantId, InvalidGrantIdError

PREFIX = "rendezvous/v1/ride"
KINDS = frozenset({"grant", "imu", "match", "show", "clock", "alive"})
TAG_HEX_CHARS = 32

_ID_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,128}")


class InvalidKeyIdError(ValueError):
    """An id cannot be placed in a key expression."""


def check_id(value: str, what: str = "id") -> str:
    """Return ``value`` if it is a safe key chunk, else raise :class:`InvalidKeyIdError`."""
    if not isinstance(value, str) or not _ID_PATTERN.fullmatch(value):
        raise InvalidKeyIdError(f"{what} {value!r} is not 1-128 characters of [A-Za-z0-9_-]")
    return value


def grant_id_hex(grant_id: GrantId | bytes) -> str:
    """The key form of a grant id (a :class:`GrantId` or its 16 bytes); :class:`InvalidKeyIdError` otherwise."""
    try:
        return GrantId.of(grant_id).hex()
    except InvalidGrantIdError as error:
        raise InvalidKeyIdError(str(error)) from error


def _tag(label: bytes, *parts: str) -> str:
    digest = hashlib.sha256(label)
    for part in parts:
        raw = part.encode("utf-8")
        digest.update(struct.pack("<I", len(raw)) + raw)
    return digest.hexdigest()[:TAG_HEX_CHARS]


def ride_tag(ride_id: str) -> str:
    """The key chunk of a ride: 32 hex characters of SHA-256("rendezvous/v1/ride-tag" || u32 len || ride_id)."""
    return _tag(b"rendezvous/v1/ride-tag", check_id(ride_id, "ride id"))


def vehicle_tag(ride_id: str, vehicle_id: str) -> str:
    """The key chunk of a vehicle's liveliness token on one ride (unlinkable across rides)."""
    return _tag(b"rendezvous/v1/vehicle-tag", check_id(ride_id, "ride id"), check_id(vehicle_id, "vehicle id"))


def _ride(ride_id: str) -> str:
    return f"{PREFIX}/{ride_tag(ride_id)}"


def grant_key(ride_id: str, grant_id: GrantId | bytes) -> str:
    """Where a ConsentMessage (sealed grant or revocation) for one grant is published and served."""
    return f"{_ride(ride_id)}/grant/{grant_id_hex(grant_id)}"


def imu_key(ride_id: str, grant_id: GrantId | bytes) -> str:
    """Where the SealedBatch stream of one grant is published (and its history served)."""
    return f"{_ride(ride_id)}/imu/{grant_id_hex(grant_id)}"


def match_key(ride_id: str, grant_id: GrantId | bytes) -> str:
    """Where the vehicle puts the sealed SignedMatchResults for one grant."""
    return f"{_ride(ride_id)}/match/{grant_id_hex(grant_id)}"


def show_key(ride_id: str, grant_id: GrantId | bytes) -> str:
    """Where the vehicle puts the sealed SignedShowRequests for one grant (the phone subscribes)."""
    return f"{_ride(ride_id)}/show/{grant_id_hex(grant_id)}"


def clock_key(ride_id: str, grant_id: GrantId | bytes) -> str:
    """The phone's queryable that answers sealed ClockProbes for one grant."""
    return f"{_ride(ride_id)}/clock/{grant_id_hex(grant_id)}"


def phone_alive_key(ride_id: str, grant_id: GrantId | bytes) -> str:
    """The liveliness token of the phone of one grant."""
    return f"{_ride(ride_id)}/alive/{grant_id_hex(grant_id)}"


def vehicle_alive_key(ride_id: str, vehicle_id: str) -> str:
    """The liveliness token of a vehicle on a ride: ``alive/v{vehicle_tag}``, which the ``v`` keeps from
    ever reading as a phone's grant id (32 hex characters)."""
    return f"{_ride(ride_id)}/alive/v{vehicle_tag(ride_id, vehicle_id)}"


def ride_wildcard(ride_id: str, kind: str) -> str:
    """All keys of one kind (``grant``, ``imu``, ``match``, ``show``, ``clock``, ``alive``) on a ride."""
    if kind not in KINDS:
        raise InvalidKeyIdError(f"unknown key kind {kind!r}")
    return f"{_ride(ride_id)}/{kind}/*"
