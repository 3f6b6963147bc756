import time

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey

from phone_sdk.consent import (
    BatchSealer,
    ConsentError,
    DeviceKey,
    InvalidVehicleKeyError,
    MatchResultError,
    create_grant,
    create_revocation,
    open_batch_key,
    open_sealed_batch,
    parse_vehicle_key,
    verify_match_result,
)
from rendezvous.v1 import common_pb2, consent_pb2, imu_pb2, match_pb2
from shared_proto import contract

from .conftest import Vehicle

RIDE = "ride-Zq8"


def _grant(vehicle: Vehicle, **kwargs):
    return create_grant(DeviceKey.generate(), RIDE, vehicle.text, **kwargs)


def test_grant_is_signed_and_holds_what_was_chosen(vehicle):
    device = DeviceKey.generate()
    grant = create_grant(device, RIDE, vehicle.text, fields=["acceleration"], validity_minutes=5, now_utc_ns=10**18)
    message = consent_pb2.ConsentMessage.FromString(grant.consent_message())
    inner = consent_pb2.ConsentGrant.FromString(message.grant.grant)
    Ed25519PublicKey.from_public_bytes(device.public_bytes).verify(
        message.grant.signature, contract.signing_input(contract.GRANT_CONTEXT, message.grant.grant)
    )
    assert inner.ride_id == RIDE and len(inner.grant_id) == 16 and inner.grant_id == grant.grant_id
    assert list(inner.fields) == [common_pb2.IMU_FIELD_ACCELERATION]
    assert inner.not_after_utc_ns - inner.not_before_utc_ns == 5 * 60 * 10**9
    assert inner.purpose == consent_pb2.PURPOSE_RENDEZVOUS
    assert inner.vehicle == vehicle.public
    assert grant.is_valid_at(10**18 + 1) and not grant.is_valid_at(10**18 + 6 * 60 * 10**9)
    assert "batch_key" not in repr(grant)


def test_only_the_granted_vehicle_opens_the_batch_key_and_the_batches(vehicle):
    grant = _grant(vehicle)
    inner = consent_pb2.ConsentGrant.FromString(grant.signed_grant.grant)
    key = open_batch_key(inner, vehicle.encryption_private)
    assert key == grant.batch_key
    with pytest.raises(ConsentError):
        open_batch_key(inner, X25519PrivateKey.generate())
    sealed = BatchSealer(grant).seal(imu_pb2.ImuBatch(sequence=7, sample_count=1))
    assert len(sealed.nonce) == 12
    assert open_sealed_batch(sealed.SerializeToString(), key, RIDE).sequence == 7
    with pytest.raises(ConsentError):
        open_sealed_batch(sealed, bytes(32), RIDE)
    with pytest.raises(ConsentError):
        open_sealed_batch(sealed, key, "another-ride")
    replayed = imu_pb2.SealedBatch()
    replayed.CopyFrom(sealed)
    replayed.sequence = 8  # moved to another sequence: the AAD no longer matches
    with pytest.raises(ConsentError):
        open_sealed_batch(replayed, key, RIDE)
    with pytest.raises(ConsentError):
        open_sealed_batch(b"\x00garbage", key, RIDE)


def test_nonces_are_fresh(vehicle):
    sealer = BatchSealer(_grant(vehicle))
    nonces = {sealer.seal(imu_pb2.ImuBatch(sequence=i)).nonce for i in range(200)}
    assert len(nonces) == 200


@pytest.mark.parametrize("minutes", [0, -1, 31, float("nan")])
def test_validity_must_be_minutes_not_hours(vehicle, minutes):
    with pytest.raises(ConsentError):
        _grant(vehicle, validity_minutes=minutes)


def test_bad_fields_and_ride_ids(vehicle):
    with pytest.raises(ConsentError):
        _grant(vehicle, fields=[])
    with pytest.raises(ConsentError):
        _grant(vehicle, fields=["location"])
    with pytest.raises(ConsentError):
        create_grant(DeviceKey.generate(), "ride/../x", vehicle.text)


@pytest.mark.parametrize("text", ["", "hello", "rdzv-vehicle-v1:!!!", "rdzv-vehicle-v1:AAAA", 42])
def test_a_vehicle_key_that_is_not_a_key_is_a_typed_error(text):
    with pytest.raises(InvalidVehicleKeyError):
        parse_vehicle_key(text)


def test_revocation_is_signed_by_the_grant_key(vehicle):
    device = DeviceKey.generate()
    grant = create_grant(device, RIDE, vehicle.text)
    message = consent_pb2.ConsentMessage.FromString(create_revocation(device, grant))
    revocation = consent_pb2.Revocation.FromString(message.revocation.revocation)
    assert revocation.grant_id == grant.grant_id and revocation.ride_id == RIDE
    assert abs(revocation.revoked_utc_ns - time.time_ns()) < 10**10
    with pytest.raises(ConsentError):
        create_revocation(DeviceKey.generate(), grant)


def test_device_key_round_trip():
    device = DeviceKey.generate()
    assert DeviceKey.from_private_bytes(device.private_bytes()).public_bytes == device.public_bytes
    with pytest.raises(ConsentError):
        DeviceKey.from_private_bytes(b"short")


def _signed_result(vehicle: Vehicle, grant, **overrides) -> bytes:
    fields = dict(ride_id=RIDE, vehicle_id=vehicle.public.vehicle_id, grant_id=grant.grant_id, decision=match_pb2.DECISION_MATCH, track_id=3, confidence=0.9)
    fields.update(overrides)
    result = match_pb2.MatchResult(**fields).SerializeToString()
    signature = vehicle.signing_private.sign(contract.signing_input(contract.MATCH_CONTEXT, result))
    return match_pb2.SignedMatchResult(result=result, signature=signature).SerializeToString()


def test_match_results_verify_only_from_the_granted_vehicle_for_this_grant(vehicle):
    grant = _grant(vehicle)
    assert verify_match_result(_signed_result(vehicle, grant), grant).track_id == 3
    impostor = Vehicle.generate(vehicle.public.vehicle_id)
    cases = {
        "bad_signature": _signed_result(impostor, grant),
        "other_grant": _signed_result(vehicle, grant, grant_id=bytes(16)),
        "other_ride_or_vehicle": _signed_result(vehicle, grant, ride_id="other"),
        "malformed": b"\xff\xff\xff",
        "too_large": b"\x00" * (contract.MAX_MESSAGE_BYTES + 1),
    }
    for reason, payload in cases.items():
        with pytest.raises(MatchResultError, match=reason):
            verify_match_result(payload, grant)
