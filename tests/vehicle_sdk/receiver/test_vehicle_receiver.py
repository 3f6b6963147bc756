"""VehicleReceiver over real Zenoh on loopback, against a phone side built from the protocol by hand
in the same process (the two-process test with phone_sdk is test_two_processes.py)."""

import logging
import time

import pytest
import zenoh
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey
from rendezvous.v1 import clock_pb2, match_pb2
from shared_proto.contract import (
    MATCH_CONTEXT,
    MAX_MESSAGE_BYTES,
    SEAL_CLOCK_PROBE,
    SEAL_CLOCK_REPLY,
    SEAL_MATCH,
    signing_input,
)
from shared_proto.grant_id import GrantId
from shared_proto.keys import (
    PREFIX,
    clock_key,
    grant_key,
    imu_key,
    match_key,
    phone_alive_key,
    ride_tag,
)
from shared_proto.sealing import SealError, open_sealed, seal_bytes

from vehicle_sdk.receiver import CoreLimits, VehicleReceiver, VehicleReceiverOptions

pytestmark = pytest.mark.slow
RIDE = "ride-zenoh"
PHONE_AHEAD_NS = 40_000_000
# Generous: the 2-core machine runs other people's tests beside these. Each poll ends as soon as it holds.
DEADLINE_S = 30.0


def _alive_key(item: str) -> str:
    """A liveliness key of the ride naming ``item`` (anything: phones choose, vehicles check)."""
    return f"{PREFIX}/{ride_tag(RIDE)}/alive/{item}"


class HandPhone:
    """The phone's Zenoh surface: grant queryable, clock queryable (sealed replies echoing the challenge),
    liveliness, batch publisher and history queryable, sealed match results received."""

    def __init__(self, session, grant, *, silent=False):
        self.session = session
        self.grant = grant
        self.published = []
        self.results = []
        self.clock_queries = 0
        # A silent phone takes queries and never answers (nor ends them): only Zenoh's timeout does.
        self.held_queries = [] if silent else None
        gid = grant.grant_id
        self._entities = [
            session.declare_queryable(grant_key(RIDE, gid), self._serve_grant),
            session.declare_queryable(clock_key(RIDE, gid), self._serve_clock),
            session.declare_queryable(imu_key(RIDE, gid), self._serve_history),
            session.declare_subscriber(match_key(RIDE, gid), lambda s: self.results.append(s.payload.to_bytes())),
        ]
        self.token = session.liveliness().declare_token(phone_alive_key(RIDE, gid))
        self.publisher = session.declare_publisher(imu_key(RIDE, gid), congestion_control=zenoh.CongestionControl.BLOCK)
        self.grant_served = grant.consent_message

    def _hold(self, query) -> bool:
        if self.held_queries is None:
            return False
        self.held_queries.append(query)
        return True

    def _serve_grant(self, query):
        if not self._hold(query):
            query.reply(grant_key(RIDE, self.grant.grant_id), self.grant_served)

    def _serve_clock(self, query):
        received = time.time_ns() + PHONE_AHEAD_NS
        self.clock_queries += 1
        if self._hold(query):
            return
        g = self.grant
        probe = clock_pb2.ClockProbe.FromString(
            open_sealed(SEAL_CLOCK_PROBE, g.batch_key, RIDE, g.grant_id, query.payload.to_bytes()))
        reply = clock_pb2.ClockReply(
            probe_id=probe.probe_id, vehicle_send_utc_ns=probe.vehicle_send_utc_ns, challenge=probe.challenge,
            phone_receive_utc_ns=received, phone_send_utc_ns=time.time_ns() + PHONE_AHEAD_NS,
        )
        query.reply(clock_key(RIDE, g.grant_id), seal_bytes(SEAL_CLOCK_REPLY, g.batch_key, RIDE, g.grant_id,
                                                            reply.SerializeToString()))

    def _serve_history(self, query):
        if not self._hold(query):
            for payload in self.published[-100:]:
                query.reply(imu_key(RIDE, self.grant.grant_id), payload)

    def send(self, first_index):
        payload = self.grant.batch(first_index)
        self.published.append(payload)
        self.publisher.put(payload)

    def opened_results(self, vehicle):
        """The results received, each opened under the grant's key and verified under the vehicle's key."""
        verifier = Ed25519PublicKey.from_public_bytes(vehicle.public_key.signing_key_ed25519)
        results = []
        for payload in self.results:
            signed = match_pb2.SignedMatchResult.FromString(
                open_sealed(SEAL_MATCH, self.grant.batch_key, RIDE, self.grant.grant_id, payload))
            verifier.verify(signed.signature, signing_input(MATCH_CONTEXT, signed.result))
            results.append(match_pb2.MatchResult.FromString(signed.result))
        return results

    def close(self):
        for entity in self._entities:
            entity.undeclare()
        self.held_queries = None


def _grant_now(wire, vehicle, **kwargs):
    now = time.time_ns()
    return wire.make_grant(vehicle.public_key, RIDE, not_before_utc_ns=now - now % wire.PERIOD_NS, **kwargs)


def _options(wire, vehicle, endpoint, **options):
    return VehicleReceiverOptions(keys=vehicle, booking_keys=wire.BOOKING_KEYS, rides=(RIDE,),
                                  connect_endpoints=(endpoint,), **options)


@pytest.fixture
def phone_session(net):
    port = net.free_port()
    session = zenoh.open(net.zenoh_peer_config(listen=f"tcp/127.0.0.1:{port}"))
    yield session, f"tcp/127.0.0.1:{port}"
    session.close()


@pytest.fixture
def phone_and_receiver(wire, vehicle, phone_session):
    session, endpoint = phone_session
    phone = HandPhone(session, _grant_now(wire, vehicle))
    for first in range(0, 50, 10):  # sent before the vehicle came: history
        phone.send(first)
    presence = []
    receiver = VehicleReceiver(_options(
        wire, vehicle, endpoint, clock_probe_interval_s=0.2,
        limits=CoreLimits(retain_after_final_match_ns=500_000_000),
        on_presence=lambda ride, grant_id, present: presence.append((grant_id.hex(), present)),
    ))
    yield phone, receiver, presence
    receiver.close()
    phone.close()


def _held(receiver, grant):
    return len(receiver.core.buffered_samples(RIDE, grant.grant_id)[0])


def _bounded(receiver, check):
    """``check()`` polled, with the receiver's pending queries checked against their bound at every poll."""
    def poll():
        # Pending first: a grant taken meanwhile only raises the bound (none is deleted while this runs).
        pending = receiver.pending_queries()
        assert pending <= len(receiver.rides()) + 2 * len(receiver.grants()), pending
        return check()

    return poll


def test_late_follower_gets_grant_history_live_batches_clock_and_sends_sealed_signed_results(
    phone_and_receiver, net, vehicle, caplog
):
    phone, receiver, presence = phone_and_receiver
    grant = phone.grant
    assert net.wait_until(_bounded(receiver, lambda: _held(receiver, grant) == 50), DEADLINE_S), "grant and history fetched"
    assert net.wait_until(lambda: receiver.phone_present(RIDE, grant.grant_id), DEADLINE_S)
    assert net.wait_until(lambda: phone.publisher.matching_status.matching, DEADLINE_S)
    for first in range(50, 200, 10):
        phone.send(first)
    caplog.set_level(logging.WARNING, logger="vehicle_sdk.receiver")
    # Batches of a grant this vehicle does not hold are not even delivered to it.
    # BLOCK, as the SDKs put: Zenoh's default (DROP) may drop a fragmented message on a loaded machine.
    block = zenoh.CongestionControl.BLOCK
    phone.session.put(imu_key(RIDE, bytes(16)), grant.batch(0), congestion_control=block)
    phone.session.put(imu_key(RIDE, grant.grant_id), b"\xff garbage", congestion_control=block)
    phone.session.put(imu_key(RIDE, grant.grant_id), bytes(MAX_MESSAGE_BYTES + 10), congestion_control=block)
    phone.send(200)
    assert net.wait_until(lambda: _held(receiver, grant) == 210, DEADLINE_S)
    assert net.wait_until(lambda: receiver.rejection_counts() == {"garbage": 1, "oversized": 1}, DEADLINE_S), \
        receiver.rejection_counts()
    assert any('"reason": "garbage"' in record.message for record in caplog.records)
    held = receiver.core.buffered_samples(RIDE, grant.grant_id)
    expected = [grant.series(first) for first in range(0, 210, 10)]
    assert list(held[0]) == [t for series in expected for t in series.utc_ns()]

    assert net.wait_until(_bounded(receiver, lambda: receiver.clock_offset(RIDE, grant.grant_id) is not None), DEADLINE_S)
    clock = receiver.clock_offset(RIDE, grant.grant_id)
    assert abs(clock.offset_ns - PHONE_AHEAD_NS) <= clock.uncertainty_ns + 2_000_000
    assert receiver.clock_offset(RIDE, bytes(16)) is None  # per grant
    t0 = grant.not_before_utc_ns - clock.offset_ns
    window = receiver.imu_window(RIDE, grant.grant_id, t0, t0 + 1_000_000_000, n_samples=90).window
    assert window.coverage > 0.95

    first = receiver.publish_result(RIDE, grant.grant_id, match_pb2.DECISION_UNCERTAIN, track_id=3, confidence=0.4)
    sent = receiver.publish_result(RIDE, grant.grant_id, match_pb2.DECISION_MATCH, track_id=3, confidence=0.9, final=True)
    assert net.wait_until(lambda: len(phone.results) == 2, DEADLINE_S)
    # Sealed under the grant's key (an observer of the key space reads nothing), signed by the vehicle.
    with pytest.raises(SealError):
        open_sealed(SEAL_MATCH, bytes(32), RIDE, grant.grant_id, phone.results[0])
    assert phone.opened_results(vehicle) == [first, sent] and first.sequence < sent.sequence
    assert sent.vehicle_id == vehicle.vehicle_id and sent.decision == match_pb2.DECISION_MATCH
    # The final match starts the retention clock: half a second later nothing is held.
    assert net.wait_until(lambda: receiver.grants(RIDE) == [] and _held(receiver, grant) == 0, DEADLINE_S)
    with pytest.raises(KeyError):
        receiver.publish_result(RIDE, grant.grant_id, match_pb2.DECISION_MATCH)
    assert {grant_hex for grant_hex, _ in presence} == {grant.hex}, presence  # its own token is no phone


def test_liveliness_and_revocation(phone_and_receiver, net):
    phone, receiver, presence = phone_and_receiver
    grant = phone.grant
    assert net.wait_until(lambda: receiver.phone_present(RIDE, grant.grant_id), DEADLINE_S)
    # Tokens that name no grant, or a grant nobody serves, change nothing.
    strays = [phone.session.liveliness().declare_token(_alive_key(name)) for name in ("zz", "ab" * 16)]

    phone.token.undeclare()
    assert net.wait_until(lambda: not receiver.phone_present(RIDE, grant.grant_id), DEADLINE_S)
    phone.token = phone.session.liveliness().declare_token(phone_alive_key(RIDE, grant.grant_id))
    assert net.wait_until(lambda: receiver.phone_present(RIDE, grant.grant_id), DEADLINE_S)
    # The presence callback runs on the receiver's thread after the state it reports: wait for it too.
    assert net.wait_until(lambda: [p for g, p in presence if g == grant.hex][-3:] == [True, False, True], DEADLINE_S), presence
    assert receiver._worker.is_alive() and receiver.grants(RIDE) == [GrantId(grant.grant_id)]
    for token in strays:
        token.undeclare()
    assert net.wait_until(lambda: _held(receiver, grant) == 50, DEADLINE_S)
    # A revocation not sealed by the grant's phone changes nothing; the phone's own deletes everything.
    phone.session.put(grant_key(RIDE, grant.grant_id), grant.revocation(seal_key=bytes(32)))
    assert net.wait_until(lambda: receiver.rejection_counts().get("tampered") == 1, DEADLINE_S)
    assert receiver.grants(RIDE) == [GrantId(grant.grant_id)]
    phone.session.put(grant_key(RIDE, grant.grant_id), grant.revocation())
    assert net.wait_until(lambda: receiver.grants(RIDE) == [] and _held(receiver, grant) == 0, DEADLINE_S)


def test_a_silent_phone_delays_nothing(wire, net, vehicle, phone_session):
    """A booked phone that takes every query (grant, history, clock) and never answers: the other phone's
    grant, history and clock still arrive, and the queries in flight stay within their bound."""
    session, endpoint = phone_session
    silent = HandPhone(session, _grant_now(wire, vehicle), silent=True)
    honest = HandPhone(session, _grant_now(wire, vehicle))
    for first in range(0, 50, 10):
        honest.send(first)
    options = _options(wire, vehicle, endpoint, clock_probe_interval_s=0.2, query_timeout_s=20.0)
    with VehicleReceiver(options) as receiver:
        # The silent phone's grant arrives by its put (the same path as a phone starting after the vehicle),
        # once the receiver's subscription has reached the phone's session: a put before that goes nowhere.
        grant_publisher = session.declare_publisher(grant_key(RIDE, silent.grant.grant_id))
        assert net.wait_until(lambda: grant_publisher.matching_status.matching, DEADLINE_S)
        grant_publisher.put(silent.grant.consent_message)
        started = time.monotonic()
        assert net.wait_until(_bounded(receiver, lambda: _held(receiver, honest.grant) == 50), DEADLINE_S)
        assert net.wait_until(_bounded(receiver, lambda: receiver.clock_offset(RIDE, honest.grant.grant_id) is not None),
                              DEADLINE_S)
        assert time.monotonic() - started < options.query_timeout_s, "waited on the silent phone's queries"
        assert net.wait_until(lambda: GrantId(silent.grant.grant_id) in receiver.grants(RIDE), DEADLINE_S)
        assert net.wait_until(lambda: silent.clock_queries >= 1, DEADLINE_S)
        # One probe per grant in flight: while the silent phone holds its probe (until the probe's 1 s
        # timeout), none goes out to it again, while the honest phone is probed every 0.2 s.
        silent_before, honest_before, since = silent.clock_queries, honest.clock_queries, time.monotonic()
        assert net.wait_until(lambda: honest.clock_queries >= honest_before + 10, DEADLINE_S)
        elapsed_s = time.monotonic() - since
        assert silent.clock_queries - silent_before <= elapsed_s / 1.0 + 1, (silent.clock_queries, elapsed_s)
        assert receiver.clock_offset(RIDE, silent.grant.grant_id) is None
        grant_publisher.undeclare()
    silent.close()
    honest.close()


def test_deletions_survive_a_receiver_restart(wire, net, vehicle, phone_session, tmp_path):
    session, endpoint = phone_session
    phone = HandPhone(session, _grant_now(wire, vehicle))
    tombstones = tmp_path / "state" / "tombstones"
    options = _options(wire, vehicle, endpoint, tombstones_file=tombstones)
    with VehicleReceiver(options) as receiver:
        assert net.wait_until(lambda: receiver.grants(RIDE) == [GrantId(phone.grant.grant_id)], DEADLINE_S)
        session.put(grant_key(RIDE, phone.grant.grant_id), phone.grant.revocation())
        assert net.wait_until(lambda: receiver.grants(RIDE) == [], DEADLINE_S)
    # The phone (or anyone who kept its bytes) still serves the grant: a restarted vehicle must not take it back.
    with VehicleReceiver(options) as restarted:
        assert net.wait_until(lambda: restarted.rejection_counts().get("revoked", 0) >= 1, DEADLINE_S)
        assert restarted.grants(RIDE) == []
    phone.close()


def test_phone_presence_is_bounded_per_ride(wire, net, vehicle, phone_session):
    session, endpoint = phone_session
    phone = HandPhone(session, _grant_now(wire, vehicle))
    with VehicleReceiver(_options(wire, vehicle, endpoint, max_presence_per_ride=3)) as receiver:
        assert net.wait_until(lambda: receiver.phone_present(RIDE, phone.grant.grant_id)
                              and GrantId(phone.grant.grant_id) in receiver.grants(RIDE), DEADLINE_S)
        strays = [session.liveliness().declare_token(phone_alive_key(RIDE, bytes([i]) * 16)) for i in range(1, 7)]
        assert net.wait_until(lambda: receiver.rejection_counts().get("too_many_peers", 0) >= 4, DEADLINE_S), \
            receiver.rejection_counts()
        assert receiver.phone_present(RIDE, phone.grant.grant_id)  # the held grant's phone is kept
        for token in strays:
            token.undeclare()
    phone.close()


def _receiver_for(wire, vehicle, endpoint, **options):
    return VehicleReceiver(_options(wire, vehicle, endpoint, **options))


@pytest.fixture
def lone_phone(wire, vehicle, phone_session):
    session, endpoint = phone_session
    phone = HandPhone(session, _grant_now(wire, vehicle))
    for first in range(0, 50, 10):
        phone.send(first)
    yield phone, endpoint
    phone.close()


def test_nothing_is_written_to_disk_without_debug_recording(lone_phone, wire, net, vehicle, tmp_path, monkeypatch):
    phone, endpoint = lone_phone
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HOME", str(tmp_path))
    with _receiver_for(wire, vehicle, endpoint) as receiver:
        assert net.wait_until(lambda: _held(receiver, phone.grant) == 50, DEADLINE_S)
    assert list(tmp_path.iterdir()) == []


def test_debug_recording_is_explicit_and_deleted_with_the_grant(lone_phone, wire, net, vehicle, tmp_path):
    phone, endpoint = lone_phone
    recording = tmp_path / "debug"
    with _receiver_for(wire, vehicle, endpoint, debug_recording_dir=recording) as receiver:
        assert net.wait_until(lambda: _held(receiver, phone.grant) == 50, DEADLINE_S)
        files = list(recording.iterdir())
        assert len(files) == 1 and len(files[0].read_text().splitlines()) == 5
        phone.session.put(grant_key(RIDE, phone.grant.grant_id), phone.grant.revocation())
        assert net.wait_until(lambda: not any(recording.iterdir()), DEADLINE_S)


def test_options_refuse_a_receiver_that_trusts_no_booking(vehicle):
    with pytest.raises(ValueError, match="booking key"):
        VehicleReceiverOptions(keys=vehicle, rides=(RIDE,))
    with pytest.raises(ValueError, match="booking key"):
        VehicleReceiverOptions(keys=vehicle, booking_keys=("rdzv-booking-v1:AAAA",), rides=(RIDE,))
