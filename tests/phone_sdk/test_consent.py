import base64
import stat
import time

import numpy as np
import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey

from shared_proto.batch import Batcher, decode_batch, encode_batch
from phone_sdk.consent import (
    ConsentError,
    DeviceKey,
    InvalidVehicleKeyError,
    MatchResultError,
    MatchResultGate,
    answer_clock_probe,
    create_grant,
    create_revocation,
    parse_vehicle_key,
)
from shared_proto.imu.grid import SAMPLE_PERIOD_NS, UniformImuSeries
from rendezvous.v1 import booking_pb2, clock_pb2, common_pb2, consent_pb2, imu_pb2, match_pb2
from shared_proto import contract
from shared_proto.booking import ticket_to_text
from shared_proto.sealing import BatchSealer, SealError, open_grant, open_sealed, open_sealed_batch, pad_batch, seal_bytes
from shared_proto.vectors import load

from vehicle_sdk.receiver.core import ReceiverCore
from vehicle_sdk.vehicle_keys import VehicleKeys

from .conftest import Vehicle
from .wire import BOOKING, batch_key, booked_grant, opened_grant, sealed_result, ticket_for

RIDE = "ride-Zq8"
SECOND_NS = 1_000_000_000


def test_grant_is_signed_sealed_and_holds_what_was_chosen(vehicle):
    device = DeviceKey.generate()
    ticket = ticket_for(device, RIDE, vehicle)
    grant = create_grant(device, RIDE, vehicle.text, ticket, fields=["acceleration"], validity_minutes=5, now_utc_ns=10**18)
    message = consent_pb2.ConsentMessage.FromString(grant.consent_message())
    assert message.WhichOneof("body") == "sealed_grant"
    signed = opened_grant(vehicle, grant.consent_message(), RIDE, grant.grant_id)
    assert signed == grant.signed_grant
    Ed25519PublicKey.from_public_bytes(device.public_bytes).verify(
        signed.signature, contract.signing_input(contract.GRANT_CONTEXT, signed.grant)
    )
    inner = consent_pb2.ConsentGrant.FromString(signed.grant)
    assert inner.ride_id == RIDE and len(inner.grant_id) == 16 and inner.grant_id == grant.grant_id
    assert inner.rider_public_key_ed25519 == device.public_bytes
    assert list(inner.fields) == [common_pb2.IMU_FIELD_ACCELERATION]
    assert inner.not_after_utc_ns - inner.not_before_utc_ns == 5 * 60 * SECOND_NS
    assert inner.purpose == consent_pb2.PURPOSE_RENDEZVOUS
    assert inner.vehicle == vehicle.public
    assert inner.ticket == ticket
    assert inner.batch_key == grant.batch_key and len(grant.batch_key) == contract.BATCH_KEY_BYTES
    assert grant.is_valid_at(10**18 + 1) and not grant.is_valid_at(10**18 + 6 * 60 * SECOND_NS)
    assert "batch_key" not in repr(grant) and grant.batch_key.hex() not in repr(grant)


def test_the_ticket_may_be_given_as_text(vehicle):
    device = DeviceKey.generate()
    ticket = ticket_for(device, RIDE, vehicle)
    grant = create_grant(device, RIDE, vehicle.text, ticket_to_text(ticket))
    assert consent_pb2.ConsentGrant.FromString(grant.signed_grant.grant).ticket == ticket


REFUSED_TICKETS = {
    "another ride key": lambda device, vehicle: ticket_for(DeviceKey.generate(), RIDE, vehicle),
    "another ride": lambda device, vehicle: ticket_for(device, "ride-other", vehicle),
    "another vehicle": lambda device, vehicle: ticket_for(device, RIDE, Vehicle.generate("vehicle-9")),
    "no ticket inside": lambda device, vehicle: booking_pb2.SignedRideTicket(ticket=b"\xff\xff", signature=bytes(64)),
    "garbage text": lambda device, vehicle: "rdzv-ticket-v1:AAAA",
    "not ticket text": lambda device, vehicle: "hello",
}


@pytest.mark.parametrize("case", sorted(REFUSED_TICKETS))
def test_create_grant_refuses_a_ticket_for_another_key_ride_or_vehicle(vehicle, case):
    device = DeviceKey.generate()
    with pytest.raises(ConsentError):
        create_grant(device, RIDE, vehicle.text, REFUSED_TICKETS[case](device, vehicle))


def test_only_the_granted_vehicle_opens_the_grant_and_the_batches(vehicle):
    grant = booked_grant(vehicle, RIDE)
    sealed = consent_pb2.ConsentMessage.FromString(grant.consent_message()).sealed_grant
    for private, ride, grant_id in [(X25519PrivateKey.generate(), RIDE, grant.grant_id), (vehicle.encryption_private, "ride-other", grant.grant_id),
                                    (vehicle.encryption_private, RIDE, bytes(16))]:
        with pytest.raises(SealError):
            open_grant(sealed, private, ride, grant_id)
    key = batch_key(vehicle, grant)
    batch = BatchSealer(grant.batch_key, grant.ride_id, grant.grant_id).seal(imu_pb2.ImuBatch(sequence=7, sample_count=1))
    assert len(batch.nonce) == 12
    assert open_sealed_batch(batch.SerializeToString(), key, RIDE).sequence == 7
    with pytest.raises(SealError):
        open_sealed_batch(batch, bytes(32), RIDE)
    with pytest.raises(SealError):
        open_sealed_batch(batch, key, "another-ride")
    replayed = imu_pb2.SealedBatch()
    replayed.CopyFrom(batch)
    replayed.sequence = 8  # moved to another sequence: the AAD no longer matches
    with pytest.raises(SealError):
        open_sealed_batch(replayed, key, RIDE)
    with pytest.raises(SealError):
        open_sealed_batch(b"\x00garbage", key, RIDE)


def test_nonces_batch_keys_and_grant_ids_are_fresh(vehicle):
    grant = booked_grant(vehicle, RIDE)
    sealer = BatchSealer(grant.batch_key, grant.ride_id, grant.grant_id)
    nonces = {sealer.seal(imu_pb2.ImuBatch(sequence=i)).nonce for i in range(200)}
    assert len(nonces) == 200
    others = [booked_grant(vehicle, RIDE) for _ in range(5)]
    assert len({g.batch_key for g in [grant, *others]}) == len({g.grant_id for g in [grant, *others]}) == 6


@pytest.mark.parametrize("minutes", [0, -1, 31, float("nan")])
def test_validity_must_be_minutes_not_hours(vehicle, minutes):
    with pytest.raises(ConsentError):
        booked_grant(vehicle, RIDE, validity_minutes=minutes)


def test_bad_fields_and_ride_ids(vehicle):
    with pytest.raises(ConsentError):
        booked_grant(vehicle, RIDE, fields=[])
    with pytest.raises(ConsentError):
        booked_grant(vehicle, RIDE, fields=["location"])
    device = DeviceKey.generate()
    with pytest.raises(ConsentError):
        create_grant(device, "ride/../x", vehicle.text, ticket_for(device, RIDE, vehicle))


@pytest.mark.parametrize("text", ["", "hello", "rdzv-vehicle-v1:!!!", "rdzv-vehicle-v1:AAAA", 42])
def test_a_vehicle_key_that_is_not_a_key_is_a_typed_error(text):
    with pytest.raises(InvalidVehicleKeyError):
        parse_vehicle_key(text)


def test_revocation_is_sealed_under_the_grant_key_and_signed_by_the_ride_key(vehicle):
    device = DeviceKey.generate()
    grant = booked_grant(vehicle, RIDE, device)
    message = consent_pb2.ConsentMessage.FromString(create_revocation(device, grant))
    assert message.WhichOneof("body") == "sealed_revocation"
    key = batch_key(vehicle, grant)
    signed = consent_pb2.SignedRevocation.FromString(
        open_sealed(contract.SEAL_REVOCATION, key, RIDE, grant.grant_id, message.sealed_revocation)
    )
    Ed25519PublicKey.from_public_bytes(device.public_bytes).verify(
        signed.signature, contract.signing_input(contract.REVOCATION_CONTEXT, signed.revocation)
    )
    revocation = consent_pb2.Revocation.FromString(signed.revocation)
    assert revocation.grant_id == grant.grant_id and revocation.ride_id == RIDE
    assert abs(revocation.revoked_utc_ns - time.time_ns()) < 10 * SECOND_NS
    other = booked_grant(vehicle, RIDE)
    with pytest.raises(SealError):  # another grant's key, or the revocation taken for another kind
        open_sealed(contract.SEAL_REVOCATION, other.batch_key, RIDE, grant.grant_id, message.sealed_revocation)
    with pytest.raises(SealError):
        open_sealed(contract.SEAL_MATCH, key, RIDE, grant.grant_id, message.sealed_revocation)
    with pytest.raises(ConsentError):
        create_revocation(DeviceKey.generate(), grant)


def test_device_key_round_trips_through_bytes_text_and_its_file(tmp_path):
    device = DeviceKey.generate()
    assert DeviceKey.from_private_bytes(device.private_bytes()).public_bytes == device.public_bytes
    assert base64.urlsafe_b64decode(device.public_text + "=") == device.public_bytes and "=" not in device.public_text
    path = tmp_path / "ride.key"
    device.save(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert DeviceKey.load(path).public_bytes == device.public_bytes
    assert device.private_bytes().hex() not in repr(device)
    with pytest.raises(ConsentError):
        device.save(path)  # never replaces a key
    with pytest.raises(ConsentError):
        DeviceKey.from_private_bytes(b"short")
    for content in ("not json", '{"format": "other"}', '{"format": "rendezvous-ride-key/1"}',
                    '{"format": "rendezvous-ride-key/1", "ed25519_private": "AAAA"}'):
        bad = tmp_path / "bad.key"
        bad.write_text(content)
        with pytest.raises(ConsentError):
            DeviceKey.load(bad)
    with pytest.raises(ConsentError):
        DeviceKey.load(tmp_path / "missing.key")


# -- padding -----------------------------------------------------------------------------------
def _series(count: int, seed: int, spread: float) -> UniformImuSeries:
    rng = np.random.default_rng(seed)
    gap = rng.random(count) < 0.05
    return UniformImuSeries(179_600_000_000 * SAMPLE_PERIOD_NS, SAMPLE_PERIOD_NS, np.cumsum(rng.normal(0, spread, (count, 3)), axis=0),
                            np.cumsum(rng.normal(0, spread / 2, (count, 3)), axis=0), gap, 1500)


def test_every_batch_size_below_the_last_bucket_pads_to_the_smallest_padded_size_that_fits_it_or_the_next():
    """Exact sizes through gap_mask lengths, from the smallest batch to past the second-largest padded size.

    The next size is taken only where the gap cannot be filled by one padding field (1 tag byte, varint
    length, zeros): 1 byte, or a varint length boundary."""
    wrong = {}
    for length in range(contract.PADDED_BATCH_BYTES[-2] + 1):
        batch = imu_pb2.ImuBatch(sequence=1, sample_count=1, gap_mask=bytes(length))
        size, smallest = batch.ByteSize(), contract.padded_batch_bytes(batch.ByteSize())
        if len(pad_batch(batch)) not in (smallest, contract.padded_batch_bytes(smallest + 1)):
            wrong[size] = len(pad_batch(batch))
    assert wrong == {}


def test_a_batch_two_bytes_below_a_padded_size_is_padded():
    batch = imu_pb2.ImuBatch(sequence=1, sample_count=1)
    batch.gap_mask = bytes(contract.PADDED_BATCH_BYTES[0] - 2 - batch.ByteSize() - 3)
    assert batch.ByteSize() == contract.PADDED_BATCH_BYTES[0] - 2
    assert len(pad_batch(batch)) in contract.PADDED_BATCH_BYTES


@pytest.mark.parametrize("count", [1, 2, 5, 10, 20, 40, 100, 250, 500, 1000])
@pytest.mark.parametrize("spread", [0.001, 0.05, 3.0])
def test_real_batches_pad_to_a_padded_size_of_zeros_that_the_decoder_ignores(count, spread):
    batch, _ = encode_batch(_series(count, count, spread), 40)
    padded_bytes = pad_batch(batch)
    assert len(padded_bytes) in contract.PADDED_BATCH_BYTES and len(padded_bytes) >= batch.ByteSize()
    padded = imu_pb2.ImuBatch.FromString(padded_bytes)
    assert padded.padding == bytes(len(padded.padding))
    plain, with_padding = decode_batch(batch), decode_batch(padded_bytes)
    assert with_padding.sequence == plain.sequence and with_padding.start_utc_ns == plain.start_utc_ns
    assert np.array_equal(with_padding.acceleration_mps2, plain.acceleration_mps2)
    assert np.array_equal(with_padding.rotation_rate_radps, plain.rotation_rate_radps)
    assert np.array_equal(with_padding.gap, plain.gap)


def test_padding_replaces_any_given_padding_by_zeros_and_leaves_the_batch_alone():
    batch, _ = encode_batch(_series(20, 1, 0.05), 20)
    batch.padding = b"\x01" * 50
    before = batch.SerializeToString()
    padded = imu_pb2.ImuBatch.FromString(pad_batch(batch))
    assert set(padded.padding) == {0} and batch.SerializeToString() == before
    assert pad_batch(padded) == pad_batch(batch)


def test_padding_matches_the_golden_vector():
    by_name = {vector.name: vector for vector in load()}
    assert pad_batch(by_name["imu_batch"].decoded()) == by_name["imu_batch_padded"].encoded


def test_sealed_batches_of_every_length_take_one_of_a_few_sizes(vehicle):
    grant = booked_grant(vehicle, RIDE, now_utc_ns=179_600_000_000 * SAMPLE_PERIOD_NS)
    sealer, batcher = BatchSealer(grant.batch_key, grant.ride_id, grant.grant_id), Batcher(grant.not_before_utc_ns, grant.fields)
    batches = batcher.push(_series(2000, 3, 0.05)) + batcher.flush()
    sizes = {len(sealer.seal(batch).ciphertext) - contract.TAG_BYTES for batch in batches}
    assert sizes <= set(contract.PADDED_BATCH_BYTES) and len(sizes) <= 2
    opened = open_sealed_batch(sealer.seal(batches[0]), batch_key(vehicle, grant), RIDE)
    assert opened.padding and opened.ByteSize() in contract.PADDED_BATCH_BYTES


# -- match results -------------------------------------------------------------------------------
def test_a_fresh_result_is_accepted_and_an_equal_or_lower_sequence_is_stale(vehicle):
    grant = booked_grant(vehicle, RIDE)
    gate = MatchResultGate(grant)
    assert gate.accept(sealed_result(vehicle, grant, sequence=10)).track_id == 3
    for sequence in (10, 9, 0):
        with pytest.raises(MatchResultError, match="stale"):
            gate.accept(sealed_result(vehicle, grant, sequence=sequence, track_id=4))
    assert gate.accept(sealed_result(vehicle, grant, sequence=11, track_id=5)).track_id == 5
    assert gate.last_sequence == 11


def test_a_replayed_genuine_result_is_refused(vehicle):
    grant = booked_grant(vehicle, RIDE)
    gate = MatchResultGate(grant)
    captured = sealed_result(vehicle, grant, sequence=1_796_000_000_000_000)
    assert gate.accept(captured).decision == match_pb2.DECISION_MATCH
    with pytest.raises(MatchResultError, match="stale"):
        gate.accept(captured)
    # A new gate (the app restarted for a new grant) does not take another grant's capture either.
    with pytest.raises(MatchResultError, match="unsealed"):
        MatchResultGate(booked_grant(vehicle, RIDE)).accept(captured)


def test_results_not_for_this_grant_from_this_vehicle_are_refused_with_their_reason(vehicle):
    grant = booked_grant(vehicle, RIDE)
    other = booked_grant(vehicle, RIDE)
    tolerance = MatchResultGate(grant).clock_tolerance_ns
    signed_garbage = seal_bytes(contract.SEAL_MATCH, grant.batch_key, RIDE, grant.grant_id, b"\xff\xff\xff")
    cases = [
        ("unsealed", sealed_result(vehicle, grant, seal_key=bytes(32))),
        ("unsealed", sealed_result(vehicle, other)),  # another grant's result under its own key
        ("unsealed", seal_bytes(contract.SEAL_CLOCK_REPLY, grant.batch_key, RIDE, grant.grant_id, b"")),
        ("unsealed", b"not a message"),
        ("unsealed", b"\x00" * (contract.MAX_MESSAGE_BYTES + 1)),
        ("malformed", signed_garbage),
        ("bad_signature", sealed_result(vehicle, grant, signer=Vehicle.generate(vehicle.public.vehicle_id))),
        ("other_grant", sealed_result(vehicle, grant, grant_id=other.grant_id)),
        ("other_ride_or_vehicle", sealed_result(vehicle, grant, ride_id="ride-other")),
        ("other_ride_or_vehicle", sealed_result(vehicle, grant, vehicle_id="vehicle-9")),
        ("outside_grant", sealed_result(vehicle, grant, window_end_utc_ns=grant.not_before_utc_ns - tolerance - 1)),
        ("outside_grant", sealed_result(vehicle, grant, window_end_utc_ns=grant.not_after_utc_ns + tolerance + 1)),
    ]
    gate = MatchResultGate(grant)
    for reason, payload in cases:
        with pytest.raises(MatchResultError) as error:
            gate.accept(payload)
        assert str(error.value) == reason
    # Nothing refused moved the gate: a result of sequence 1 is still fresh.
    assert gate.last_sequence is None and gate.accept(sealed_result(vehicle, grant, sequence=1)).sequence == 1
    assert gate.accept(sealed_result(vehicle, grant, sequence=2, window_end_utc_ns=grant.not_after_utc_ns + tolerance)).sequence == 2


# -- clock probes --------------------------------------------------------------------------------
def _probe(grant, *, key: bytes | None = None, kind: bytes = contract.SEAL_CLOCK_PROBE, challenge: bytes = bytes(range(16)),
           grant_id: bytes | None = None) -> bytes:
    probe = clock_pb2.ClockProbe(probe_id=77, vehicle_send_utc_ns=123, challenge=challenge).SerializeToString()
    return seal_bytes(kind, key or grant.batch_key, grant.ride_id, grant_id or grant.grant_id, probe)


def test_a_sealed_probe_is_answered_with_a_sealed_reply_echoing_its_challenge(vehicle):
    grant = booked_grant(vehicle, RIDE)
    challenge = bytes(range(100, 116))
    reply_bytes = answer_clock_probe(grant, _probe(grant, challenge=challenge), 1_000, 1_250)
    key = batch_key(vehicle, grant)
    reply = clock_pb2.ClockReply.FromString(open_sealed(contract.SEAL_CLOCK_REPLY, key, RIDE, grant.grant_id, reply_bytes))
    assert (reply.probe_id, reply.vehicle_send_utc_ns, reply.challenge) == (77, 123, challenge)
    assert (reply.phone_receive_utc_ns, reply.phone_send_utc_ns) == (1_000, 1_250)
    with pytest.raises(SealError):  # a reply never passes for a probe
        open_sealed(contract.SEAL_CLOCK_PROBE, key, RIDE, grant.grant_id, reply_bytes)


def test_only_probes_sealed_under_the_grant_key_are_answered(vehicle):
    grant = booked_grant(vehicle, RIDE)
    other = booked_grant(vehicle, RIDE)
    refused = {
        "another key": _probe(grant, key=bytes(32)),
        "another grant's probe": _probe(other),
        "sealed for another grant id": _probe(grant, grant_id=other.grant_id),
        "a reflected reply": _probe(grant, kind=contract.SEAL_CLOCK_REPLY),
        "no challenge": _probe(grant, challenge=b""),
        "short challenge": _probe(grant, challenge=bytes(8)),
        "an unsealed probe": clock_pb2.ClockProbe(probe_id=1, challenge=bytes(16)).SerializeToString(),
        "garbage": b"\xff\xff\xff",
        "oversized": b"\x00" * (contract.MAX_MESSAGE_BYTES + 1),
    }
    answered = []
    for case, payload in refused.items():
        try:
            answer_clock_probe(grant, payload, 1, 2)
            answered.append(case)
        except ConsentError:
            pass
    assert answered == []


def test_what_the_vehicle_sdk_sends_passes_the_phones_checks_across_a_vehicle_restart(vehicle_keys):
    """Genuine results and probes, made by the vehicle SDK's core for a grant it accepted."""
    device = DeviceKey.generate()
    now = time.time_ns()
    ticket = BOOKING.issue(RIDE, device.public_bytes, vehicle_keys.vehicle_id, now_utc_ns=now)
    grant = create_grant(device, RIDE, vehicle_keys.public_text, ticket, now_utc_ns=now)
    gate = MatchResultGate(grant)
    sequences = []
    for restart in range(2):
        core = ReceiverCore(vehicle_keys, [BOOKING.public_key])
        core.follow(RIDE)
        assert core.handle_consent(RIDE, grant.grant_id.hex(), grant.consent_message(), now + restart) == "granted"
        result = match_pb2.MatchResult(ride_id=RIDE, grant_id=grant.grant_id, decision=match_pb2.DECISION_MATCH, track_id=8,
                                       window_start_utc_ns=now, window_end_utc_ns=now + SECOND_NS)
        completed, payload = core.next_result(result, now + (restart + 1) * SECOND_NS, final=False)
        assert gate.accept(payload) == completed
        sequences.append(completed.sequence)
        with pytest.raises(MatchResultError, match="stale"):
            gate.accept(payload)
        probe, sent = core.clock_probe(RIDE, grant.grant_id.hex(), 5, now)
        assert core.handle_clock_reply(answer_clock_probe(grant, probe, now + 10, now + 20), sent, now + 40)
        assert core.clock_offset(RIDE, grant.grant_id) is not None
    assert sequences[1] > sequences[0]


@pytest.fixture(scope="module")
def vehicle_keys() -> VehicleKeys:
    return VehicleKeys.generate("vehicle-7")


def test_a_grant_never_outlives_the_ticket_and_an_expired_ticket_makes_none(vehicle):
    key = DeviceKey.generate()
    now = time.time_ns()
    ticket = BOOKING.issue(RIDE, key.public_bytes, vehicle.public.vehicle_id, validity_minutes=2, now_utc_ns=now)
    grant = create_grant(key, RIDE, vehicle.text, ticket, validity_minutes=10, now_utc_ns=now)
    assert grant.not_after_utc_ns == now + 2 * 60 * 10**9
    assert consent_pb2.ConsentGrant.FromString(grant.signed_grant.grant).not_after_utc_ns == grant.not_after_utc_ns
    with pytest.raises(ConsentError, match="expired"):
        create_grant(key, RIDE, vehicle.text, ticket, now_utc_ns=now + 3 * 60 * 10**9)
