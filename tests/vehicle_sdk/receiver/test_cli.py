"""python -m vehicle_sdk keygen | public-key | receive."""

import subprocess
import sys

import pytest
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


@pytest.mark.slow
def test_receive_runs_and_stops_on_its_own(tmp_path, net):
    keys = tmp_path / "v.keys"
    VehicleKeys.generate("vehicle-7").save(keys)
    result = subprocess.run(
        [sys.executable, "-m", "vehicle_sdk", "receive", "--keys", str(keys), "--ride", "ride-A",
         "--listen", f"tcp/127.0.0.1:{net.free_port()}", "--seconds", "1"],
        capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert '"grants": {"ride-A": []}' in result.stdout


def test_receive_refuses_a_bad_ride_id(tmp_path):
    keys = tmp_path / "v.keys"
    VehicleKeys.generate("vehicle-7").save(keys)
    assert main(["receive", "--keys", str(keys), "--ride", "bad/ride"]) == 2
