"""The booking service's ride tickets: who may ride which ride in which vehicle.

A grant's own signature proves only that its key signed it. The booking service, which knows its
riders, signs a ``RideTicket`` for the rider's per-ride public key; the phone carries it inside its
grant, and the vehicle, configured with the booking service's public key, accepts a grant only with a
valid ticket for that ride, that rider key and itself (docs/protocol.md, "Trust").

Text forms: ``rdzv-booking-v1:<base64url BookingPublicKey>`` (configured on vehicles) and
``rdzv-ticket-v1:<base64url SignedRideTicket>`` (handed to the rider's app with the ride).

``python -m shared_proto.booking keygen | ticket`` makes a booking key and tickets, for demos, tests
and operators who sign tickets by hand.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from cryptography.hazmat.primitives.serialization import Encoding, NoEncryption, PrivateFormat, PublicFormat
from google.protobuf.message import DecodeError, Message
from rendezvous.v1 import booking_pb2

from shared_proto import contract
from shared_proto.key_files import KeyFileError, b64, read_key_file, unb64, write_key_file
from shared_proto.keys import InvalidKeyIdError, check_id

BOOKING_KEY_PREFIX = "rdzv-booking-v1:"
TICKET_PREFIX = "rdzv-ticket-v1:"
KEY_FILE_FORMAT = "rendezvous-booking-key/1"
MAX_TEXT_CHARS = 2048


class TicketError(ValueError):
    """A ticket or booking key is malformed, forged, expired, or not for this ride, rider and vehicle.

    ``reason`` is a short stable id (``malformed``, ``forged``, ``wrong_ride``, ``wrong_rider``,
    ``wrong_vehicle``, ``expired``, ``not_yet_valid``) that receivers count.
    """

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


def _to_text(prefix: str, message: Message) -> str:
    return prefix + b64(message.SerializeToString(deterministic=True))


def _from_text(prefix: str, text: str, message_type: type[Message]) -> Message:
    """The message after ``prefix``: strict unpadded base64url of a non-empty message."""
    if not isinstance(text, str) or not text.startswith(prefix) or len(text) > MAX_TEXT_CHARS:
        raise TicketError("malformed", f"expected text starting with {prefix!r}")
    body = text[len(prefix) :].strip()
    try:
        raw = unb64(body)
        message = message_type.FromString(raw)
    except (ValueError, DecodeError) as error:
        raise TicketError("malformed", f"not base64url protobuf: {error}") from error
    if not raw:
        raise TicketError("malformed", "empty")
    return message


def booking_key_to_text(key: booking_pb2.BookingPublicKey) -> str:
    """``rdzv-booking-v1:`` and unpadded base64url of the message."""
    return _to_text(BOOKING_KEY_PREFIX, key)


def booking_key_from_text(text: str) -> booking_pb2.BookingPublicKey:
    """Parse :func:`booking_key_to_text`'s output; :class:`TicketError` (malformed) otherwise."""
    key = _from_text(BOOKING_KEY_PREFIX, text, booking_pb2.BookingPublicKey)
    try:
        check_id(key.booking_id, "booking id")
        Ed25519PublicKey.from_public_bytes(key.signing_key_ed25519)
    except (InvalidKeyIdError, ValueError) as error:
        raise TicketError("malformed", f"booking key: {error}") from error
    return key


def ticket_to_text(ticket: booking_pb2.SignedRideTicket) -> str:
    """``rdzv-ticket-v1:`` and unpadded base64url of the signed ticket."""
    return _to_text(TICKET_PREFIX, ticket)


def ticket_from_text(text: str) -> booking_pb2.SignedRideTicket:
    """Parse :func:`ticket_to_text`'s output; :class:`TicketError` (malformed) otherwise."""
    ticket = _from_text(TICKET_PREFIX, text, booking_pb2.SignedRideTicket)
    if not ticket.ticket or not ticket.signature:
        raise TicketError("malformed", "a ticket needs its body and its signature")
    return ticket


@dataclass(frozen=True)
class BookingKey:
    """The booking service's Ed25519 signing key (secret) and id."""

    booking_id: str
    private_key: Ed25519PrivateKey

    @classmethod
    def generate(cls, booking_id: str) -> BookingKey:
        """A fresh random booking key."""
        check_id(booking_id, "booking id")
        return cls(booking_id, Ed25519PrivateKey.generate())

    @property
    def public_key(self) -> booking_pb2.BookingPublicKey:
        """What vehicles are configured with."""
        raw = self.private_key.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)
        return booking_pb2.BookingPublicKey(booking_id=self.booking_id, signing_key_ed25519=raw)

    @property
    def public_text(self) -> str:
        """``rdzv-booking-v1:...``."""
        return booking_key_to_text(self.public_key)

    def issue(
        self,
        ride_id: str,
        rider_public_key_ed25519: bytes,
        vehicle_id: str,
        *,
        validity_minutes: float = 60.0,
        now_utc_ns: int | None = None,
    ) -> booking_pb2.SignedRideTicket:
        """A signed ticket: the holder of ``rider_public_key_ed25519`` rides ``ride_id`` in ``vehicle_id``."""
        check_id(ride_id, "ride id")
        check_id(vehicle_id, "vehicle id")
        if len(rider_public_key_ed25519) != contract.ED25519_KEY_BYTES:
            raise ValueError("a rider public key is 32 raw Ed25519 bytes")
        now = time.time_ns() if now_utc_ns is None else int(now_utc_ns)
        ticket = booking_pb2.RideTicket(
            ride_id=ride_id,
            rider_public_key_ed25519=bytes(rider_public_key_ed25519),
            vehicle_id=vehicle_id,
            not_before_utc_ns=now,
            not_after_utc_ns=now + int(validity_minutes * 60e9),
        ).SerializeToString(deterministic=True)
        signature = self.private_key.sign(contract.signing_input(contract.TICKET_CONTEXT, ticket))
        return booking_pb2.SignedRideTicket(ticket=ticket, signature=signature)

    def save(self, path: Path) -> None:
        """Write the key to a new file with mode 0600 (refuses to replace one); :class:`KeyFileError` otherwise."""
        raw = self.private_key.private_bytes(Encoding.Raw, PrivateFormat.Raw, NoEncryption())
        write_key_file(path, {"format": KEY_FILE_FORMAT, "booking_id": self.booking_id, "ed25519_private": b64(raw)})

    @classmethod
    def load(cls, path: Path) -> BookingKey:
        """Read :meth:`save`'s file; a ``ValueError`` (:class:`KeyFileError`) with a one-line reason otherwise."""
        document = read_key_file(path, KEY_FILE_FORMAT)
        try:
            raw = unb64(str(document["ed25519_private"]))
            return cls(check_id(str(document["booking_id"]), "booking id"), Ed25519PrivateKey.from_private_bytes(raw))
        except (KeyError, ValueError) as error:
            raise KeyFileError(f"key file {path}: no usable booking id and key ({error})") from error


def verify_ticket(
    signed: booking_pb2.SignedRideTicket,
    booking_keys: Iterable[booking_pb2.BookingPublicKey],
    *,
    ride_id: str,
    rider_public_key_ed25519: bytes,
    vehicle_id: str,
    now_utc_ns: int,
    clock_tolerance_ns: int,
) -> booking_pb2.RideTicket:
    """The ticket if one of ``booking_keys`` signed it for this ride, rider key and vehicle, now.

    Raises :class:`TicketError` naming the failed check otherwise.
    """
    message = contract.signing_input(contract.TICKET_CONTEXT, signed.ticket)
    for key in booking_keys:
        try:
            Ed25519PublicKey.from_public_bytes(key.signing_key_ed25519).verify(signed.signature, message)
            break
        except (InvalidSignature, ValueError):
            continue
    else:
        raise TicketError("forged", "no configured booking key signed this ticket")
    try:
        ticket = booking_pb2.RideTicket.FromString(signed.ticket)
    except (DecodeError, ValueError) as error:
        raise TicketError("malformed", f"not a RideTicket: {error}") from error
    if ticket.ride_id != ride_id:
        raise TicketError("wrong_ride", "ticket is for another ride")
    if ticket.rider_public_key_ed25519 != rider_public_key_ed25519:
        raise TicketError("wrong_rider", "ticket is for another rider key")
    if ticket.vehicle_id != vehicle_id:
        raise TicketError("wrong_vehicle", "ticket is for another vehicle")
    if now_utc_ns > ticket.not_after_utc_ns + clock_tolerance_ns:
        raise TicketError("expired", f"ticket expired {now_utc_ns - ticket.not_after_utc_ns} ns ago")
    if now_utc_ns < ticket.not_before_utc_ns - clock_tolerance_ns:
        raise TicketError("not_yet_valid", f"ticket valid in {ticket.not_before_utc_ns - now_utc_ns} ns")
    return ticket


def _keygen(args: argparse.Namespace) -> int:
    key = BookingKey.generate(args.booking_id)
    key.save(args.out)
    print(key.public_text)
    return 0


def _ticket(args: argparse.Namespace) -> int:
    key = BookingKey.load(args.key)
    rider = unb64(args.rider_public_key)
    print(ticket_to_text(key.issue(args.ride, rider, args.vehicle_id, validity_minutes=args.minutes)))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m shared_proto.booking keygen|ticket``; one-line errors with exit status 2."""
    parser = argparse.ArgumentParser(prog="python -m shared_proto.booking", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    keygen = commands.add_parser("keygen", help="make a booking key file (0600) and print its public text")
    keygen.add_argument("--booking-id", required=True, help="1-128 characters of [A-Za-z0-9_-]")
    keygen.add_argument("--out", type=Path, required=True, help="key file to create (secret)")
    keygen.set_defaults(run=_keygen)
    ticket = commands.add_parser("ticket", help="sign a ride ticket and print its text")
    ticket.add_argument("--key", type=Path, required=True, help="booking key file from keygen")
    ticket.add_argument("--ride", required=True, help="ride id (--ride=ID when it starts with '-')")
    ticket.add_argument("--rider-public-key", required=True,
                        help="the rider's per-ride public key, base64url (python -m phone_sdk ride-key prints it); "
                             "write --rider-public-key=PUB, as a base64url value may start with '-'")
    ticket.add_argument("--vehicle-id", required=True, help="the vehicle the ride is booked in")
    ticket.add_argument("--minutes", type=float, default=60.0, help="validity (default 60)")
    ticket.set_defaults(run=_ticket)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, OSError) as error:
        print(f"{parser.prog} {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
