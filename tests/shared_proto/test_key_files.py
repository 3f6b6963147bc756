"""Key files: written private, never replaced unless asked, refused when open to others or not of their format."""

import os
import stat

import pytest

from shared_proto.key_files import KeyFileError, b64, read_key_file, unb64, write_key_file

FORMAT = "rendezvous-test-key/1"


def test_a_key_file_is_written_0600_and_read_back(tmp_path):
    path = tmp_path / "k.key"
    write_key_file(path, {"format": FORMAT, "secret": b64(b"\x00\xff" * 16)})
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert unb64(read_key_file(path, FORMAT)["secret"]) == b"\x00\xff" * 16


def test_an_existing_key_file_is_replaced_only_when_asked_and_then_made_private(tmp_path):
    path = tmp_path / "k.key"
    path.write_text("old")
    os.chmod(path, 0o644)
    with pytest.raises(KeyFileError, match="exists"):
        write_key_file(path, {"format": FORMAT})
    write_key_file(path, {"format": FORMAT}, overwrite=True)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and read_key_file(path, FORMAT) == {"format": FORMAT}


@pytest.mark.parametrize(
    ("content", "mode", "message"),
    [
        ('{"format": "rendezvous-test-key/1"}', 0o640, "has mode 0640, open to group or others; make it private"),
        ("", 0o600, "is empty"),
        ('{"format": "rendezvous-test-', 0o600, "not JSON, or cut short"),
        ('{"format": "other/1"}', 0o600, "not a rendezvous-test-key/1 key file"),
        ("[1, 2]", 0o600, "not a rendezvous-test-key/1 key file"),
    ],
)
def test_bad_key_files_are_refused_with_one_sentence_naming_the_path(tmp_path, content, mode, message):
    path = tmp_path / "k.key"
    path.write_text(content)
    os.chmod(path, mode)
    with pytest.raises(KeyFileError, match=message) as error:
        read_key_file(path, FORMAT)
    assert str(path) in str(error.value) and "\n" not in str(error.value)


def test_missing_files_and_directories_are_refused(tmp_path):
    with pytest.raises(KeyFileError, match="cannot read key file"):
        read_key_file(tmp_path / "missing.key", FORMAT)
    with pytest.raises(KeyFileError, match="not a regular file"):
        read_key_file(tmp_path, FORMAT)


def test_base64url_is_strict():
    assert unb64(b64(b"\xfb\xff")) == b"\xfb\xff"
    with pytest.raises(ValueError):
        unb64("!!!!")
