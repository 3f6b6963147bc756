"""python -m vehicle_sdk keygen | public-key | receive."""

import subprocess
import sys

import pytest
from shared_proto.booking import BookingKey
from shared_proto.identity import vehicle_key_from_text

from vehicle_sdk.__main__ import main
from vehicle_sdk.vehicle_keys import VehicleKeys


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


BOOKING_KEY = BookingKey.generate("booking-1").public_text


@pytest.mark.slow
@pytest.mark.parametrize("tombstones", [None, "state/deleted-grants"], ids=["beside-the-key-file", "given"])
def test_receive_runs_and_stops_on_its_own(tmp_path, net, tombstones):
    keys = tmp_path / "v.keys"
    VehicleKeys.generate("vehicle-7").save(keys)
    extra = ["--tombstones", str(tmp_path / tombstones)] if tombstones else []
    result = subprocess.run(
        [sys.executable, "-m", "vehicle_sdk", "receive", "--keys", str(keys), "--booking-key", BOOKING_KEY,
         "--booking-key", BookingKey.generate("booking-2").public_text, "--ride", "ride-A",
         "--listen", f"tcp/127.0.0.1:{net.free_port()}", "--seconds", "1", *extra],
        capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert '"grants": {"ride-A": []}' in result.stdout
    # Deletions are remembered on disk (the file is there from the start, private to the vehicle's user).
    stored = tmp_path / (tombstones or "v.keys.tombstones")
    assert stored.is_file() and stored.stat().st_mode & 0o077 == 0


def test_receive_refuses_a_bad_ride_id(tmp_path, capsys):
    keys = tmp_path / "v.keys"
    VehicleKeys.generate("vehicle-7").save(keys)
    assert main(["receive", "--keys", str(keys), "--booking-key", BOOKING_KEY, "--ride", "bad/ride"]) == 2
    [line] = capsys.readouterr().err.splitlines()
    assert line.startswith("receive: error: ") and "bad/ride" in line, line


@pytest.mark.parametrize("booking_key", ["", "rdzv-booking-v1:", "rdzv-booking-v1:AAAA", "rdzv-vehicle-v1:AAAA",
                                         BOOKING_KEY[:-4]])
def test_receive_refuses_a_bad_booking_key_in_one_line(tmp_path, capsys, booking_key):
    keys = tmp_path / "v.keys"
    VehicleKeys.generate("vehicle-7").save(keys)
    assert main(["receive", "--keys", str(keys), "--booking-key", BOOKING_KEY, "--booking-key", booking_key,
                 "--ride", "ride-A", "--seconds", "0.1"]) == 2
    [line] = capsys.readouterr().err.splitlines()
    assert line.startswith("receive: error: ") and "booking key" in line, line


def test_receive_needs_a_booking_key(tmp_path, capsys):
    keys = tmp_path / "v.keys"
    VehicleKeys.generate("vehicle-7").save(keys)
    with pytest.raises(SystemExit) as exited:
        main(["receive", "--keys", str(keys), "--ride", "ride-A", "--seconds", "0.1"])
    assert exited.value.code == 2 and "--booking-key" in capsys.readouterr().err


def _bad_key_files(folder) -> dict:
    """One key file of each kind ``receive`` must refuse in one line: name -> path."""
    good = folder / "good.keys"
    VehicleKeys.generate("vehicle-7").save(good)
    text = good.read_text()
    files = {"missing": folder / "missing.keys", "a directory": folder}
    for name, content, mode in (("empty", "", 0o600), ("truncated", text[: len(text) // 2], 0o600),
                                ("not a key file", '{"format": "other"}', 0o600), ("readable by all", text, 0o644)):
        path = folder / f"{name.replace(' ', '-')}.keys"
        path.write_text(content)
        path.chmod(mode)
        files[name] = path
    return files


def test_receive_refuses_each_bad_key_file_in_one_line(tmp_path, capsys):
    for name, path in _bad_key_files(tmp_path).items():
        assert main(["receive", "--keys", str(path), "--booking-key", BOOKING_KEY, "--ride", "ride-A",
                     "--seconds", "0.1"]) == 2, name
        [line] = capsys.readouterr().err.splitlines()
        assert line.startswith("receive: error: ") and str(path) in line, line


def test_receive_with_a_bad_key_file_exits_2_without_a_traceback(tmp_path):
    path = _bad_key_files(tmp_path)["readable by all"]
    result = subprocess.run([sys.executable, "-m", "vehicle_sdk", "receive", "--keys", str(path), "--booking-key",
                             BOOKING_KEY, "--ride", "r1", "--seconds", "0.1"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        f"receive: error: key file {path} has mode 0644, open to group or others; make it private with: "
        f"chmod 600 {path}"]
