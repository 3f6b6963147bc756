"""Pure consent checks: does this sealed grant open for this vehicle, is it a valid grant of a booked
rider *to this vehicle, now*; is this sealed revocation the grant's rider's (docs/protocol.md,
"Consent" and "Trust"). No I/O; the clock is an argument."""

from __future__ import annotations

from dataclasses import dataclass, field

from collections.abc import Sequence

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey
from google.protobuf.message import DecodeError
from rendezvous.v1 import booking_pb2, common_pb2, consent_pb2
from shared_proto.booking import TicketError, verify_ticket
from shared_proto.contract import (
    BATCH_KEY_BYTES,
    CLOCK_TOLERANCE_NS,
    ED25519_KEY_BYTES,
    GRANT_CONTEXT,
    GRANT_ID_BYTES,
    MAX_GRANT_VALIDITY_NS,
    REVOCATION_CONTEXT,
    SEAL_REVOCATION,
    signing_input,
)
from shared_proto.sealing import SealError, open_grant, open_sealed

from vehicle_sdk.receiver.rejections import RejectReason, Rejected
from vehicle_sdk.vehicle_keys import VehicleKeys

KNOWN_FIELDS = frozenset({common_pb2.IMU_FIELD_ACCELERATION, common_pb2.IMU_FIELD_ROTATION_RATE})


@dataclass(frozen=True)
class VerifiedGrant:
    """A grant that passed every check. ``fields`` are ``ImuField`` values; times are UTC ns."""

    ride_id: str
    grant_id: bytes
    rider_public_key_ed25519: bytes
    fields: frozenset[int]
    not_before_utc_ns: int
    not_after_utc_ns: int
    grant_bytes: bytes = field(repr=False)
    batch_key: bytes = field(repr=False)


def parse_consent_message(payload: bytes) -> consent_pb2.ConsentMessage:
    """The ConsentMessage in ``payload``; :class:`Rejected` (garbage) if it is not one with a body."""
    try:
        message = consent_pb2.ConsentMessage.FromString(payload)
    except (DecodeError, ValueError) as error:
        raise Rejected(RejectReason.GARBAGE, f"not a ConsentMessage: {error}") from error
    if message.WhichOneof("body") is None:
        raise Rejected(RejectReason.GARBAGE, "ConsentMessage without grant or revocation")
    return message


def _verify_signature(public_key: bytes, signature: bytes, context: bytes, message: bytes) -> None:
    if len(public_key) != ED25519_KEY_BYTES:
        raise Rejected(RejectReason.GARBAGE, f"rider key is {len(public_key)} bytes, not {ED25519_KEY_BYTES}")
    try:
        Ed25519PublicKey.from_public_bytes(public_key).verify(signature, signing_input(context, message))
    except (InvalidSignature, ValueError) as error:
        raise Rejected(RejectReason.FORGED_SIGNATURE, "signature does not verify under the rider key") from error


def open_signed_grant(
    sealed_grant: bytes, vehicle: VehicleKeys, ride_id: str, grant_id: bytes
) -> consent_pb2.SignedGrant:
    """The SignedGrant sealed to this vehicle for this ride and grant id, or :class:`Rejected`.

    A grant that does not open is, in a busy zone, almost always another vehicle's: ``FOREIGN``.
    """
    try:
        plaintext = open_grant(sealed_grant, vehicle.encryption_private_key, ride_id, grant_id)
    except SealError as error:
        raise Rejected(RejectReason.FOREIGN, "sealed grant does not open with this vehicle's key") from error
    try:
        return consent_pb2.SignedGrant.FromString(plaintext)
    except (DecodeError, ValueError) as error:
        raise Rejected(RejectReason.GARBAGE, f"sealed grant holds no SignedGrant: {error}") from error


def verify_grant(
    signed: consent_pb2.SignedGrant,
    *,
    vehicle: VehicleKeys,
    booking_keys: Sequence[booking_pb2.BookingPublicKey],
    ride_id: str,
    now_utc_ns: int,
    clock_tolerance_ns: int = CLOCK_TOLERANCE_NS,
    max_validity_ns: int = MAX_GRANT_VALIDITY_NS,
) -> VerifiedGrant:
    """Check ``signed`` as docs/protocol.md lists, its ride ticket included, or raise :class:`Rejected`.

    The ticket must be signed by one of ``booking_keys`` for this ride, the grant's rider key and this
    vehicle: without it a grant proves only that its own key signed it. ``grant_id``, known to the
    caller from the key expression, is checked by the caller.
    """
    try:
        grant = consent_pb2.ConsentGrant.FromString(signed.grant)
    except (DecodeError, ValueError) as error:
        raise Rejected(RejectReason.GARBAGE, f"grant bytes are not a ConsentGrant: {error}") from error
    if grant.ride_id != ride_id:
        raise Rejected(RejectReason.WRONG_RIDE, f"grant is for ride {grant.ride_id[:64]!r}")
    own = vehicle.public_key
    if (
        grant.vehicle.vehicle_id != own.vehicle_id
        or grant.vehicle.encryption_key_x25519 != own.encryption_key_x25519
        or grant.vehicle.signing_key_ed25519 != own.signing_key_ed25519
    ):
        raise Rejected(RejectReason.FOREIGN, f"grant is for vehicle {grant.vehicle.vehicle_id[:64]!r}")
    if len(grant.grant_id) != GRANT_ID_BYTES:
        raise Rejected(RejectReason.GARBAGE, f"grant id is {len(grant.grant_id)} bytes")
    _verify_signature(grant.rider_public_key_ed25519, signed.signature, GRANT_CONTEXT, signed.grant)
    if grant.purpose != consent_pb2.PURPOSE_RENDEZVOUS:
        raise Rejected(RejectReason.BAD_PURPOSE, f"purpose {grant.purpose}")
    fields = frozenset(grant.fields)
    if not fields or not fields <= KNOWN_FIELDS or len(fields) != len(grant.fields):
        raise Rejected(RejectReason.BAD_FIELDS, f"fields {list(grant.fields)}")
    validity_ns = grant.not_after_utc_ns - grant.not_before_utc_ns
    if not 0 < validity_ns <= max_validity_ns:
        raise Rejected(RejectReason.VALIDITY_TOO_LONG, f"validity {validity_ns} ns (at most {max_validity_ns})")
    if now_utc_ns > grant.not_after_utc_ns + clock_tolerance_ns:
        raise Rejected(RejectReason.EXPIRED, f"expired {now_utc_ns - grant.not_after_utc_ns} ns ago")
    if now_utc_ns < grant.not_before_utc_ns - clock_tolerance_ns:
        raise Rejected(RejectReason.NOT_YET_VALID, f"valid in {grant.not_before_utc_ns - now_utc_ns} ns")
    if not grant.HasField("ticket"):
        raise Rejected(RejectReason.UNBOOKED, "grant carries no ride ticket")
    try:
        ticket = verify_ticket(
            grant.ticket,
            booking_keys,
            ride_id=ride_id,
            rider_public_key_ed25519=grant.rider_public_key_ed25519,
            vehicle_id=own.vehicle_id,
            now_utc_ns=now_utc_ns,
            clock_tolerance_ns=clock_tolerance_ns,
        )
    except TicketError as error:
        raise Rejected(RejectReason.UNBOOKED, f"ride ticket refused: {error}") from error
    if grant.not_after_utc_ns > ticket.not_after_utc_ns + clock_tolerance_ns:
        raise Rejected(RejectReason.UNBOOKED, "grant outlives its ride ticket")
    if len(grant.batch_key) != BATCH_KEY_BYTES:
        raise Rejected(RejectReason.GARBAGE, f"batch key is {len(grant.batch_key)} bytes")
    return VerifiedGrant(
        ride_id=ride_id,
        grant_id=grant.grant_id,
        rider_public_key_ed25519=grant.rider_public_key_ed25519,
        fields=fields,
        not_before_utc_ns=grant.not_before_utc_ns,
        not_after_utc_ns=grant.not_after_utc_ns,
        grant_bytes=signed.grant,
        batch_key=grant.batch_key,
    )


def verify_revocation(sealed: common_pb2.Sealed, grant: VerifiedGrant) -> consent_pb2.Revocation:
    """The revocation of ``grant`` if ``sealed`` opens under its key to one signed by its rider; else :class:`Rejected`."""
    try:
        signed = consent_pb2.SignedRevocation.FromString(
            open_sealed(SEAL_REVOCATION, grant.batch_key, grant.ride_id, grant.grant_id, sealed)
        )
    except SealError as error:
        raise Rejected(RejectReason.TAMPERED, f"revocation does not open under the grant's key: {error}") from error
    except (DecodeError, ValueError) as error:
        raise Rejected(RejectReason.GARBAGE, f"not a SignedRevocation: {error}") from error
    try:
        revocation = consent_pb2.Revocation.FromString(signed.revocation)
    except (DecodeError, ValueError) as error:
        raise Rejected(RejectReason.GARBAGE, f"not a Revocation: {error}") from error
    if revocation.ride_id != grant.ride_id or revocation.grant_id != grant.grant_id:
        raise Rejected(RejectReason.WRONG_RIDE, "revocation names another ride or grant")
    _verify_signature(grant.rider_public_key_ed25519, signed.signature, REVOCATION_CONTEXT, signed.revocation)
    return revocation
