import stat
import subprocess
import sys

import numpy as np
import pytest

from phone_sdk.__main__ import main as cli
from phone_sdk.consent import DeviceKey
from shared_proto.imu.recording import write_recording_csv
from phone_sdk.replay import build_parser, main
from shared_proto.booking import ticket_to_text

from .wire import ticket_for


@pytest.fixture
def booked(tmp_path, vehicle) -> list[str]:
    """The ride arguments of a booked ride r1: vehicle key, a ride key file and its ticket."""
    device_key = DeviceKey.generate()
    device_key.save(tmp_path / "ride.key")
    return ["--ride", "r1", "--vehicle-key", vehicle.text, "--ride-key", str(tmp_path / "ride.key"),
            "--ticket", ticket_to_text(ticket_for(device_key, "r1", vehicle))]


def _with(arguments: list[str], option: str, value: str) -> list[str]:
    """``arguments`` with ``option``'s value replaced."""
    changed = list(arguments)
    changed[changed.index(option) + 1] = value
    return changed


def test_help_names_the_command_and_its_options(capsys):
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for option in ("--ride", "--vehicle-key", "--ride-key", "--ticket", "--speed", "--connect", "--listen", "--fields"):
        assert option in text
    assert cli([]) == 2 and cli(["--help"]) == 0 and cli(["nonsense"]) == 2
    assert "ride-key" in capsys.readouterr().out


def test_bad_inputs_exit_with_a_message_not_a_traceback(tmp_path, capsys, booked):
    csv = write_recording_csv(tmp_path / "r.csv", np.array([1.0, 1.01]), np.array([1, 2]) + 10**18, np.zeros((2, 3)), np.zeros((2, 3)))
    assert main([str(csv), *_with(booked, "--vehicle-key", "not-a-key")]) == 2
    assert "--vehicle-key" in capsys.readouterr().err
    assert main([str(tmp_path / "missing.csv"), *booked]) == 2
    assert main([str(csv), *booked, "--speed", "0"]) == 2
    assert main([str(csv), *booked, "--fields", "location"]) == 2
    assert main([str(csv), *_with(booked, "--ride", "bad/ride")]) == 2
    empty = write_recording_csv(tmp_path / "empty.csv", np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))
    assert main([str(empty), *booked]) == 2
    capsys.readouterr()
    (tmp_path / "garbage.key").write_text("not a key")
    assert main([str(csv), *_with(booked, "--ride-key", str(tmp_path / "garbage.key"))]) == 2
    assert main([str(csv), *_with(booked, "--ride-key", str(tmp_path / "missing.key"))]) == 2
    assert main([str(csv), *_with(booked, "--ticket", "rdzv-ticket-v1:AAAA")]) == 2
    assert main([str(csv), *_with(booked, "--ticket", "hello")]) == 2
    assert len(capsys.readouterr().err.splitlines()) == 4


def test_a_ticket_for_another_ride_key_exits_2(tmp_path, vehicle, booked):
    csv = write_recording_csv(tmp_path / "r.csv", np.array([1.0, 1.01]), np.array([1, 2]) + 10**18, np.zeros((2, 3)), np.zeros((2, 3)))
    someone_else = ticket_to_text(ticket_for(DeviceKey.generate(), "r1", vehicle))
    assert main([str(csv), *_with(booked, "--ticket", someone_else), "--no-progress"]) == 2


def test_ride_key_makes_a_fresh_private_key_file_and_prints_its_public_key(tmp_path):
    def ride_key(path):
        return subprocess.run([sys.executable, "-m", "phone_sdk", "ride-key", "--out", str(path)], capture_output=True, text=True, timeout=60)

    first, second = ride_key(tmp_path / "a.key"), ride_key(tmp_path / "b.key")
    assert first.returncode == second.returncode == 0, first.stderr
    assert stat.S_IMODE((tmp_path / "a.key").stat().st_mode) == 0o600
    assert first.stdout.strip() == DeviceKey.load(tmp_path / "a.key").public_text
    assert second.stdout.strip() == DeviceKey.load(tmp_path / "b.key").public_text != first.stdout.strip()
    before = (tmp_path / "a.key").read_bytes()
    again = ride_key(tmp_path / "a.key")
    assert again.returncode == 2 and again.stdout == "" and len(again.stderr.splitlines()) == 1
    assert (tmp_path / "a.key").read_bytes() == before  # never replaced
