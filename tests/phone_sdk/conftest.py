"""Shared fixtures of the phone SDK tests: the real recordings and a vehicle identity."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey

from rendezvous.v1 import common_pb2
from shared_proto.identity import vehicle_key_to_text

from ..waiting import free_port


def _raw(key) -> bytes:
    return key.public_key().public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)


@dataclass(frozen=True)
class Vehicle:
    """A vehicle's key pairs, as the vehicle SDK would hold them."""

    encryption_private: X25519PrivateKey
    signing_private: Ed25519PrivateKey
    public: common_pb2.VehiclePublicKey

    @property
    def text(self) -> str:
        return vehicle_key_to_text(self.public)

    @classmethod
    def generate(cls, vehicle_id: str = "vehicle-7") -> Vehicle:
        encryption, signing = X25519PrivateKey.generate(), Ed25519PrivateKey.generate()
        public = common_pb2.VehiclePublicKey(
            vehicle_id=vehicle_id, encryption_key_x25519=_raw(encryption), signing_key_ed25519=_raw(signing)
        )
        return cls(encryption, signing, public)


@pytest.fixture
def vehicle() -> Vehicle:
    return Vehicle.generate()


def zenoh_peer(*, listen: str | None = None, connect: str | None = None):
    """A Zenoh peer session with the settings of ../shared/notes/zenoh.md (the vehicle's stand-in)."""
    import zenoh

    from shared_proto.zenoh_config import session_config

    return zenoh.open(session_config(listen=[listen] if listen else (), connect=[connect] if connect else ()))
