"""shared_proto.booking: ride tickets are verified for one ride, rider key and vehicle, within their validity."""

import base64
import stat
import subprocess
import sys

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat
from rendezvous.v1 import booking_pb2

from shared_proto import contract
from shared_proto.booking import (
    BookingKey,
    TicketError,
    booking_key_from_text,
    booking_key_to_text,
    ticket_from_text,
    ticket_to_text,
    verify_ticket,
)
from shared_proto.key_files import KeyFileError

RIDE = "ride-book-1"
VEHICLE = "vehicle-7"
NOW = 1_796_000_000_000_000_000
MINUTE_NS = 60 * 1_000_000_000
TOLERANCE_NS = 5_000_000_000


def _rider() -> bytes:
    return Ed25519PrivateKey.generate().public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)


@pytest.fixture(scope="module")
def booking() -> BookingKey:
    return BookingKey.generate("booking-test")


def _verify(signed, keys, rider: bytes, **overrides):
    arguments = dict(ride_id=RIDE, rider_public_key_ed25519=rider, vehicle_id=VEHICLE, now_utc_ns=NOW, clock_tolerance_ns=TOLERANCE_NS)
    arguments.update(overrides)
    return verify_ticket(signed, keys, **arguments)


def test_an_issued_ticket_verifies_and_says_who_rides_where_and_when(booking) -> None:
    rider = _rider()
    signed = booking.issue(RIDE, rider, VEHICLE, validity_minutes=30, now_utc_ns=NOW)
    ticket = _verify(signed, [booking.public_key], rider)
    assert (ticket.ride_id, ticket.rider_public_key_ed25519, ticket.vehicle_id) == (RIDE, rider, VEHICLE)
    assert (ticket.not_before_utc_ns, ticket.not_after_utc_ns) == (NOW, NOW + 30 * MINUTE_NS)
    assert signed.ticket == ticket.SerializeToString(deterministic=True) and len(signed.signature) == 64
    other = BookingKey.generate("booking-other")
    assert _verify(signed, [other.public_key, booking.public_key], rider) == ticket  # any configured key will do


def test_each_failed_check_gives_its_reason(booking) -> None:
    rider = _rider()
    signed = booking.issue(RIDE, rider, VEHICLE, validity_minutes=10, now_utc_ns=NOW)
    tampered = booking_pb2.SignedRideTicket(ticket=signed.ticket[:-1] + bytes([signed.ticket[-1] ^ 1]), signature=signed.signature)
    keys = [booking.public_key]
    cases = [
        ("forged", BookingKey.generate("booking-evil").issue(RIDE, rider, VEHICLE, now_utc_ns=NOW), keys, {}),
        ("forged", tampered, keys, {}),
        ("forged", signed, [], {}),
        ("wrong_ride", signed, keys, {"ride_id": "ride-book-2"}),
        ("wrong_rider", signed, keys, {"rider_public_key_ed25519": _rider()}),
        ("wrong_vehicle", signed, keys, {"vehicle_id": "vehicle-9"}),
        ("expired", signed, keys, {"now_utc_ns": NOW + 10 * MINUTE_NS + TOLERANCE_NS + 1}),
        ("not_yet_valid", signed, keys, {"now_utc_ns": NOW - TOLERANCE_NS - 1}),
    ]
    for reason, ticket, trusted, overrides in cases:
        with pytest.raises(TicketError) as error:
            _verify(ticket, trusted, rider, **overrides)
        assert error.value.reason == reason
    # Within the clock tolerance at either end it still holds.
    assert _verify(signed, keys, rider, now_utc_ns=NOW + 10 * MINUTE_NS + TOLERANCE_NS)
    assert _verify(signed, keys, rider, now_utc_ns=NOW - TOLERANCE_NS)


def test_a_ticket_signed_for_another_context_does_not_verify(booking) -> None:
    rider = _rider()
    body = booking.issue(RIDE, rider, VEHICLE, now_utc_ns=NOW).ticket
    signature = booking.private_key.sign(contract.signing_input(contract.GRANT_CONTEXT, body))
    with pytest.raises(TicketError, match="forged"):
        _verify(booking_pb2.SignedRideTicket(ticket=body, signature=signature), [booking.public_key], rider)


def test_text_forms_round_trip(booking) -> None:
    signed = booking.issue(RIDE, _rider(), VEHICLE, now_utc_ns=NOW)
    text = ticket_to_text(signed)
    assert text.startswith("rdzv-ticket-v1:") and "=" not in text
    assert ticket_from_text(text) == signed
    assert booking.public_text.startswith("rdzv-booking-v1:")
    assert booking_key_from_text(booking.public_text) == booking.public_key
    assert booking_key_to_text(booking.public_key) == booking.public_text


@pytest.mark.parametrize(
    "text",
    ["", "hello", 42, "rdzv-booking-v1:AAAA", "rdzv-ticket-v1:AAAA", "rdzv-ticket-v1:garbage", "rdzv-ticket-v1:" + "A" * 4096,
     "rdzv-ticket-v1:", "rdzv-ticket-v1:!!!!"],
)
def test_garbage_ticket_text_is_malformed(text) -> None:
    with pytest.raises(TicketError) as error:
        ticket_from_text(text)
    assert error.value.reason == "malformed"


@pytest.mark.parametrize("text", ["", "rdzv-ticket-v1:AAAA", "rdzv-booking-v1:AAAA", "rdzv-booking-v1:", "rdzv-booking-v1:!!"])
def test_garbage_booking_key_text_is_malformed(text) -> None:
    with pytest.raises(TicketError) as error:
        booking_key_from_text(text)
    assert error.value.reason == "malformed"


def test_a_booking_key_file_is_private_and_never_replaced(tmp_path, booking) -> None:
    path = tmp_path / "booking.key"
    booking.save(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert BookingKey.load(path).public_key == booking.public_key
    with pytest.raises(KeyFileError, match="exists"):
        booking.save(path)
    path.chmod(0o644)
    with pytest.raises(KeyFileError, match="open to group or others"):
        BookingKey.load(path)
    with pytest.raises(ValueError):
        BookingKey.generate("bad/id")
    with pytest.raises(ValueError):
        booking.issue(RIDE, b"short", VEHICLE)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shared_proto.booking", *args], capture_output=True, text=True, timeout=60)


def test_the_cli_makes_a_key_and_signs_tickets_that_verify(tmp_path) -> None:
    key_file = tmp_path / "booking.key"
    keygen = _cli("keygen", "--booking-id", "booking-cli", "--out", str(key_file))
    assert keygen.returncode == 0, keygen.stderr
    public = booking_key_from_text(keygen.stdout.strip())
    assert public.booking_id == "booking-cli" and stat.S_IMODE(key_file.stat().st_mode) == 0o600
    rider = _rider()
    rider_text = base64.urlsafe_b64encode(rider).rstrip(b"=").decode()
    issued = _cli("ticket", "--key", str(key_file), "--ride", RIDE, f"--rider-public-key={rider_text}", "--vehicle-id", VEHICLE, "--minutes", "5")
    assert issued.returncode == 0, issued.stderr
    signed = ticket_from_text(issued.stdout.strip())
    ticket = booking_pb2.RideTicket.FromString(signed.ticket)
    assert ticket.not_after_utc_ns - ticket.not_before_utc_ns == 5 * MINUTE_NS
    assert _verify(signed, [public], rider, now_utc_ns=ticket.not_before_utc_ns) == ticket


@pytest.mark.parametrize("content", [b"not json", b'{"format": "something-else"}', b"\xff\xfe\x00", b'{"format": "rendezvous-booking-key/1"}',
                                     b'{"format": "rendezvous-booking-key/1", "booking_id": "b", "ed25519_private": "AAAA"}'])
def test_a_bad_key_file_exits_2_with_one_line(tmp_path, content: bytes) -> None:
    key_file = tmp_path / "booking.key"
    key_file.write_bytes(content)
    result = _cli("ticket", "--key", str(key_file), "--ride", RIDE, "--rider-public-key", "A" * 43, "--vehicle-id", VEHICLE)
    assert result.returncode == 2 and result.stdout == ""
    assert len(result.stderr.splitlines()) == 1 and "error" in result.stderr, result.stderr


def test_a_missing_key_file_and_a_bad_rider_key_exit_2(tmp_path) -> None:
    missing = _cli("ticket", "--key", str(tmp_path / "none.key"), "--ride", RIDE, "--rider-public-key", "A" * 43, "--vehicle-id", VEHICLE)
    assert missing.returncode == 2 and len(missing.stderr.splitlines()) == 1
    key_file = tmp_path / "booking.key"
    assert _cli("keygen", "--booking-id", "b1", "--out", str(key_file)).returncode == 0
    short = _cli("ticket", "--key", str(key_file), "--ride", RIDE, "--rider-public-key", "AAAA", "--vehicle-id", VEHICLE)
    assert short.returncode == 2 and len(short.stderr.splitlines()) == 1
    again = _cli("keygen", "--booking-id", "b1", "--out", str(key_file))
    assert again.returncode == 2 and len(again.stderr.splitlines()) == 1
