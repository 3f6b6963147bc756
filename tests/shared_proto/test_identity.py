import pytest
from rendezvous.v1 import common_pb2

from shared_proto import identity


def _key(**overrides) -> common_pb2.VehiclePublicKey:
    fields = dict(vehicle_id="veh-1", encryption_key_x25519=bytes(32), signing_key_ed25519=bytes(range(32)))
    fields.update(overrides)
    return common_pb2.VehiclePublicKey(**fields)


def test_text_form_round_trips() -> None:
    text = identity.vehicle_key_to_text(_key())
    assert text.startswith("rdzv-vehicle-v1:")
    assert identity.vehicle_key_from_text(text) == _key()


@pytest.mark.parametrize(
    "text",
    ["", "rdzv-vehicle-v1:", "rdzv-vehicle-v1:!!!", "ssh-ed25519 AAAA", "rdzv-vehicle-v1:" + "A" * 600, None, 42],
)
def test_what_is_not_a_vehicle_key_is_refused_with_a_typed_error(text) -> None:
    with pytest.raises(identity.InvalidVehicleKeyError):
        identity.vehicle_key_from_text(text)


def test_keys_of_the_wrong_size_or_unsafe_ids_are_refused() -> None:
    for bad in (_key(encryption_key_x25519=bytes(31)), _key(signing_key_ed25519=b""), _key(vehicle_id="a/b")):
        with pytest.raises(identity.InvalidVehicleKeyError):
            identity.vehicle_key_to_text(bad)
