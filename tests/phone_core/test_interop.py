"""Two real processes on loopback: the Rust phone core (binary ``replay``, cargo feature ``transport``, the
``zenoh`` crate 1.10.2) streams a recording CSV to a Python vehicle (``vehicle_sdk.VehicleReceiver``, driven by
``vehicle.py`` beside this file). The vehicle must hold exactly what ``phone_sdk replay`` would have delivered
from the same file (the offline pipeline's series, quantised by the codec, moved to now by whole grid periods),
and the phone must accept the vehicle's signed result, refuse forged ones, and prompt the vehicle's show request.

The first run builds the ``zenoh`` crate: 2-6 minutes cold on these 2-core machines, seconds once built
(docs/phone_core.md, "Measured here").
"""

from __future__ import annotations

import json
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from phone_sdk.consent import DeviceKey
from phone_sdk.show import PROMPT_TEXT, Gesture
from shared_proto.batch import ACCELERATION_SCALE_MPS2, BATCH_SAMPLES, ROTATION_RATE_SCALE_RADPS
from shared_proto.booking import BookingKey, ticket_to_text
from shared_proto.imu.pipeline import process_csv

from ..recordings import swinging_recording_csv
from ..waiting import free_port

pytestmark = pytest.mark.slow
VEHICLE = Path(__file__).with_name("vehicle.py")
RIDE = "ride-rust-phone"
VEHICLE_ID = "vehicle-rust-interop"


def _lines(stream, out: queue.Queue) -> None:
    for line in stream:
        if line.startswith("{"):
            out.put(json.loads(line))


def _wait_for(events: queue.Queue, predicate, timeout_s: float) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            event = events.get(timeout=0.2)
        except queue.Empty:
            continue
        if predicate(event):
            return event
    raise AssertionError("the awaited event did not come")


@pytest.mark.parametrize("mode", ["peer", "client"])
def test_the_rust_phone_streams_to_the_python_vehicle_and_checks_its_results(phone_core_binary, vehicle_keygen, tmp_path, mode) -> None:
    replay = phone_core_binary("replay", features=("transport",))
    recording = swinging_recording_csv(tmp_path / "imu" / "rider.csv", 6.0, seed=11, start_s=3000.0)
    vehicle_text = vehicle_keygen(tmp_path / "vehicle.key", VEHICLE_ID)
    booking = BookingKey.generate("interop-booking")
    device_key = DeviceKey.generate()
    device_key.save(tmp_path / "ride.key")
    ticket = ticket_to_text(booking.issue(RIDE, device_key.public_bytes, VEHICLE_ID))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    vehicle = subprocess.Popen([sys.executable, str(VEHICLE), "--keys", str(tmp_path / "vehicle.key"), "--booking-key",
                                booking.public_text, "--ride", RIDE, "--listen", endpoint],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    vehicle_events: queue.Queue = queue.Queue()
    phone_events: queue.Queue = queue.Queue()
    threading.Thread(target=_lines, args=(vehicle.stdout, vehicle_events), daemon=True).start()
    phone = None
    try:
        # A client's session fails to open when nothing listens yet (Zenoh's default, as in Python): wait for the vehicle.
        _wait_for(vehicle_events, lambda e: e["event"] == "status", 30)
        phone = subprocess.Popen([str(replay), str(recording), "--ride", RIDE, "--vehicle-key", vehicle_text, "--ride-key",
                                  str(tmp_path / "ride.key"), "--ticket", ticket, "--mode", mode, "--connect", endpoint,
                                  "--speed", "2", "--wait-for-vehicle", "10", "--linger", "6"], stdout=subprocess.PIPE, text=True)
        threading.Thread(target=_lines, args=(phone.stdout, phone_events), daemon=True).start()
        grant = _wait_for(phone_events, lambda e: e["event"] == "grant", 30)
        _wait_for(vehicle_events, lambda e: e["event"] == "status" and e["held"].get(grant["grant_id"], 0) > 0, 30)
        vehicle.stdin.write("result\n")
        vehicle.stdin.flush()
        sent = _wait_for(vehicle_events, lambda e: e["event"] == "results", 10)
        vehicle.stdin.write("show\n")
        vehicle.stdin.flush()
        shown = _wait_for(vehicle_events, lambda e: e["event"] == "shows", 10)
        vehicle.stdin.write("forged\n")
        vehicle.stdin.flush()
        _wait_for(vehicle_events, lambda e: e["event"] == "forged", 10)
        assert phone.wait(timeout=60) == 0
        time.sleep(0.5)  # the last, partial batch was put at close
        vehicle.stdin.write(f"dump {tmp_path / 'held.json'}\n")
        vehicle.stdin.flush()
        _wait_for(vehicle_events, lambda e: e["event"] == "dumped", 10)
        vehicle.stdin.write("quit\n")
        vehicle.stdin.flush()
        assert vehicle.wait(timeout=30) == 0
    finally:
        for process in (phone, vehicle):
            if process is not None and process.poll() is None:
                process.kill()
    events = []
    while not phone_events.empty():
        events.append(phone_events.get())
    done = next(e for e in events if e["event"] == "done")
    matches = [e for e in events if e["event"] == "match"]
    shows = [e for e in events if e["event"] == "show"]

    # The vehicle's signed result is delivered once; the forgeries are refused and counted.
    assert [m["sequence"] for m in matches] == [sent["sequences"][grant["grant_id"]]]
    assert matches[0]["decision"] == "DECISION_MATCH" and matches[0]["track_id"] == 3
    assert done["rejections"].get("match_bad_signature") == 1 and done["rejections"].get("match_unsealed") == 1
    assert done["clock_replies"] >= 1 and done["matches_delivered"] == 1
    # The vehicle's show request is prompted: its rhythm, its sequence, the Python SDK's words for it.
    assert [(s["gesture"], s["beat_offsets_ms"], s["sequence"], s["text"]) for s in shows] == [
        ("GESTURE_KIND_RAISE", [0, 900, 2300], shown["sequences"][grant["grant_id"]], PROMPT_TEXT[Gesture.RAISE])]
    assert done["prompts_shown"] == 1

    # The vehicle holds exactly the offline series, quantised by the codec, later by whole grid periods.
    held = json.loads((tmp_path / "held.json").read_text())[grant["grant_id"]]
    offline = process_csv(recording)
    assert done["shift_ns"] % 10_000_000 == 0
    np.testing.assert_array_equal(held["utc_ns"], offline.utc_ns() + done["shift_ns"])
    np.testing.assert_array_equal(held["gap"], offline.gap)
    samples = np.array(held["samples"])
    quantised = np.concatenate([np.rint(offline.acceleration_mps2 / ACCELERATION_SCALE_MPS2) * ACCELERATION_SCALE_MPS2,
                                np.rint(offline.rotation_rate_radps / ROTATION_RATE_SCALE_RADPS) * ROTATION_RATE_SCALE_RADPS], axis=1)
    np.testing.assert_allclose(samples, quantised, rtol=0, atol=1e-9)
    # Batches are cut on multiples of the Python SDK's batch length counted from the grant's start, as the Rust core cuts them.
    assert len(offline) // BATCH_SAMPLES <= done["batches_sent"] <= len(offline) // BATCH_SAMPLES + 2
