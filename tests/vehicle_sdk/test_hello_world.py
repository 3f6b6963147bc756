"""The hello world at the top of docs/vehicle_sdk.md, run as written against a real phone, and the public entry
point it relies on (``from vehicle_sdk import ...``, options checked when made, the deletion wiring, closing)."""

from __future__ import annotations

import re
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from phone_sdk import DeviceKey, MatchNotice, PhoneSender, PhoneSenderOptions
from shared_proto.booking import BookingKey, ticket_to_text

import vehicle_sdk
from vehicle_sdk import (DeletionReason, FrontEndConfig, LiveDecision, RunningMode, Vehicle, VehicleKeyFileError,
                         VehicleKeys, VehicleOptions)
from vehicle_sdk.live import device_name

from ..waiting import doc_python_block, wait_until

DOC = Path(__file__).resolve().parents[2] / "docs" / "vehicle_sdk.md"
RIDE = "ride-vehicle-hello"


def hello_world() -> str:
    """The first python block under "## Hello world" of docs/vehicle_sdk.md."""
    return doc_python_block(DOC, "Hello world")


class _Phone:
    """A rider's phone streaming a walk in real time from a thread, collecting the vehicle's notices."""

    def __init__(self, keys: VehicleKeys, booking: BookingKey, endpoint: str) -> None:
        ride_key = DeviceKey.generate()
        ticket = ticket_to_text(booking.issue(RIDE, ride_key.public_bytes, keys.vehicle_id))
        self.notices: list[MatchNotice] = []
        self.sender = PhoneSender(PhoneSenderOptions(ride_id=RIDE, vehicle_key=keys.public_text, device_key=ride_key,
                                                     ticket=ticket, connect_endpoints=(endpoint,),
                                                     on_match=self.notices.append))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._stream, daemon=True)

    def __enter__(self) -> _Phone:
        self.sender.start()
        self._thread.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._stop.set()
        self._thread.join(timeout=10)
        self.sender.close()

    @property
    def device(self) -> str:
        return device_name(RIDE, bytes(self.sender.grant_id))

    def _stream(self) -> None:
        started, boot_s = time.monotonic(), 500.0
        for chunk in range(6000):
            if self._stop.is_set():
                return
            times = boot_s + 0.1 * chunk + 0.01 * np.arange(10)
            time.sleep(max(0.0, 0.1 * chunk - (time.monotonic() - started)))
            bounce = 0.15 * np.sin(2 * np.pi * 1.8 * times)
            self.sender.push_core_motion(times, np.stack([0 * times, 0 * times, bounce], axis=1),
                                         np.stack([0.5 * np.sin(2 * np.pi * 0.9 * times), 0 * times, 0 * times], axis=1))


@pytest.fixture
def vehicle_files(tmp_path):
    keys = VehicleKeys.generate("vehicle-hello")
    keys.save(tmp_path / "vehicle.keys")
    return keys, tmp_path / "vehicle.keys", BookingKey.generate("booking-hello")


def test_the_hello_world_is_short_and_imports_only_the_package():
    code = hello_world()
    assert len(code.strip().splitlines()) < 15
    imports = [line for line in code.splitlines() if re.match(r"\s*(from|import) ", line)]
    assert imports == ["from vehicle_sdk import LiveDecision, Vehicle, VehicleOptions"]


def test_the_hello_world_decides_a_real_phone_and_publishes_to_it(vehicle_files, tiny_models, loopback_endpoint,
                                                                 capsys):
    keys, key_file, booking = vehicle_files
    namespace: dict = {}
    phone_box: list[_Phone] = []

    def camera():
        """A camera stand-in: 30 grey 320x180 frames a second, from the moment the vehicle holds the phone's grant
        until the vehicle has decided a window for it and the phone has heard that decision."""
        vehicle = namespace["vehicle"]
        phone = phone_box[0]
        assert wait_until(lambda: vehicle.grants(RIDE), 20), vehicle.rejection_counts()
        started = time.monotonic()
        for index in range(3000):
            time.sleep(max(0.0, index / 30 - (time.monotonic() - started)))
            yield np.full((180, 320, 3), 90 + index % 40, np.uint8)
            if (phone.notices and any(d.device == phone.device for d in vehicle.decisions)) \
                    or time.monotonic() - started > 60:
                return

    namespace.update(MODELS=tiny_models, KEY_FILE=key_file, BOOKING_KEY=booking.public_text, RIDE_ID=RIDE,
                     ENDPOINT=loopback_endpoint, camera=camera)
    with _Phone(keys, booking, loopback_endpoint) as phone:
        phone_box.append(phone)
        exec(compile(hello_world(), str(DOC), "exec"), namespace)
        vehicle: Vehicle = namespace["vehicle"]
        decisions = [d for d in vehicle.decisions if d.device == phone.device]
        assert decisions, vehicle.rejection_counts()
        assert all(d.published and isinstance(d, LiveDecision) for d in decisions)
        assert wait_until(lambda: phone.notices, 5)
        notice = phone.notices[0]
        assert notice.ride_id == RIDE and notice.decision.name == decisions[0].decision.name
        assert f"{phone.device}: {decisions[0].decision.value}, track" in capsys.readouterr().out
        assert vehicle.closed and vehicle.rejection_counts() == {}
    with pytest.raises(RuntimeError, match="closed"):
        vehicle.process(np.zeros((180, 320, 3), np.uint8))


def test_the_package_exports_exactly_its_public_names():
    assert sorted(vehicle_sdk.__all__) == sorted(set(vehicle_sdk.__all__))
    assert {"Vehicle", "VehicleOptions", "FrontEndConfig", "RunningMode"} <= set(vehicle_sdk.__all__)
    for name in vehicle_sdk.__all__:
        assert getattr(vehicle_sdk, name) is not None
    with pytest.raises(AttributeError):
        vehicle_sdk.NotAName  # noqa: B018


def test_options_are_frozen_and_checked_when_made(tmp_path):
    with pytest.raises(ValueError, match="key_file"):
        VehicleOptions(booking_keys=("b",))
    with pytest.raises(ValueError, match="booking_keys"):
        VehicleOptions(key_file=tmp_path / "k")
    with pytest.raises(ValueError, match="Vehicle.locate"):
        VehicleOptions(running_mode=RunningMode.OFFLINE, recording=tmp_path)
    with pytest.raises(ValueError, match="detector"):
        FrontEndConfig(detector="hog")
    with pytest.raises(ValueError, match="at least 1"):
        FrontEndConfig(detect_every=0)
    with pytest.raises(ValueError, match="--working-size"):
        FrontEndConfig(size_px=(1280,))
    options = VehicleOptions(key_file=str(tmp_path / "v.keys"), booking_keys="rdzv-booking-v1:x", rides=["r"])
    assert options.key_file == tmp_path / "v.keys" and options.booking_keys == ("rdzv-booking-v1:x",)
    assert options.rides == ("r",) and options.resolved_tombstones_file() == tmp_path / "v.keys.tombstones"
    with pytest.raises(AttributeError):
        options.rides = ()  # type: ignore[misc]


def test_a_bad_key_file_is_the_first_error(tmp_path):
    options = VehicleOptions(key_file=tmp_path / "missing.keys", booking_keys=("b",), models=tmp_path / "no-models")
    with pytest.raises(VehicleKeyFileError, match="missing.keys"):
        Vehicle.create_from_options(options)


def test_offline_locate_refuses_live_calls_and_live_refuses_locate(tiny_models, vehicle_files, loopback_endpoint):
    with Vehicle.create_from_options(VehicleOptions(models=tiny_models, running_mode="offline")) as offline:
        assert offline.front_end is None and offline.rides() == [] and offline.encoders is not None
        with pytest.raises(RuntimeError, match="LIVE"):
            offline.process(np.zeros((10, 10, 3), np.uint8))
    keys, key_file, booking = vehicle_files
    with Vehicle.create_from_options(VehicleOptions(key_file=key_file, booking_keys=(booking.public_text,),
                                                    listen_endpoints=(loopback_endpoint,), models=tiny_models,
                                                    front_end=FrontEndConfig(detect_every=3))) as live:
        assert live.front_end.options.detect_every == 3
        with pytest.raises(RuntimeError, match="OFFLINE"):
            live.locate(Path("somewhere"))


def test_a_revoked_grant_is_forgotten_by_the_engine_before_the_app_hears_of_it(vehicle_files, tiny_models,
                                                                              loopback_endpoint):
    keys, key_file, booking = vehicle_files
    events: list[tuple] = []
    options = VehicleOptions(models=tiny_models, key_file=key_file, booking_keys=(booking.public_text,), rides=(RIDE,),
                             listen_endpoints=(loopback_endpoint,),
                             on_deleted=lambda ride, grant, reason: events.append(("deleted", ride, grant, reason)))
    with Vehicle.create_from_options(options) as vehicle:
        forget = vehicle.engine.forget
        vehicle.engine.forget = lambda device: events.append(("forget", device)) or forget(device)  # type: ignore
        with _Phone(keys, booking, loopback_endpoint) as phone:
            assert wait_until(lambda: vehicle.grants(RIDE), 20), vehicle.rejection_counts()
            grant_id = phone.sender.grant_id  # a GrantId on both sides
            phone.sender.revoke()
            assert wait_until(lambda: any(e[0] == "deleted" for e in events), 20)
        assert events[:2] == [("forget", device_name(RIDE, grant_id)),
                              ("deleted", RIDE, grant_id, DeletionReason.REVOKED)]
        assert vehicle.grants(RIDE) == []
