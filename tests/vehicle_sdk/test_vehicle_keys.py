import os

import pytest
from shared_proto.identity import vehicle_key_from_text

from vehicle_sdk.vehicle_keys import VehicleKeyFileError, VehicleKeys


def test_keys_round_trip_through_a_private_file(tmp_path):
    keys = VehicleKeys.generate("vehicle-7")
    path = tmp_path / "vehicle.keys"
    keys.save(path)
    assert os.stat(path).st_mode & 0o777 == 0o600
    loaded = VehicleKeys.load(path)
    assert loaded.public_key == keys.public_key
    assert vehicle_key_from_text(loaded.public_text) == keys.public_key
    with pytest.raises(VehicleKeyFileError):
        keys.save(path)
    assert "private" not in repr(keys)


@pytest.mark.parametrize("text", ["", "{}", "[1]", '{"format": "rendezvous-vehicle-keys/1"}',
                                  '{"format": "rendezvous-vehicle-keys/1", "vehicle_id": "a/b", '
                                  '"x25519_private": "AAAA", "ed25519_private": "AAAA"}'])
def test_bad_key_files_raise_a_typed_error(tmp_path, text):
    path = tmp_path / "bad.keys"
    path.write_text(text)
    with pytest.raises(VehicleKeyFileError):
        VehicleKeys.load(path)
    with pytest.raises(VehicleKeyFileError):
        VehicleKeys.load(tmp_path / "missing.keys")
