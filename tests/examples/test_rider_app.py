import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from phone_sdk.recording import write_recording_csv
from rendezvous.v1 import match_pb2

from vehicle_sdk.receiver import VehicleReceiver, VehicleReceiverOptions
from vehicle_sdk.vehicle_keys import VehicleKeys

APP = Path(__file__).resolve().parents[2] / "examples" / "rider_app" / "rider_app.py"
RIDE = "ride-rider-app"


def _recording(path, moving_s=6.0, still_s=7.0):
    """A walk (about 1.8 Hz bounce) then the phone left still on a table."""
    seconds = np.arange(0, moving_s + still_s, 0.01) + 1000.0
    walking = (seconds - 1000.0) < moving_s
    acceleration_g = np.zeros((len(seconds), 3))
    acceleration_g[:, 2] = np.where(walking, 0.15 * np.sin(2 * np.pi * 1.8 * seconds), 0.0)
    rotation = np.zeros((len(seconds), 3))
    rotation[:, 0] = np.where(walking, 0.5 * np.sin(2 * np.pi * 0.9 * seconds), 0.0)
    write_recording_csv(path, seconds, np.zeros(len(seconds), np.int64) + time.time_ns(), acceleration_g, rotation)


@pytest.mark.slow
def test_rider_app_hears_found_you_move_your_phone_and_stops_sharing(tmp_path, loopback_endpoint):
    keys = VehicleKeys.generate("vehicle-app")
    csv = tmp_path / "phone.csv"
    _recording(csv)
    endpoint = loopback_endpoint
    options = VehicleReceiverOptions(keys=keys, rides=(RIDE,), listen_endpoints=(endpoint,))
    with VehicleReceiver(options) as receiver:
        app = subprocess.Popen([sys.executable, str(APP), "--ride", RIDE, "--vehicle-key", keys.public_text,
                                "--connect", endpoint, "--recording", str(csv), "--cancel-after", "12"],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            deadline = time.monotonic() + 20
            while not receiver.grants(RIDE) and time.monotonic() < deadline:
                time.sleep(0.1)
            grant = receiver.grants(RIDE)[0]
            time.sleep(1.0)
            receiver.publish_result(RIDE, grant, match_pb2.DECISION_MATCH, track_id=3, confidence=0.9,
                                    window_start_utc_ns=time.time_ns() - 5_000_000_000, window_end_utc_ns=time.time_ns())
            output, _ = app.communicate(timeout=40)
        finally:
            app.kill()
        assert app.returncode == 0, output
        assert "APP: sharing acceleration, rotation_rate" in output
        assert "the vehicle has found you (confidence 0.90)" in output
        assert "move your phone a little" in output
        assert "sharing stopped" in output
        deadline = time.monotonic() + 5
        while receiver.grants(RIDE) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert receiver.grants(RIDE) == []
