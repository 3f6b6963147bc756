"""VehicleReceiver over real Zenoh on loopback, against a phone side built from the protocol by hand
in the same process (the two-process test with phone_sdk is test_two_processes.py)."""

import logging
import time

import pytest
import zenoh
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey
from rendezvous.v1 import clock_pb2, match_pb2
from shared_proto.contract import MATCH_CONTEXT, MAX_MESSAGE_BYTES, signing_input
from shared_proto.keys import alive_key, clock_key, grant_key, imu_key, match_key

from vehicle_sdk.receiver import CoreLimits, VehicleReceiver, VehicleReceiverOptions

pytestmark = pytest.mark.slow
RIDE = "ride-zenoh"
PHONE_AHEAD_NS = 40_000_000


class HandPhone:
    """The phone's Zenoh surface: grant queryable, clock queryable, liveliness, batch publisher."""

    def __init__(self, session, grant):
        self.session = session
        self.grant = grant
        self.published = []
        self.results = []
        self._entities = [
            session.declare_queryable(grant_key(RIDE, grant.grant_id), self._serve_grant),
            session.declare_queryable(clock_key(RIDE, "vehicle-7"), self._serve_clock),
            session.declare_queryable(imu_key(RIDE, grant.grant_id), self._serve_history),
            session.declare_subscriber(match_key(RIDE, "vehicle-7"), lambda s: self.results.append(s.payload.to_bytes())),
        ]
        self.token = session.liveliness().declare_token(alive_key(RIDE, grant.hex))
        self.publisher = session.declare_publisher(imu_key(RIDE, grant.grant_id), congestion_control=zenoh.CongestionControl.BLOCK)

    def _serve_grant(self, query):
        query.reply(grant_key(RIDE, self.grant.grant_id), self.grant.consent_message)

    def _serve_clock(self, query):
        probe = clock_pb2.ClockProbe.FromString(query.payload.to_bytes())
        received = time.time_ns() + PHONE_AHEAD_NS
        reply = clock_pb2.ClockReply(
            probe_id=probe.probe_id, vehicle_send_utc_ns=probe.vehicle_send_utc_ns,
            phone_receive_utc_ns=received, phone_send_utc_ns=time.time_ns() + PHONE_AHEAD_NS,
        )
        query.reply(clock_key(RIDE, "vehicle-7"), reply.SerializeToString())

    def _serve_history(self, query):
        for payload in self.published[-100:]:
            query.reply(imu_key(RIDE, self.grant.grant_id), payload)

    def send(self, first_index):
        payload = self.grant.batch(first_index)
        self.published.append(payload)
        self.publisher.put(payload)

    def close(self):
        for entity in self._entities:
            entity.undeclare()


@pytest.fixture
def phone_and_receiver(wire, net, vehicle):
    port = net.free_port()
    session = zenoh.open(net.zenoh_peer_config(listen=f"tcp/127.0.0.1:{port}"))
    now = time.time_ns()
    grant = wire.make_grant(vehicle.public_key, RIDE, not_before_utc_ns=now - now % wire.PERIOD_NS)
    phone = HandPhone(session, grant)
    for first in range(0, 50, 10):  # sent before the vehicle came: history
        phone.send(first)
    presence = []
    options = VehicleReceiverOptions(
        keys=vehicle,
        rides=(RIDE,),
        connect_endpoints=(f"tcp/127.0.0.1:{port}",),
        clock_probe_interval_s=0.2,
        limits=CoreLimits(retain_after_final_match_ns=500_000_000),
        on_presence=lambda ride, grant_hex, present: presence.append(present),
    )
    receiver = VehicleReceiver(options)
    yield phone, receiver, presence
    receiver.close()
    phone.close()
    session.close()


def _held(receiver, grant):
    return len(receiver.core.buffered_samples(RIDE, grant.grant_id)[0])


def test_late_follower_gets_grant_history_live_batches_clock_and_sends_signed_results(phone_and_receiver, net, vehicle, caplog):
    phone, receiver, presence = phone_and_receiver
    grant = phone.grant
    assert net.wait_until(lambda: _held(receiver, grant) == 50), "grant and history fetched by queries"
    assert net.wait_until(lambda: receiver.phone_present(RIDE, grant.grant_id))
    assert net.wait_until(lambda: phone.publisher.matching_status.matching)
    for first in range(50, 200, 10):
        phone.send(first)
    caplog.set_level(logging.WARNING, logger="vehicle_sdk.receiver")
    # Batches of a grant this vehicle does not hold are not even delivered to it.
    phone.session.put(imu_key(RIDE, bytes(16)), grant.batch(0))
    phone.session.put(imu_key(RIDE, grant.grant_id), b"\xff garbage")
    phone.session.put(imu_key(RIDE, grant.grant_id), bytes(MAX_MESSAGE_BYTES + 10))
    phone.send(200)
    assert net.wait_until(lambda: _held(receiver, grant) == 210)
    assert net.wait_until(lambda: receiver.rejection_counts() == {"garbage": 1, "oversized": 1})
    assert any('"reason": "garbage"' in record.message for record in caplog.records)

    assert net.wait_until(lambda: receiver.clock_offset(RIDE) is not None)
    clock = receiver.clock_offset(RIDE)
    assert abs(clock.offset_ns - PHONE_AHEAD_NS) <= clock.uncertainty_ns + 2_000_000
    t0 = grant.not_before_utc_ns - clock.offset_ns
    window = receiver.imu_window(RIDE, grant.grant_id, t0, t0 + 1_000_000_000, n_samples=90).window
    assert window.coverage > 0.95

    sent = receiver.publish_result(RIDE, grant.grant_id, match_pb2.DECISION_MATCH, track_id=3, confidence=0.9, final=True)
    assert net.wait_until(lambda: phone.results)
    signed = match_pb2.SignedMatchResult.FromString(phone.results[0])
    Ed25519PublicKey.from_public_bytes(vehicle.public_key.signing_key_ed25519).verify(
        signed.signature, signing_input(MATCH_CONTEXT, signed.result)
    )
    assert match_pb2.MatchResult.FromString(signed.result) == sent
    # The final match starts the retention clock: half a second later nothing is held.
    assert net.wait_until(lambda: receiver.grants(RIDE) == [] and _held(receiver, grant) == 0)
    with pytest.raises(KeyError):
        receiver.publish_result(RIDE, grant.grant_id, match_pb2.DECISION_MATCH)


def test_liveliness_and_revocation(phone_and_receiver, net):
    phone, receiver, presence = phone_and_receiver
    grant = phone.grant
    assert net.wait_until(lambda: receiver.phone_present(RIDE, grant.grant_id))
    # Tokens that name no grant, or a grant nobody serves, change nothing.
    strays = [phone.session.liveliness().declare_token(alive_key(RIDE, name)) for name in ("zz", "ab" * 16)]

    phone.token.undeclare()
    assert net.wait_until(lambda: not receiver.phone_present(RIDE, grant.grant_id), timeout_s=5)
    phone.token = phone.session.liveliness().declare_token(alive_key(RIDE, grant.hex))
    assert net.wait_until(lambda: receiver.phone_present(RIDE, grant.grant_id), timeout_s=5)
    assert presence[-3:] == [True, False, True]
    assert receiver._worker.is_alive() and receiver.grants(RIDE) == [grant.grant_id]
    for token in strays:
        token.undeclare()
    assert net.wait_until(lambda: _held(receiver, grant) == 50)
    phone.session.put(grant_key(RIDE, grant.grant_id), grant.revocation())
    assert net.wait_until(lambda: receiver.grants(RIDE) == [] and _held(receiver, grant) == 0)


def _receiver_for(phone, vehicle, port_endpoint, **options):
    return VehicleReceiver(
        VehicleReceiverOptions(keys=vehicle, rides=(RIDE,), connect_endpoints=(port_endpoint,), **options)
    )


@pytest.fixture
def lone_phone(wire, net, vehicle):
    port = net.free_port()
    session = zenoh.open(net.zenoh_peer_config(listen=f"tcp/127.0.0.1:{port}"))
    now = time.time_ns()
    phone = HandPhone(session, wire.make_grant(vehicle.public_key, RIDE, not_before_utc_ns=now - now % wire.PERIOD_NS))
    for first in range(0, 50, 10):
        phone.send(first)
    yield phone, f"tcp/127.0.0.1:{port}"
    phone.close()
    session.close()


def test_nothing_is_written_to_disk_without_debug_recording(lone_phone, net, vehicle, tmp_path, monkeypatch):
    phone, endpoint = lone_phone
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HOME", str(tmp_path))
    with _receiver_for(phone, vehicle, endpoint) as receiver:
        assert net.wait_until(lambda: _held(receiver, phone.grant) == 50)
    assert list(tmp_path.iterdir()) == []


def test_debug_recording_is_explicit_and_deleted_with_the_grant(lone_phone, net, vehicle, tmp_path):
    phone, endpoint = lone_phone
    recording = tmp_path / "debug"
    with _receiver_for(phone, vehicle, endpoint, debug_recording_dir=recording) as receiver:
        assert net.wait_until(lambda: _held(receiver, phone.grant) == 50)
        files = list(recording.iterdir())
        assert len(files) == 1 and len(files[0].read_text().splitlines()) == 5
        phone.session.put(grant_key(RIDE, phone.grant.grant_id), phone.grant.revocation())
        assert net.wait_until(lambda: not any(recording.iterdir()))
