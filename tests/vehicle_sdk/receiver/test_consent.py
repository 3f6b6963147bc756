"""Grant and revocation checks (pure): each wrong grant fails with its own reason."""

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from rendezvous.v1 import common_pb2, consent_pb2
from shared_proto.contract import MAX_GRANT_VALIDITY_NS

from vehicle_sdk.receiver.consent import parse_consent_message, verify_grant, verify_revocation
from vehicle_sdk.receiver.rejections import RejectReason, Rejected


NOW_UTC_NS = 1_780_000_000_000_000_000
SECOND_NS = 1_000_000_000


def _verify(vehicle, test_grant, now=NOW_UTC_NS + SECOND_NS, ride_id="ride-A"):
    message = parse_consent_message(test_grant.consent_message)
    return verify_grant(message.grant, vehicle=vehicle, ride_id=ride_id, now_utc_ns=now)


def _reason(call) -> RejectReason:
    with pytest.raises(Rejected) as caught:
        call()
    return caught.value.reason


def test_a_valid_grant_opens_its_batch_key(wire, vehicle):
    test_grant = wire.make_grant(vehicle.public_key)
    grant = _verify(vehicle, test_grant)
    assert grant.grant_id == test_grant.grant_id
    assert grant.fields == {common_pb2.IMU_FIELD_ACCELERATION, common_pb2.IMU_FIELD_ROTATION_RATE}
    assert grant.batch_key == test_grant.batch_key


@pytest.mark.parametrize(
    ("make", "now", "reason"),
    [
        (lambda w, v, o: w.make_grant(v.public_key, signer=Ed25519PrivateKey.generate()), 0, RejectReason.FORGED_SIGNATURE),
        (lambda w, v, o: w.make_grant(o.public_key), 0, RejectReason.FOREIGN),
        (lambda w, v, o: w.make_grant(v.public_key, ride_id="ride-B"), 0, RejectReason.WRONG_RIDE),
        (lambda w, v, o: w.make_grant(v.public_key), 20 * 60 * SECOND_NS, RejectReason.EXPIRED),
        (lambda w, v, o: w.make_grant(v.public_key), -60 * SECOND_NS, RejectReason.NOT_YET_VALID),
        (lambda w, v, o: w.make_grant(v.public_key, purpose=consent_pb2.PURPOSE_UNSPECIFIED), 0, RejectReason.BAD_PURPOSE),
        (lambda w, v, o: w.make_grant(v.public_key, fields=()), 0, RejectReason.BAD_FIELDS),
        (lambda w, v, o: w.make_grant(v.public_key, fields=(7,)), 0, RejectReason.BAD_FIELDS),
        (
            lambda w, v, o: w.make_grant(v.public_key, validity_ns=MAX_GRANT_VALIDITY_NS + 1),
            0,
            RejectReason.VALIDITY_TOO_LONG,
        ),
        (
            lambda w, v, o: w.make_grant(v.public_key, seal_to=o.public_key.encryption_key_x25519),
            0,
            RejectReason.SEALED_KEY_UNOPENABLE,
        ),
    ],
    ids=["forged", "other-vehicle", "other-ride", "expired", "not-yet-valid", "purpose", "no-fields",
         "unknown-field", "too-long", "sealed-to-other-key"],
)
def test_each_wrong_grant_is_rejected_with_its_reason(wire, vehicle, other_vehicle, make, now, reason):
    test_grant = make(wire, vehicle, other_vehicle)
    assert _reason(lambda: _verify(vehicle, test_grant, now=NOW_UTC_NS + now)) == reason


def test_a_grant_naming_this_vehicle_id_with_other_keys_is_foreign(wire, vehicle, other_vehicle):
    impostor = common_pb2.VehiclePublicKey()
    impostor.CopyFrom(other_vehicle.public_key)
    impostor.vehicle_id = vehicle.vehicle_id
    assert _reason(lambda: _verify(vehicle, wire.make_grant(impostor))) == RejectReason.FOREIGN


def test_a_flipped_bit_in_the_grant_breaks_its_signature(wire, vehicle):
    message = consent_pb2.ConsentMessage.FromString(wire.make_grant(vehicle.public_key).consent_message)
    body = bytearray(message.grant.grant)
    body[-1] ^= 0x01  # issued_utc_ns: still parses, still addressed to us
    message.grant.grant = bytes(body)
    call = lambda: verify_grant(message.grant, vehicle=vehicle, ride_id="ride-A", now_utc_ns=NOW_UTC_NS)
    assert _reason(call) == RejectReason.FORGED_SIGNATURE


def test_clock_tolerance_accepts_a_grant_a_little_early(wire, vehicle):
    assert _verify(vehicle, wire.make_grant(vehicle.public_key), now=NOW_UTC_NS - 2 * SECOND_NS)


def test_revocation_must_be_signed_by_the_grant_rider(wire, vehicle):
    test_grant = wire.make_grant(vehicle.public_key)
    grant = _verify(vehicle, test_grant)
    good = parse_consent_message(test_grant.revocation()).revocation
    assert verify_revocation(good, grant).grant_id == test_grant.grant_id
    forged = parse_consent_message(test_grant.revocation(signer=Ed25519PrivateKey.generate())).revocation
    assert _reason(lambda: verify_revocation(forged, grant)) == RejectReason.FORGED_SIGNATURE


@pytest.mark.parametrize("payload", [b"", b"\xff\xff\xff", b"\x0a\x03abc"])
def test_garbage_is_not_a_consent_message(payload):
    assert _reason(lambda: parse_consent_message(payload)) == RejectReason.GARBAGE
