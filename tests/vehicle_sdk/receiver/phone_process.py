"""A real phone for the two-process test: phone_sdk's PhoneSender pushing Core-Motion-like samples
at 100 Hz in real time, its clock optionally running ahead of the wall clock. Its ride key (``--ride-key``,
a ``python -m phone_sdk ride-key`` file) and the booking's ticket for it (``--ticket``) come from the test,
as the booking hands them to a rider's app. Every chunk is appended to --log (flushed) before it is
pushed, so the test can rebuild exactly what this process sent. Prints ``grant <hex> <not_before_utc_ns>``
once, then ``match <decision>`` per verified result; on SIGUSR1 it revokes its grant and prints
``revoked``. Stops cleanly on SIGTERM."""

import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
from phone_sdk.consent import DeviceKey
from phone_sdk.sender import PhoneSender, PhoneSenderOptions

BOOT_UTC_NS = 1_700_000_000_000_000_000


def motion(seconds_since_boot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Walking-like user acceleration (g, Core Motion's sign) and rotation rate (rad/s)."""
    t = seconds_since_boot[:, None]
    acceleration_g = 0.15 * np.sin(2 * np.pi * 1.9 * t + np.array([0.0, 1.0, 2.0]))
    rotation_radps = 0.4 * np.cos(2 * np.pi * 0.9 * t + np.array([0.5, 1.5, 2.5]))
    return acceleration_g, rotation_radps


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--ride", required=True)
    parser.add_argument("--vehicle-key", required=True)
    parser.add_argument("--ride-key", type=Path, required=True)
    parser.add_argument("--ticket", required=True)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--log", required=True)
    parser.add_argument("--clock-ahead-ms", type=float, default=0.0, help="this phone's UTC estimate runs ahead")
    args = parser.parse_args()
    ahead_ns = int(args.clock_ahead_ms * 1e6)
    now_utc_ns = lambda: time.time_ns() + ahead_ns
    stop, revoke = threading.Event(), threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGUSR1, lambda *_: revoke.set())
    options = PhoneSenderOptions(
        ride_id=args.ride,
        vehicle_key=args.vehicle_key,
        device_key=DeviceKey.load(args.ride_key),
        ticket=args.ticket,
        connect_endpoints=(args.connect,),
        boot_utc_ns=BOOT_UTC_NS,
        now_utc_ns=now_utc_ns,
        on_match=lambda notice: print(f"match {notice.decision.value}", flush=True),
    )
    with PhoneSender(options) as sender, open(args.log, "a", encoding="utf-8") as log:
        print(f"grant {sender.grant.grant_id.hex()} {sender.grant.not_before_utc_ns}", flush=True)
        # The phone's since-boot clock, mapped so that sample UTC times are the wall clock.
        next_s = (now_utc_ns() - BOOT_UTC_NS) / 1e9
        rng = np.random.default_rng(int(next_s))
        revoked = False
        while not stop.is_set():
            stop.wait(0.05)
            if revoke.is_set() and not revoked:
                sender.revoke()
                revoked = True
                print("revoked", flush=True)
            if revoked:
                continue
            now_s = (now_utc_ns() - BOOT_UTC_NS) / 1e9
            count = int((now_s - next_s) * 100)
            if count <= 0:
                continue
            # Irregular like a real phone: 10 ms ± 1.5 ms.
            seconds = next_s + np.cumsum(rng.uniform(0.0085, 0.0115, count))
            next_s = float(seconds[-1])
            acceleration_g, rotation_radps = motion(seconds)
            log.write(json.dumps({"t": seconds.tolist(), "a": acceleration_g.tolist(), "w": rotation_radps.tolist()}) + "\n")
            log.flush()
            sender.push_core_motion(seconds, acceleration_g, rotation_radps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
