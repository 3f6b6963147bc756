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


def test_the_shipped_config_checks():
    done = _run("--config", str(FOLDER / "dashcam.json"), "--check")
    assert done.returncode == 0, done.stderr
    checked = json.loads(done.stdout)
    assert checked["key_file"] == "/var/lib/rendezvous/vehicle.keys" and checked["source"] == "0"
    assert checked["rides_file"] == "/var/lib/rendezvous/rides.txt" and checked["front_end"]["detect_every"] == 3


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
def test_the_service_runs_a_vehicle_on_a_video(tmp_path, simulate_scene, vehicle_keygen, loopback_endpoint):
    scene = simulate_scene(tmp_path / "scene", seed=2)
    keys = tmp_path / "vehicle.keys"
    vehicle_keygen(keys, "dashcam-test")
    config = tmp_path / "dashcam.json"
    rides = tmp_path / "rides.txt"
    rides.write_text("ride-x\nnot a ride id\n")
    booking = BookingKey.generate("dashcam-booking").public_text
    config.write_text(json.dumps({"keys": str(keys), "booking_keys": [booking], "rides_file": str(rides),
                                  "tombstones": str(tmp_path / "tombstones"), "listen": [loopback_endpoint],
                                  "video": str(scene / "video.mp4"), "allow_missing_models": True,
                                  "models": str(tmp_path / "none"), "detect_every": 3}))
    done = _run("--config", str(config))
    assert done.returncode == 0, done.stdout + done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    assert [line["event"] for line in lines[:2]] == ["started", "rides"] and lines[-1]["event"] == "done"
    assert lines[1]["now"] == ["ride-x"] and lines[1]["invalid_lines"] == ["not a ride id"]
    assert lines[-1]["frames"] == 90


def test_the_shipped_config_amounts_to_these_vehicle_options():
    """The service maps its config onto ``vehicle_sdk.VehicleOptions`` and runs a ``Vehicle`` on them."""
    import importlib.util

    from vehicle_sdk import FrontEndConfig, RunningMode

    spec = importlib.util.spec_from_file_location("dashcam_service", SERVICE)
    service = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(service)
    options = service.vehicle_options(json.loads((FOLDER / "dashcam.json").read_text()))
    assert options.running_mode is RunningMode.LIVE
    assert options.key_file == Path("/var/lib/rendezvous/vehicle.keys")
    assert options.tombstones_file == Path("/var/lib/rendezvous/vehicle.tombstones")
    assert options.rides_file == Path("/var/lib/rendezvous/rides.txt") and options.rides == ()
    assert options.models == Path("/opt/rendezvous/models") and options.precision == "int8"
    assert options.front_end == FrontEndConfig(detect_every=3, pose_every=3)
    assert options.listen_endpoints == ("tcp/0.0.0.0:7447",) and options.settle_ms == 500
    assert options.booking_keys[0].startswith("rdzv-booking-v1:") and options.on_deleted is not None
