import json
import os

import pytest
from shared_proto.identity import vehicle_key_from_text

from vehicle_sdk.vehicle_keys import KEY_FILE_FORMAT, VehicleKeyFileError, VehicleKeys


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


def test_an_overwritten_key_file_ends_up_private(tmp_path):
    path = tmp_path / "vehicle.keys"
    path.write_text("old")
    path.chmod(0o644)
    keys = VehicleKeys.generate("vehicle-7")
    keys.save(path, overwrite=True)
    assert os.stat(path).st_mode & 0o777 == 0o600
    assert VehicleKeys.load(path).public_key == keys.public_key


def _valid_document() -> dict:
    return json.loads(VehicleKeys.generate("vehicle-7").to_json())


def _truncated() -> str:
    text = VehicleKeys.generate("vehicle-7").to_json()
    return text[: len(text) // 2]


BAD_KEY_FILES = {
    "empty": ("", "is empty"),
    "blank": ("\n  \n", "is empty"),
    "truncated": (_truncated(), "not JSON, or cut short"),
    "not JSON": ("vehicle-7 secret", "not JSON, or cut short"),
    "a list": ("[1]", f"not a {KEY_FILE_FORMAT} key file"),
    "no format": ("{}", f"not a {KEY_FILE_FORMAT} key file"),
    "another format": (json.dumps({**_valid_document(), "format": "ssh-ed25519"}), f"not a {KEY_FILE_FORMAT}"),
    "no keys": (json.dumps({"format": KEY_FILE_FORMAT, "vehicle_id": "vehicle-7"}), "no 'x25519_private' field"),
    "bad vehicle id": (json.dumps({**_valid_document(), "vehicle_id": "a/b"}), "bad vehicle id or key"),
    "short key": (json.dumps({**_valid_document(), "x25519_private": "AAAA"}), "bad vehicle id or key"),
    "key not text": (json.dumps({**_valid_document(), "ed25519_private": 7}), "bad vehicle id or key"),
    "not UTF-8": (b"\xff\xfe\x00", "is not UTF-8 text"),
}


@pytest.mark.parametrize("content, message", BAD_KEY_FILES.values(), ids=BAD_KEY_FILES.keys())
def test_a_bad_key_file_raises_one_sentence_naming_it(tmp_path, content, message):
    path = tmp_path / "bad.keys"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    path.chmod(0o600)
    with pytest.raises(VehicleKeyFileError) as raised:
        VehicleKeys.load(path)
    assert message in str(raised.value) and str(path) in str(raised.value)
    assert "\n" not in str(raised.value)


def test_a_missing_file_or_a_directory_raises_naming_it(tmp_path):
    for path, message in ((tmp_path / "missing.keys", "No such file or directory"),
                          (tmp_path, "is not a regular file")):
        with pytest.raises(VehicleKeyFileError, match=message) as raised:
            VehicleKeys.load(path)
        assert str(path) in str(raised.value)


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    path = tmp_path / "keys.fifo"
    os.mkfifo(path, 0o600)
    with pytest.raises(VehicleKeyFileError, match="is not a regular file"):
        VehicleKeys.load(path)


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o610, 0o620, 0o666, 0o700 | 0o001])
def test_a_key_file_open_to_group_or_others_is_refused(tmp_path, mode):
    path = tmp_path / "vehicle.keys"
    keys = VehicleKeys.generate("vehicle-7")
    keys.save(path)
    path.chmod(mode)
    with pytest.raises(VehicleKeyFileError) as raised:
        VehicleKeys.load(path)
    assert f"mode {mode:04o}" in str(raised.value) and f"chmod 600 {path}" in str(raised.value)
    assert VehicleKeys.load(path, allow_insecure_permissions=True).public_key == keys.public_key


def test_the_owners_own_bits_do_not_matter(tmp_path):
    path = tmp_path / "vehicle.keys"
    VehicleKeys.generate("vehicle-7").save(path)
    for mode in (0o400, 0o700):
        path.chmod(mode)
        assert VehicleKeys.load(path).vehicle_id == "vehicle-7"


def test_a_key_file_that_cannot_be_written_raises_the_typed_error(tmp_path):
    with pytest.raises(VehicleKeyFileError, match="cannot write key file"):
        VehicleKeys.generate("vehicle-7").save(tmp_path / "no-such-folder" / "vehicle.keys")
