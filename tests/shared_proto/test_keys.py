import pytest

from shared_proto import keys

GRANT_ID = bytes(range(16))


def test_key_expressions_follow_the_design() -> None:
    assert keys.grant_key("r1", GRANT_ID) == "rendezvous/v1/ride/r1/grant/000102030405060708090a0b0c0d0e0f"
    assert keys.imu_key("r1", GRANT_ID) == "rendezvous/v1/ride/r1/imu/000102030405060708090a0b0c0d0e0f"
    assert keys.match_key("r1", "veh-9") == "rendezvous/v1/ride/r1/match/veh-9"
    assert keys.clock_key("r1", "veh-9") == "rendezvous/v1/ride/r1/clock/veh-9"
    assert keys.alive_key("r1", "phone_2") == "rendezvous/v1/ride/r1/alive/phone_2"
    assert keys.ride_wildcard("r1", "imu") == "rendezvous/v1/ride/r1/imu/*"


@pytest.mark.parametrize("bad", ["", "a/b", "*", "**", "a b", "x" * 129, "r$1"])
def test_ids_that_would_widen_or_break_a_key_are_refused(bad: str) -> None:
    with pytest.raises(keys.InvalidKeyIdError):
        keys.imu_key(bad, GRANT_ID)
    with pytest.raises(keys.InvalidKeyIdError):
        keys.match_key("r1", bad)


def test_grant_ids_must_be_16_bytes() -> None:
    with pytest.raises(keys.InvalidKeyIdError):
        keys.grant_key("r1", b"short")
