"""What the booking and the granted vehicle do around a phone under test (not a test module).

The booking signs ride tickets (:data:`BOOKING`); the vehicle opens the sealed grant with its X25519
key and seals signed match results under the grant's batch key, all with shared_proto's one
implementation of the protocol, so the phone SDK is tested against the same bytes a vehicle makes.
"""

from __future__ import annotations

from rendezvous.v1 import booking_pb2, consent_pb2, match_pb2
from shared_proto import contract
from shared_proto.booking import BookingKey
from shared_proto.sealing import open_grant, seal_bytes

from phone_sdk.consent import DeviceKey, Grant, create_grant

from .conftest import Vehicle

BOOKING = BookingKey.generate("phone-tests-booking")
"""Stands in for the booking service: it vouches for each test's ride key."""


def ticket_for(device_key: DeviceKey, ride_id: str, vehicle: Vehicle) -> booking_pb2.SignedRideTicket:
    """The booking's ticket: ``device_key``'s holder rides ``ride_id`` in ``vehicle`` (valid 60 min from now)."""
    return BOOKING.issue(ride_id, device_key.public_bytes, vehicle.public.vehicle_id)


def booked_grant(vehicle: Vehicle, ride_id: str, device_key: DeviceKey | None = None, **options) -> Grant:
    """``create_grant`` with a fresh ride key (unless given) and its booking ticket; ``options`` go to it."""
    device_key = device_key or DeviceKey.generate()
    return create_grant(device_key, ride_id, vehicle.text, ticket_for(device_key, ride_id, vehicle), **options)


def opened_grant(vehicle: Vehicle, consent_message: bytes, ride_id: str, grant_id: bytes) -> consent_pb2.SignedGrant:
    """The SignedGrant in a ConsentMessage, opened as the vehicle opens it (``SealError`` if it is not its)."""
    sealed = consent_pb2.ConsentMessage.FromString(consent_message).sealed_grant
    return consent_pb2.SignedGrant.FromString(open_grant(sealed, vehicle.encryption_private, ride_id, grant_id))


def batch_key(vehicle: Vehicle, grant: Grant) -> bytes:
    """The batch key as the vehicle learns it: from the sealed grant, not from the phone's memory."""
    signed = opened_grant(vehicle, grant.consent_message(), grant.ride_id, grant.grant_id)
    return consent_pb2.ConsentGrant.FromString(signed.grant).batch_key


def sealed_result(vehicle: Vehicle, grant: Grant, *, signer: Vehicle | None = None, seal_key: bytes | None = None,
                  **fields) -> bytes:
    """A match result as the vehicle puts it on ``match/{grant_id}``: signed (by ``signer``, default the
    vehicle), sealed under ``seal_key`` (default the grant's batch key) as kind SEAL_MATCH.

    ``fields`` override the MatchResult's (default: a MATCH on track 3, sequence 1, window ending at not-before).
    """
    values = dict(ride_id=grant.ride_id, vehicle_id=vehicle.public.vehicle_id, grant_id=grant.grant_id,
                  decision=match_pb2.DECISION_MATCH, track_id=3, confidence=0.9, sequence=1,
                  window_start_utc_ns=grant.not_before_utc_ns - 5_000_000_000, window_end_utc_ns=grant.not_before_utc_ns)
    values.update(fields)
    result = match_pb2.MatchResult(**values).SerializeToString(deterministic=True)
    signature = (signer or vehicle).signing_private.sign(contract.signing_input(contract.MATCH_CONTEXT, result))
    signed = match_pb2.SignedMatchResult(result=result, signature=signature).SerializeToString(deterministic=True)
    return seal_bytes(contract.SEAL_MATCH, seal_key or grant.batch_key, grant.ride_id, grant.grant_id, signed)


def sealed_show(vehicle: Vehicle, grant: Grant, *, signer: Vehicle | None = None, seal_key: bytes | None = None,
                kind: bytes = contract.SEAL_SHOW, **fields) -> bytes:
    """A show request as the vehicle puts it on ``show/{grant_id}``: signed (by ``signer``, default the vehicle)
    and sealed under ``seal_key`` (default the grant's batch key) as ``kind`` (default SEAL_SHOW), built here
    from docs/protocol.md rather than by shared_proto.show, so that malformed ones can be made too.

    ``fields`` override the ShowRequest's (default: a fresh nonce, three beats starting 1 s after ``start_utc_ns``
    or the grant's not-before, deadline 8 s after the start, sequence 1).
    """
    import os

    start = fields.pop("start_utc_ns", grant.not_before_utc_ns + 1_000_000_000)
    values = dict(ride_id=grant.ride_id, vehicle_id=vehicle.public.vehicle_id, grant_id=grant.grant_id,
                  nonce=os.urandom(16), gesture=match_pb2.Gesture(kind=match_pb2.GESTURE_KIND_RAISE,
                                                                  beat_offsets_ms=[0, 800, 2100]),
                  start_utc_ns=start, deadline_utc_ns=start + 8_000_000_000, sequence=1)
    values.update(fields)
    request = match_pb2.ShowRequest(**values).SerializeToString(deterministic=True)
    signature = (signer or vehicle).signing_private.sign(contract.signing_input(contract.SHOW_CONTEXT, request))
    signed = match_pb2.SignedShowRequest(request=request, signature=signature).SerializeToString(deterministic=True)
    return seal_bytes(kind, seal_key or grant.batch_key, grant.ride_id, grant.grant_id, signed)
