"""ReceiverCore: the issue's security list, each refused and counted while a valid stream goes on,
and retention, looking into the buffers after each event."""

import numpy as np
import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from shared_proto.batch import encode_batch, sequence_of
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305
from rendezvous.v1 import clock_pb2, common_pb2, imu_pb2, match_pb2
from shared_proto.booking import BookingKey
from shared_proto.contract import MAX_MESSAGE_BYTES, SEAL_CLOCK_PROBE, SEAL_CLOCK_REPLY, SEAL_MATCH
from shared_proto.sealing import open_sealed, seal_bytes

from vehicle_sdk.receiver.core import CoreLimits, DeletionReason, ReceiverCore, parse_key
from vehicle_sdk.receiver.tombstones import TombstoneStore

RIDE = "ride-A"


@pytest.fixture
def setup(wire, vehicle):
    deleted = []
    core = ReceiverCore(
        vehicle,
        wire.BOOKING_KEYS,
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
    unbooked = wire.make_grant(vehicle.public_key, ticket=None)
    self_booked = wire.make_grant(vehicle.public_key, ticket_signer=BookingKey.generate("outsider"))
    other_ride_ticket = wire.make_grant(vehicle.public_key, ticket_ride_id="ride-B")
    borrowed = wire.make_grant(vehicle.public_key)
    stolen_ticket = wire.make_grant(vehicle.public_key, ticket=borrowed.ticket)
    return accel_only, [
        ("forged signature", "grant", forged.hex, lambda last: forged.consent_message, "forged_signature"),
        ("minted grant without a ticket", "grant", unbooked.hex, lambda last: unbooked.consent_message, "unbooked"),
        ("ticket signed by a key not the booking's", "grant", self_booked.hex, lambda last: self_booked.consent_message, "unbooked"),
        ("ticket for another ride", "grant", other_ride_ticket.hex, lambda last: other_ride_ticket.consent_message, "unbooked"),
        ("a rider's ticket carried by another key", "grant", stolen_ticket.hex, lambda last: stolen_ticket.consent_message, "unbooked"),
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
        ("grant replayed under another key", "grant", "00" * 16, lambda last: good.consent_message, "foreign"),
        ("grant under a key that names no grant", "grant", "zz", lambda last: good.consent_message, "bad_key"),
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
    unsealed = good.revocation(seal_key=ChaCha20Poly1305.generate_key())
    assert core.handle_consent(RIDE, good.hex, unsealed, now) is None and _held(core, good) == 10
    assert core.handle_consent(RIDE, good.hex, good.revocation(), now) == "revoked"
    assert _held(core, good) == 0 and core.grants() == [] and deleted == [(good.grant_id, DeletionReason.REVOKED)]
    assert core.imu_window(RIDE, good.grant_id, now, now + wire.SECOND_NS) is None
    assert not core.handle_batch(RIDE, good.hex, good.batch(10), now)
    assert core.handle_consent(RIDE, good.hex, good.consent_message, now) is None
    assert core.rejections.counts() == {"forged_signature": 1, "tampered": 1, "revoked": 2}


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
    result, _ = core.next_result(match_pb2.MatchResult(ride_id=RIDE, grant_id=good.grant_id), now, final=True)
    assert result.sequence == now // 1000 and result.vehicle_id == core.vehicle.vehicle_id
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


def _answer(good, payload: bytes, offset_ns: int, reply_after_ns: int = 100_000, **override) -> bytes:
    """The grant's phone answering a sealed probe with its clock ``offset_ns`` ahead (``override`` bends the reply)."""
    probe = clock_pb2.ClockProbe.FromString(open_sealed(SEAL_CLOCK_PROBE, good.batch_key, RIDE, good.grant_id, payload))
    fields = dict(probe_id=probe.probe_id, vehicle_send_utc_ns=probe.vehicle_send_utc_ns,
                  phone_receive_utc_ns=probe.vehicle_send_utc_ns + offset_ns + reply_after_ns,
                  phone_send_utc_ns=probe.vehicle_send_utc_ns + offset_ns + reply_after_ns + 50_000,
                  challenge=probe.challenge)
    fields.update(override)
    reply = clock_pb2.ClockReply(**fields).SerializeToString()
    return seal_bytes(SEAL_CLOCK_REPLY, good.batch_key, RIDE, good.grant_id, reply)


def test_the_window_is_mapped_through_the_clock_offset(setup, wire):
    core, good, now, _ = setup
    for first in range(0, 600, 10):
        core.handle_batch(RIDE, good.hex, good.batch(first), now)
    t0_phone = good.not_before_utc_ns + 50 * wire.PERIOD_NS
    offset = 23_000_000  # the phone's clock runs 23 ms ahead of the vehicle's
    payload, sent = core.clock_probe(RIDE, good.hex, 1, now)
    assert core.handle_clock_reply(_answer(good, payload, offset), sent, now + 250_000)
    clock = core.clock_offset(RIDE, good.grant_id)
    assert abs(clock.offset_ns - offset) <= clock.uncertainty_ns
    received = core.imu_window(RIDE, good.grant_id, t0_phone - offset, t0_phone - offset + 4_490_000_000)
    assert received.clock.offset_ns == offset
    window = received.window
    assert window.samples.shape == (450, 6) and not window.is_gap.any()
    first_sent = good.series(50, 1)
    np.testing.assert_allclose(window.samples[0, :3], first_sent.acceleration_mps2[0], atol=0.0011)


def test_reset_clock_forgets_the_exchanges(setup):
    core, good, now, _ = setup
    payload, sent = core.clock_probe(RIDE, good.hex, 1, now)
    assert core.handle_clock_reply(_answer(good, payload, 0, reply_after_ns=5), sent, now + 200_000)
    core.reset_clock(RIDE, good.grant_id)
    assert core.clock_offset(RIDE, good.grant_id) is None


def test_clock_replies_not_sealed_by_the_phone_or_not_echoing_the_probe_are_refused(setup, wire):
    core, good, now, _ = setup
    payload, sent = core.clock_probe(RIDE, good.hex, 5, now)
    forger = wire.make_grant(core.vehicle.public_key)  # knows the probe's bytes, not the grant's key
    forged = _answer(good, payload, 3 * wire.SECOND_NS)
    forged_by_stranger = seal_bytes(SEAL_CLOCK_REPLY, forger.batch_key, RIDE, good.grant_id, b"\x08\x05")
    replayed = _answer(good, payload, 0, challenge=b"\x00" * 16)
    renumbered = _answer(good, payload, 0, probe_id=6)
    reflected = payload  # the vehicle's own sealed probe sent back
    for reply in (forged_by_stranger, replayed, renumbered, reflected, b"\xff\xff"):
        assert not core.handle_clock_reply(reply, sent, now + 200_000)
    assert core.rejections.counts() == {"bad_clock_reply": 5}
    assert core.clock_offset(RIDE, good.grant_id) is None
    assert core.handle_clock_reply(forged, sent, now + 200_000)  # the real phone's word, whatever its offset


def test_a_probe_is_sealed_under_the_grant_key_with_a_fresh_challenge(setup):
    core, good, now, _ = setup
    first, _ = core.clock_probe(RIDE, good.hex, 1, now)
    second, _ = core.clock_probe(RIDE, good.hex, 1, now)
    probes = [clock_pb2.ClockProbe.FromString(open_sealed(SEAL_CLOCK_PROBE, good.batch_key, RIDE, good.grant_id, p))
              for p in (first, second)]
    assert probes[0].challenge != probes[1].challenge and len(probes[0].challenge) == 16
    assert core.clock_probe(RIDE, "ab" * 16, 1, now) is None


def test_results_are_sealed_signed_and_increase_across_a_restart(setup, wire, vehicle):
    core, good, now, _ = setup
    first, payload = core.next_result(match_pb2.MatchResult(ride_id=RIDE, grant_id=good.grant_id), now, final=False)
    second, _ = core.next_result(match_pb2.MatchResult(ride_id=RIDE, grant_id=good.grant_id), now, final=False)
    signed = match_pb2.SignedMatchResult.FromString(open_sealed(SEAL_MATCH, good.batch_key, RIDE, good.grant_id, payload))
    assert match_pb2.MatchResult.FromString(signed.result) == first
    restarted = ReceiverCore(vehicle, wire.BOOKING_KEYS)
    restarted.follow(RIDE)
    assert restarted.handle_consent(RIDE, good.hex, good.consent_message, now + 10_000) == "granted"
    third, _ = restarted.next_result(match_pb2.MatchResult(ride_id=RIDE, grant_id=good.grant_id), now + 10_000, final=False)
    assert first.sequence < second.sequence < third.sequence


def test_grants_are_bounded_per_ride_and_in_total(wire, vehicle):
    core = ReceiverCore(vehicle, wire.BOOKING_KEYS, CoreLimits(max_grants_per_ride=2, max_grants_total=3))
    for ride in ("ride-A", "ride-B"):
        core.follow(ride)
    now = wire.NOW_UTC_NS + wire.SECOND_NS
    outcomes = [core.handle_consent(ride, g.hex, g.consent_message, now)
                for ride in ("ride-A", "ride-A", "ride-A", "ride-B", "ride-B")
                for g in [wire.make_grant(vehicle.public_key, ride)]]
    assert outcomes == ["granted", "granted", None, "granted", None]
    assert core.rejections.counts() == {"too_many_grants": 2} and len(core.grants()) == 3


def test_deletions_survive_a_restart_through_the_tombstone_store(wire, vehicle, tmp_path):
    now = wire.NOW_UTC_NS + wire.SECOND_NS
    revoked, completed, live = (wire.make_grant(vehicle.public_key) for _ in range(3))
    with TombstoneStore.open(tmp_path / "tombstones") as store:
        core = ReceiverCore(vehicle, wire.BOOKING_KEYS, tombstones=store)
        core.follow(RIDE)
        for grant in (revoked, completed, live):
            assert core.handle_consent(RIDE, grant.hex, grant.consent_message, now) == "granted"
        assert core.handle_consent(RIDE, revoked.hex, revoked.revocation(), now) == "revoked"
        core.next_result(match_pb2.MatchResult(ride_id=RIDE, grant_id=completed.grant_id), now, final=True)
        core.enforce_retention(now + 31 * wire.SECOND_NS)
    with TombstoneStore.open(tmp_path / "tombstones") as store:
        restarted = ReceiverCore(vehicle, wire.BOOKING_KEYS, tombstones=store)
        restarted.follow(RIDE)
        later = now + 40 * wire.SECOND_NS
        assert restarted.handle_consent(RIDE, revoked.hex, revoked.consent_message, later) is None
        assert restarted.handle_consent(RIDE, completed.hex, completed.consent_message, later) is None
        assert not restarted.handle_batch(RIDE, revoked.hex, revoked.batch(0), later)
        assert restarted.handle_consent(RIDE, live.hex, live.consent_message, later) == "granted"
        assert restarted.rejections.counts() == {"revoked": 2, "expired": 1}


@pytest.mark.parametrize(
    ("key", "parts"),
    [
        ("rendezvous/v1/ride/t1/imu/ab", ("t1", "imu", "ab")),
        ("rendezvous/v1/ride/r1/imu", None),
        ("other/v1/ride/r1/imu/ab", None),
        ("rendezvous/v1/ride/r1/imu/ab/c", None),
    ],
)
def test_parse_key(key, parts):
    parsed = parse_key(key)
    assert (parsed and (parsed.ride_tag, parsed.kind, parsed.item)) == parts


def test_a_revocation_seen_before_its_grant_refuses_the_grant_when_it_comes(wire, vehicle, tmp_path):
    """A vehicle that was away when the rider revoked learns of both from the phone's queryable, in either
    order: the grant is refused and remembered as revoked, also across a restart."""
    now = wire.NOW_UTC_NS + wire.SECOND_NS
    revoked = wire.make_grant(vehicle.public_key)
    with TombstoneStore.open(tmp_path / "tombstones") as store:
        core = ReceiverCore(vehicle, wire.BOOKING_KEYS, tombstones=store)
        core.follow(RIDE)
        assert core.handle_consent(RIDE, revoked.hex, revoked.revocation(), now) is None
        assert core.handle_consent(RIDE, revoked.hex, revoked.consent_message, now) is None
        assert core.grants() == [] and core.rejections.counts() == {"unknown_grant": 1, "revoked": 1}
    with TombstoneStore.open(tmp_path / "tombstones") as store:
        restarted = ReceiverCore(vehicle, wire.BOOKING_KEYS, tombstones=store)
        restarted.follow(RIDE)
        assert restarted.handle_consent(RIDE, revoked.hex, revoked.consent_message, now) is None
        assert restarted.rejections.counts() == {"revoked": 1}


def test_junk_revocations_under_a_grant_id_do_not_keep_the_grant_out(wire, vehicle):
    core = ReceiverCore(vehicle, wire.BOOKING_KEYS, CoreLimits(max_pending_revocations=2))
    core.follow(RIDE)
    now = wire.NOW_UTC_NS + wire.SECOND_NS
    good = wire.make_grant(vehicle.public_key)
    forged = good.revocation(signer=Ed25519PrivateKey.generate(), seal_key=ChaCha20Poly1305.generate_key())
    assert core.handle_consent(RIDE, good.hex, forged, now) is None
    strangers = [wire.make_grant(vehicle.public_key) for _ in range(3)]  # push the pending store past its bound
    for stranger in strangers:
        core.handle_consent(RIDE, stranger.hex, stranger.revocation(), now)
    assert core.handle_consent(RIDE, good.hex, good.consent_message, now) == "granted"


def test_one_rider_key_cannot_churn_grants_without_end(wire, vehicle):
    core = ReceiverCore(vehicle, wire.BOOKING_KEYS, CoreLimits(max_grants_per_rider=3))
    core.follow(RIDE)
    now = wire.NOW_UTC_NS + wire.SECOND_NS
    rider = Ed25519PrivateKey.generate()
    outcomes = []
    for _ in range(4):
        grant = wire.make_grant(vehicle.public_key, rider_key=rider)
        outcomes.append(core.handle_consent(RIDE, grant.hex, grant.consent_message, now))
        core.handle_consent(RIDE, grant.hex, grant.revocation(), now)
    assert outcomes == ["granted", "granted", "granted", None]
    assert core.rejections.counts().get("too_many_grants") == 1
    other = wire.make_grant(vehicle.public_key)
    assert core.handle_consent(RIDE, other.hex, other.consent_message, now) == "granted"
