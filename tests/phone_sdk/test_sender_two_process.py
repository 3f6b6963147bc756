"""Two real processes over Zenoh on loopback: the phone (``python -m phone_sdk replay``) and a
vehicle-side subscriber (``zenoh_subscriber.py``) that decrypts what it receives."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cryptography.hazmat.primitives import serialization

from shared_proto.batch import ACCELERATION_SCALE_MPS2, ROTATION_RATE_SCALE_RADPS
from phone_sdk.consent import DeviceKey
from shared_proto.imu.grid import SAMPLE_PERIOD_NS
from shared_proto.imu.pipeline import process_csv
from shared_proto.booking import ticket_to_text
from shared_proto.contract import PADDED_BATCH_BYTES

from ..recordings import swinging_recording_csv
from .conftest import free_port
from .wire import ticket_for

pytestmark = pytest.mark.slow
SUBSCRIBER = Path(__file__).with_name("zenoh_subscriber.py")
RIDE = "ride-two-proc"


def _secret_hex(vehicle) -> str:
    return vehicle.encryption_private.private_bytes(
        serialization.Encoding.Raw, serialization.PrivateFormat.Raw, serialization.NoEncryption()
    ).hex()


def _subscriber(vehicle, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(SUBSCRIBER), "--ride", RIDE, "--vehicle-secret", _secret_hex(vehicle), "--out", str(out), "--timeout", "40", *extra]
    )


def _phone(vehicle, recording: Path, *extra: str) -> subprocess.Popen:
    """``python -m phone_sdk replay`` with a fresh ride key file (beside the recording) and its booking ticket."""
    device_key = DeviceKey.generate()
    ride_key = recording.with_name(f"ride-{device_key.public_bytes.hex()[:8]}.key")
    device_key.save(ride_key)
    return subprocess.Popen(
        [sys.executable, "-m", "phone_sdk", "replay", str(recording), "--ride", RIDE, "--vehicle-key", vehicle.text,
         "--ride-key", str(ride_key), "--ticket", ticket_to_text(ticket_for(device_key, RIDE, vehicle)), "--no-progress", *extra],
        stdout=subprocess.PIPE,
        text=True,
    )


def _contiguous(batches: list[dict], samples: dict) -> bool:
    """Each batch starts where the previous one ended: no sample missing or repeated."""
    for previous, current in zip(batches, batches[1:]):
        if current["sequence"] != previous["sequence"] + len(samples[str(previous["sequence"])]["gap"]):
            return False
    return True


def _second_subscriber_got_every_batch(phone, second, seen_path):
    """Both processes end cleanly, and history plus live batches of the second subscriber hold every batch the
    phone sent, once, with contiguous samples. Returns what the subscriber saw."""
    phone_out, _ = phone.communicate(timeout=60)
    assert phone.returncode == 0
    assert second.wait(timeout=60) == 0
    done = json.loads(phone_out.strip().splitlines()[-1])
    seen = json.loads(seen_path.read_text())
    by_sequence = {batch["sequence"]: batch for batch in seen["history"] + seen["live"]}
    assert len(by_sequence) == done["batches_sent"]
    assert _contiguous([by_sequence[s] for s in sorted(by_sequence)], seen["samples"])
    return seen


def test_every_sample_arrives_once_in_order_equal_to_offline_and_only_for_the_right_key(tmp_path, vehicle):
    recording = swinging_recording_csv(tmp_path / "imu" / "rider.csv", 4.0, seed=7, start_s=2000.0)
    port = free_port()
    out = tmp_path / "seen.json"
    subscriber = _subscriber(vehicle, out, "--listen", f"tcp/127.0.0.1:{port}")
    phone = _phone(vehicle, recording, "--connect", f"tcp/127.0.0.1:{port}", "--speed", "4", "--wait-for-vehicle", "10", "--linger", "3")
    phone_out, _ = phone.communicate(timeout=60)
    assert phone.returncode == 0
    assert subscriber.wait(timeout=60) == 0
    done = json.loads(phone_out.strip().splitlines()[-1])
    seen = json.loads(out.read_text())

    live = seen["live"]
    sequences = [batch["sequence"] for batch in live]
    assert len(live) == done["batches_sent"] > 0
    assert sequences == sorted(set(sequences))  # once each, in order
    assert _contiguous(live, seen["samples"])
    assert seen["wrong_key_opened"] is False and seen["wrong_batch_key_opened"] is False
    assert seen["clock_replies"] == 1
    assert seen["padded_bytes"] and set(seen["padded_bytes"]) <= set(PADDED_BATCH_BYTES)

    # What arrived is the offline pipeline's output, sample for sample (quantised by the codec),
    # later by a whole number of grid periods: the replay moves the recording to now, after the
    # grant's not-before, so the first sample sent is the offline series' first.
    offline = process_csv(recording)
    assert (seen["samples"][str(sequences[0])]["start_utc_ns"] - offline.start_utc_ns) % SAMPLE_PERIOD_NS == 0
    acceleration = np.concatenate([seen["samples"][str(s)]["acceleration_mps2"] for s in sequences])
    rotation = np.concatenate([seen["samples"][str(s)]["rotation_rate_radps"] for s in sequences])
    expected = offline[: len(acceleration)]
    assert len(expected) == len(acceleration) == len(offline)
    assert np.allclose(acceleration, np.rint(expected.acceleration_mps2 / ACCELERATION_SCALE_MPS2) * ACCELERATION_SCALE_MPS2, rtol=0, atol=1e-9)
    assert np.allclose(rotation, np.rint(expected.rotation_rate_radps / ROTATION_RATE_SCALE_RADPS) * ROTATION_RATE_SCALE_RADPS, rtol=0, atol=1e-9)


def test_a_vehicle_that_drops_off_and_comes_back_gets_the_history_and_the_phone_carries_on(tmp_path, vehicle):
    recording = swinging_recording_csv(tmp_path / "rider.csv", 6.0, seed=7, start_s=2000.0)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    phone = _phone(vehicle, recording, "--listen", endpoint, "--speed", "1", "--linger", "3")
    first = _subscriber(vehicle, tmp_path / "first.json", "--connect", endpoint, "--stop-after-batches", "4")
    assert first.wait(timeout=30) == 3  # died abruptly, no clean close: the link is simply lost
    second = _subscriber(vehicle, tmp_path / "second.json", "--connect", endpoint)
    seen = _second_subscriber_got_every_batch(phone, second, tmp_path / "second.json")
    # The history (10 s) reaches back to the first batch; live batches continue after it.
    assert seen["history"] and seen["live"]
    assert [b["sequence"] for b in seen["history"]] == sorted(b["sequence"] for b in seen["history"])


def test_a_phone_that_connects_reconnects_when_the_vehicle_comes_back(tmp_path, vehicle):
    recording = swinging_recording_csv(tmp_path / "rider.csv", 7.0, seed=7, start_s=2000.0)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    first = _subscriber(vehicle, tmp_path / "first.json", "--listen", endpoint, "--stop-after-batches", "4")
    phone = _phone(vehicle, recording, "--connect", endpoint, "--speed", "1", "--wait-for-vehicle", "10", "--linger", "3")
    assert first.wait(timeout=30) == 3  # the vehicle's process dies: the phone's link is gone
    second = _subscriber(vehicle, tmp_path / "second.json", "--listen", endpoint)  # back on the same endpoint
    seen = _second_subscriber_got_every_batch(phone, second, tmp_path / "second.json")
    assert seen["live"], "the phone reconnected and kept streaming"
