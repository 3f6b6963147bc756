"""Messages a rider's phone would send, built straight from docs/protocol.md with shared_proto and
cryptography, so the receiver's checks are tested on exact bytes (forged and tampered ones included)."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pytest
from cryptography.hazmat.primitives import hpke
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PublicKey
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat
from rendezvous.v1 import booking_pb2, common_pb2, consent_pb2, imu_pb2
from shared_proto.booking import BookingKey
from shared_proto.contract import (
    GRANT_CONTEXT,
    REVOCATION_CONTEXT,
    SEAL_REVOCATION,
    batch_associated_data,
    grant_seal_info,
    sealed_associated_data,
    signing_input,
)

from shared_proto.batch import encode_batch, sequence_of
from shared_proto.imu.grid import UniformImuSeries

from vehicle_sdk.vehicle_keys import VehicleKeys

from ...waiting import free_port, wait_until

NOW_UTC_NS = 1_780_000_000_000_000_000
SECOND_NS = 1_000_000_000
PERIOD_NS = 10_000_000
BOTH_FIELDS = (common_pb2.IMU_FIELD_ACCELERATION, common_pb2.IMU_FIELD_ROTATION_RATE)
_SUITE = hpke.Suite(hpke.KEM.X25519, hpke.KDF.HKDF_SHA256, hpke.AEAD.CHACHA20_POLY1305)
# The booking service every receiver under test trusts.
BOOKING = BookingKey.generate("test-booking")


@dataclass
class TestGrant:
    ride_id: str
    grant_id: bytes
    batch_key: bytes
    rider_key: Ed25519PrivateKey
    not_before_utc_ns: int
    consent_message: bytes
    ticket: booking_pb2.SignedRideTicket | None = None

    @property
    def hex(self) -> str:
        return self.grant_id.hex()

    def seal(self, imu_batch: imu_pb2.ImuBatch, *, sequence: int | None = None, nonce: bytes | None = None) -> bytes:
        """A SealedBatch of ``imu_batch`` as the phone seals it (outer sequence overridable)."""
        outer = imu_batch.sequence if sequence is None else sequence
        nonce = os.urandom(12) if nonce is None else nonce
        ciphertext = ChaCha20Poly1305(self.batch_key).encrypt(
            nonce, imu_batch.SerializeToString(), batch_associated_data(self.ride_id, self.grant_id, outer)
        )
        return imu_pb2.SealedBatch(
            grant_id=self.grant_id, sequence=outer, nonce=nonce, ciphertext=ciphertext
        ).SerializeToString()

    def series(self, first_index: int, count: int = 10, gap: tuple[int, ...] = ()) -> UniformImuSeries:
        """``count`` grid samples from grid point ``first_index`` after not-before, values from a seed."""
        start = (self.not_before_utc_ns // PERIOD_NS + first_index) * PERIOD_NS
        rng = np.random.default_rng(first_index)
        is_gap = np.zeros(count, bool)
        is_gap[list(gap)] = True
        return UniformImuSeries(start, PERIOD_NS, rng.normal(0, 2, (count, 3)), rng.normal(0, 1, (count, 3)), is_gap)

    def batch(self, first_index: int, count: int = 10, fields=BOTH_FIELDS, **seal) -> bytes:
        """A sealed batch of :meth:`series` as the phone SDK encodes it."""
        series = self.series(first_index, count)
        sequence = sequence_of(series.start_utc_ns, self.not_before_utc_ns, PERIOD_NS)
        imu_batch, _ = encode_batch(series, sequence, frozenset(fields))
        return self.seal(imu_batch, **seal)

    def revocation(self, signer: Ed25519PrivateKey | None = None, seal_key: bytes | None = None) -> bytes:
        """A sealed, signed revocation (``signer`` and ``seal_key`` make it wrong on purpose)."""
        revocation = consent_pb2.Revocation(ride_id=self.ride_id, grant_id=self.grant_id, revoked_utc_ns=NOW_UTC_NS)
        body = revocation.SerializeToString()
        signature = (signer or self.rider_key).sign(signing_input(REVOCATION_CONTEXT, body))
        signed = consent_pb2.SignedRevocation(revocation=body, signature=signature).SerializeToString()
        nonce = os.urandom(12)
        ciphertext = ChaCha20Poly1305(seal_key or self.batch_key).encrypt(
            nonce, signed, sealed_associated_data(SEAL_REVOCATION, self.ride_id, self.grant_id)
        )
        return consent_pb2.ConsentMessage(
            sealed_revocation=common_pb2.Sealed(nonce=nonce, ciphertext=ciphertext)
        ).SerializeToString()


def make_grant(
    vehicle_public: common_pb2.VehiclePublicKey,
    ride_id: str = "ride-A",
    *,
    fields=BOTH_FIELDS,
    not_before_utc_ns: int = NOW_UTC_NS,
    validity_ns: int = 10 * 60 * SECOND_NS,
    purpose: int = consent_pb2.PURPOSE_RENDEZVOUS,
    signer: Ed25519PrivateKey | None = None,
    seal_to: bytes | None = None,
    ticket: booking_pb2.SignedRideTicket | None | str = "booked",
    ticket_signer: BookingKey = BOOKING,
    ticket_ride_id: str | None = None,
    rider_key: Ed25519PrivateKey | None = None,
) -> TestGrant:
    """A ConsentMessage with a grant to ``vehicle_public``; the keyword arguments make it wrong on purpose.

    ``ticket``: "booked" (a valid ticket of :data:`BOOKING` for this rider key, ride and vehicle), None
    (no ticket) or a given SignedRideTicket; ``ticket_signer`` and ``ticket_ride_id`` bend the default one.
    """
    rider_key = rider_key or Ed25519PrivateKey.generate()
    rider_public = rider_key.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)
    grant_id = os.urandom(16)
    batch_key = os.urandom(32)
    if ticket == "booked":
        ticket = ticket_signer.issue(ticket_ride_id or ride_id, rider_public, vehicle_public.vehicle_id,
                                     now_utc_ns=not_before_utc_ns - SECOND_NS)
    grant = consent_pb2.ConsentGrant(
        ride_id=ride_id,
        grant_id=grant_id,
        rider_public_key_ed25519=rider_public,
        vehicle=vehicle_public,
        fields=list(fields),
        not_before_utc_ns=not_before_utc_ns,
        not_after_utc_ns=not_before_utc_ns + validity_ns,
        purpose=purpose,
        issued_utc_ns=not_before_utc_ns,
        batch_key=batch_key,
        ticket=ticket,
    )
    body = grant.SerializeToString()
    signature = (signer or rider_key).sign(signing_input(GRANT_CONTEXT, body))
    signed = consent_pb2.SignedGrant(grant=body, signature=signature).SerializeToString()
    recipient = X25519PublicKey.from_public_bytes(seal_to or vehicle_public.encryption_key_x25519)
    sealed = _SUITE.encrypt(signed, recipient, info=grant_seal_info(ride_id, grant_id))
    message = consent_pb2.ConsentMessage(sealed_grant=sealed)
    return TestGrant(ride_id, grant_id, batch_key, rider_key, not_before_utc_ns, message.SerializeToString(),
                     ticket if isinstance(ticket, booking_pb2.SignedRideTicket) else None)


@pytest.fixture(scope="session")
def vehicle() -> VehicleKeys:
    return VehicleKeys.generate("vehicle-7")


@pytest.fixture(scope="session")
def other_vehicle() -> VehicleKeys:
    return VehicleKeys.generate("vehicle-9")


@pytest.fixture(scope="session")
def wire():
    """The builders and constants above (test modules cannot import conftest under importlib mode)."""
    import types

    return types.SimpleNamespace(
        make_grant=make_grant, NOW_UTC_NS=NOW_UTC_NS, SECOND_NS=SECOND_NS, PERIOD_NS=PERIOD_NS, BOTH_FIELDS=BOTH_FIELDS,
        BOOKING=BOOKING, BOOKING_KEYS=(BOOKING.public_key,),
    )


def zenoh_peer_config(listen: str | None = None, connect: str | None = None):
    """The settings of ../shared/notes/zenoh.md for one test session."""
    from shared_proto.zenoh_config import session_config

    return session_config(listen=[listen] if listen else (), connect=[connect] if connect else ())


@pytest.fixture(scope="session")
def net():
    """Networking helpers for the Zenoh tests."""
    import types

    return types.SimpleNamespace(free_port=free_port, wait_until=wait_until, zenoh_peer_config=zenoh_peer_config)
