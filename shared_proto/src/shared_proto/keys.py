"""Zenoh key expressions of the Rendezvous protocol (DESIGN.md, "Zenoh key expressions").

Every id placed in a key must be a non-empty chunk of ``[A-Za-z0-9_-]``: no ``/``, no wildcard,
so a peer cannot widen a key by choosing its id. Binary ids (grant ids) travel as lowercase hex.
"""

from __future__ import annotations

import re

PREFIX = "rendezvous/v1/ride"

_ID_PATTERN = re.compile(r"^[A-Za-z0-9_-]{1,128}$")


class InvalidKeyIdError(ValueError):
    """An id cannot be placed in a key expression."""


def check_id(value: str, what: str = "id") -> str:
    """Return ``value`` if it is a safe key chunk, else raise :class:`InvalidKeyIdError`."""
    if not isinstance(value, str) or not _ID_PATTERN.match(value):
        raise InvalidKeyIdError(f"{what} {value!r} is not 1-128 characters of [A-Za-z0-9_-]")
    return value


def grant_id_hex(grant_id: bytes) -> str:
    """The key form of a 16-byte grant id."""
    if len(grant_id) != 16:
        raise InvalidKeyIdError(f"grant id must be 16 bytes, got {len(grant_id)}")
    return grant_id.hex()


def _ride(ride_id: str) -> str:
    return f"{PREFIX}/{check_id(ride_id, 'ride id')}"


def grant_key(ride_id: str, grant_id: bytes) -> str:
    """Where a ConsentMessage (grant or revocation) for one grant is published."""
    return f"{_ride(ride_id)}/grant/{grant_id_hex(grant_id)}"


def imu_key(ride_id: str, grant_id: bytes) -> str:
    """Where the SealedBatch stream of one grant is published."""
    return f"{_ride(ride_id)}/imu/{grant_id_hex(grant_id)}"


def match_key(ride_id: str, vehicle_id: str) -> str:
    """Where a vehicle publishes its SignedMatchResults for a ride."""
    return f"{_ride(ride_id)}/match/{check_id(vehicle_id, 'vehicle id')}"


def clock_key(ride_id: str, vehicle_id: str) -> str:
    """The phone's queryable that answers one vehicle's ClockProbes."""
    return f"{_ride(ride_id)}/clock/{check_id(vehicle_id, 'vehicle id')}"


def alive_key(ride_id: str, device_or_vehicle_id: str) -> str:
    """A liveliness token of a phone or a vehicle on a ride."""
    return f"{_ride(ride_id)}/alive/{check_id(device_or_vehicle_id, 'device or vehicle id')}"


def ride_wildcard(ride_id: str, kind: str) -> str:
    """All keys of one kind (``grant``, ``imu``, ``match``, ``clock``, ``alive``) on a ride."""
    if kind not in {"grant", "imu", "match", "clock", "alive"}:
        raise InvalidKeyIdError(f"unknown key kind {kind!r}")
    return f"{_ride(ride_id)}/{kind}/*"
