"""The vehicle's long-lived identity: an X25519 key (batches are sealed to it), an Ed25519 key (match
results are signed with it) and a ``vehicle_id``; generated, saved, loaded and shown as the
``VehiclePublicKey`` text form that the booking hands to the rider's app (docs/protocol.md, "Identities").

The key file is JSON (``{"format": "rendezvous-vehicle-keys/1", "vehicle_id", "x25519_private",
"ed25519_private"}``, raw private keys as base64url), written and read by :mod:`shared_proto.key_files`:
mode 0600, never overwritten unless asked, refused when group or others may read, write or execute it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey
from cryptography.hazmat.primitives.serialization import Encoding, NoEncryption, PrivateFormat, PublicFormat
from rendezvous.v1 import common_pb2
from shared_proto.identity import check_vehicle_key, vehicle_key_to_text
from shared_proto.key_files import KeyFileError, b64, read_key_file, unb64, write_key_file
from shared_proto.keys import check_id

KEY_FILE_FORMAT = "rendezvous-vehicle-keys/1"


class VehicleKeyFileError(KeyFileError):
    """A key file is missing, unreadable or not a Rendezvous vehicle key file."""


def _raw_public(key: X25519PrivateKey | Ed25519PrivateKey) -> bytes:
    return key.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)


def _raw_private(key: X25519PrivateKey | Ed25519PrivateKey) -> bytes:
    return key.private_bytes(Encoding.Raw, PrivateFormat.Raw, NoEncryption())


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

    def to_document(self) -> dict:
        """The key file's JSON object (secret)."""
        return {
            "format": KEY_FILE_FORMAT,
            "vehicle_id": self.vehicle_id,
            "x25519_private": b64(_raw_private(self.encryption_private_key)),
            "ed25519_private": b64(_raw_private(self.signing_private_key)),
        }

    @classmethod
    def from_document(cls, document: dict) -> VehicleKeys:
        """Parse :meth:`to_document`'s object; raise :class:`VehicleKeyFileError` on anything else."""
        if document.get("format") != KEY_FILE_FORMAT:
            raise VehicleKeyFileError(f"not a {KEY_FILE_FORMAT} key file")
        try:
            keys = cls(
                str(document["vehicle_id"]),
                X25519PrivateKey.from_private_bytes(unb64(document["x25519_private"])),
                Ed25519PrivateKey.from_private_bytes(unb64(document["ed25519_private"])),
            )
        except KeyError as error:
            raise VehicleKeyFileError(f"no {error} field") from error
        except (ValueError, TypeError) as error:
            raise VehicleKeyFileError(f"bad vehicle id or key: {error}") from error
        check_vehicle_key(keys.public_key)
        return keys

    def to_json(self) -> str:
        """The key file's content (secret: store it with mode 0600)."""
        return json.dumps(self.to_document(), indent=2)

    @classmethod
    def from_json(cls, text: str) -> VehicleKeys:
        """Parse :meth:`to_json`'s output; raise :class:`VehicleKeyFileError` on anything else."""
        try:
            document = json.loads(text)
        except ValueError as error:
            raise VehicleKeyFileError(f"not JSON, or cut short ({error})") from error
        if not isinstance(document, dict):
            raise VehicleKeyFileError(f"not a {KEY_FILE_FORMAT} key file")
        return cls.from_document(document)

    def save(self, path: Path, *, overwrite: bool = False) -> None:
        """Write the key file at ``path`` with mode 0600 (refuses to replace one unless ``overwrite``;
        a replaced file is set to 0600 too, whatever its mode was)."""
        try:
            write_key_file(path, self.to_document(), overwrite=overwrite)
        except KeyFileError as error:
            raise VehicleKeyFileError(str(error)) from error

    @classmethod
    def load(cls, path: Path, *, allow_insecure_permissions: bool = False) -> VehicleKeys:
        """Read a key file written by :meth:`save`; raise :class:`VehicleKeyFileError`, whose message
        names ``path``, if it is missing, not a regular file, empty, not a key file, or (unless
        ``allow_insecure_permissions``) open to group or others."""
        try:
            document = read_key_file(Path(path), KEY_FILE_FORMAT, allow_insecure_permissions=allow_insecure_permissions)
        except KeyFileError as error:
            raise VehicleKeyFileError(str(error)) from error
        try:
            return cls.from_document(document)
        except VehicleKeyFileError as error:
            raise VehicleKeyFileError(f"key file {path}: {error}") from error
