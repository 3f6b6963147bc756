"""Show requests on the phone: ShowRequestGate on exact bytes, then PhoneSender over real Zenoh on loopback.

The real vehicle process and an attacker replaying its requests are in tests/security/test_attacks.py.
"""

import dataclasses
import os
import time

import pytest
import zenoh

import phone_sdk
from phone_sdk import Gesture, PhoneSender, PhoneSenderOptions, ShowPrompt, ShowRejectReason
from phone_sdk.consent import DeviceKey
from phone_sdk.show import ShowRequestGate, ShowRequestRejected
from rendezvous.v1 import match_pb2
from shared_proto import contract
from shared_proto.keys import show_key
from shared_proto.sealing import open_sealed

from ..waiting import wait_until
from .conftest import Vehicle, free_port, zenoh_peer
from .wire import booked_grant, sealed_show, ticket_for

RIDE = "ride-show-1"
SECOND_NS = 1_000_000_000


def _reason(gate: ShowRequestGate, payload: bytes, now: int) -> ShowRejectReason:
    with pytest.raises(ShowRequestRejected) as caught:
        gate.accept(payload, now)
    return caught.value.reason


def test_a_signed_request_becomes_the_prompt_the_app_shows():
    vehicle = Vehicle.generate()
    grant = booked_grant(vehicle, RIDE)
    gate = ShowRequestGate(grant)
    now = grant.not_before_utc_ns
    nonce = os.urandom(16)
    prompt = gate.accept(sealed_show(vehicle, grant, nonce=nonce, sequence=7), now)
    assert isinstance(prompt, ShowPrompt) and dataclasses.is_dataclass(prompt)
    assert prompt.text == "Raise your phone and move it to the beat" and prompt.gesture is Gesture.RAISE
    assert prompt.beat_offsets_ms == (0, 800, 2100)
    assert prompt.beat_utc_ns == tuple(now + SECOND_NS + offset * 1_000_000 for offset in (0, 800, 2100))
    assert (prompt.nonce, prompt.sequence, prompt.shown_utc_ns) == (nonce, 7, now)
    assert prompt.deadline_utc_ns == now + 9 * SECOND_NS and bytes(prompt.grant_id) == grant.grant_id
    with pytest.raises(dataclasses.FrozenInstanceError):
        prompt.nonce = b""  # type: ignore[misc]
    shake = sealed_show(vehicle, grant, sequence=8, gesture=match_pb2.Gesture(kind=match_pb2.GESTURE_KIND_SHAKE, beat_offsets_ms=[0, 700, 1900, 2600]))
    assert gate.accept(shake, now + 11 * SECOND_NS).gesture is Gesture.SHAKE


def test_forged_replayed_stale_foreign_and_too_frequent_requests_are_refused_by_reason():
    vehicle, impostor = Vehicle.generate(), Vehicle.generate()
    grant = booked_grant(vehicle, RIDE)
    other_grant = booked_grant(vehicle, RIDE)
    gate = ShowRequestGate(grant, min_interval_ns=10 * SECOND_NS)
    now = grant.not_before_utc_ns
    first = sealed_show(vehicle, grant, sequence=10)
    # Forged: signed by another vehicle's key, sealed under a key that is not the grant's, or sealed as a match result.
    assert _reason(gate, sealed_show(vehicle, grant, signer=impostor, sequence=11), now) is ShowRejectReason.FORGED
    assert _reason(gate, sealed_show(vehicle, grant, seal_key=os.urandom(32), sequence=11), now) is ShowRejectReason.FORGED
    assert _reason(gate, sealed_show(vehicle, grant, kind=contract.SEAL_MATCH, sequence=11), now) is ShowRejectReason.FORGED
    assert _reason(gate, b"\x00garbage", now) is ShowRejectReason.FORGED
    # Another ride, vehicle or grant, even signed by this vehicle and sealed under this grant's key.
    for fields in (dict(ride_id="ride-other"), dict(vehicle_id="vehicle-9"), dict(grant_id=other_grant.grant_id)):
        assert _reason(gate, sealed_show(vehicle, grant, sequence=11, **fields), now) is ShowRejectReason.OTHER_RIDE
    # Malformed: a 3-byte nonce, beats that go backwards, a deadline before the last beat.
    assert _reason(gate, sealed_show(vehicle, grant, nonce=b"abc", sequence=11), now) is ShowRejectReason.MALFORMED
    bad_beats = match_pb2.Gesture(kind=match_pb2.GESTURE_KIND_RAISE, beat_offsets_ms=[0, 900, 400])
    assert _reason(gate, sealed_show(vehicle, grant, gesture=bad_beats, sequence=11), now) is ShowRejectReason.MALFORMED
    assert gate.last_sequence is None and gate.last_prompt_utc_ns is None  # nothing refused so far moved the gate
    assert gate.accept(first, now).sequence == 10
    # Replayed: the same bytes again, a fresh nonce under an old sequence, an old nonce under a new sequence.
    assert _reason(gate, first, now + 20 * SECOND_NS) is ShowRejectReason.REPLAYED
    assert _reason(gate, sealed_show(vehicle, grant, sequence=10), now + 20 * SECOND_NS) is ShowRejectReason.REPLAYED
    signed = open_sealed(contract.SEAL_SHOW, grant.batch_key, RIDE, grant.grant_id, first)
    nonce = match_pb2.ShowRequest.FromString(match_pb2.SignedShowRequest.FromString(signed).request).nonce
    assert _reason(gate, sealed_show(vehicle, grant, nonce=nonce, sequence=99), now + 20 * SECOND_NS) is ShowRejectReason.REPLAYED
    # Too frequent: valid and fresh, 3 s after the last prompt; then shown once 10 s have passed.
    assert _reason(gate, sealed_show(vehicle, grant, sequence=100, start_utc_ns=now + 4 * SECOND_NS), now + 3 * SECOND_NS) \
        is ShowRejectReason.TOO_FREQUENT
    # Stale: the deadline passed more than the clock tolerance ago; too early: the first beat 30 s ahead.
    late = now + 30 * SECOND_NS
    assert _reason(gate, sealed_show(vehicle, grant, sequence=101), late) is ShowRejectReason.STALE
    assert _reason(gate, sealed_show(vehicle, grant, sequence=102, start_utc_ns=late + 30 * SECOND_NS), late) \
        is ShowRejectReason.TOO_EARLY
    assert gate.accept(sealed_show(vehicle, grant, sequence=103, start_utc_ns=late + SECOND_NS), late).sequence == 103



@pytest.mark.slow
def test_the_sender_prompts_once_counts_every_refusal_and_keeps_nonce_and_time_shown():
    """A vehicle-side session puts sealed requests on show/{grant_id}: the app's on_show_request gets the valid one
    once (also when it is put again), the rest are counted by reason, and prompts() reads back its nonce and time."""
    vehicle, impostor = Vehicle.generate(), Vehicle.generate()
    port = free_port()
    heard: list[ShowPrompt] = []
    device_key = DeviceKey.generate()
    options = PhoneSenderOptions(ride_id=RIDE, vehicle_key=vehicle.text, device_key=device_key,
                                 ticket=ticket_for(device_key, RIDE, vehicle), listen_endpoints=(f"tcp/127.0.0.1:{port}",),
                                 on_show_request=heard.append, show_min_interval_s=10.0)
    with PhoneSender.create(options) as sender:
        session = zenoh_peer(connect=f"tcp/127.0.0.1:{port}")
        try:
            grant, key = sender.grant, show_key(RIDE, sender.grant.grant_id)
            publisher = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
            assert wait_until(lambda: publisher.matching_status.matching, 30), "the phone never subscribed to its show key"
            now = time.time_ns()
            valid = sealed_show(vehicle, grant, sequence=5, start_utc_ns=now + SECOND_NS)
            before = time.time_ns()
            publisher.put(valid)
            assert wait_until(lambda: len(heard) == 1)
            publisher.put(valid)  # replayed
            publisher.put(sealed_show(impostor, grant, sequence=6, start_utc_ns=now))  # forged
            publisher.put(sealed_show(vehicle, grant, sequence=7, start_utc_ns=now - 60 * SECOND_NS))  # stale
            publisher.put(sealed_show(vehicle, grant, sequence=8, start_utc_ns=now, ride_id="ride-other"))  # other ride
            publisher.put(sealed_show(vehicle, grant, sequence=9, start_utc_ns=now + 2 * SECOND_NS))  # too frequent
            expected = {ShowRejectReason.REPLAYED: 1, ShowRejectReason.FORGED: 1, ShowRejectReason.STALE: 1,
                        ShowRejectReason.OTHER_RIDE: 1, ShowRejectReason.TOO_FREQUENT: 1}
            assert wait_until(lambda: dict(sender.stats.show_rejections) == expected), sender.stats.show_rejections
            assert len(heard) == 1 and sender.stats.prompts_shown == 1
            [prompt] = sender.prompts()
            assert prompt == heard[0] and prompt.sequence == 5 and prompt.start_utc_ns == now + SECOND_NS
            assert before <= prompt.shown_utc_ns <= time.time_ns()
            assert len(prompt.nonce) == 16
            assert {name: count for name, count in sender.rejections.items() if name.startswith("show_")} == {
                "show_replayed": 1, "show_forged": 1, "show_stale": 1, "show_other_ride": 1, "show_too_frequent": 1}
            sender.revoke()
            publisher.put(sealed_show(vehicle, grant, sequence=20, start_utc_ns=time.time_ns() + SECOND_NS))
            assert wait_until(lambda: sender.stats.show_rejections[ShowRejectReason.REVOKED] == 1)
            assert len(heard) == 1
            publisher.undeclare()
        finally:
            session.close()


def test_the_show_names_are_public():
    for name in ("ShowPrompt", "ShowCallback", "ShowRejectReason", "Gesture"):
        assert name in phone_sdk.__all__ and hasattr(phone_sdk, name)
    vehicle, device_key = Vehicle.generate(), DeviceKey.generate()
    with pytest.raises(ValueError, match="show_min_interval_s"):
        PhoneSenderOptions(ride_id=RIDE, vehicle_key=vehicle.text, device_key=device_key,
                           ticket=ticket_for(device_key, RIDE, vehicle), show_min_interval_s=-1)
