"""How fast a VehicleReceiver notices a phone gone (its process killed) and picks up a new one.

    .venv/bin/python benchmarks/receiver_liveliness.py --rounds 5

Each round starts a real phone process (phone_sdk's PhoneSender, peer mode, lease 2000 ms),
waits for the receiver to see its liveliness token, then makes it vanish and times until the
receiver reports it gone: ``--how kill`` (SIGKILL: the kernel closes its socket, as when an app
crashes) or ``--how freeze`` (SIGSTOP: the socket stays open and silent, as when a phone drops off
the network; only the lease can tell). Prints the medians and every round as JSON.
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

# argv: ride id, vehicle key text, endpoint, ride key file, ticket text.
PHONE = """
import sys, time
from phone_sdk.consent import DeviceKey
from phone_sdk.sender import PhoneSender, PhoneSenderOptions
options = PhoneSenderOptions(ride_id=sys.argv[1], vehicle_key=sys.argv[2], connect_endpoints=(sys.argv[3],),
                             device_key=DeviceKey.load(sys.argv[4]), ticket=sys.argv[5])
with PhoneSender(options):
    print("up", flush=True)
    time.sleep(3600)
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5, help="kill/restart rounds (default: %(default)s)")
    parser.add_argument("--how", choices=["kill", "freeze"], default="kill", help="how the phone vanishes")
    parser.add_argument("--lease-ms", type=int, default=2000, help="Zenoh lease of the receiver (default: %(default)s)")
    args = parser.parse_args(argv)

    from phone_sdk.consent import DeviceKey
    from shared_proto.booking import BookingKey, ticket_to_text
    from shared_proto.grant_id import GrantId

    from vehicle_sdk.receiver import CoreLimits, VehicleReceiver, VehicleReceiverOptions
    from vehicle_sdk.vehicle_keys import VehicleKeys

    keys = VehicleKeys.generate("bench-vehicle")
    booking = BookingKey.generate("bench-booking")
    folder = tempfile.TemporaryDirectory()  # the phones' ride key files (one fresh key per phone process)
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{probe.getsockname()[1]}"
    events: dict[tuple[str, bool], float] = {}
    changed = threading.Condition()

    def on_presence(ride_id: str, grant_id: GrantId, present: bool) -> None:
        with changed:
            events[(grant_id.hex(), present)] = time.monotonic()
            changed.notify_all()

    def wait_for(key: tuple[str, bool] | None, timeout_s: float = 20.0) -> float:
        with changed:
            changed.wait_for(lambda: key in events if key else len(events) > 0, timeout=timeout_s)
            return events[key]

    # Every round's killed phone leaves its grant held until it expires: room for all of them.
    options = VehicleReceiverOptions(
        keys=keys, booking_keys=(booking.public_key,), rides=("ride-live",), listen_endpoints=(endpoint,),
        lease_ms=args.lease_ms, on_presence=on_presence,
        limits=CoreLimits(max_grants_per_ride=args.rounds + 1, max_grants_total=args.rounds + 1),
    )
    rounds = []
    with VehicleReceiver(options) as receiver:
        for round_index in range(args.rounds):
            known = set(receiver.grants("ride-live"))
            ride_key = DeviceKey.generate()
            ride_key_file = Path(folder.name) / f"ride-{round_index}.key"
            ride_key.save(ride_key_file)
            ticket = ticket_to_text(booking.issue("ride-live", ride_key.public_bytes, keys.vehicle_id))
            started = time.monotonic()
            phone = subprocess.Popen([sys.executable, "-c", PHONE, "ride-live", keys.public_text, endpoint,
                                      str(ride_key_file), ticket], stdout=subprocess.PIPE, text=True)
            assert phone.stdout.readline().strip() == "up"
            deadline = time.monotonic() + 20
            while not set(receiver.grants("ride-live")) - known and time.monotonic() < deadline:
                time.sleep(0.005)
            grant_hex = (set(receiver.grants("ride-live")) - known).pop().hex()
            present_at = wait_for((grant_hex, True))
            time.sleep(1.0)
            killed = time.monotonic()
            phone.send_signal(signal.SIGKILL if args.how == "kill" else signal.SIGSTOP)
            gone_at = wait_for((grant_hex, False))
            phone.kill()
            phone.wait()
            rounds.append({"picked_up_s": round(present_at - started, 3), "gone_noticed_s": round(gone_at - killed, 3)})
    folder.cleanup()
    report = {
        "how": args.how,
        "lease_ms": args.lease_ms,
        "median_gone_noticed_s": statistics.median(r["gone_noticed_s"] for r in rounds),
        "median_picked_up_after_process_start_s": statistics.median(r["picked_up_s"] for r in rounds),
        "rounds": rounds,
    }
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
