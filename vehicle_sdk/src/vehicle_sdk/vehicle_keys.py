"""The vehicle's long-lived identity: an X25519 key (batches are sealed to it), an Ed25519 key (match
results are signed with it) and a ``vehicle_id``; generated, saved, loaded and shown as the
``VehiclePublicKey`` text form that the booking hands to the rider's app (docs/protocol.md, "Identities").

The key file is JSON (``{"format": "rendezvous-vehicle-keys/1", "vehicle_id", "x25519_private",
"ed25519_private"}``, raw private keys as base64url), created with mode 0600 and never overwritten
unless asked.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey
from cryptography.hazmat.primitives.serialization import Encoding, NoEncryption, PrivateFormat, PublicFormat
from rendezvous.v1 import common_pb2
from shared_proto.identity import check_vehicle_key, vehicle_key_to_text
from shared_proto.keys import InvalidKeyIdError, check_id

KEY_FILE_FORMAT = "rendezvous-vehicle-keys/1"


class VehicleKeyFileError(ValueError):
    """A key file is missing, unreadable or not a Rendezvous vehicle key file."""


def _raw_public(key: X25519PrivateKey | Ed25519PrivateKey) -> bytes:
    return key.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)


def _raw_private(key: X25519PrivateKey | Ed25519PrivateKey) -> bytes:
    return key.private_bytes(Encoding.Raw, PrivateFormat.Raw, NoEncryption())


def _b64(raw: bytes) -> str:
    return base64.urlsafe_b64encode(raw).rstrip(b"=").decode("ascii")


def _unb64(text: str) -> bytes:
    return base64.urlsafe_b64decode(text + "=" * (-len(text) % 4))


@dataclass(frozen=True)
class VehicleKeys:
    """A vehicle's id and private keys. ``public_key`` is what riders' phones seal to and verify with."""

    vehicle_id: str
    encryption_private_key: X25519PrivateKey = field(repr=False)
    signing_private_key: Ed25519PrivateKey = field(repr=False)

    def __post_init__(self) -> None:
        check_id(self.vehicle_id, "vehicle id")

    @classmethod
    def generate(cls, vehicle_id: str) -> VehicleKeys:
        """Fresh random keys for ``vehicle_id`` (1-128 characters of ``[A-Za-z0-9_-]``)."""
        return cls(vehicle_id, X25519PrivateKey.generate(), Ed25519PrivateKey.generate())

    @property
    def public_key(self) -> common_pb2.VehiclePublicKey:
        """The ``VehiclePublicKey`` message of this vehicle."""
        return common_pb2.VehiclePublicKey(
            vehicle_id=self.vehicle_id,
            encryption_key_x25519=_raw_public(self.encryption_private_key),
            signing_key_ed25519=_raw_public(self.signing_private_key),
        )

    @property
    def public_text(self) -> str:
        """``rdzv-vehicle-v1:<base64url>``, the form the booking hands to the rider's app."""
        return vehicle_key_to_text(self.public_key)

    def to_json(self) -> str:
        """The key file's content (secret: store it with mode 0600)."""
        return json.dumps(
            {
                "format": KEY_FILE_FORMAT,
                "vehicle_id": self.vehicle_id,
                "x25519_private": _b64(_raw_private(self.encryption_private_key)),
                "ed25519_private": _b64(_raw_private(self.signing_private_key)),
            },
            indent=2,
        )

    @classmethod
    def from_json(cls, text: str) -> VehicleKeys:
        """Parse :meth:`to_json`'s output; raise :class:`VehicleKeyFileError` on anything else."""
        try:
            document = json.loads(text)
            if not isinstance(document, dict) or document.get("format") != KEY_FILE_FORMAT:
                raise VehicleKeyFileError(f"not a {KEY_FILE_FORMAT} key file")
            keys = cls(
                str(document["vehicle_id"]),
                X25519PrivateKey.from_private_bytes(_unb64(document["x25519_private"])),
                Ed25519PrivateKey.from_private_bytes(_unb64(document["ed25519_private"])),
            )
        except VehicleKeyFileError:
            raise
        except (ValueError, KeyError, TypeError, binascii.Error, InvalidKeyIdError) as error:
            raise VehicleKeyFileError(f"malformed vehicle key file: {error}") from error
        check_vehicle_key(keys.public_key)
        return keys

    def save(self, path: Path, *, overwrite: bool = False) -> None:
        """Write the key file at ``path`` with mode 0600 (refuses to replace one unless ``overwrite``)."""
        flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL)
        try:
            descriptor = os.open(path, flags, 0o600)
        except FileExistsError as error:
            raise VehicleKeyFileError(f"{path} exists; pass overwrite=True to replace it") from error
        with os.fdopen(descriptor, "w", encoding="utf-8") as handle:
            handle.write(self.to_json() + "\n")

    @classmethod
    def load(cls, path: Path) -> VehicleKeys:
        """Read a key file written by :meth:`save`."""
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as error:
            raise VehicleKeyFileError(f"cannot read {path}: {error}") from error
        return cls.from_json(text)
