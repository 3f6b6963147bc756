"""An honest rider's phone driven over stdin: a real PhoneSender (its own Zenoh session) that streams a
recording when told, revokes when told, and reports what the app saw of match results.

    python tests/security/phone.py --ride R --vehicle-key K --ride-key FILE --ticket T --connect EP --csv FILE

stdout, one JSON line each: ``grant`` (grant_id, at start), ``streamed`` (batches_sent and
samples_sent so far, the latter counted from the sealed batches themselves), ``match`` (once per
result the app's on_match got: sequence, decision), ``show`` (once per prompt the app's on_show_request got:
nonce, sequence, beats_ms), ``revoked``, ``stats`` (SenderStats and rejections, show requests' among them),
``closed`` (final batches_sent and samples_sent; 0 samples after a revocation, which empties the
history). stdin commands: ``stream``, ``revoke``, ``stats``,
``quit`` (or end of input).
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import numpy as np
from phone_sdk.consent import DeviceKey
from shared_proto.sealing import open_sealed_batch
from shared_proto.imu.grid import SAMPLE_PERIOD_NS
from shared_proto.imu.recording import read_recording_csv
from phone_sdk.sender import PhoneSender, PhoneSenderOptions

_print_lock = threading.Lock()
CHUNK = 10


def emit(**event) -> None:
    with _print_lock:
        print(json.dumps(event, sort_keys=True), flush=True)


def samples_sent(sender: PhoneSender) -> int:
    """Samples in the batches this phone sent and still serves as history (all of a short recording)."""
    return sum(open_sealed_batch(payload, sender.grant.batch_key, sender.options.ride_id).sample_count
               for payload in sender.history())


def stream(sender: PhoneSender, csv: Path, speed: float) -> None:
    """Push the recording as a live phone would, its receipt clock moved onto now (whole grid periods)."""
    recording = read_recording_csv(csv)
    shift = time.time_ns() - int(recording.received_utc_ns[0])
    shift = -(-shift // SAMPLE_PERIOD_NS) * SAMPLE_PERIOD_NS
    started = time.monotonic()
    seconds = recording.seconds_since_boot
    for start in range(0, len(seconds), CHUNK):
        rows = slice(start, start + CHUNK)
        due = (seconds[min(start + CHUNK, len(seconds)) - 1] - seconds[0]) / speed
        delay = due - (time.monotonic() - started)
        if delay > 0:
            time.sleep(delay)
        sender.push_core_motion(
            seconds[rows],
            recording.user_acceleration_g[rows],
            recording.rotation_rate_radps[rows],
            np.asarray(recording.received_utc_ns[rows], dtype=np.int64) + shift,
            gravity_g=None if recording.gravity_g is None else recording.gravity_g[rows],
        )
    sender.flush()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ride", required=True)
    parser.add_argument("--vehicle-key", required=True)
    parser.add_argument("--ride-key", type=Path, required=True)
    parser.add_argument("--ticket", required=True)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--csv", type=Path, required=True)
    parser.add_argument("--speed", type=float, default=4.0)
    args = parser.parse_args()

    def on_match(result) -> None:
        emit(event="match", sequence=result.sequence, decision=result.decision.value, grant_id=result.grant_id.hex())

    def on_show_request(prompt) -> None:
        emit(event="show", nonce=prompt.nonce.hex(), sequence=prompt.sequence, beats_ms=list(prompt.beat_offsets_ms),
             text=prompt.text)

    options = PhoneSenderOptions(
        ride_id=args.ride,
        vehicle_key=args.vehicle_key,
        device_key=DeviceKey.load(args.ride_key),
        ticket=args.ticket,
        connect_endpoints=(args.connect,),
        on_match=on_match,
        on_show_request=on_show_request,
    )
    with PhoneSender(options) as sender:
        emit(event="grant", grant_id=sender.grant.grant_id.hex())
        for line in sys.stdin:
            command = line.strip()
            if command == "stream":
                stream(sender, args.csv, args.speed)
                emit(event="streamed", batches_sent=sender.stats.batches_sent, samples_sent=samples_sent(sender))
            elif command == "revoke":
                sender.revoke()
                emit(event="revoked")
            elif command == "stats":
                stats = sender.stats
                emit(event="stats", batches_sent=stats.batches_sent, matches_delivered=stats.matches_delivered,
                     prompts_shown=stats.prompts_shown,
                     clock_replies=stats.clock_replies, rejections=dict(sender.rejections))
            elif command == "quit":
                break
    emit(event="closed", batches_sent=sender.stats.batches_sent, samples_sent=samples_sent(sender))
    return 0


if __name__ == "__main__":
    sys.exit(main())
