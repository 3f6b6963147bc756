"""ReceiverCore: the issue's security list, each refused and counted while a valid stream goes on,
and retention, looking into the buffers after each event."""

import numpy as np
import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from phone_sdk.batch import encode_batch, sequence_of
from rendezvous.v1 import clock_pb2, common_pb2, imu_pb2, match_pb2
from shared_proto.contract import MAX_MESSAGE_BYTES

from vehicle_sdk.receiver.core import CoreLimits, DeletionReason, ReceiverCore, parse_key

RIDE = "ride-A"


@pytest.fixture
def setup(wire, vehicle):
    deleted = []
    core = ReceiverCore(
        vehicle,
        CoreLimits(reorder_tolerance_steps=100, retain_after_final_match_ns=10 * wire.SECOND_NS),
        on_deleted=lambda ride, grant_id, reason: deleted.append((grant_id, reason)),
    )
    core.follow(RIDE)
    good = wire.make_grant(vehicle.public_key)
    now = wire.NOW_UTC_NS + wire.SECOND_NS
    assert core.handle_consent(RIDE, good.hex, good.consent_message, now) == "granted"
    return core, good, now, deleted


def _held(core, grant):
    return len(core.buffered_samples(RIDE, grant.grant_id)[0])


def test_a_valid_stream_is_held_sample_by_sample(setup):
    core, good, now, _ = setup
    for first in (0, 10, 30, 20):  # one batch late, within tolerance
        assert core.handle_batch(RIDE, good.hex, good.batch(first), now)
    utc_ns, samples, is_gap = core.buffered_samples(RIDE, good.grant_id)
    expected = [good.series(first) for first in (0, 10, 20, 30)]
    assert list(utc_ns) == [t for s in expected for t in s.utc_ns()]
    sent = np.vstack([np.hstack([s.acceleration_mps2, s.rotation_rate_radps]) for s in expected])
    np.testing.assert_allclose(samples, sent, atol=0.0011)  # the codec's int16 quantisation
    assert not is_gap.any() and core.rejections.counts() == {}


def _bad_messages(wire, vehicle, other_vehicle, good):
    """(description, kind, grant hex, payload(last accepted first index), reason) for every attack of the issue."""
    def flipped(first):
        sealed = bytearray(good.batch(first))
        sealed[-3] ^= 0x40
        return bytes(sealed)

    def renumbered(first):
        sealed = imu_pb2.SealedBatch.FromString(good.batch(first))
        sealed.sequence += 2
        return sealed.SerializeToString()

    other_grant = wire.make_grant(other_vehicle.public_key)
    forged = wire.make_grant(vehicle.public_key, signer=Ed25519PrivateKey.generate())
    expired = wire.make_grant(vehicle.public_key, not_before_utc_ns=wire.NOW_UTC_NS - 3600 * wire.SECOND_NS)
    future = wire.make_grant(vehicle.public_key, not_before_utc_ns=wire.NOW_UTC_NS + 3600 * wire.SECOND_NS)
    accel_only = wire.make_grant(vehicle.public_key, fields=(common_pb2.IMU_FIELD_ACCELERATION,))
    return accel_only, [
        ("forged signature", "grant", forged.hex, lambda last: forged.consent_message, "forged_signature"),
        ("grant for another vehicle", "grant", other_grant.hex, lambda last: other_grant.consent_message, "foreign"),
        ("expired grant", "grant", expired.hex, lambda last: expired.consent_message, "expired"),
        ("not yet valid grant", "grant", future.hex, lambda last: future.consent_message, "not_yet_valid"),
        ("replayed sequence", "imu", good.hex, lambda last: good.batch(last), "replayed"),
        ("reordered beyond tolerance", "imu", good.hex, lambda last: good.batch(last - 200), "reordered_beyond_tolerance"),
        ("bit-flipped ciphertext", "imu", good.hex, lambda last: flipped(last - 5), "tampered"),
        ("sequence number renumbered", "imu", good.hex, lambda last: renumbered(last - 5), "tampered"),
        ("fields the grant does not cover", "imu", accel_only.hex, lambda last: accel_only.batch(0), "out_of_grant"),
        ("oversized batch", "imu", good.hex, lambda last: b"\x00" * (MAX_MESSAGE_BYTES + 1), "oversized"),
        ("oversized grant", "grant", good.hex, lambda last: b"\x00" * (MAX_MESSAGE_BYTES + 1), "oversized"),
        ("garbage batch", "imu", good.hex, lambda last: b"\xff\x00garbage", "garbage"),
        ("garbage consent", "grant", good.hex, lambda last: b"\xff\x00garbage", "garbage"),
        ("batch of another vehicle's grant", "imu", other_grant.hex, lambda last: other_grant.batch(0), "unknown_grant"),
        ("grant replayed under another key", "grant", "00" * 16, lambda last: good.consent_message, "bad_key"),
    ]


def test_each_attack_is_refused_and_counted_while_valid_traffic_continues(setup, wire, vehicle, other_vehicle):
    core, good, now, _ = setup
    accel_only, attacks = _bad_messages(wire, vehicle, other_vehicle, good)
    assert core.handle_consent(RIDE, accel_only.hex, accel_only.consent_message, now) == "granted"
    assert core.handle_batch(RIDE, good.hex, good.batch(0), now)
    assert core.handle_batch(RIDE, good.hex, good.batch(300), now)
    next_first = 310
    for description, kind, grant_hex, payload, reason in attacks:
        before = core.rejections.counts().get(reason, 0)
        handle = core.handle_batch if kind == "imu" else core.handle_consent
        assert not handle(RIDE, grant_hex, payload(next_first - 10), now), description
        assert core.rejections.counts().get(reason, 0) == before + 1, description
        assert core.handle_batch(RIDE, good.hex, good.batch(next_first), now), description
        next_first += 10
    assert _held(core, good) == 20 + 10 * len(attacks)
    assert len(core.grants(RIDE)) == 2


def test_sequences_that_disagree_are_refused_even_when_authentic(setup, wire):
    core, good, now, _ = setup
    series = good.series(40)
    inner, _ = encode_batch(series, sequence_of(series.start_utc_ns, good.not_before_utc_ns, wire.PERIOD_NS) + 10)
    assert not core.handle_batch(RIDE, good.hex, good.seal(inner, sequence=inner.sequence - 10), now)
    assert not core.handle_batch(RIDE, good.hex, good.seal(inner), now)
    assert core.rejections.counts() == {"tampered": 1, "sequence_mismatch": 1}


def test_batches_of_grants_not_held_are_never_opened(setup, wire, other_vehicle):
    core, _, now, _ = setup
    stranger = wire.make_grant(other_vehicle.public_key)
    # Not even a SealedBatch: were it parsed or decrypted, this would count as garbage or tampered.
    assert not core.handle_batch(RIDE, stranger.hex, b"\xff" * 100, now)
    assert not core.handle_batch("ride-not-followed", stranger.hex, b"\xff" * 100, now)
    assert core.rejections.counts() == {"unknown_grant": 2}


def test_history_repeats_are_not_counted_as_replays(setup):
    core, good, now, _ = setup
    assert core.handle_batch(RIDE, good.hex, good.batch(0), now)
    assert not core.handle_batch(RIDE, good.hex, good.batch(0), now, from_history=True)
    assert core.rejections.counts() == {} and core.history_duplicates == 1


def test_revocation_deletes_the_buffer_and_refuses_the_grant_again(setup, wire):
    core, good, now, deleted = setup
    core.handle_batch(RIDE, good.hex, good.batch(0), now)
    assert _held(core, good) == 10
    forged = good.revocation(signer=Ed25519PrivateKey.generate())
    assert core.handle_consent(RIDE, good.hex, forged, now) is None and _held(core, good) == 10
    assert core.handle_consent(RIDE, good.hex, good.revocation(), now) == "revoked"
    assert _held(core, good) == 0 and core.grants() == [] and deleted == [(good.grant_id, DeletionReason.REVOKED)]
    assert core.imu_window(RIDE, good.grant_id, now, now + wire.SECOND_NS) is None
    assert not core.handle_batch(RIDE, good.hex, good.batch(10), now)
    assert core.handle_consent(RIDE, good.hex, good.consent_message, now) is None
    assert core.rejections.counts() == {"forged_signature": 1, "revoked": 2}


def test_expiry_deletes_the_buffer(setup, wire):
    core, good, now, deleted = setup
    core.handle_batch(RIDE, good.hex, good.batch(0), now)
    assert core.enforce_retention(now) == [] and _held(core, good) == 10
    after = good.not_before_utc_ns + 11 * 60 * wire.SECOND_NS
    assert core.enforce_retention(after) == [(RIDE, good.grant_id, DeletionReason.EXPIRED)]
    assert _held(core, good) == 0 and deleted == [(good.grant_id, DeletionReason.EXPIRED)]


def test_a_batch_after_expiry_deletes_the_grant_at_once(setup, wire):
    core, good, _, deleted = setup
    after = good.not_before_utc_ns + 11 * 60 * wire.SECOND_NS
    assert not core.handle_batch(RIDE, good.hex, good.batch(0), after)
    assert deleted == [(good.grant_id, DeletionReason.EXPIRED)] and core.rejections.counts() == {"expired": 1}


def test_final_match_deletes_after_the_configured_time(setup, wire):
    core, good, now, deleted = setup
    core.handle_batch(RIDE, good.hex, good.batch(0), now)
    result = core.next_result(match_pb2.MatchResult(ride_id=RIDE, grant_id=good.grant_id), now, final=True)
    assert result.sequence == 0 and result.vehicle_id == core.vehicle.vehicle_id
    core.enforce_retention(now + 9 * wire.SECOND_NS)
    assert _held(core, good) == 10
    core.enforce_retention(now + 10 * wire.SECOND_NS)
    assert _held(core, good) == 0 and deleted == [(good.grant_id, DeletionReason.RENDEZVOUS_COMPLETE)]
    with pytest.raises(KeyError):
        core.next_result(match_pb2.MatchResult(ride_id=RIDE, grant_id=good.grant_id), now, final=False)


def test_unfollow_deletes_the_ride(setup):
    core, good, now, deleted = setup
    core.handle_batch(RIDE, good.hex, good.batch(0), now)
    core.unfollow(RIDE)
    assert core.rides() == [] and _held(core, good) == 0 and deleted[0][1] == DeletionReason.UNFOLLOWED


def test_the_window_is_mapped_through_the_clock_offset(setup, wire):
    core, good, now, _ = setup
    for first in range(0, 600, 10):
        core.handle_batch(RIDE, good.hex, good.batch(first), now)
    t0_phone = good.not_before_utc_ns + 50 * wire.PERIOD_NS
    offset = 23_000_000  # the phone's clock runs 23 ms ahead of the vehicle's
    probe = clock_pb2.ClockProbe(probe_id=1, vehicle_send_utc_ns=now)
    reply = clock_pb2.ClockReply(
        probe_id=1, vehicle_send_utc_ns=now, phone_receive_utc_ns=now + offset + 100_000,
        phone_send_utc_ns=now + offset + 150_000,
    ).SerializeToString()
    assert core.handle_clock_reply(RIDE, reply, probe, now + 250_000)
    assert abs(core.clock_offset(RIDE).offset_ns - offset) <= core.clock_offset(RIDE).uncertainty_ns
    received = core.imu_window(RIDE, good.grant_id, t0_phone - offset, t0_phone - offset + 4_490_000_000)
    assert received.clock.offset_ns == offset
    window = received.window
    assert window.samples.shape == (450, 6) and not window.is_gap.any()
    first_sent = good.series(50, 1)
    np.testing.assert_allclose(window.samples[0, :3], first_sent.acceleration_mps2[0], atol=0.0011)


def test_reset_clock_forgets_the_exchanges(setup):
    core, _, now, _ = setup
    probe = clock_pb2.ClockProbe(probe_id=1, vehicle_send_utc_ns=now)
    reply = clock_pb2.ClockReply(probe_id=1, vehicle_send_utc_ns=now, phone_receive_utc_ns=now + 5,
                                 phone_send_utc_ns=now + 6).SerializeToString()
    assert core.handle_clock_reply(RIDE, reply, probe, now + 10)
    core.reset_clock(RIDE)
    assert core.clock_offset(RIDE) is None


def test_clock_replies_that_do_not_echo_the_probe_are_refused(setup):
    core, _, now, _ = setup
    probe = clock_pb2.ClockProbe(probe_id=5, vehicle_send_utc_ns=now)
    wrong = clock_pb2.ClockReply(probe_id=6, vehicle_send_utc_ns=now).SerializeToString()
    assert not core.handle_clock_reply(RIDE, wrong, probe, now)
    assert not core.handle_clock_reply(RIDE, b"\xff\xff", probe, now)
    assert core.rejections.counts() == {"bad_clock_reply": 1, "garbage": 1}


@pytest.mark.parametrize(
    ("key", "parts"),
    [
        ("rendezvous/v1/ride/r1/imu/ab", ("r1", "imu", "ab")),
        ("rendezvous/v1/ride/r1/imu", None),
        ("other/v1/ride/r1/imu/ab", None),
        ("rendezvous/v1/ride/r1/imu/ab/c", None),
    ],
)
def test_parse_key(key, parts):
    parsed = parse_key(key)
    assert (parsed and (parsed.ride_id, parsed.kind, parsed.item)) == parts
