import json
import subprocess
import sys
from pathlib import Path

import pytest
from shared_proto.booking import BookingKey

FOLDER = Path(__file__).resolve().parents[2] / "examples" / "dashcam"
SERVICE = FOLDER / "dashcam_service.py"


def _run(*args, timeout=120):
    return subprocess.run([sys.executable, str(SERVICE), *args], capture_output=True, text=True, timeout=timeout)


def test_the_shipped_config_maps_onto_the_run_command():
    done = _run("--config", str(FOLDER / "dashcam.json"), "--print-args")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(
        "python -m vehicle_sdk run --keys /var/lib/rendezvous/vehicle.keys --booking-key rdzv-booking-v1:")
    assert "--tombstones /var/lib/rendezvous/vehicle.tombstones --rides-file /var/lib/rendezvous/rides.txt " in done.stdout
    assert "--camera 0" in done.stdout and "--detect-every 3" in done.stdout


def test_unknown_config_keys_are_refused(tmp_path):
    config = tmp_path / "bad.json"
    config.write_text(json.dumps({"keys": "k", "booking_keys": ["b"], "rides": ["r"], "camra": "0"}))
    done = _run("--config", str(config))
    assert done.returncode == 2 and "camra" in done.stderr


def test_a_config_without_rides_is_refused(tmp_path):
    config = tmp_path / "no-rides.json"
    config.write_text(json.dumps({"keys": "k", "booking_keys": ["b"], "camera": "0"}))
    done = _run("--config", str(config))
    assert done.returncode == 2 and "rides_file" in done.stderr


def test_a_config_without_booking_keys_is_refused(tmp_path):
    config = tmp_path / "no-booking.json"
    config.write_text(json.dumps({"keys": "k", "rides": ["r"], "camera": "0"}))
    done = _run("--config", str(config))
    assert done.returncode == 2 and "booking_keys" in done.stderr


def test_the_systemd_unit_starts_the_service_with_its_config():
    unit = (FOLDER / "rendezvous-dashcam.service").read_text()
    assert "dashcam_service.py --config /etc/rendezvous/dashcam.json" in unit and "Restart=on-failure" in unit


@pytest.mark.slow
def test_the_service_runs_the_live_command_on_a_recording(tmp_path, simulate_scene, vehicle_keygen, loopback_endpoint):
    scene = simulate_scene(tmp_path / "scene", seed=2)
    keys = tmp_path / "vehicle.keys"
    vehicle_keygen(keys, "dashcam-test")
    config = tmp_path / "dashcam.json"
    rides = tmp_path / "rides.txt"
    rides.write_text("ride-x\n")
    booking = BookingKey.generate("dashcam-booking").public_text
    config.write_text(json.dumps({"keys": str(keys), "booking_keys": [booking], "rides_file": str(rides),
                                  "tombstones": str(tmp_path / "tombstones"), "listen": [loopback_endpoint],
                                  "recording": str(scene), "allow_missing_models": True, "models": str(tmp_path / "none")}))
    done = _run("--config", str(config))
    assert done.returncode == 0, done.stdout + done.stderr
    events = [json.loads(line)["event"] for line in done.stdout.splitlines() if line.startswith("{")]
    assert events[:3] == ["models", "listening", "rides"] and events[-1] == "done"
