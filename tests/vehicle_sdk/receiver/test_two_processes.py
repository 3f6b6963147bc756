"""A real phone_sdk process and a real vehicle_sdk process over Zenoh on loopback: booked ride key and
ticket, sealed grant, batches, clock and a sealed, signed result; the phone process is killed mid-stream
and started again. The vehicle loses only the gap, notices the phone gone and back, measures the
phone's clock running 250 ms ahead, and holds exactly what each phone process sent, sample by sample
(rebuilt offline from the samples each process logged before pushing them). A revoked grant stays out
of a vehicle killed and started again, even when its bytes are put again."""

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
import zenoh
from shared_proto.batch import Batcher, decode_batch
from phone_sdk.consent import DeviceKey
from shared_proto.imu.pipeline import ImuPipeline, PipelineOptions
from shared_proto.booking import BookingKey, ticket_to_text
from shared_proto.keys import ride_wildcard

from vehicle_sdk.vehicle_keys import VehicleKeys

pytestmark = pytest.mark.slow
HERE = Path(__file__).resolve().parent
RIDE = "ride-two-processes"
BOOT_UTC_NS = 1_700_000_000_000_000_000  # phone_process.BOOT_UTC_NS
PHONE_AHEAD_MS = 250
# Every wait below ends as soon as its condition holds; the limits only bound a hang on a loaded machine.
DEADLINE_S = 40.0


class Process:
    """A child process whose stdout lines are read on a thread; lines not yet asked for are kept."""

    def __init__(self, *args):
        self.popen = subprocess.Popen(
            [sys.executable, *map(str, args)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        self.lines: queue.Queue = queue.Queue()
        self.backlog: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.popen.stdout:
            self.lines.put(line.strip())

    def expect(self, predicate, timeout_s=DEADLINE_S):
        for index, line in enumerate(self.backlog):
            if predicate(line):
                return self.backlog.pop(index)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            if predicate(line):
                return line
            self.backlog.append(line)
        raise AssertionError(f"expected line never came; seen: {self.backlog[-10:]}")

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
        return isinstance(event, dict) and event.get("event") == name and all(event.get(k) == v for k, v in fields.items())

    return matches


def _ask(vehicle: Process, command: str, event: str, until, **fields) -> dict:
    """Send ``command`` to the vehicle until its ``event`` reply satisfies ``until`` (a poll, bounded)."""
    deadline = time.monotonic() + DEADLINE_S
    while True:
        vehicle.send(command)
        reply = json.loads(vehicle.expect(_event(event, **fields)))
        if until(reply) or time.monotonic() > deadline:
            return reply
        time.sleep(0.1)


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


class Ride:
    """The booking's side of one ride: the vehicle's keys, the booking key it trusts, and one rider's
    ride key file and ticket (a restarted app keeps both and signs a new grant)."""

    def __init__(self, folder: Path, net):
        self.folder = folder
        self.keys = VehicleKeys.generate("vehicle-7")
        self.keys.save(folder / "vehicle.keys")
        self.booking = BookingKey.generate("test-booking")
        rider = DeviceKey.generate()
        rider.save(folder / "ride.key")
        self.ticket = ticket_to_text(self.booking.issue(RIDE, rider.public_bytes, self.keys.vehicle_id))
        self.endpoint = f"tcp/127.0.0.1:{net.free_port()}"

    def vehicle(self, *extra) -> Process:
        process = Process(HERE / "vehicle_process.py", "--keys", self.folder / "vehicle.keys", "--booking-key",
                          self.booking.public_text, "--ride", RIDE, "--listen", self.endpoint, *extra)
        process.expect(_event("ready"))
        return process

    def phone(self, log: Path, *extra) -> tuple[Process, str, int]:
        process = Process(HERE / "phone_process.py", "--ride", RIDE, "--vehicle-key", self.keys.public_text,
                          "--ride-key", self.folder / "ride.key", "--ticket", self.ticket, "--connect", self.endpoint,
                          "--log", log, *extra)
        _, grant_hex, not_before = process.expect(lambda line: line.startswith("grant ")).split()
        return process, grant_hex, int(not_before)


def test_phone_killed_and_restarted_mid_stream(tmp_path, net):
    ride = Ride(tmp_path, net)
    vehicle = ride.vehicle()
    phones = []
    try:
        first, grant_1, not_before_1 = ride.phone(tmp_path / "phone-1.jsonl", "--clock-ahead-ms", PHONE_AHEAD_MS)
        phones.append(first)
        vehicle.expect(_event("presence", grant=grant_1, present=True))
        # Streaming for a while (over 1.5 s of samples held) before it dies.
        held = _ask(vehicle, f"held {grant_1}", "held", lambda reply: reply["samples"] > 150, grant=grant_1)
        assert held["samples"] > 150
        first.popen.send_signal(signal.SIGKILL)
        first.stop()
        vehicle.expect(_event("presence", grant=grant_1, present=False))

        second, grant_2, not_before_2 = ride.phone(tmp_path / "phone-2.jsonl", "--clock-ahead-ms", PHONE_AHEAD_MS)
        phones.append(second)
        assert grant_2 != grant_1
        vehicle.expect(_event("presence", grant=grant_2, present=True))
        clock = _ask(vehicle, f"clock {grant_2}", "clock", lambda reply: reply["offset_ns"] is not None, grant=grant_2)
        assert abs(clock["offset_ns"] - PHONE_AHEAD_MS * 1e6) <= clock["uncertainty_ns"] + 1e6, clock
        assert _ask(vehicle, f"held {grant_2}", "held", lambda reply: reply["samples"] > 100, grant=grant_2)["samples"] > 100
        vehicle.send("result")
        # Two grants held (the killed phone's has not expired): each gets its result, the live phone reads its own.
        second.expect(lambda line: line == "match match")
        second.popen.send_signal(signal.SIGTERM)
        assert second.popen.wait(timeout=DEADLINE_S) == 0
        # The final batch, flushed on close, may still be in flight: wait until it is held (a hang guard).
        expected_2 = len(_expected(tmp_path / "phone-2.jsonl", not_before_2)[0])
        _ask(vehicle, f"held {grant_2}", "held", lambda reply: reply["samples"] >= expected_2, grant=grant_2)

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
    ride = Ride(tmp_path, net)
    vehicle = ride.vehicle()
    phone = None
    try:
        phone, grant_hex, _ = ride.phone(tmp_path / "phone.jsonl")
        vehicle.expect(_event("presence", grant=grant_hex, present=True))
        phone.popen.send_signal(signal.SIGSTOP)
        vehicle.expect(_event("presence", grant=grant_hex, present=False))
        phone.popen.send_signal(signal.SIGCONT)
        vehicle.expect(_event("presence", grant=grant_hex, present=True))
        # The grant may still be on its way: stopped right after it started, the phone may not have answered
        # the vehicle's first fetch, which the presence event queues again (a hang guard, not a timing).
        held = _ask(vehicle, "grants", "grants", lambda reply: reply["grants"] == [grant_hex])
        assert held["grants"] == [grant_hex]
    finally:
        for process in (phone, vehicle):
            if process is not None:
                process.stop()


def test_a_revoked_grant_stays_out_of_a_vehicle_killed_and_restarted(tmp_path, net):
    """The phone revokes; the vehicle is killed (no clean shutdown) and started again with the same
    tombstones file; the grant's bytes, captured off the network and put again, are refused as revoked."""
    ride = Ride(tmp_path, net)
    tombstones = tmp_path / "tombstones"
    vehicle = ride.vehicle("--tombstones", tombstones)
    spy = zenoh.open(net.zenoh_peer_config(connect=ride.endpoint))
    captured: list[tuple[str, bytes]] = []
    spy.declare_subscriber(ride_wildcard(RIDE, "grant"), lambda s: captured.append((str(s.key_expr), s.payload.to_bytes())))
    phone = None
    try:
        phone, grant_hex, _ = ride.phone(tmp_path / "phone.jsonl")
        assert _ask(vehicle, "grants", "grants", lambda reply: reply["grants"] == [grant_hex])["grants"] == [grant_hex]
        assert net.wait_until(lambda: captured, DEADLINE_S), "the spy saw no grant put"
        key, grant_bytes = captured[0]
        assert key.endswith(grant_hex)
        phone.popen.send_signal(signal.SIGUSR1)
        phone.expect(lambda line: line == "revoked")
        assert _ask(vehicle, "grants", "grants", lambda reply: reply["grants"] == [])["grants"] == []
        vehicle.popen.send_signal(signal.SIGKILL)
        vehicle.stop()

        vehicle = ride.vehicle("--tombstones", tombstones)

        def put_again(reply) -> bool:
            if reply["rejections"].get("revoked", 0) >= 1:
                return True
            spy.put(key, grant_bytes)  # again until it arrives: the spy reconnects to the new process by itself
            return False

        rejections = _ask(vehicle, "rejections", "rejections", put_again)
        assert rejections["rejections"].get("revoked", 0) >= 1, rejections
        vehicle.send("grants")
        assert json.loads(vehicle.expect(_event("grants")))["grants"] == []
    finally:
        spy.close()
        for process in (phone, vehicle):
            if process is not None:
                process.stop()
