"""How a rider app embeds the phone SDK: ride key and booking in, consent screen, sensor loop, three callbacks.

For every ride the app makes a fresh ride key (so rides do not link to one rider) and sends its public
half to the booking backend, which assigns a vehicle and answers with the ride id, the vehicle's public
key and a ride ticket: the booking's signature that this key rides this ride in that vehicle (the
vehicle refuses a grant without it). The rider's consent screen picks what to share (acceleration,
rotation rate) and for how long. From then on the app pushes Core Motion samples as they arrive, and
hears back:

- "the vehicle has found you": a MATCH decision sealed and signed by that vehicle (checked by the SDK);
- "move your phone a little": the last 5 s moved too little to be matched (the vehicle's still-phone rule);
- "raise your phone and move it to the beat": the vehicle asks for a gesture (a signed show request the SDK
  checked: the granted vehicle's, this ride's, fresh, at most one every 10 s); the app shows the text and
  pulses the screen and haptics on each beat;
- "sharing stopped": the rider cancelled (the grant is revoked, the vehicle deletes what it holds).

Runnable: the sensor loop is fed from a Core-Motion-style recording in real time, standing in for
CMMotionManager on a phone, and the booking backend is simulated in this script from a booking key
file (``python -m shared_proto.booking keygen``), standing in for a server; everything else is what an
app would call, and it uses only the phone SDK's public names (``from phone_sdk import ...``).

    python examples/rider_app/rider_app.py --ride RIDE --vehicle-key rdzv-vehicle-v1:... \\
        --booking-key booking.key --connect tcp/127.0.0.1:7447 --recording scene/imu/phone0.csv \\
        [--share-minutes 10] [--cancel-after 30]
"""

from __future__ import annotations

import argparse
import base64
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from phone_sdk import DeviceKey, MatchNotice, MotionStatus, PhoneSender, PhoneSenderOptions, ShowPrompt

# Stand-ins for what is not the app: the booking backend (a server) and the phone's sensors (a recording).
from shared_proto.booking import BookingKey, ticket_to_text
from shared_proto.identity import vehicle_key_from_text
from shared_proto.imu.recording import read_recording_csv


@dataclass(frozen=True)
class Booking:
    """What the booking backend gives the app once a vehicle is assigned to the app's ride key."""

    ride_id: str
    vehicle_key: str
    ticket: str


class SimulatedBookingBackend:
    """STANDS IN FOR THE BOOKING BACKEND, a server: a real app never holds the booking's signing key.

    It knows its riders, assigns the vehicle and signs a ride ticket for the ride key the app sent.
    """

    def __init__(self, key: BookingKey, vehicle_key: str) -> None:
        self.key = key
        self.vehicle_key = vehicle_key

    def book(self, ride_id: str, rider_public_text: str) -> Booking:
        """The booking of ``ride_id`` for the holder of the ride key ``rider_public_text`` (unpadded base64url)."""
        rider = base64.urlsafe_b64decode(rider_public_text + "=" * (-len(rider_public_text) % 4))
        vehicle_id = vehicle_key_from_text(self.vehicle_key).vehicle_id
        return Booking(ride_id, self.vehicle_key, ticket_to_text(self.key.issue(ride_id, rider, vehicle_id)))


@dataclass(frozen=True)
class ConsentChoice:
    """What the rider chose on the consent screen (``minutes``: how long the grant lasts, at most 30)."""

    fields: tuple[str, ...] = ("acceleration", "rotation_rate")
    minutes: float = 10.0


class ConsoleScreen:
    """The app's screen, as printed lines (a real app shows banners and haptics)."""

    def vehicle_found(self, notice: MatchNotice) -> None:
        print(f"APP: the vehicle has found you (confidence {notice.confidence:.2f})", flush=True)

    def move_phone(self, status: MotionStatus) -> None:
        print(f"APP: move your phone a little (motion {status.acceleration_std_mps2:.3f} m/s²)", flush=True)

    def motion_ok(self, status: MotionStatus) -> None:
        print("APP: motion is fine again", flush=True)

    def show_prompt(self, prompt: ShowPrompt) -> None:
        beats = ", ".join(f"+{offset / 1000:.1f} s" for offset in prompt.beat_offsets_ms)
        print(f"APP: {prompt.text} (beats at {beats})", flush=True)

    def beat(self, index: int, count: int) -> None:
        print(f"APP: * beat {index}/{count} *  (screen flash, haptic pulse)", flush=True)

    def sharing_stopped(self) -> None:
        print("APP: sharing stopped; the vehicle deletes your motion data", flush=True)


class RiderApp:
    """Owns the phone SDK's sender for one ride, signed with that ride's key. Use as a context manager."""

    def __init__(self, booking: Booking, ride_key: DeviceKey, consent: ConsentChoice, screen: ConsoleScreen,
                 connect: tuple[str, ...] = (), listen: tuple[str, ...] = ()) -> None:
        self.screen = screen
        self.found = False
        self.sender = PhoneSender(PhoneSenderOptions(  # opens nothing yet: __enter__ starts it
            ride_id=booking.ride_id, vehicle_key=booking.vehicle_key, device_key=ride_key, ticket=booking.ticket,
            fields=consent.fields, validity_minutes=consent.minutes, connect_endpoints=connect, listen_endpoints=listen,
            on_match=self._on_match, on_motion=self._on_motion, on_show_request=self._on_show_request))

    def _on_match(self, notice: MatchNotice) -> None:
        # Only the first MATCH is announced: later windows keep confirming it.
        if notice.is_match and not self.found:
            self.found = True
            self.screen.vehicle_found(notice)

    def _on_motion(self, status: MotionStatus) -> None:
        (self.screen.motion_ok if status.sufficient else self.screen.move_phone)(status)

    def _on_show_request(self, prompt: ShowPrompt) -> None:
        # Called on a Zenoh thread: show the text now and schedule the beats (a phone would schedule haptics).
        self.screen.show_prompt(prompt)
        for index, beat_utc_ns in enumerate(prompt.beat_utc_ns, start=1):
            timer = threading.Timer(max(0.0, (beat_utc_ns - time.time_ns()) / 1e9), self.screen.beat,
                                    (index, len(prompt.beat_utc_ns)))
            timer.daemon = True
            timer.start()

    def on_core_motion(self, seconds_since_boot, user_acceleration_g, rotation_rate_radps) -> None:
        """CMMotionManager's handler: pass the samples (s since boot, g, rad/s) on, stamped on arrival by the SDK."""
        self.sender.push_core_motion(seconds_since_boot, user_acceleration_g, rotation_rate_radps)

    def cancel(self) -> None:
        """The rider tapped "stop sharing"."""
        self.sender.revoke()
        self.screen.sharing_stopped()

    def __enter__(self) -> RiderApp:
        self.sender.start()  # signs the grant, opens the Zenoh session, publishes the grant to the vehicle
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.sender.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ride", required=True, help="ride id from the booking")
    parser.add_argument("--vehicle-key", required=True, help="the vehicle's public key from the booking")
    parser.add_argument("--booking-key", type=Path, required=True,
                        help="booking key file (python -m shared_proto.booking keygen) of the simulated booking backend")
    parser.add_argument("--connect", action="append", default=[], help="Zenoh endpoint (repeatable)")
    parser.add_argument("--recording", type=Path, required=True, help="Core-Motion-style CSV standing in for the sensors")
    parser.add_argument("--share-minutes", type=float, default=10.0, help="consent duration chosen by the rider")
    parser.add_argument("--share", default="acceleration,rotation_rate", help="fields chosen by the rider")
    parser.add_argument("--cancel-after", type=float, default=None, help="rider stops sharing after S seconds")
    args = parser.parse_args(argv)
    recording = read_recording_csv(args.recording)
    consent = ConsentChoice(tuple(f for f in args.share.split(",") if f), args.share_minutes)
    ride_key = DeviceKey.generate()  # fresh for this ride; kept in memory only, for this ride only
    booking = SimulatedBookingBackend(BookingKey.load(args.booking_key), args.vehicle_key).book(args.ride, ride_key.public_text)
    with RiderApp(booking, ride_key, consent, ConsoleScreen(), tuple(args.connect)) as app:
        print(f"APP: sharing {', '.join(consent.fields)} with the vehicle for {consent.minutes:g} min", flush=True)
        started = time.monotonic()
        since_boot = recording.seconds_since_boot
        for start in range(0, len(since_boot), 10):
            if args.cancel_after is not None and time.monotonic() - started >= args.cancel_after:
                app.cancel()
                break
            rows = slice(start, start + 10)
            delay = (since_boot[min(start + 10, len(since_boot)) - 1] - since_boot[0]) - (time.monotonic() - started)
            if delay > 0:
                time.sleep(delay)
            # A phone delivers samples stamped on its own boot clock, now: keep the recording's spacing.
            app.on_core_motion(since_boot[rows], recording.user_acceleration_g[rows], recording.rotation_rate_radps[rows])
    return 0


if __name__ == "__main__":
    sys.exit(main())
