"""Grant and revocation checks (pure): the sealed grant opens only for its vehicle, and each wrong grant
(its own fields or its booking ticket) fails with its own reason."""

import dataclasses

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat
from rendezvous.v1 import booking_pb2, common_pb2, consent_pb2
from shared_proto.booking import BookingKey
from shared_proto.contract import MAX_GRANT_VALIDITY_NS
from shared_proto.sealing import seal_grant

from vehicle_sdk.receiver.consent import open_signed_grant, parse_consent_message, verify_grant, verify_revocation
from vehicle_sdk.receiver.rejections import RejectReason, Rejected

NOW_UTC_NS = 1_780_000_000_000_000_000
SECOND_NS = 1_000_000_000
MINUTE_NS = 60 * SECOND_NS


def _open(vehicle, test_grant, ride_id=None):
    """The SignedGrant of a test grant's ConsentMessage, opened as the receiver opens it."""
    message = parse_consent_message(test_grant.consent_message)
    assert message.WhichOneof("body") == "sealed_grant"
    return open_signed_grant(message.sealed_grant, vehicle, ride_id or test_grant.ride_id, test_grant.grant_id)


def _verify(wire, vehicle, test_grant, now=NOW_UTC_NS + SECOND_NS, ride_id="ride-A", booking_keys=None):
    signed = _open(vehicle, test_grant)
    keys = wire.BOOKING_KEYS if booking_keys is None else booking_keys
    return verify_grant(signed, vehicle=vehicle, booking_keys=keys, ride_id=ride_id, now_utc_ns=now)


def _rejected(call) -> Rejected:
    with pytest.raises(Rejected) as caught:
        call()
    return caught.value


def _public(key: Ed25519PrivateKey) -> bytes:
    return key.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)


def test_a_valid_grant_opens_its_batch_key(wire, vehicle):
    test_grant = wire.make_grant(vehicle.public_key)
    grant = _verify(wire, vehicle, test_grant)
    assert grant.grant_id == test_grant.grant_id and grant.ride_id == "ride-A"
    assert grant.fields == {common_pb2.IMU_FIELD_ACCELERATION, common_pb2.IMU_FIELD_ROTATION_RATE}
    assert grant.batch_key == test_grant.batch_key
    assert grant.rider_public_key_ed25519 == _public(test_grant.rider_key)
    assert grant.not_before_utc_ns == test_grant.not_before_utc_ns


@pytest.mark.parametrize(
    ("make", "now", "reason"),
    [
        (lambda w, v, o: w.make_grant(v.public_key, signer=Ed25519PrivateKey.generate()), 0, RejectReason.FORGED_SIGNATURE),
        (lambda w, v, o: w.make_grant(v.public_key), 20 * MINUTE_NS, RejectReason.EXPIRED),
        (lambda w, v, o: w.make_grant(v.public_key), -MINUTE_NS, RejectReason.NOT_YET_VALID),
        (lambda w, v, o: w.make_grant(v.public_key, purpose=consent_pb2.PURPOSE_UNSPECIFIED), 0, RejectReason.BAD_PURPOSE),
        (lambda w, v, o: w.make_grant(v.public_key, fields=()), 0, RejectReason.BAD_FIELDS),
        (lambda w, v, o: w.make_grant(v.public_key, fields=(7,)), 0, RejectReason.BAD_FIELDS),
        (
            lambda w, v, o: w.make_grant(v.public_key, fields=(common_pb2.IMU_FIELD_ACCELERATION,) * 2),
            0,
            RejectReason.BAD_FIELDS,
        ),
        (
            lambda w, v, o: w.make_grant(v.public_key, validity_ns=MAX_GRANT_VALIDITY_NS + 1),
            0,
            RejectReason.VALIDITY_TOO_LONG,
        ),
        (lambda w, v, o: w.make_grant(v.public_key, validity_ns=0), 0, RejectReason.VALIDITY_TOO_LONG),
        # Addressed inside to another vehicle, yet sealed to this one (an outsider cannot redirect a grant).
        (
            lambda w, v, o: w.make_grant(o.public_key, seal_to=v.public_key.encryption_key_x25519),
            0,
            RejectReason.FOREIGN,
        ),
    ],
    ids=["forged", "expired", "not-yet-valid", "purpose", "no-fields", "unknown-field", "repeated-field",
         "too-long", "no-validity", "names-another-vehicle"],
)
def test_each_wrong_grant_is_rejected_with_its_reason(wire, vehicle, other_vehicle, make, now, reason):
    test_grant = make(wire, vehicle, other_vehicle)
    assert _rejected(lambda: _verify(wire, vehicle, test_grant, now=NOW_UTC_NS + now)).reason == reason


def test_a_grant_sealed_to_another_vehicle_is_foreign(wire, vehicle, other_vehicle):
    for test_grant in (
        wire.make_grant(other_vehicle.public_key),  # another vehicle's grant, as a busy zone carries many
        wire.make_grant(vehicle.public_key, seal_to=other_vehicle.public_key.encryption_key_x25519),
    ):
        assert _rejected(lambda: _open(vehicle, test_grant)).reason == RejectReason.FOREIGN
    # The other vehicle opens its own grant.
    assert _open(other_vehicle, wire.make_grant(other_vehicle.public_key)).grant


def test_the_seal_binds_the_ride_and_the_grant_id(wire, vehicle):
    test_grant = wire.make_grant(vehicle.public_key)
    sealed = parse_consent_message(test_grant.consent_message).sealed_grant
    for ride_id, grant_id in (("ride-B", test_grant.grant_id), ("ride-A", bytes(16))):
        call = lambda: open_signed_grant(sealed, vehicle, ride_id, grant_id)
        assert _rejected(call).reason == RejectReason.FOREIGN, (ride_id, grant_id)
    for truncated in (sealed[:31], sealed[:-1], b""):
        assert _rejected(lambda: open_signed_grant(truncated, vehicle, "ride-A", test_grant.grant_id)).reason == RejectReason.FOREIGN


def test_a_sealed_grant_that_holds_no_signed_grant_is_garbage(vehicle):
    grant_id = bytes(range(16))
    sealed = seal_grant(b"\xff\xff\xff", vehicle.public_key.encryption_key_x25519, "ride-A", grant_id)
    assert _rejected(lambda: open_signed_grant(sealed, vehicle, "ride-A", grant_id)).reason == RejectReason.GARBAGE


def test_a_grant_for_another_ride_is_wrong_ride(wire, vehicle):
    # Sealed for ride B (so it opens when fetched under ride B's key), checked as ride A's.
    test_grant = wire.make_grant(vehicle.public_key, ride_id="ride-B")
    signed = _open(vehicle, test_grant)
    call = lambda: verify_grant(signed, vehicle=vehicle, booking_keys=wire.BOOKING_KEYS, ride_id="ride-A",
                                now_utc_ns=NOW_UTC_NS + SECOND_NS)
    assert _rejected(call).reason == RejectReason.WRONG_RIDE


def test_a_grant_naming_this_vehicle_id_with_other_keys_is_foreign(wire, vehicle, other_vehicle):
    impostor = common_pb2.VehiclePublicKey()
    impostor.CopyFrom(other_vehicle.public_key)
    impostor.vehicle_id = vehicle.vehicle_id
    test_grant = wire.make_grant(impostor, seal_to=vehicle.public_key.encryption_key_x25519)
    assert _rejected(lambda: _verify(wire, vehicle, test_grant)).reason == RejectReason.FOREIGN


def test_a_changed_grant_breaks_its_signature(wire, vehicle):
    signed = _open(vehicle, wire.make_grant(vehicle.public_key))
    grant = consent_pb2.ConsentGrant.FromString(signed.grant)
    grant.not_after_utc_ns += 5 * MINUTE_NS  # still valid, still addressed to us, still booked
    signed.grant = grant.SerializeToString()
    call = lambda: verify_grant(signed, vehicle=vehicle, booking_keys=wire.BOOKING_KEYS, ride_id="ride-A",
                                now_utc_ns=NOW_UTC_NS + SECOND_NS)
    assert _rejected(call).reason == RejectReason.FORGED_SIGNATURE


def test_clock_tolerance_accepts_a_grant_a_little_early(wire, vehicle):
    assert _verify(wire, vehicle, wire.make_grant(vehicle.public_key), now=NOW_UTC_NS - 2 * SECOND_NS)


# -- booking tickets --------------------------------------------------------------------------------

def _ticket(wire, rider_key, ride_id="ride-A", vehicle_id="vehicle-7", *, signer=None, minutes=60.0,
            issued_utc_ns=NOW_UTC_NS - SECOND_NS) -> booking_pb2.SignedRideTicket:
    return (signer or wire.BOOKING).issue(ride_id, _public(rider_key), vehicle_id, validity_minutes=minutes,
                                           now_utc_ns=issued_utc_ns)


def _tampered_ticket(wire, rider_key):
    """A real ticket whose body was changed after signing (validity stretched by a day)."""
    ticket = _ticket(wire, rider_key)
    body = booking_pb2.RideTicket.FromString(ticket.ticket)
    body.not_after_utc_ns += 24 * 60 * MINUTE_NS
    return booking_pb2.SignedRideTicket(ticket=body.SerializeToString(), signature=ticket.signature)


@pytest.mark.parametrize(
    ("make_ticket", "ticket_reason"),
    [
        (lambda w, rider, other_rider: None, None),
        (lambda w, rider, other_rider: _ticket(w, rider, signer=BookingKey.generate("test-booking")), "forged"),
        (lambda w, rider, other_rider: _tampered_ticket(w, rider), "forged"),
        (lambda w, rider, other_rider: _ticket(w, rider, ride_id="ride-B"), "wrong_ride"),
        (lambda w, rider, other_rider: _ticket(w, other_rider), "wrong_rider"),
        (lambda w, rider, other_rider: _ticket(w, rider, vehicle_id="vehicle-9"), "wrong_vehicle"),
        (lambda w, rider, other_rider: _ticket(w, rider, minutes=1, issued_utc_ns=NOW_UTC_NS - 10 * MINUTE_NS), "expired"),
        (lambda w, rider, other_rider: _ticket(w, rider, issued_utc_ns=NOW_UTC_NS + 3 * MINUTE_NS), "not_yet_valid"),
        (lambda w, rider, other_rider: booking_pb2.SignedRideTicket(), "forged"),
    ],
    ids=["no-ticket", "unknown-booking-key", "tampered-ticket", "other-ride", "other-rider-key", "other-vehicle",
         "expired-ticket", "future-ticket", "empty-ticket"],
)
def test_a_grant_without_a_valid_ticket_for_this_ride_rider_and_vehicle_is_unbooked(
    wire, vehicle, make_ticket, ticket_reason
):
    rider, other_rider = Ed25519PrivateKey.generate(), Ed25519PrivateKey.generate()
    ticket = make_ticket(wire, rider, other_rider)
    test_grant = wire.make_grant(vehicle.public_key, rider_key=rider, ticket=ticket)
    rejection = _rejected(lambda: _verify(wire, vehicle, test_grant))
    assert rejection.reason == RejectReason.UNBOOKED
    # Refused by the ticket check that the case is about, not by an earlier one.
    assert (ticket_reason or "no ride ticket") in rejection.detail, rejection.detail


def test_the_same_ticket_with_its_own_rider_key_is_accepted(wire, vehicle):
    """The control of the test above: its tickets are refused for what is wrong with them, nothing else."""
    rider = Ed25519PrivateKey.generate()
    test_grant = wire.make_grant(vehicle.public_key, rider_key=rider, ticket=_ticket(wire, rider))
    assert _verify(wire, vehicle, test_grant).rider_public_key_ed25519 == _public(rider)


def test_a_ticket_is_accepted_from_any_configured_booking_key_and_only_from_those(wire, vehicle):
    second = BookingKey.generate("second-booking")
    test_grant = wire.make_grant(vehicle.public_key, ticket_signer=second)
    both = (wire.BOOKING.public_key, second.public_key)
    assert _verify(wire, vehicle, test_grant, booking_keys=both).grant_id == test_grant.grant_id
    assert _rejected(lambda: _verify(wire, vehicle, test_grant)).reason == RejectReason.UNBOOKED
    assert _rejected(lambda: _verify(wire, vehicle, test_grant, booking_keys=())).reason == RejectReason.UNBOOKED


def test_a_grant_that_outlives_its_ticket_is_unbooked(wire, vehicle):
    rider = Ed25519PrivateKey.generate()
    rider_public = rider.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)
    short = wire.BOOKING.issue("ride-A", rider_public, vehicle.vehicle_id, validity_minutes=2, now_utc_ns=NOW_UTC_NS)
    grant = wire.make_grant(vehicle.public_key, rider_key=rider, ticket=short)  # a grant of 10 minutes
    rejection = _rejected(lambda: _verify(wire, vehicle, grant))
    assert rejection.reason == RejectReason.UNBOOKED and "outlives" in rejection.detail


def test_a_stolen_ticket_does_not_book_another_key(wire, vehicle):
    """A rider's ticket copied into a grant signed by another key (which the ticket does not name)."""
    victim = wire.make_grant(vehicle.public_key)
    thief = wire.make_grant(vehicle.public_key, ticket=victim.ticket)
    rejection = _rejected(lambda: _verify(wire, vehicle, thief))
    assert rejection.reason == RejectReason.UNBOOKED and "wrong_rider" in rejection.detail


# -- revocations ------------------------------------------------------------------------------------

def test_revocation_must_be_sealed_under_the_grant_key_and_signed_by_its_rider(wire, vehicle):
    test_grant = wire.make_grant(vehicle.public_key)
    grant = _verify(wire, vehicle, test_grant)

    def sealed(message: bytes):
        parsed = parse_consent_message(message)
        assert parsed.WhichOneof("body") == "sealed_revocation"
        return parsed.sealed_revocation

    assert verify_revocation(sealed(test_grant.revocation()), grant).grant_id == test_grant.grant_id
    forged = sealed(test_grant.revocation(signer=Ed25519PrivateKey.generate()))
    assert _rejected(lambda: verify_revocation(forged, grant)).reason == RejectReason.FORGED_SIGNATURE
    unsealed = sealed(test_grant.revocation(seal_key=ChaCha20Poly1305.generate_key()))
    assert _rejected(lambda: verify_revocation(unsealed, grant)).reason == RejectReason.TAMPERED
    # Sealed under this grant's key but bound to another grant id: it does not open for this one.
    other = dataclasses.replace(wire.make_grant(vehicle.public_key), batch_key=test_grant.batch_key,
                                rider_key=test_grant.rider_key)
    assert _rejected(lambda: verify_revocation(sealed(other.revocation()), grant)).reason == RejectReason.TAMPERED
    empty = common_pb2.Sealed()
    assert _rejected(lambda: verify_revocation(empty, grant)).reason == RejectReason.TAMPERED


@pytest.mark.parametrize("payload", [b"", b"\xff\xff\xff", b"\x0a\x03abc", b"\x12\x00"])
def test_garbage_is_not_a_consent_message(payload):
    assert _rejected(lambda: parse_consent_message(payload)).reason == RejectReason.GARBAGE


def test_the_golden_vectors_grant_and_revocation_pass_the_real_receiver():
    """The committed vectors are a working ride, not just bytes: with the published test keys the receiver
    opens the sealed grant, verifies its rider's signature and the booking's ticket, and honours the revocation."""
    from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey
    from shared_proto import vectors

    from vehicle_sdk.receiver.core import ReceiverCore
    from vehicle_sdk.vehicle_keys import VehicleKeys

    by_name = {vector.name: vector for vector in vectors.load()}
    keys = VehicleKeys(vectors.VEHICLE_ID, X25519PrivateKey.from_private_bytes(vectors.VEHICLE_X25519_PRIVATE),
                       Ed25519PrivateKey.from_private_bytes(vectors.VEHICLE_ED25519_PRIVATE))
    core = ReceiverCore(keys, (by_name["booking_public_key"].decoded(),))
    core.follow(vectors.RIDE_ID)
    during = consent_pb2.ConsentGrant.FromString(by_name["consent_grant"].encoded).not_before_utc_ns + SECOND_NS
    grant_hex = vectors.GRANT_ID.hex()
    assert core.handle_consent(vectors.RIDE_ID, grant_hex, by_name["consent_message_grant"].encoded, during) == "granted"
    assert core.handle_consent(vectors.RIDE_ID, grant_hex, by_name["consent_message_revocation"].encoded, during) == "revoked"
    assert core.rejections.counts() == {}
