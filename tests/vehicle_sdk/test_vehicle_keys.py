import os
import subprocess
import sys

import pytest
from shared_proto.identity import vehicle_key_from_text

from vehicle_sdk.__main__ import main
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


def test_keygen_prints_the_public_text(tmp_path, capsys):
    path = tmp_path / "v.keys"
    assert main(["keygen", "--vehicle-id", "vehicle-7", "--out", str(path)]) == 0
    printed = capsys.readouterr().out.strip()
    assert vehicle_key_from_text(printed) == VehicleKeys.load(path).public_key
    assert main(["public-key", str(path)]) == 0
    assert capsys.readouterr().out.strip() == printed
    assert main(["keygen", "--vehicle-id", "vehicle-7", "--out", str(path)]) == 2


def test_the_module_runs_as_a_program(tmp_path):
    result = subprocess.run([sys.executable, "-m", "vehicle_sdk", "--help"], capture_output=True, text=True, check=True)
    assert "keygen" in result.stdout and "receive" in result.stdout
