import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from shared_proto.imu.recording import write_recording_csv
from rendezvous.v1 import match_pb2
from shared_proto.booking import BookingKey

from vehicle_sdk.receiver import VehicleReceiver, VehicleReceiverOptions
from vehicle_sdk.vehicle_keys import VehicleKeys

from ..waiting import wait_until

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



def _app(keys: VehicleKeys, booking_key: Path, endpoint: str, csv: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(APP), "--ride", RIDE, "--vehicle-key", keys.public_text,
                             "--booking-key", str(booking_key), "--connect", endpoint, "--recording", str(csv),
                             "--cancel-after", "12"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.mark.slow
def test_rider_app_hears_found_you_move_your_phone_the_beat_and_stops_sharing(tmp_path, loopback_endpoint):
    keys = VehicleKeys.generate("vehicle-app")
    booking = BookingKey.generate("booking-app")  # the booking backend the app's script simulates
    booking.save(tmp_path / "booking.key")
    csv = tmp_path / "phone.csv"
    _recording(csv)
    options = VehicleReceiverOptions(keys=keys, booking_keys=(booking.public_text,), rides=(RIDE,), listen_endpoints=(loopback_endpoint,))
    with VehicleReceiver(options) as receiver:
        app = _app(keys, tmp_path / "booking.key", loopback_endpoint, csv)
        try:
            assert wait_until(lambda: bool(receiver.grants(RIDE)), 20), receiver.rejection_counts()
            grant = receiver.grants(RIDE)[0]
            # The phone declares its match subscriber before its liveliness token: once the vehicle sees the
            # phone, a result put on match/{grant} reaches it.
            assert wait_until(lambda: receiver.phone_present(RIDE, grant), 10)
            receiver.publish_result(RIDE, grant, match_pb2.DECISION_MATCH, track_id=3, confidence=0.9,
                                    window_start_utc_ns=time.time_ns() - 5_000_000_000, window_end_utc_ns=time.time_ns())
            receiver.send_show_request(RIDE, grant, [0, 900, 2200])  # the vehicle asks for a gesture
            output, _ = app.communicate(timeout=40)
        finally:
            app.kill()
        assert app.returncode == 0, output
        assert "APP: sharing acceleration, rotation_rate" in output
        assert "the vehicle has found you (confidence 0.90)" in output
        assert "move your phone a little" in output
        assert "APP: Raise your phone and move it to the beat (beats at +0.0 s, +0.9 s, +2.2 s)" in output
        assert [line for line in output.splitlines() if "* beat" in line] == [
            f"APP: * beat {index}/3 *  (screen flash, haptic pulse)" for index in (1, 2, 3)]
        assert "sharing stopped" in output
        assert wait_until(lambda: receiver.grants(RIDE) == [], 5)
        assert receiver.rejection_counts().get("unbooked", 0) == 0


@pytest.mark.slow
def test_a_vehicle_that_does_not_trust_the_booking_refuses_the_app_as_unbooked(tmp_path, loopback_endpoint):
    keys = VehicleKeys.generate("vehicle-app")
    BookingKey.generate("booking-app").save(tmp_path / "booking.key")
    csv = tmp_path / "phone.csv"
    _recording(csv, moving_s=2.0, still_s=0.0)
    other_booking = BookingKey.generate("booking-other").public_text
    options = VehicleReceiverOptions(keys=keys, booking_keys=(other_booking,), rides=(RIDE,), listen_endpoints=(loopback_endpoint,))
    with VehicleReceiver(options) as receiver:
        app = _app(keys, tmp_path / "booking.key", loopback_endpoint, csv)
        try:
            assert wait_until(lambda: receiver.rejection_counts().get("unbooked", 0) >= 1, 20), receiver.rejection_counts()
            output, _ = app.communicate(timeout=40)
        finally:
            app.kill()
        assert app.returncode == 0, output
        assert receiver.grants(RIDE) == []
