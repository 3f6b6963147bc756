"""The vehicle's show requests (vehicle_sdk.receiver.show_requests): made well formed, numbered like results, and
opened by the phone's check as the granted vehicle's. The live path (VehicleReceiver.send_show_request to a real
phone process, with an attacker replaying and forging) is tests/security/test_attacks.py."""

import pytest
from rendezvous.v1 import match_pb2
from shared_proto.show import ShowRequestError, open_show_request, seal_show_request

from vehicle_sdk.gesture import random_rhythm, rhythm_ms
from vehicle_sdk.receiver import VehicleReceiver, VehicleReceiverOptions
from vehicle_sdk.receiver.show_requests import ANSWER_ALLOWANCE_NS, ShowSequences, build_show_request

GRANT = bytes(range(16))


def test_a_built_request_carries_a_fresh_nonce_and_a_deadline_after_the_rhythm(vehicle, wire):
    import numpy as np

    beats = rhythm_ms(random_rhythm(np.random.default_rng(1)))
    one, two = (build_show_request("ride-A", GRANT, vehicle.vehicle_id, beats, match_pb2.GESTURE_KIND_RAISE,
                                   start_utc_ns=wire.NOW_UTC_NS, sequence=s) for s in (1, 2))
    assert len(one.nonce) == 16 and one.nonce != two.nonce
    assert list(one.gesture.beat_offsets_ms) == beats
    assert one.deadline_utc_ns == wire.NOW_UTC_NS + beats[-1] * 1_000_000 + ANSWER_ALLOWANCE_NS
    batch_key = bytes(32)
    payload = seal_show_request(one, vehicle.signing_private_key, batch_key)
    assert open_show_request(payload, batch_key, "ride-A", GRANT, vehicle.public_key.signing_key_ed25519) == one
    with pytest.raises(ShowRequestError):
        build_show_request("ride-A", GRANT, vehicle.vehicle_id, [0, 300, 200], match_pb2.GESTURE_KIND_RAISE,
                           start_utc_ns=wire.NOW_UTC_NS, sequence=3)


def test_sequences_increase_per_grant_and_across_a_restart():
    sequences = ShowSequences()
    first = [sequences.next("ride-A", GRANT, 5_000_000) for _ in range(3)]
    assert first == [5000, 5001, 5002]
    assert sequences.next("ride-A", bytes(16), 5_000_000) == 5000  # another grant counts on its own
    restarted = ShowSequences()  # a restarted vehicle keeps no counter; its clock has moved on
    assert restarted.next("ride-A", GRANT, 6_000_000) > first[-1]
    sequences.forget_except({("ride-A", GRANT)})
    assert sequences.next("ride-A", bytes(16), 0) == 0


def test_no_request_goes_to_a_grant_not_held(vehicle, wire, net):
    options = VehicleReceiverOptions(keys=vehicle, booking_keys=wire.BOOKING_KEYS, rides=("ride-A",),
                                     listen_endpoints=(f"tcp/127.0.0.1:{net.free_port()}",))
    with VehicleReceiver(options) as receiver, pytest.raises(KeyError):
        receiver.send_show_request("ride-A", GRANT, [0, 900, 2000])
