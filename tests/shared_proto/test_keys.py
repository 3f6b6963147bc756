import dataclasses
import hashlib
import re
import struct

import pytest

from shared_proto import keys
from shared_proto.grant_id import GrantId, InvalidGrantIdError

GRANT_ID = bytes(range(16))
GRANT_HEX = "000102030405060708090a0b0c0d0e0f"
RIDE = "ride-Secret-7Qx2"
VEHICLE = "vehicle-0042"
TAG = re.compile(r"^[0-9a-f]{32}$")


def _every_key(ride_id: str, vehicle_id: str) -> list[str]:
    grant_keys = [make(ride_id, GRANT_ID) for make in (keys.grant_key, keys.imu_key, keys.match_key, keys.show_key, keys.clock_key, keys.phone_alive_key)]
    return grant_keys + [keys.vehicle_alive_key(ride_id, vehicle_id)] + [keys.ride_wildcard(ride_id, kind) for kind in sorted(keys.KINDS)]


def test_key_expressions_follow_the_design() -> None:
    ride = f"rendezvous/v1/ride/{keys.ride_tag(RIDE)}"
    assert keys.grant_key(RIDE, GRANT_ID) == f"{ride}/grant/{GRANT_HEX}"
    assert keys.imu_key(RIDE, GRANT_ID) == f"{ride}/imu/{GRANT_HEX}"
    assert keys.match_key(RIDE, GRANT_ID) == f"{ride}/match/{GRANT_HEX}"
    assert keys.clock_key(RIDE, GRANT_ID) == f"{ride}/clock/{GRANT_HEX}"
    assert keys.phone_alive_key(RIDE, GRANT_ID) == f"{ride}/alive/{GRANT_HEX}"
    assert keys.vehicle_alive_key(RIDE, VEHICLE) == f"{ride}/alive/v{keys.vehicle_tag(RIDE, VEHICLE)}"
    assert keys.ride_wildcard(RIDE, "imu") == f"{ride}/imu/*"


def test_tags_are_the_documented_sha256_prefixes() -> None:
    def tag(label: bytes, *parts: str) -> str:
        return hashlib.sha256(label + b"".join(struct.pack("<I", len(p.encode())) + p.encode() for p in parts)).hexdigest()[:32]

    assert keys.ride_tag(RIDE) == tag(b"rendezvous/v1/ride-tag", RIDE)
    assert keys.vehicle_tag(RIDE, VEHICLE) == tag(b"rendezvous/v1/vehicle-tag", RIDE, VEHICLE)


def test_no_key_holds_a_ride_id_or_a_vehicle_id() -> None:
    for key in _every_key(RIDE, VEHICLE):
        assert RIDE not in key and RIDE.lower() not in key.lower(), key
        assert VEHICLE not in key and VEHICLE.lower() not in key.lower(), key


def test_tags_are_32_lowercase_hex_and_unlinkable() -> None:
    rides = [f"ride-{i}" for i in range(20)]
    ride_tags = {keys.ride_tag(ride) for ride in rides}
    vehicle_tags = {keys.vehicle_tag(ride, VEHICLE) for ride in rides}
    assert all(TAG.match(tag) for tag in ride_tags | vehicle_tags)
    assert len(ride_tags) == len(vehicle_tags) == len(rides)  # one vehicle's token differs on every ride
    assert not ride_tags & vehicle_tags
    assert keys.vehicle_tag(RIDE, VEHICLE) != keys.vehicle_tag(RIDE, "vehicle-0043")
    assert keys.ride_tag(RIDE) == keys.ride_tag(RIDE)


@pytest.mark.parametrize(
    "bad", ["", "a/b", "*", "**", "a b", "x" * 129, "r$1", "ride\n"]
)
def test_ids_that_would_widen_or_break_a_key_are_refused(bad: str) -> None:
    for make in (lambda: keys.imu_key(bad, GRANT_ID), lambda: keys.ride_tag(bad), lambda: keys.vehicle_alive_key("r1", bad),
                 lambda: keys.vehicle_tag(bad, VEHICLE), lambda: keys.ride_wildcard(bad, "grant")):
        with pytest.raises(keys.InvalidKeyIdError):
            make()


def test_grant_ids_must_be_16_bytes_and_kinds_known() -> None:
    with pytest.raises(keys.InvalidKeyIdError):
        keys.grant_key("r1", b"short")
    with pytest.raises(keys.InvalidKeyIdError):
        keys.ride_wildcard("r1", "secrets")


def test_a_grant_id_is_sixteen_bytes_with_one_key_form() -> None:
    raw = bytes(range(16))
    grant_id = GrantId(raw)
    assert bytes(grant_id) == raw and grant_id.hex() == raw.hex() == str(grant_id)
    assert GrantId.from_hex(raw.hex()) == grant_id and GrantId.of(raw) == grant_id and GrantId.of(grant_id) is grant_id
    assert {grant_id: 1}[GrantId(bytearray(raw))] == 1
    assert keys.imu_key("ride-1", grant_id) == keys.imu_key("ride-1", raw)
    with pytest.raises(dataclasses.FrozenInstanceError):
        grant_id.value = bytes(16)  # type: ignore[misc]
    for text in ("", raw.hex().upper(), raw.hex()[:-1], raw.hex() + "0", "v" + raw.hex()[1:], raw.hex()[:-1] + "g"):
        with pytest.raises(InvalidGrantIdError):
            GrantId.from_hex(text)
    for value in (bytes(15), bytes(17), raw.hex()):
        with pytest.raises(InvalidGrantIdError):
            GrantId(value)  # type: ignore[arg-type]
    assert GrantId.generate() != GrantId.generate()


def test_show_requests_have_their_own_per_grant_key() -> None:
    ride = f"{keys.PREFIX}/{keys.ride_tag(RIDE)}"
    assert keys.show_key(RIDE, GRANT_ID) == f"{ride}/show/{GRANT_HEX}"
    assert keys.ride_wildcard(RIDE, "show") == f"{ride}/show/*"
    assert "show" in keys.KINDS
