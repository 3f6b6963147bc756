"""One VehicleReceiver in a busy pickup zone: N concurrent phone streams, most of them for other vehicles.

    .venv/bin/python benchmarks/receiver_load.py --phones 50 --own 5 --seconds 30
    .venv/bin/python benchmarks/receiver_load.py --phones 50 --own 5 --seconds 30 --foreign-rides

A "swarm" process runs the phones and their booking service (one Zenoh session; a ride key and a
booking ticket per phone, phone_sdk grants, codec, sealing and sealed clock answers; real 100 Hz motion,
one sealed batch per phone every ``--batch-samples`` samples) and the receiver runs in this process, so
its CPU time and memory are this process's. By default every phone is on a ride the receiver
follows (other vehicles' grants reach it and are refused; it subscribes to the batches of its own
grants only); with ``--foreign-rides`` the other vehicles' phones are on rides it does not follow. ``--phones 0`` measures the idle receiver.

Printed (JSON): CPU share of one core over the measured span, RSS now and peak, batches sent and
accepted on the receiver's own grants (drops = the difference), the rejection counters, and the
clock estimate of its rides (true offset 0: one machine).
"""

from __future__ import annotations

import argparse
import json
import resource
import signal
import subprocess
import sys
import threading
import time

import numpy as np
from shared_proto.batch import BATCH_SAMPLES

PERIOD_NS = 10_000_000


def _memory_kib() -> dict[str, int]:
    fields = {}
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith(("VmRSS:", "VmHWM:")):
                name, value = line.split(":")
                fields[name] = int(value.split()[0])
    return {"rss_kib": fields["VmRSS"], "peak_rss_kib": fields["VmHWM"]}


def _ride_of(phone: int, args: argparse.Namespace) -> str:
    own = phone < args.own
    if args.foreign_rides and not own:
        return f"elsewhere-{phone}"
    return f"zone-{phone % args.rides}"


def _zenoh_config(listen: str | None = None, connect: str | None = None):
    from shared_proto.zenoh_config import session_config

    return session_config(listen=[listen] if listen else (), connect=[connect] if connect else ())


def run_swarm(args: argparse.Namespace) -> int:
    """The phones: grants published and served, liveliness, sealed clock answers, one batch each per 100 ms.

    The swarm is also the zone's booking service: it prints its public key with ``ready``, and each
    phone's grant carries its ticket for that phone's ride key, its ride and its vehicle.
    """
    import zenoh
    from shared_proto.batch import encode_batch, sequence_of
    from phone_sdk.consent import DeviceKey, answer_clock_probe, create_grant
    from shared_proto.sealing import BatchSealer
    from shared_proto.imu.grid import UniformImuSeries
    from shared_proto.booking import BookingKey
    from shared_proto.identity import vehicle_key_from_text
    from shared_proto.keys import clock_key, grant_key, imu_key, phone_alive_key

    from vehicle_sdk.vehicle_keys import VehicleKeys

    own_vehicle = vehicle_key_from_text(args.vehicle_key)
    booking = BookingKey.generate("bench-booking")
    session = zenoh.open(_zenoh_config(listen=args.endpoint))
    phones, entities = [], []
    for phone in range(args.phones):
        ride = _ride_of(phone, args)
        vehicle = own_vehicle if phone < args.own else VehicleKeys.generate(f"other-{phone}").public_key
        ride_key = DeviceKey.generate()
        ticket = booking.issue(ride, ride_key.public_bytes, vehicle.vehicle_id)
        grant = create_grant(ride_key, ride, vehicle, ticket, validity_minutes=10)
        message = grant.consent_message()
        key = grant_key(ride, grant.grant_id)
        entities.append(session.declare_queryable(key, lambda query, key=key, message=message: query.reply(key, message)))
        entities.append(session.liveliness().declare_token(phone_alive_key(ride, grant.grant_id)))
        if phone < args.own:
            def answer(query, grant=grant, key=clock_key(ride, grant.grant_id)):
                t2 = time.time_ns()
                try:
                    reply = answer_clock_probe(grant, query.payload.to_bytes(), t2, time.time_ns())
                except ValueError:  # not a probe of this grant's vehicle: no answer
                    return
                query.reply(key, reply)

            entities.append(session.declare_queryable(clock_key(ride, grant.grant_id), answer))
        publisher = session.declare_publisher(imu_key(ride, grant.grant_id), congestion_control=zenoh.CongestionControl.BLOCK)
        phones.append((grant, BatchSealer(grant.batch_key, grant.ride_id, grant.grant_id), publisher))
    print(f"ready {booking.public_text}", flush=True)
    if sys.stdin.readline().strip() != "go":
        return 1
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    sent = {grant.grant_id.hex(): 0 for grant, _, _ in phones}
    rng = np.random.default_rng(0)
    size = args.batch_samples
    # The first batch boundary (a multiple of the batch size) at or after every grant's start.
    latest_start = max((grant.not_before_utc_ns for grant, _, _ in phones), default=time.time_ns())
    next_index = -(-latest_start // PERIOD_NS // size) * size
    try:
        while not stop.is_set():
            start_ns = next_index * PERIOD_NS
            t = (start_ns + np.arange(size) * PERIOD_NS) / 1e9
            for phone, (grant, sealer, publisher) in enumerate(phones):
                walk = np.sin(2 * np.pi * 1.8 * t + phone)[:, None]
                series = UniformImuSeries(
                    start_ns, PERIOD_NS, walk * [1.0, 2.0, 0.5] + rng.normal(0, 0.05, (size, 3)),
                    walk * [0.3, 0.1, 0.2], np.zeros(size, bool),
                )
                batch, _ = encode_batch(series, sequence_of(start_ns, grant.not_before_utc_ns, PERIOD_NS), grant.fields)
                publisher.put(sealer.seal(batch).SerializeToString())
                sent[grant.grant_id.hex()] += 1
            next_index += size
            stop.wait(max(0.0, next_index * PERIOD_NS / 1e9 - time.time()))
    finally:
        # The receiver waits for this line: it must come even if a phone failed.
        print(json.dumps(sent), flush=True)
    for entity in entities:
        entity.undeclare()
    session.close()
    return 0


def run_receiver(args: argparse.Namespace) -> int:
    from vehicle_sdk.receiver import VehicleReceiver, VehicleReceiverOptions
    from vehicle_sdk.vehicle_keys import VehicleKeys

    keys = VehicleKeys.generate("bench-vehicle")
    port_probe = __import__("socket").socket()
    port_probe.bind(("127.0.0.1", 0))
    endpoint = f"tcp/127.0.0.1:{port_probe.getsockname()[1]}"
    port_probe.close()
    swarm = subprocess.Popen(
        [sys.executable, __file__, "--role", "swarm", "--vehicle-key", keys.public_text, "--endpoint", endpoint,
         "--phones", str(args.phones), "--own", str(args.own), "--rides", str(args.rides),
         "--batch-samples", str(args.batch_samples)]
        + (["--foreign-rides"] if args.foreign_rides else []),
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )
    try:
        ready, _, booking_key = swarm.stdout.readline().strip().partition(" ")
        assert ready == "ready", ready
        rides = sorted({_ride_of(phone, args) for phone in range(args.own)}) or ["zone-0"]
        options = VehicleReceiverOptions(keys=keys, booking_keys=(booking_key,), rides=tuple(rides),
                                         connect_endpoints=(endpoint,), log_lines_per_second=0)
        with VehicleReceiver(options) as receiver:
            deadline = time.monotonic() + 20
            while len(receiver.grants()) < args.own and time.monotonic() < deadline:
                time.sleep(0.05)
            swarm.stdin.write("go\n")
            swarm.stdin.flush()
            time.sleep(args.warmup_seconds)
            usage0, wall0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
            time.sleep(args.seconds)
            usage1, wall1 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
            memory = _memory_kib()
            clocks = [clock for ride in rides for grant_id in receiver.grants(ride)
                      if (clock := receiver.clock_offset(ride, grant_id)) is not None]
            pending_queries = receiver.pending_queries()
            swarm.send_signal(signal.SIGTERM)
            sent = json.loads(swarm.stdout.readline())
            swarm.wait(timeout=20)
            time.sleep(1.0)  # the last batches in flight
            own = {grant_id.hex(): receiver.core.accepted_batches(ride, grant_id) for ride in rides for grant_id in receiver.grants(ride)}
            cpu_s = (usage1.ru_utime - usage0.ru_utime) + (usage1.ru_stime - usage0.ru_stime)
            report = {
                "phones": args.phones,
                "batch_samples": args.batch_samples,
                "own_phones": args.own,
                "followed_rides": len(rides),
                "foreign_rides": args.foreign_rides,
                "measured_s": round(wall1 - wall0, 2),
                "cpu_share_of_one_core": round(cpu_s / (wall1 - wall0), 4),
                **memory,
                "own_batches_sent": sum(sent[h] for h in own),
                "own_batches_accepted": sum(own.values()),
                "own_batches_dropped": sum(sent[h] - own[h] for h in own),
                "all_batches_sent": sum(sent.values()),
                "rejections": receiver.rejection_counts(),
                "pending_queries_at_end": pending_queries,
                "clock_estimates": len(clocks),
                # Phones and receiver share this machine's clock: the true offset is 0.
                "clock_max_abs_offset_us": max((abs(c.offset_ns) / 1e3 for c in clocks), default=None),
                "clock_max_uncertainty_us": max((c.uncertainty_ns / 1e3 for c in clocks), default=None),
            }
    finally:
        if swarm.poll() is None:  # it failed or hung: never leave it behind
            swarm.kill()
    print(json.dumps(report, sort_keys=True))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--phones", type=int, default=50, help="phone streams in the zone (default: %(default)s)")
    parser.add_argument("--own", type=int, default=5, help="of which granted to this vehicle (default: %(default)s)")
    parser.add_argument("--rides", type=int, default=5, help="rides the zone's phones share (default: %(default)s)")
    parser.add_argument("--foreign-rides", action="store_true", help="other vehicles' phones on rides not followed")
    parser.add_argument("--batch-samples", type=int, default=BATCH_SAMPLES,
                        help="samples per batch (default: the phone SDK's, %(default)s)")
    parser.add_argument("--seconds", type=float, default=30.0, help="measured span (default: %(default)s)")
    parser.add_argument("--warmup-seconds", type=float, default=3.0, help="before measuring (default: %(default)s)")
    parser.add_argument("--role", choices=["receiver", "swarm"], default="receiver", help=argparse.SUPPRESS)
    parser.add_argument("--vehicle-key", help=argparse.SUPPRESS)
    parser.add_argument("--endpoint", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    args.own = min(args.own, args.phones)
    return run_swarm(args) if args.role == "swarm" else run_receiver(args)


if __name__ == "__main__":
    raise SystemExit(main())
