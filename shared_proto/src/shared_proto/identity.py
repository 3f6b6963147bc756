"""Text form of a vehicle's public identity, as the booking hands it to the rider's app."""

from __future__ import annotations

import base64
import binascii

from google.protobuf.message import DecodeError
from rendezvous.v1 import common_pb2

from shared_proto.contract import ED25519_KEY_BYTES, X25519_KEY_BYTES
from shared_proto.keys import InvalidKeyIdError, check_id

TEXT_PREFIX = "rdzv-vehicle-v1:"


class InvalidVehicleKeyError(ValueError):
    """A string or message is not a well-formed vehicle public key."""


def check_vehicle_key(key: common_pb2.VehiclePublicKey) -> common_pb2.VehiclePublicKey:
    """Return ``key`` if its id is a key-safe id and both keys have their sizes, else raise."""
    try:
        check_id(key.vehicle_id, "vehicle id")
    except InvalidKeyIdError as error:
        raise InvalidVehicleKeyError(str(error)) from error
    if len(key.encryption_key_x25519) != X25519_KEY_BYTES:
        raise InvalidVehicleKeyError("encryption key is not 32 bytes")
    if len(key.signing_key_ed25519) != ED25519_KEY_BYTES:
        raise InvalidVehicleKeyError("signing key is not 32 bytes")
    return key


def vehicle_key_to_text(key: common_pb2.VehiclePublicKey) -> str:
    """``rdzv-vehicle-v1:`` followed by unpadded base64url of the serialised message."""
    check_vehicle_key(key)
    encoded = base64.urlsafe_b64encode(key.SerializeToString(deterministic=True)).rstrip(b"=")
    return TEXT_PREFIX + encoded.decode("ascii")


def vehicle_key_from_text(text: str) -> common_pb2.VehiclePublicKey:
    """Parse :func:`vehicle_key_to_text`'s output; raise :class:`InvalidVehicleKeyError` otherwise."""
    if not isinstance(text, str) or not text.startswith(TEXT_PREFIX) or len(text) > 512:
        raise InvalidVehicleKeyError(f"a vehicle key starts with {TEXT_PREFIX!r}")
    body = text[len(TEXT_PREFIX) :]
    try:
        raw = base64.urlsafe_b64decode(body + "=" * (-len(body) % 4))
        key = common_pb2.VehiclePublicKey.FromString(raw)
    except (binascii.Error, ValueError, DecodeError) as error:
        raise InvalidVehicleKeyError(f"vehicle key is not valid base64url protobuf: {error}") from error
    return check_vehicle_key(key)
