"""Phone SDK costs: CPU, bytes on the wire, latency, and the batch sizes that padding must cover.

CPU per second of 100 Hz input, bytes on the wire, sample-to-subscriber latency; and the serialised
sizes of ImuBatches, which the padded sizes (``contract.PADDED_BATCH_BYTES``) have to cover.

Runs a real PhoneSender in this process, fed the real TyRex iPhone Texting recording one Core
Motion sample at a time in real time (as an app's CMMotionManager handler would), and a vehicle-side
subscriber in a second process that opens the sealed grant and decrypts every batch. Between them sits
a TCP relay (in the subscriber's process) that counts every byte the phone's Zenoh session sends:
protobuf, padding, crypto, Zenoh framing; TCP/IP headers come on top and are estimated from the
segment count. The live runs are repeated with other smallest padded sizes (``--smallest-buckets``:
the first of ``contract.PADDED_BATCH_BYTES`` replaced, the SDK's own ``pad_batch`` used).

    .venv/bin/python benchmarks/phone_sdk_bench.py [--seconds 20] [--batch-samples 40 20] [--smallest-buckets 256 320 384]

Also reports, offline: the pure pipeline's CPU alone (no network) over the whole Texting recording, and
over every real recording the distribution of unpadded ImuBatch serialised sizes (bytes) at the default
batch size with the SealedBatch bytes per second each smallest padded size would cost.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from unittest import mock

import numpy as np
import zenoh
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey

from shared_proto.batch import BATCH_SAMPLES, Batcher, decode_batch
from phone_sdk.consent import DeviceKey, Grant, create_grant
from shared_proto.sealing import BatchSealer, open_sealed_batch, pad_batch
from shared_proto.imu.grid import SAMPLE_PERIOD_NS
from shared_proto.imu.pipeline import ImuPipeline, process_recording
from shared_proto.imu.recording import AndroidRecording, read_tyrex_ios, real_recordings
from phone_sdk.sender import PhoneSender, PhoneSenderOptions
from shared_proto.zenoh_config import session_config
from rendezvous.v1 import booking_pb2, common_pb2, consent_pb2
from shared_proto import contract
from shared_proto.booking import BookingKey
from shared_proto.identity import vehicle_key_to_text
from shared_proto.keys import ride_wildcard
from shared_proto.sealing import open_grant

REPO = Path(__file__).resolve().parents[1]
REAL_IMU = REPO / ".." / "shared" / "data" / "real_imu"
TEXTING = REAL_IMU / "tyrex" / "ios" / "Guillaume_iPhone5_NoDist_Texting"
RIDE = "bench-ride"
VEHICLE_ID = "bench-vehicle"
# Stands in for the booking service: it vouches for each run's fresh ride key.
BOOKING = BookingKey.generate("bench-booking")
# UTC of boot given to recordings without receipt times (the TyRex iPhone ones), ns.
BOOT_UTC_NS = 1_796_000_000_000_000_000


def ride_key_and_ticket() -> tuple[DeviceKey, booking_pb2.SignedRideTicket]:
    """A fresh ride key and the booking's ticket for it on RIDE in VEHICLE_ID."""
    device_key = DeviceKey.generate()
    return device_key, BOOKING.issue(RIDE, device_key.public_bytes, VEHICLE_ID)


def bench_grant(vehicle: str, now_utc_ns: int) -> Grant:
    """A grant on RIDE for ``vehicle`` (its text key), signed with a fresh ride key the booking vouched for."""
    device_key, ticket = ride_key_and_ticket()
    return create_grant(device_key, RIDE, vehicle, ticket, now_utc_ns=now_utc_ns)


@contextmanager
def smallest_bucket(size: int | None) -> Iterator[tuple[int, ...]]:
    """``contract.PADDED_BATCH_BYTES`` with its first size replaced by ``size`` (bytes) while inside; None
    keeps the contract's, 0 pads nothing. The SDK's ``pad_batch`` reads the constant when it runs."""
    if size is None:
        yield contract.PADDED_BATCH_BYTES
        return
    buckets = () if size == 0 else (size, *contract.PADDED_BATCH_BYTES[1:])
    with mock.patch.object(contract, "PADDED_BATCH_BYTES", buckets):
        yield buckets


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


# -- the vehicle side (second process) ----------------------------------------------------------
class CountingRelay:
    """Forwards one TCP listener to one target, counting bytes each way."""

    def __init__(self, listen_port: int, target_port: int) -> None:
        self.to_vehicle = 0
        self.to_phone = 0
        self.segments_to_vehicle = 0
        self._server = socket.create_server(("127.0.0.1", listen_port))
        self._target = target_port
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            client, _ = self._server.accept()
            upstream = socket.create_connection(("127.0.0.1", self._target))
            for sock in (client, upstream):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            threading.Thread(target=self._pump, args=(client, upstream, True), daemon=True).start()
            threading.Thread(target=self._pump, args=(upstream, client, False), daemon=True).start()

    def _pump(self, source: socket.socket, sink: socket.socket, phone_to_vehicle: bool) -> None:
        while True:
            try:
                data = source.recv(65536)
            except OSError:
                return
            if not data:
                return
            if phone_to_vehicle:
                self.to_vehicle += len(data)
                self.segments_to_vehicle += 1
            else:
                self.to_phone += len(data)
            try:
                sink.sendall(data)
            except OSError:
                return


def run_subscriber(args: argparse.Namespace) -> int:
    """The vehicle side: relay in front of a Zenoh peer that opens and decodes every batch; prints its counts."""
    zenoh_port = free_port()
    relay = CountingRelay(args.relay_port, zenoh_port)
    session = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{zenoh_port}"]))
    secret = X25519PrivateKey.from_private_bytes(bytes.fromhex(args.vehicle_secret))
    state: dict = {"key": None, "received": {}}
    done = threading.Event()

    def on_grant(sample) -> None:
        message = consent_pb2.ConsentMessage.FromString(sample.payload.to_bytes())
        if message.WhichOneof("body") == "sealed_grant":
            grant_id = bytes.fromhex(str(sample.key_expr).rsplit("/", 1)[1])
            signed = consent_pb2.SignedGrant.FromString(open_grant(message.sealed_grant, secret, RIDE, grant_id))
            state["key"] = consent_pb2.ConsentGrant.FromString(signed.grant).batch_key

    def on_imu(sample) -> None:
        payload = sample.payload.to_bytes()
        batch = open_sealed_batch(payload, state["key"], RIDE)
        decode_batch(batch)
        state["received"][batch.sequence] = time.time_ns()

    def on_alive(sample) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            done.set()

    entities = [
        session.declare_subscriber(ride_wildcard(RIDE, "grant"), on_grant),
        session.declare_subscriber(ride_wildcard(RIDE, "imu"), on_imu),
        session.liveliness().declare_subscriber(ride_wildcard(RIDE, "alive"), on_alive, history=True),
    ]
    print("ready", flush=True)
    done.wait(timeout=args.timeout)
    time.sleep(0.2)
    for entity in entities:
        entity.undeclare()
    session.close()
    print(json.dumps({"received": state["received"], "bytes_to_vehicle": relay.to_vehicle, "bytes_to_phone": relay.to_phone, "segments_to_vehicle": relay.segments_to_vehicle}), flush=True)
    return 0


# -- the phone side (this process) ---------------------------------------------------------------
def run_phone(recording, seconds: float, batch_samples: int, vehicle, secret_hex: str, push: bool = True,
              smallest: int | None = None) -> dict:
    """Stream ``seconds`` of the recording in real time; with ``push=False`` the same loop and
    session run but no sample is pushed (the baseline to subtract: the app's own loop, Zenoh idle).
    ``smallest``: the smallest padded batch size in bytes (None: the contract's)."""
    relay_port = free_port()
    subscriber = subprocess.Popen(
        [sys.executable, __file__, "--subscriber", "--relay-port", str(relay_port), "--vehicle-secret", secret_hex, "--timeout", str(seconds + 30)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert subscriber.stdout.readline().strip() == "ready"
    count = int(np.searchsorted(recording.seconds_since_boot, recording.seconds_since_boot[0] + seconds))
    pushed_at: dict[int, int] = {}
    device_key, ticket = ride_key_and_ticket()
    options = PhoneSenderOptions(
        ride_id=RIDE, vehicle_key=vehicle, device_key=device_key, ticket=ticket,
        connect_endpoints=(f"tcp/127.0.0.1:{relay_port}",), batch_samples=batch_samples
    )
    with smallest_bucket(smallest) as buckets, PhoneSender(options) as sender:
        sender.wait_for_subscriber(5.0)
        time.sleep(0.3)
        start_wall = time.monotonic()
        cpu_start = time.process_time()
        for i in range(count):
            due = recording.seconds_since_boot[i] - recording.seconds_since_boot[0]
            delay = due - (time.monotonic() - start_wall)
            if delay > 0:
                time.sleep(delay)
            before = sender.stats.batches_sent
            now = time.time_ns()
            if not push:
                continue
            sender.push_core_motion(
                recording.seconds_since_boot[i : i + 1],
                recording.user_acceleration_g[i : i + 1],
                recording.rotation_rate_radps[i : i + 1],
                [now],
                gravity_g=recording.gravity_g[i : i + 1],
            )
            if sender.stats.batches_sent > before:
                pushed_at[sender.stats.last_sequence_sent] = now
        cpu = time.process_time() - cpu_start
        close_started = time.monotonic()
    close_s = time.monotonic() - close_started
    # Counted after close: it sends the last, partial batch.
    sent = sender.stats.batches_sent
    payload_bytes = sender.stats.payload_bytes_sent
    out, _ = subscriber.communicate(timeout=60)
    report = json.loads(out.strip().splitlines()[-1])
    received = {int(k): v for k, v in report["received"].items()}
    latency_ms = np.array([(received[s] - t) / 1e6 for s, t in pushed_at.items() if s in received] or [np.nan])
    data_seconds = recording.seconds_since_boot[count - 1] - recording.seconds_since_boot[0]
    return {
        "pushing": push,
        "batch_samples": batch_samples,
        "padded_batch_bytes": list(buckets[:2]),
        "data_seconds": round(float(data_seconds), 2),
        "batches_sent": sent,
        "batches_received": len(received),
        "cpu_percent_of_core": round(100 * cpu / data_seconds, 3),
        "payload_bytes_per_s": round(payload_bytes / data_seconds),
        "wire_bytes_per_s": round(report["bytes_to_vehicle"] / data_seconds),
        "wire_bytes_back_per_s": round(report["bytes_to_phone"] / data_seconds),
        "tcp_segments_per_s": round(report["segments_to_vehicle"] / data_seconds, 1),
        "latency_ms_p50": round(float(np.percentile(latency_ms, 50)), 3),
        "latency_ms_p99": round(float(np.percentile(latency_ms, 99)), 3),
        "close_ms": round(1000 * close_s, 1),
    }


def close_after_vehicle_vanished(recording, vehicle, secret_hex: str) -> dict:
    """Time ``close()`` when the vehicle's process was killed a moment before (link half-dead)."""

    relay_port = free_port()
    subscriber = subprocess.Popen(
        [sys.executable, __file__, "--subscriber", "--relay-port", str(relay_port), "--vehicle-secret", secret_hex, "--timeout", "30"],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert subscriber.stdout.readline().strip() == "ready"
    device_key, ticket = ride_key_and_ticket()
    sender = PhoneSender.create(PhoneSenderOptions(ride_id=RIDE, vehicle_key=vehicle, device_key=device_key, ticket=ticket,
                                            connect_endpoints=(f"tcp/127.0.0.1:{relay_port}",)))
    sender.wait_for_subscriber(5.0)
    sender.push_core_motion(recording.seconds_since_boot[:200], recording.user_acceleration_g[:200], recording.rotation_rate_radps[:200])
    subscriber.kill()
    subscriber.wait()
    started = time.monotonic()
    sender.close()
    return {"close_ms_after_vehicle_killed": round(1000 * (time.monotonic() - started), 1)}


def pipeline_cpu(recording, batch_samples: int, vehicle, chunk: int) -> dict:
    """The pure core alone (pipeline, batching, sealing; no Zenoh), ``chunk`` samples per call.

    PhoneSender buffers single pushes and runs the pipeline once per batch, so chunk = the
    batch size is what a live phone pays; chunk = 1 shows why it buffers."""
    pipeline = ImuPipeline()
    grant = bench_grant(vehicle, 0)
    batcher, sealer = Batcher(0, grant.fields, batch_samples), BatchSealer(grant.batch_key, grant.ride_id, grant.grant_id)
    received = 1_796_000_000_000_000_000 + np.rint(recording.seconds_since_boot * 1e9).astype(np.int64) + 2_000_000
    start = time.process_time()
    for i in range(0, len(recording), chunk):
        rows = slice(i, i + chunk)
        for run in pipeline.push_core_motion(
            recording.seconds_since_boot[rows], recording.user_acceleration_g[rows], recording.rotation_rate_radps[rows], received[rows]
        ):
            for batch in batcher.push(run):
                sealer.seal(batch).SerializeToString()
    cpu = time.process_time() - start
    seconds = recording.seconds_since_boot[-1] - recording.seconds_since_boot[0]
    return {"batch_samples": batch_samples, "chunk": chunk, "data_seconds": round(float(seconds), 1), "cpu_percent_of_core": round(100 * cpu / seconds, 3), "us_per_sample": round(1e6 * cpu / len(recording), 1)}


def _quantiles(values: list[int]) -> dict:
    return {"min": int(np.min(values)), "median": float(np.median(values)), "p95": float(np.percentile(values, 95)),
            "max": int(np.max(values))}


def batch_sizes(vehicle: str, smallest_buckets: list[int], batch_samples: int = BATCH_SAMPLES) -> list[dict]:
    """Per real recording and over all of them: unpadded serialised ImuBatch sizes (bytes) of
    ``batch_samples``-sample batches; for no padding and for each smallest padded size (the rest of
    ``contract.PADDED_BATCH_BYTES`` kept) the SealedBatch bytes per second of data and the share of
    batches padded past that smallest size."""
    rows = []
    pooled: dict = {"data_seconds": 0.0, "sizes": [], "sealed": {}, "past": {}}
    for name, recording in real_recordings(REAL_IMU).items():
        series = process_recording(recording, boot_utc_ns=None if isinstance(recording, AndroidRecording) else BOOT_UTC_NS)
        grant = bench_grant(vehicle, series.start_utc_ns)
        batcher = Batcher(grant.not_before_utc_ns, grant.fields, batch_samples)
        batches = batcher.push(series) + batcher.flush()
        sealer = BatchSealer(grant.batch_key, grant.ride_id, grant.grant_id)
        data_s = len(series) * SAMPLE_PERIOD_NS / 1e9
        sealed, past = {}, {}
        for size in [0, *smallest_buckets]:
            label = "unpadded" if size == 0 else f"smallest_{size}"
            with smallest_bucket(size):
                sealed[label] = sum(len(sealer.seal(batch).SerializeToString()) for batch in batches)
                past[label] = sum(len(pad_batch(batch)) > size for batch in batches) if size else 0
            pooled["sealed"][label] = pooled["sealed"].get(label, 0) + sealed[label]
            pooled["past"][label] = pooled["past"].get(label, 0) + past[label]
        sizes = [batch.ByteSize() for batch in batches]
        pooled["sizes"] += sizes
        pooled["data_seconds"] += data_s
        rows.append(_size_row(name, data_s, sizes, sealed, past))
    rows.append(_size_row("all", pooled["data_seconds"], pooled["sizes"], pooled["sealed"], pooled["past"]))
    return rows


def _size_row(name: str, data_s: float, sizes: list[int], sealed: dict[str, int], past: dict[str, int]) -> dict:
    """One line of :func:`batch_sizes`: sizes in bytes, rates in bytes per second of data."""
    return {
        "recording": name,
        "data_seconds": round(data_s, 1),
        "batches": len(sizes),
        "imu_batch_bytes": {"min": int(np.min(sizes)), "median": float(np.median(sizes)),
                            "p95": float(np.percentile(sizes, 95)), "max": int(np.max(sizes))},
        "sealed_batch_bytes_per_s": {label: round(total / data_s) for label, total in sealed.items()},
        "share_padded_past_smallest": {label: round(count / len(sizes), 4) for label, count in past.items() if label != "unpadded"},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="real-time span streamed per setting (default 20)")
    parser.add_argument("--batch-samples", type=int, nargs="+", default=[BATCH_SAMPLES, 20],
                        help=f"samples per batch (default {BATCH_SAMPLES} 20: the SDK's and the one before)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per setting (quote the median)")
    parser.add_argument("--smallest-buckets", type=int, nargs="+", default=[256, 320, 384], metavar="BYTES",
                        help="smallest padded ImuBatch sizes to compare, live at the default batch size and offline "
                             f"(default 256 320 384; the contract's is {contract.PADDED_BATCH_BYTES[0]})")
    parser.add_argument("--subscriber", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--relay-port", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--vehicle-secret", help=argparse.SUPPRESS)
    parser.add_argument("--timeout", type=float, default=60.0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.subscriber:
        return run_subscriber(args)

    secret = X25519PrivateKey.generate()
    raw = lambda key: key.public_key().public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)  # noqa: E731
    vehicle = vehicle_key_to_text(
        common_pb2.VehiclePublicKey(vehicle_id=VEHICLE_ID, encryption_key_x25519=raw(secret), signing_key_ed25519=raw(Ed25519PrivateKey.generate()))
    )
    secret_hex = secret.private_bytes(serialization.Encoding.Raw, serialization.PrivateFormat.Raw, serialization.NoEncryption()).hex()
    recording = read_tyrex_ios(TEXTING)
    print(f"machine: {os.cpu_count()} CPUs, {sys.platform}, python {sys.version.split()[0]}; date {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    for row in batch_sizes(vehicle, args.smallest_buckets):
        print(json.dumps({"batch_sizes": row}), flush=True)
    for batch_samples in args.batch_samples:
        for chunk in (1, batch_samples):
            print(json.dumps({"pure_core": pipeline_cpu(recording, batch_samples, vehicle, chunk)}), flush=True)
    for _ in range(args.repeats):
        print(json.dumps(close_after_vehicle_vanished(recording, vehicle, secret_hex)), flush=True)
    print(json.dumps({"zenoh_two_process_baseline": run_phone(recording, args.seconds, args.batch_samples[0], vehicle, secret_hex, push=False)}), flush=True)
    others = [size for size in args.smallest_buckets if size != contract.PADDED_BATCH_BYTES[0]]
    for _ in range(args.repeats):
        for batch_samples in args.batch_samples:
            print(json.dumps({"zenoh_two_process": run_phone(recording, args.seconds, batch_samples, vehicle, secret_hex)}), flush=True)
        for size in others:
            run = run_phone(recording, args.seconds, BATCH_SAMPLES, vehicle, secret_hex, smallest=size)
            print(json.dumps({"zenoh_two_process": run}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
