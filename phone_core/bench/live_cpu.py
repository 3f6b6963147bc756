"""CPU of the Rust phone (binary ``replay``, feature ``transport``) over a minute of live streaming to a Python vehicle.

    .venv/bin/python phone_core/bench/live_cpu.py PATH/TO/release/replay [--seconds 60]

Writes a recording CSV (60 s by default) (a phone swinging at ~97 Hz with jittery receipt times), starts the vehicle of
``tests/phone_core/vehicle.py`` on a loopback port, replays the recording in real time into it, and prints one
JSON line: the replay process's CPU (user + system, every thread, Zenoh's included, session setup and the
vehicle's clock probes too) as a share of one core, its peak RSS, and the SealedBatch payload rate.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from phone_sdk.consent import DeviceKey  # noqa: E402
from shared_proto.booking import BookingKey, ticket_to_text  # noqa: E402
from shared_proto.imu.recording import read_recording_csv  # noqa: E402
from tests.recordings import swinging_recording_csv  # noqa: E402
from tests.waiting import free_port  # noqa: E402

RIDE, VEHICLE_ID = "ride-bench", "vehicle-bench"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("replay", help="the release build of phone_core's replay binary (feature transport)")
    parser.add_argument("--seconds", type=float, default=60.0,
                        help="length of the stream (default %(default)s); a longer one spreads the session's set-up")
    args = parser.parse_args(argv)
    replay = args.replay
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        csv = swinging_recording_csv(out / "rider.csv", args.seconds, seed=3)
        seconds_since_boot = read_recording_csv(csv).seconds_since_boot
        stream_s = float(seconds_since_boot[-1] - seconds_since_boot[0])
        keygen = subprocess.run([sys.executable, "-m", "vehicle_sdk", "keygen", "--vehicle-id", VEHICLE_ID, "--out", str(out / "vehicle.key")],
                                capture_output=True, text=True, check=True, cwd=REPO)
        vehicle_text = next(word for word in keygen.stdout.split() if word.startswith("rdzv-vehicle-v1:"))
        booking = BookingKey.generate("bench-booking")
        ride_key = DeviceKey.generate()
        ride_key.save(out / "ride.key")
        ticket = ticket_to_text(booking.issue(RIDE, ride_key.public_bytes, VEHICLE_ID))
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        vehicle = subprocess.Popen([sys.executable, "tests/phone_core/vehicle.py", "--keys", str(out / "vehicle.key"), "--booking-key",
                                    booking.public_text, "--ride", RIDE, "--listen", endpoint, "--interval", "5"],
                                   stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, cwd=REPO)
        try:
            run = subprocess.run(["/usr/bin/time", "-f", "TIME %U %S %M", replay, str(csv), "--ride", RIDE, "--vehicle-key", vehicle_text,
                                  "--ride-key", str(out / "ride.key"), "--ticket", ticket, "--connect", endpoint, "--wait-for-vehicle", "10"],
                                 capture_output=True, text=True, check=True, timeout=args.seconds + 120)
        finally:
            vehicle.communicate("quit\n", timeout=30)
    done = json.loads(run.stdout.strip().splitlines()[-1])
    user_s, system_s, rss_kib = run.stderr.strip().splitlines()[-1].split()[1:]
    cpu_s = float(user_s) + float(system_s)
    print(json.dumps({"stream_s": round(stream_s, 1), "cpu_s": cpu_s, "cpu_percent_of_one_core": round(100 * cpu_s / stream_s, 3),
                      "max_rss_kib": int(rss_kib), "payload_bytes_per_s": round(done["payload_bytes_sent"] / stream_s),
                      "batches": done["batches_sent"], "clock_replies": done["clock_replies"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
