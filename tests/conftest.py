"""Fixtures the suites of several packages share: simulated scenes, vehicle keys, loopback endpoints."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Callable

import pytest
from hypothesis import settings

from .waiting import free_port

# Hypothesis fails an example that takes over 200 ms by default: a timed assertion, and these machines are
# shared (a suite run beside a simulation failed on it). Speed is the benchmarks' business.
settings.register_profile("untimed", deadline=None)
settings.load_profile("untimed")

REAL_IMU_DIR = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real_imu"


@pytest.fixture(scope="session")
def real_imu_dir() -> Path:
    """The real phone recordings in ../shared/data beside the checkout (read in place)."""
    if not REAL_IMU_DIR.exists():
        pytest.fail(f"the real recordings are expected at {REAL_IMU_DIR} (../shared/data beside the checkout)")
    return REAL_IMU_DIR


@pytest.fixture
def loopback_endpoint() -> str:
    """A Zenoh endpoint on a loopback TCP port nobody listens on right now (bound and released)."""
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture
def simulate_scene() -> Callable[..., Path]:
    """``simulate_scene(out, seed=, people=, seconds=)``: a recording folder written by ``training.sim scene``."""

    def make(out: Path, *, seed: int, people: int = 2, seconds: float = 3.0) -> Path:
        subprocess.run([sys.executable, "-m", "training.sim", "scene", "--seed", str(seed), "--people", str(people),
                        "--seconds", str(seconds), "--out", str(out)], check=True, capture_output=True)
        return out

    return make


@pytest.fixture
def vehicle_keygen() -> Callable[[Path, str], str]:
    """``vehicle_keygen(path, vehicle_id)``: writes a vehicle's key file, returns its public key string."""

    def make(path: Path, vehicle_id: str) -> str:
        printed = subprocess.run([sys.executable, "-m", "vehicle_sdk", "keygen", "--vehicle-id", vehicle_id,
                                  "--out", str(path)], check=True, capture_output=True, text=True).stdout.split()
        return next(word for word in printed if word.startswith("rdzv-vehicle-v1:"))

    return make


@pytest.fixture
def booked_rider(tmp_path: Path) -> Callable[[str, str], tuple[str, list[str]]]:
    """``booked_rider(ride_id, vehicle_id)``: a booking key and, for one rider of that ride in that vehicle, a
    fresh ride key file and the booking's ticket for it. Returns the booking's public text (``--booking-key``
    of the vehicle) and the replay's ``--ride-key FILE --ticket TEXT`` arguments."""
    from phone_sdk.consent import DeviceKey
    from shared_proto.booking import BookingKey, ticket_to_text

    booking = BookingKey.generate("test-booking")

    def book(ride_id: str, vehicle_id: str) -> tuple[str, list[str]]:
        ride_key = DeviceKey.generate()
        path = tmp_path / f"ride-{ride_id}-{ride_key.public_text[:8]}.key"
        ride_key.save(path)
        ticket = ticket_to_text(booking.issue(ride_id, ride_key.public_bytes, vehicle_id))
        return booking.public_text, ["--ride-key", str(path), "--ticket", ticket]

    return book
