"""A real phone_sdk process and a real vehicle_sdk process over Zenoh on loopback: grant, batches,
clock and a signed result; the phone process is killed mid-stream and started again. The vehicle
loses only the gap, notices the phone gone and back, measures the phone's clock running 250 ms
ahead, and holds exactly what each phone process sent,
sample by sample (rebuilt offline from the samples each process logged before pushing them)."""

import json
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from phone_sdk.batch import Batcher, decode_batch
from phone_sdk.pipeline import ImuPipeline, PipelineOptions

from vehicle_sdk.vehicle_keys import VehicleKeys

pytestmark = pytest.mark.slow
HERE = Path(__file__).resolve().parent
RIDE = "ride-two-processes"
BOOT_UTC_NS = 1_700_000_000_000_000_000  # phone_process.BOOT_UTC_NS
PHONE_AHEAD_MS = 250


class Process:
    """A child process whose stdout lines are read on a thread."""

    def __init__(self, *args):
        self.popen = subprocess.Popen(
            [sys.executable, *map(str, args)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.popen.stdout:
            self.lines.put(line.strip())

    def expect(self, predicate, timeout_s=20.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            if predicate(line):
                return line
        raise AssertionError("expected line never came")

    def send(self, line):
        self.popen.stdin.write(line + "\n")
        self.popen.stdin.flush()

    def stop(self):
        if self.popen.poll() is None:
            self.popen.kill()
        self.popen.wait(timeout=10)


def _event(name, **fields):
    def matches(line):
        try:
            event = json.loads(line)
        except ValueError:
            return False
        return event.get("event") == name and all(event.get(k) == v for k, v in fields.items())

    return matches


def _expected(log_path: Path, not_before_utc_ns: int):
    """What a phone process sent: its logged samples through the phone SDK pipeline, batcher and codec."""
    chunks = [json.loads(line) for line in log_path.read_text().splitlines()]
    seconds = np.concatenate([chunk["t"] for chunk in chunks])
    acceleration_g = np.concatenate([chunk["a"] for chunk in chunks])
    rotation_radps = np.concatenate([chunk["w"] for chunk in chunks])
    runs = ImuPipeline(PipelineOptions(boot_utc_ns=BOOT_UTC_NS)).push_core_motion(seconds, acceleration_g, rotation_radps)
    batcher = Batcher(not_before_utc_ns)
    batches = [batch for run in runs for batch in batcher.push(run)] + batcher.flush()
    decoded = [decode_batch(batch) for batch in batches]
    utc_ns = np.concatenate([d.utc_ns() for d in decoded])
    samples = np.vstack([np.hstack([d.acceleration_mps2, d.rotation_rate_radps]) for d in decoded])
    return utc_ns, samples, np.concatenate([d.gap for d in decoded])


def test_phone_killed_and_restarted_mid_stream(tmp_path, net):
    keys = VehicleKeys.generate("vehicle-7")
    keys.save(tmp_path / "vehicle.keys")
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    vehicle = Process(HERE / "vehicle_process.py", "--keys", tmp_path / "vehicle.keys", "--ride", RIDE, "--listen", endpoint)
    phones = []
    try:
        vehicle.expect(_event("ready"))

        def start_phone(log):
            phone = Process(HERE / "phone_process.py", "--ride", RIDE, "--vehicle-key", keys.public_text,
                            "--connect", endpoint, "--log", log, "--clock-ahead-ms", PHONE_AHEAD_MS)
            phones.append(phone)
            _, grant_hex, not_before = phone.expect(lambda line: line.startswith("grant ")).split()
            return phone, grant_hex, int(not_before)

        first, grant_1, not_before_1 = start_phone(tmp_path / "phone-1.jsonl")
        vehicle.expect(_event("presence", grant=grant_1, present=True))
        time.sleep(2.5)
        first.popen.send_signal(signal.SIGKILL)
        first.stop()
        vehicle.expect(_event("presence", grant=grant_1, present=False), timeout_s=10)

        second, grant_2, not_before_2 = start_phone(tmp_path / "phone-2.jsonl")
        vehicle.expect(_event("presence", grant=grant_2, present=True))
        time.sleep(2.5)
        vehicle.send("clock")
        clock = json.loads(vehicle.expect(_event("clock")))
        assert abs(clock["offset_ns"] - PHONE_AHEAD_MS * 1e6) <= clock["uncertainty_ns"] + 1e6
        vehicle.send("result")
        second.expect(lambda line: line == "match 1")
        second.popen.send_signal(signal.SIGTERM)
        assert second.popen.wait(timeout=10) == 0
        # The final batch, flushed on close, may still be in flight: wait until it is held (a hang guard).
        expected_2 = len(_expected(tmp_path / "phone-2.jsonl", not_before_2)[0])
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            vehicle.send(f"held {grant_2}")
            if json.loads(vehicle.expect(_event("held", grant=grant_2)))["samples"] >= expected_2:
                break
            time.sleep(0.1)

        vehicle.send(f"dump {tmp_path / 'held.npz'}")
        dumped = json.loads(vehicle.expect(_event("dumped")))
        assert dumped["rejections"] == {}
    finally:
        for process in (*phones, vehicle):
            process.stop()

    held = np.load(tmp_path / "held.npz")
    # The restarted phone closed cleanly: the vehicle holds all of it, exactly.
    utc_2, samples_2, gap_2 = _expected(tmp_path / "phone-2.jsonl", not_before_2)
    np.testing.assert_array_equal(held[f"{grant_2}_utc_ns"], utc_2)
    np.testing.assert_array_equal(held[f"{grant_2}_samples"], samples_2)
    np.testing.assert_array_equal(held[f"{grant_2}_is_gap"], gap_2)
    # The killed phone: a gap-free prefix of what it logged, exactly; only its last moments are lost
    # (the samples logged but not yet sent when it died: part of the gap).
    utc_1, samples_1, gap_1 = _expected(tmp_path / "phone-1.jsonl", not_before_1)
    held_utc_1 = held[f"{grant_1}_utc_ns"]
    assert len(held_utc_1) > 150
    np.testing.assert_array_equal(held_utc_1, utc_1[: len(held_utc_1)])
    np.testing.assert_array_equal(held[f"{grant_1}_samples"], samples_1[: len(held_utc_1)])
    np.testing.assert_array_equal(held[f"{grant_1}_is_gap"], gap_1[: len(held_utc_1)])
    assert len(utc_1) - len(held_utc_1) <= 40, "more than the last 0.4 s of the killed phone was lost"


def test_a_phone_that_goes_silent_is_noticed_and_picked_up_again(tmp_path, net):
    """SIGSTOP leaves the phone's socket open and silent (a phone off the network): only the lease can tell."""
    keys = VehicleKeys.generate("vehicle-7")
    keys.save(tmp_path / "vehicle.keys")
    endpoint = f"tcp/127.0.0.1:{net.free_port()}"
    vehicle = Process(HERE / "vehicle_process.py", "--keys", tmp_path / "vehicle.keys", "--ride", RIDE, "--listen", endpoint)
    phone = None
    try:
        vehicle.expect(_event("ready"))
        phone = Process(HERE / "phone_process.py", "--ride", RIDE, "--vehicle-key", keys.public_text,
                        "--connect", endpoint, "--log", tmp_path / "phone.jsonl")
        _, grant_hex, _ = phone.expect(lambda line: line.startswith("grant ")).split()
        vehicle.expect(_event("presence", grant=grant_hex, present=True))
        phone.popen.send_signal(signal.SIGSTOP)
        vehicle.expect(_event("presence", grant=grant_hex, present=False), timeout_s=10)
        phone.popen.send_signal(signal.SIGCONT)
        vehicle.expect(_event("presence", grant=grant_hex, present=True), timeout_s=15)
        # The grant may still be on its way: stopped right after it started, the phone may not have answered
        # the vehicle's first fetch, which the presence event queues again (a hang guard, not a timing).
        deadline = time.monotonic() + 20
        while True:
            vehicle.send("grants")
            held = json.loads(vehicle.expect(_event("grants")))["grants"]
            if held == [grant_hex] or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        assert held == [grant_hex]
    finally:
        for process in (phone, vehicle):
            if process is not None:
                process.stop()
