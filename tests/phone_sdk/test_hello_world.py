"""The hello world at the top of docs/phone_sdk.md, run as written against a real vehicle receiver, and the
public entry point it relies on (``from phone_sdk import ...``, explicit start, typed notices)."""

from __future__ import annotations

import re
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from rendezvous.v1 import common_pb2, match_pb2
from shared_proto.booking import BookingKey, ticket_to_text
from shared_proto.key_files import unb64
from vehicle_sdk.receiver import VehicleReceiver, VehicleReceiverOptions
from vehicle_sdk.vehicle_keys import VehicleKeys

import phone_sdk
from phone_sdk import Decision, GrantId, MatchNotice, PhoneSender, PhoneSenderOptions

from ..waiting import doc_python_block, wait_until
from .conftest import Vehicle
from .wire import sealed_result, ticket_for

DOC = Path(__file__).resolve().parents[2] / "docs" / "phone_sdk.md"
RIDE = "ride-hello-world"


def hello_world() -> str:
    """The first python block under "## Hello world" of docs/phone_sdk.md."""
    return doc_python_block(DOC, "Hello world")


def test_the_hello_world_is_short_and_imports_only_the_package():
    code = hello_world()
    assert len(code.strip().splitlines()) < 15
    imports = [line for line in code.splitlines() if re.match(r"\s*(from|import) ", line)]
    assert imports == ["from phone_sdk import DeviceKey, MatchNotice, PhoneSender, PhoneSenderOptions"]


def test_the_hello_world_streams_to_a_real_vehicle_hears_its_match_and_closes(loopback_endpoint, capsys):
    keys = VehicleKeys.generate("vehicle-hello")
    booking_key = BookingKey.generate("booking-hello")
    booking = SimpleNamespace(ticket_for=lambda ride_id, public_text: ticket_to_text(
        booking_key.issue(ride_id, unb64(public_text), keys.vehicle_id)))
    options = VehicleReceiverOptions(keys=keys, booking_keys=(booking_key.public_text,), rides=(RIDE,),
                                     listen_endpoints=(loopback_endpoint,))
    namespace: dict = {}
    published: list = []

    def core_motion_updates():
        """CMDeviceMotion stand-in: a walk, 10 samples at a time in real time, until the app heard a match."""
        started, boot_s = time.monotonic(), 500.0
        for chunk in range(3000):
            times = boot_s + 0.1 * chunk + 0.01 * np.arange(10)
            time.sleep(max(0.0, 0.1 * chunk - (time.monotonic() - started)))
            bounce = 0.15 * np.sin(2 * np.pi * 1.8 * times)
            yield SimpleNamespace(timestamp=times, user_acceleration_g=np.stack([0 * times, 0 * times, bounce], axis=1),
                                  rotation_rate_radps=np.stack([0.5 * np.sin(2 * np.pi * 0.9 * times), 0 * times, 0 * times], axis=1))
            sender = namespace["sender"]
            if not published and receiver.grants(RIDE) and receiver.core.accepted_batches(RIDE, sender.grant_id) >= 3:
                published.append(receiver.publish_result(
                    RIDE, sender.grant_id, match_pb2.DECISION_MATCH, track_id=3, confidence=0.9,
                    window_start_utc_ns=time.time_ns() - 5_000_000_000, window_end_utc_ns=time.time_ns()))
            if sender.stats.matches_delivered or time.monotonic() - started > 30:
                return

    with VehicleReceiver(options) as receiver:
        namespace.update(booking=booking, RIDE_ID=RIDE, VEHICLE_KEY=keys.public_text, ENDPOINT=loopback_endpoint,
                         core_motion_updates=core_motion_updates)
        exec(compile(hello_world(), str(DOC), "exec"), namespace)
        sender = namespace["sender"]
        assert published, receiver.rejection_counts()
        assert sender.closed and sender.stats.batches_sent >= 3
        assert "the vehicle has found you (track 3, confidence 0.90)" in capsys.readouterr().out
        assert receiver.rejection_counts() == {}


def _options(vehicle: Vehicle, **overrides) -> PhoneSenderOptions:
    key = phone_sdk.DeviceKey.generate()
    return PhoneSenderOptions(ride_id=RIDE, vehicle_key=vehicle.text, device_key=key,
                              ticket=ticket_for(key, RIDE, vehicle), **overrides)


def test_the_package_exports_exactly_its_public_names():
    assert sorted(phone_sdk.__all__) == sorted(set(phone_sdk.__all__))
    for name in phone_sdk.__all__:
        assert getattr(phone_sdk, name) is not None


def test_constructing_opens_nothing_and_start_opens_once(vehicle, monkeypatch):
    opened = []
    real_open = phone_sdk.sender.zenoh.open
    monkeypatch.setattr(phone_sdk.sender.zenoh, "open", lambda config: opened.append(1) or real_open(config))
    sender = PhoneSender(_options(vehicle))
    assert opened == [] and not sender.started and sender.grant is None and sender.grant_id is None
    with pytest.raises(RuntimeError, match="not started"):
        sender.push_core_motion([1.0], [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]])
    with pytest.raises(RuntimeError, match="not started"):
        sender.revoke()
    assert sender.start() is sender and sender.start() is sender and opened == [1]
    assert isinstance(sender.grant_id, GrantId) and bytes(sender.grant_id) == sender.grant.grant_id
    assert sender.imu_key.endswith(sender.grant_id.hex())
    sender.close()
    sender.close()
    with pytest.raises(RuntimeError, match="closed"):
        sender.start()


def test_create_starts_with_and_close_without_start_release_nothing_twice(vehicle):
    with PhoneSender.create(_options(vehicle)) as sender:
        assert sender.started and not sender.closed
    assert sender.closed
    never_started = PhoneSender(_options(vehicle))
    never_started.close()
    assert never_started.closed and not never_started.started
    with PhoneSender(_options(vehicle)) as entered:  # entering `with` starts it too
        assert entered.started


def test_a_verified_result_reaches_the_app_as_a_typed_notice(vehicle):
    heard: list[MatchNotice] = []
    with PhoneSender.create(_options(vehicle, on_match=heard.append)) as sender:
        start, end = sender.grant.not_before_utc_ns, sender.grant.not_before_utc_ns + 5
        box = common_pb2.Box(x_px=10.0, y_px=20.0, width_px=30.0, height_px=60.0)
        for fields in (dict(track_id=7, confidence=0.75, box=box, sequence=11),
                       dict(track_id=8, decision=match_pb2.DECISION_UNCERTAIN, sequence=12)):
            payload = sealed_result(vehicle, sender.grant, window_start_utc_ns=start, window_end_utc_ns=end, **fields)
            sender._on_match_sample(SimpleNamespace(payload=_ZBytes(payload)))  # what Zenoh's thread calls
    first, second = heard
    assert first == MatchNotice(Decision.MATCH, 7, 0.75, phone_sdk.PixelBox(10.0, 20.0, 30.0, 60.0), start, end, 11,
                                RIDE, vehicle.public.vehicle_id, sender.grant_id)
    assert first.is_match and {first: 1}[first] == 1
    assert second.decision is Decision.UNCERTAIN and second.box is None and not second.is_match


class _ZBytes:
    """The part of zenoh.ZBytes the sender reads."""

    def __init__(self, data: bytes) -> None:
        self._data = data

    def __len__(self) -> int:
        return len(self._data)

    def to_bytes(self) -> bytes:
        return self._data
