"""Real processes on loopback for the attack tests and ``benchmarks/receiver_attacks.py``.

- :class:`Proc`: a child process whose stdout JSON lines are collected on a thread (stderr goes to a log
  file, so a chatty child can never block on a full pipe); :meth:`Proc.stop` always ends it.
- :class:`World`: one ride's keys and ids, made with the project's own CLIs (``vehicle_sdk keygen``,
  ``shared_proto.booking keygen|ticket``, ``phone_sdk ride-key``).
- :class:`Processes`: starts the vehicle (``python -m vehicle_sdk receive`` or ``vehicle.py``), honest
  phones (``python -m phone_sdk replay`` or ``phone.py``) and attackers (``attacker.py``), and kills
  every one of them in :meth:`Processes.close`.

Nothing here sleeps for a fixed time where it can poll, and every wait is bounded.
"""

from __future__ import annotations

import base64
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from shared_proto.batch import BATCH_SAMPLES

from ..waiting import free_port

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
ATTACKER = HERE / "attacker.py"
PHONE = HERE / "phone.py"
VEHICLE = HERE / "vehicle.py"
VEHICLE_ID = "vehicle-sec-1"


def free_endpoint() -> str:
    """A Zenoh endpoint on a loopback TCP port nobody listens on right now."""
    return f"tcp/127.0.0.1:{free_port()}"


def random_ride_id() -> str:
    """An unguessable ride id as the booking makes them: 16 random bytes as base64url (22 characters)."""
    return base64.urlsafe_b64encode(os.urandom(16)).rstrip(b"=").decode("ascii")


def rss_mb(pid: int) -> float:
    """VmRSS of a process, MB (from /proc/PID/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for {pid}")


def run_cli(*args: str) -> str:
    """Run ``python ARGS`` in the repository; its stdout (check=True, bounded)."""
    done = subprocess.run([sys.executable, *args], cwd=REPO, capture_output=True, text=True, timeout=60)
    if done.returncode != 0:
        raise RuntimeError(f"{args[:3]} failed: {done.stderr.strip()[-2000:]}")
    return done.stdout


class ProcessDied(AssertionError):
    """A child ended (or never printed) while a test waited for it."""


class Proc:
    """A child process: stdout JSON lines into :attr:`events`, stderr into ``log_dir/NAME.err``."""

    def __init__(self, name: str, argv: list[str], log_dir: Path) -> None:
        self.name = name
        self.err_path = log_dir / f"{name}.err"
        self._err = open(self.err_path, "w", encoding="utf-8")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.popen = subprocess.Popen(argv, cwd=REPO, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      stderr=self._err, text=True)
        self.pid = self.popen.pid
        self.events: list[dict] = []
        self._changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, name=f"read-{name}", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.popen.stdout:
            line = line.strip()
            if not line:
                continue
            try:
                event = json.loads(line)
            except ValueError:
                event = {"event": "_text", "text": line}
            if not isinstance(event, dict):
                event = {"event": "_text", "text": line}
            event["_t"] = time.monotonic()
            with self._changed:
                self.events.append(event)
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    @property
    def alive(self) -> bool:
        return self.popen.poll() is None

    def stderr_tail(self, chars: int = 3000) -> str:
        try:
            return self.err_path.read_text(encoding="utf-8", errors="replace")[-chars:]
        except OSError:
            return ""

    def wait_for(self, predicate: Callable[[dict], bool], timeout_s: float = 30.0, since: int = 0) -> dict:
        """The first event from index ``since`` on that satisfies ``predicate``; ProcessDied on timeout."""
        deadline = time.monotonic() + timeout_s
        index = since
        with self._changed:
            while True:
                while index < len(self.events):
                    event = self.events[index]
                    index += 1
                    if predicate(event):
                        return event
                remaining = deadline - time.monotonic()
                if remaining <= 0 or (not self._reader.is_alive() and index >= len(self.events)):
                    break
                self._changed.wait(min(remaining, 0.5))
        raise ProcessDied(f"{self.name}: no matching event within {timeout_s} s (alive={self.alive}, "
                          f"last events {self.events[-3:]}); stderr: {self.stderr_tail()}")

    def wait_event(self, name: str, timeout_s: float = 30.0, since: int = 0, **fields) -> dict:
        return self.wait_for(lambda e: e.get("event") == name and all(e.get(k) == v for k, v in fields.items()),
                             timeout_s, since)

    def of(self, name: str) -> list[dict]:
        with self._changed:
            return [event for event in self.events if event.get("event") == name]

    def mark(self) -> int:
        """The index of the next event (for ``since=``)."""
        with self._changed:
            return len(self.events)

    def send(self, line: str) -> None:
        if self.alive:
            try:
                self.popen.stdin.write(line + "\n")
                self.popen.stdin.flush()
            except (BrokenPipeError, OSError):
                pass

    def close_stdin(self) -> None:
        try:
            self.popen.stdin.close()
        except OSError:
            pass

    def wait_exit(self, timeout_s: float = 30.0) -> int:
        return self.popen.wait(timeout=timeout_s)

    def kill(self, sig: int = signal.SIGKILL) -> None:
        if self.alive:
            self.popen.send_signal(sig)

    def stop(self, grace_s: float = 5.0) -> None:
        """End it: stdin closed and SIGTERM, SIGKILL after ``grace_s``; always reaped."""
        if self.alive:
            self.close_stdin()
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                self.popen.kill()
        try:
            self.popen.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover - a kill that did not take
            pass
        self._reader.join(timeout=5)
        self._err.close()


class Vehicle(Proc):
    """A vehicle process printing status lines ({"event": "status", "grants", "held", ...})."""

    def statuses(self) -> list[dict]:
        return self.of("status")

    def status(self, timeout_s: float = 30.0) -> dict:
        """The next status line printed from now on."""
        return self.wait_event("status", timeout_s, since=self.mark())

    def wait_status(self, predicate: Callable[[dict], bool], timeout_s: float = 30.0, since: int | None = None) -> dict:
        return self.wait_for(lambda e: e.get("event") == "status" and predicate(e), timeout_s,
                             self.mark() if since is None else since)

    @staticmethod
    def granted(status: dict) -> list[str]:
        return [grant for grants in status["grants"].values() for grant in grants]

    @staticmethod
    def rejected_total(status: dict) -> int:
        return sum(status["rejected"].values())

    def rss_mb(self) -> float:
        return rss_mb(self.pid)


@dataclass
class Rider:
    """A booked rider of the ride: a ride key file and the booking's ticket for it."""

    ride_key: Path
    public_text: str
    ticket: str


@dataclass
class World:
    """One vehicle, one booking service and one ride (ids and keys; no process)."""

    root: Path
    ride: str
    vehicle_keys: Path
    vehicle_text: str
    booking_key: Path
    booking_text: str
    csv: Path
    endpoint: str = field(default_factory=free_endpoint)
    vehicle_id: str = VEHICLE_ID

    @classmethod
    def create(cls, root: Path, csv: Path, keys_dir: Path | None = None) -> World:
        """Keys made with the CLIs into ``keys_dir`` (reused when already there), a fresh ride id."""
        root.mkdir(parents=True, exist_ok=True)
        keys_dir = keys_dir or root
        keys_dir.mkdir(parents=True, exist_ok=True)
        vehicle_keys, booking_key = keys_dir / "vehicle.keys", keys_dir / "booking.key"
        if not vehicle_keys.exists():
            run_cli("-m", "vehicle_sdk", "keygen", f"--vehicle-id={VEHICLE_ID}", f"--out={vehicle_keys}")
        if not booking_key.exists():
            run_cli("-m", "shared_proto.booking", "keygen", "--booking-id=sec-booking", f"--out={booking_key}")
        vehicle_text = run_cli("-m", "vehicle_sdk", "public-key", str(vehicle_keys)).strip().split()[-1]
        booking_text = cls._booking_text(booking_key)
        return cls(root, random_ride_id(), vehicle_keys, vehicle_text, booking_key, booking_text, csv)

    @staticmethod
    def _booking_text(path: Path) -> str:
        from shared_proto.booking import BookingKey

        return BookingKey.load(path).public_text

    def rider(self, name: str, ride: str | None = None) -> Rider:
        """A fresh ride key (``phone_sdk ride-key``) and the booking's ticket for it (``shared_proto.booking ticket``)."""
        path = self.root / f"{name}.ridekey"
        public = run_cli("-m", "phone_sdk", "ride-key", f"--out={path}").strip()
        # --option=VALUE throughout: a base64url ride id or key may start with "-" (argparse would take
        # "--ride -x..." for two options).
        ticket = run_cli("-m", "shared_proto.booking", "ticket", f"--key={self.booking_key}", f"--ride={ride or self.ride}",
                         f"--rider-public-key={public}", f"--vehicle-id={self.vehicle_id}").strip()
        return Rider(path, public, ticket)


class Processes:
    """Every process a test starts; :meth:`close` ends them all (a fixture's teardown calls it)."""

    def __init__(self, world: World, log_dir: Path | None = None) -> None:
        self.world = world
        self.log_dir = log_dir or world.root
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.started: list[Proc] = []
        self._names: dict[str, int] = {}

    def _name(self, base: str) -> str:
        self._names[base] = self._names.get(base, 0) + 1
        return base if self._names[base] == 1 else f"{base}-{self._names[base]}"

    def _start(self, cls, base: str, argv: list[str]):
        process = cls(self._name(base), argv, self.log_dir)
        self.started.append(process)
        return process

    def vehicle(self, tombstones: Path | None = None, *, script: bool = False) -> Vehicle:
        """The vehicle listening on the world's endpoint; returns after its first status line."""
        w = self.world
        tombstones = tombstones or w.root / "vehicle.tombstones"
        if script:
            argv = [sys.executable, str(VEHICLE), f"--keys={w.vehicle_keys}", f"--booking-key={w.booking_text}",
                    f"--tombstones={tombstones}", f"--ride={w.ride}", f"--listen={w.endpoint}"]
        else:
            argv = [sys.executable, "-m", "vehicle_sdk", "receive", f"--keys={w.vehicle_keys}", f"--booking-key={w.booking_text}",
                    f"--tombstones={tombstones}", f"--ride={w.ride}", f"--listen={w.endpoint}", "--seconds=600"]
        vehicle = self._start(Vehicle, "vehicle", argv)
        vehicle.wait_event("status", timeout_s=60)
        return vehicle

    def replay(self, rider: Rider, *, speed: float = 4.0, linger_s: float = 0.0) -> Proc:
        """``python -m phone_sdk replay`` of the world's recording; returns after its ``grant`` line."""
        w = self.world
        argv = [sys.executable, "-m", "phone_sdk", "replay", str(w.csv), f"--ride={w.ride}", f"--vehicle-key={w.vehicle_text}",
                f"--ride-key={rider.ride_key}", f"--ticket={rider.ticket}", f"--connect={w.endpoint}",
                f"--speed={speed}", f"--linger={linger_s}", "--no-progress"]
        phone = self._start(Proc, "replay", argv)
        phone.wait_event("grant", timeout_s=60)
        return phone

    def phone(self, rider: Rider, *, speed: float = 4.0) -> Proc:
        """``phone.py`` (a PhoneSender driven over stdin); returns after its ``grant`` line."""
        w = self.world
        argv = [sys.executable, str(PHONE), f"--ride={w.ride}", f"--vehicle-key={w.vehicle_text}",
                f"--ride-key={rider.ride_key}", f"--ticket={rider.ticket}", f"--connect={w.endpoint}", f"--csv={w.csv}",
                f"--speed={speed}"]
        phone = self._start(Proc, "phone", argv)
        phone.wait_event("grant", timeout_s=60)
        return phone

    def attacker(self, attack: str, *options: str, wait: str | None = "attacked", timeout_s: float = 120.0) -> Proc:
        """``attacker.py ATTACK OPTIONS``; returns once it printed ``wait`` (its attack is out)."""
        argv = [sys.executable, str(ATTACKER), f"--connect={self.world.endpoint}", f"--ride={self.world.ride}",
                "--hold=300", attack, *options]
        attacker = self._start(Proc, f"attacker-{attack}", argv)
        if wait:
            attacker.wait_event(wait, timeout_s=timeout_s)
        return attacker

    def close(self) -> None:
        errors = []
        for process in reversed(self.started):
            try:
                process.stop()
            except Exception as error:  # noqa: BLE001 - end every other process regardless
                errors.append(error)
        self.started.clear()
        if errors:
            raise errors[0]


# -- what the tests check about the honest stream --------------------------------------------------


def stream_bounds(batches_sent: int) -> tuple[int, int]:
    """Samples a stream of ``batches_sent`` batches holds: every batch full but the first and the last
    (batches are cut where the sequence is a multiple of ``BATCH_SAMPLES``, so both ends may be partial)."""
    return max(1, (batches_sent - 2) * BATCH_SAMPLES + 2), batches_sent * BATCH_SAMPLES


def wait_honest_stream(vehicle: Vehicle, grant: str, batches_sent: int, timeout_s: float = 30.0) -> dict:
    """Wait until the vehicle holds exactly the honest grant with every sample its stream implies."""
    low, high = stream_bounds(batches_sent)

    def complete(status: dict) -> bool:
        held = status["held"].get(grant)
        return held is not None and held["samples"] >= low

    try:
        return vehicle.wait_status(complete, timeout_s, since=0)
    except ProcessDied as error:
        last = vehicle.statuses()[-1:] or [{}]
        raise AssertionError(f"honest grant {grant} never held {low}..{high} samples; last status {last}") from error


def check_honest_status(status: dict, grant: str, batches_sent: int, samples_sent: int | None = None) -> None:
    """Exactly one grant held, the honest one, with the samples its stream implies (exactly, when known)."""
    assert Vehicle.granted(status) == [grant], status["grants"]
    assert list(status["held"]) == [grant], status["held"]
    samples = status["held"][grant]["samples"]
    if samples_sent is not None:
        assert samples == samples_sent, (samples, samples_sent)
    low, high = stream_bounds(batches_sent)
    assert low <= samples <= high, (samples, low, high)



def read_capture(path: Path) -> list[dict]:
    """The records ``attacker.py capture`` wrote (payloads decoded to bytes)."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        record["payload"] = None if record["payload"] is None else base64.b64decode(record["payload"])
        records.append(record)
    return records


def simulate_recording(out: Path, seconds: float = 8.0, seed: int = 1) -> Path:
    """A recording CSV of ``training.sim scene`` (one phone, ``seconds`` long)."""
    if not (out / "imu").exists():
        run_cli("-m", "training.sim", "scene", "--seed", str(seed), "--people", "2", f"--seconds={seconds}",
                f"--out={out}")
    return sorted((out / "imu").glob("*.csv"))[0]


def log_events(process: Proc, event: str | None = None) -> list[dict]:
    """The JSON lines a process logged to stderr (the receiver's ``rejected``, ``granted``,
    ``phone_present`` ... lines), optionally of one ``event``."""
    found = []
    for line in process.stderr_tail(10_000_000).splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if isinstance(record, dict) and (event is None or record.get("event") == event):
            found.append(record)
    return found
