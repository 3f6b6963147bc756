"""Golden byte vectors: the contract a phone SDK in another language is held to.

``vectors/<name>.json`` holds ``{"message": "<full protobuf name>", "value": <proto3 JSON>}``
and ``vectors/<name>.bin`` the same message's deterministic serialisation. ``vectors/contract.json``
holds the byte layouts of :mod:`shared_proto.contract` and the key chunks of :mod:`shared_proto.keys`
for fixed inputs (bytes as hex, sizes as integers).

Vectors nest as the protocol nests them (a SignedGrant's ``grant`` is ``consent_grant.bin``, ...), and
four are seals of others (:data:`SEALED`): the grant sealed to the vehicle with HPKE, the revocation, a
match result and a show request sealed under the grant's batch key. Sealing is randomised (nonce, HPKE's ephemeral key),
so their bytes are committed data made once: a phone SDK in another language must *open* them with
the published test secrets below and find the plaintext vector's bytes.

``python -m shared_proto.vectors write`` re-encodes every ``.bin`` from its ``.json`` (run it only
when adding a vector on purpose); ``reseal`` seals the :data:`SEALED` vectors afresh from their
plaintext vectors (after changing one of those on purpose); ``resign`` puts the published signing keys
into the vectors and signs them afresh, then reseals; ``check`` verifies everything, signatures included.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat
from google.protobuf import json_format, message, symbol_database
from google.protobuf.message import DecodeError
from rendezvous.v1 import booking_pb2, clock_pb2, common_pb2, consent_pb2, imu_pb2, match_pb2

from shared_proto import contract, keys, sealing

VECTORS_DIR = Path(__file__).resolve().parents[2] / "vectors"

# Importing the generated modules registers every message type of the contract.
_CONTRACT_MODULES = (booking_pb2, clock_pb2, common_pb2, consent_pb2, imu_pb2, match_pb2)

# The fixed ids every vector uses.
RIDE_ID = "ride-7Qx2"
VEHICLE_ID = "vehicle-0042"
GRANT_ID = bytes(range(16))

# Published test secrets of the sealed and signed vectors (never real keys): the vehicle's X25519 private
# key, whose public half is vehicle_public_key's encryption key, consent_grant's batch key, and the
# Ed25519 private keys (RFC 8032 seeds) of the rider, the booking service and the vehicle, whose public
# halves the vectors carry. Ed25519 is deterministic: a phone SDK in another language signing the
# plaintext vectors with these seeds must produce the committed signatures byte for byte.
VEHICLE_X25519_PRIVATE = bytes(range(0x80, 0xA0))
BATCH_KEY = bytes(range(0xA0, 0xC0))
RIDER_ED25519_PRIVATE = bytes(range(0x20, 0x40))
BOOKING_ED25519_PRIVATE = bytes(range(0x40, 0x60))
VEHICLE_ED25519_PRIVATE = bytes(range(0x60, 0x80))

# (outer vector, field, inner vector): the field holds exactly the inner vector's bytes.
_NESTED = (
    ("signed_ride_ticket", "ticket", "ride_ticket"),
    ("consent_grant", "ticket", "signed_ride_ticket"),
    ("consent_grant", "vehicle", "vehicle_public_key"),
    ("signed_grant", "grant", "consent_grant"),
    ("signed_revocation", "revocation", "revocation"),
    ("signed_match_result", "result", "match_result"),
    ("show_request", "gesture", "gesture"),
    ("signed_show_request", "request", "show_request"),
)


@dataclass(frozen=True)
class Vector:
    """One golden vector: a message's name, its JSON value and its committed bytes."""

    name: str
    message_type: str
    value: dict
    encoded: bytes

    def decoded(self) -> message.Message:
        """The committed bytes parsed as ``message_type``."""
        return message_class(self.message_type).FromString(self.encoded)

    def from_json(self) -> message.Message:
        """The JSON value parsed as ``message_type`` (unknown fields rejected)."""
        return json_format.ParseDict(self.value, message_class(self.message_type)())


@dataclass(frozen=True)
class SealedVector:
    """A vector that seals another one's bytes.

    Attributes:
        name: the sealed vector.
        plaintext: the vector whose ``.bin`` it seals.
        kind: the ``SEAL_*`` kind under :data:`BATCH_KEY`; None for a grant sealed to the vehicle (HPKE).
        field: the ConsentMessage field that holds the seal; None when the vector is the ``Sealed`` itself.
    """

    name: str
    plaintext: str
    kind: bytes | None
    field: str | None

    def open(self, decoded: message.Message) -> bytes:
        """The plaintext sealed in ``decoded`` (this vector's message); ``SealError`` if it does not open."""
        body = getattr(decoded, self.field) if self.field else decoded
        if self.kind is None:
            return sealing.open_grant(body, X25519PrivateKey.from_private_bytes(VEHICLE_X25519_PRIVATE), RIDE_ID, GRANT_ID)
        return sealing.open_sealed(self.kind, BATCH_KEY, RIDE_ID, GRANT_ID, body)

    def seal(self, plaintext: bytes) -> message.Message:
        """A fresh seal of ``plaintext`` as this vector's message."""
        if self.kind is None:
            body = sealing.seal_grant(plaintext, vehicle_encryption_key(), RIDE_ID, GRANT_ID)
        else:
            body = sealing.seal(self.kind, BATCH_KEY, RIDE_ID, GRANT_ID, plaintext)
        return consent_pb2.ConsentMessage(**{self.field: body}) if self.field else body


@dataclass(frozen=True)
class SignedVector:
    """A vector whose ``signature`` is Ed25519 by one of the published seeds over ``signing_input(context, field)``."""

    name: str
    field: str
    context: bytes
    seed: bytes

    def signature(self, decoded: message.Message) -> bytes:
        """The signature this vector must carry (deterministic)."""
        return Ed25519PrivateKey.from_private_bytes(self.seed).sign(
            contract.signing_input(self.context, getattr(decoded, self.field))
        )


SIGNED = (
    SignedVector("signed_ride_ticket", "ticket", contract.TICKET_CONTEXT, BOOKING_ED25519_PRIVATE),
    SignedVector("signed_grant", "grant", contract.GRANT_CONTEXT, RIDER_ED25519_PRIVATE),
    SignedVector("signed_revocation", "revocation", contract.REVOCATION_CONTEXT, RIDER_ED25519_PRIVATE),
    SignedVector("signed_match_result", "result", contract.MATCH_CONTEXT, VEHICLE_ED25519_PRIVATE),
    SignedVector("signed_show_request", "request", contract.SHOW_CONTEXT, VEHICLE_ED25519_PRIVATE),
)

# (vector, field): the field holds the public half of a published seed.
_PUBLIC_KEYS = (
    ("ride_ticket", "rider_public_key_ed25519", RIDER_ED25519_PRIVATE),
    ("consent_grant", "rider_public_key_ed25519", RIDER_ED25519_PRIVATE),
    ("booking_public_key", "signing_key_ed25519", BOOKING_ED25519_PRIVATE),
    ("vehicle_public_key", "signing_key_ed25519", VEHICLE_ED25519_PRIVATE),
)


def ed25519_public(seed: bytes) -> bytes:
    """The Ed25519 public key (32 bytes) of a published seed."""
    return Ed25519PrivateKey.from_private_bytes(seed).public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)


SEALED = (
    SealedVector("consent_message_grant", "signed_grant", None, "sealed_grant"),
    SealedVector("consent_message_revocation", "signed_revocation", contract.SEAL_REVOCATION, "sealed_revocation"),
    SealedVector("sealed", "signed_match_result", contract.SEAL_MATCH, None),
    SealedVector("sealed_show_request", "signed_show_request", contract.SEAL_SHOW, None),
)


def vehicle_encryption_key() -> bytes:
    """The X25519 public key (32 bytes) of :data:`VEHICLE_X25519_PRIVATE`."""
    private = X25519PrivateKey.from_private_bytes(VEHICLE_X25519_PRIVATE)
    return private.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)


def message_class(full_name: str) -> type[message.Message]:
    """The generated class of a ``rendezvous.v1`` message by its full protobuf name."""
    if not full_name.startswith("rendezvous.v1."):
        raise KeyError(f"{full_name} is not a rendezvous.v1 message")
    return symbol_database.Default().GetSymbol(full_name)


def encode(msg: message.Message) -> bytes:
    """The contract's canonical bytes of a message (deterministic serialisation)."""
    return msg.SerializeToString(deterministic=True)


def load(vectors_dir: Path = VECTORS_DIR) -> list[Vector]:
    """Every message vector in ``vectors_dir``, sorted by name."""
    vectors = []
    for json_path in sorted(vectors_dir.glob("*.json")):
        if json_path.name == "contract.json":
            continue
        document = json.loads(json_path.read_text())
        bin_path = json_path.with_suffix(".bin")
        vectors.append(
            Vector(
                name=json_path.stem,
                message_type=document["message"],
                value=document["value"],
                encoded=bin_path.read_bytes() if bin_path.exists() else b"",
            )
        )
    return vectors


PADDED_SIZES_SHOWN = (1, 263, 264, 265, 512, 513, 1024, 1025, 4096, 16384, 16385, 64512, 64513)
"""Serialised ImuBatch sizes (bytes) whose padded size ``contract.json`` records."""


def contract_layouts() -> dict[str, str | int]:
    """The contract's byte layouts (hex) and padded sizes (bytes) for the fixed inputs of ``contract.json``."""
    layouts: dict[str, str | int] = {
        "batch_associated_data(ride-7Qx2, 000102..0f, 42)": contract.batch_associated_data(RIDE_ID, GRANT_ID, 42).hex(),
        "grant_seal_info(ride-7Qx2, 000102..0f)": contract.grant_seal_info(RIDE_ID, GRANT_ID).hex(),
    }
    for name in ("SEAL_REVOCATION", "SEAL_CLOCK_PROBE", "SEAL_CLOCK_REPLY", "SEAL_MATCH", "SEAL_SHOW"):
        data = contract.sealed_associated_data(getattr(contract, name), RIDE_ID, GRANT_ID)
        layouts[f"sealed_associated_data({name}, ride-7Qx2, 000102..0f)"] = data.hex()
    for name in ("GRANT_CONTEXT", "REVOCATION_CONTEXT", "MATCH_CONTEXT", "TICKET_CONTEXT", "SHOW_CONTEXT"):
        layouts[f"signing_input({name}, 0a0b0c)"] = contract.signing_input(getattr(contract, name), b"\x0a\x0b\x0c").hex()
    for size in PADDED_SIZES_SHOWN:
        layouts[f"padded_batch_bytes({size})"] = contract.padded_batch_bytes(size)
    layouts["ride_tag(ride-7Qx2)"] = keys.ride_tag(RIDE_ID)
    layouts["vehicle_tag(ride-7Qx2, vehicle-0042)"] = keys.vehicle_tag(RIDE_ID, VEHICLE_ID)
    return layouts


def _has(decoded: dict[str, message.Message], name: str, field: str) -> bool:
    """Whether vector ``name`` decoded to a message with ``field`` (a vector swapped for another kind has not)."""
    return name in decoded and field in decoded[name].DESCRIPTOR.fields_by_name


def _nesting_problems(decoded: dict[str, message.Message], encoded: dict[str, bytes]) -> list[str]:
    """What breaks :data:`_NESTED`, the test secrets or :data:`SEALED` among the vectors that decode."""
    problems = []
    for outer, field, inner in _NESTED:
        if outer in decoded and inner in encoded:
            value = getattr(decoded[outer], field)
            if (value if isinstance(value, bytes) else encode(value)) != encoded[inner]:
                problems.append(f"{outer}: {field} is not {inner}.bin")
    grant = decoded.get("consent_grant")
    if grant is not None and (grant.batch_key != BATCH_KEY or grant.vehicle.encryption_key_x25519 != vehicle_encryption_key()):
        problems.append("consent_grant: batch key or vehicle key is not the published test secrets'")
    for name, field, seed in _PUBLIC_KEYS:
        if _has(decoded, name, field) and getattr(decoded[name], field) != ed25519_public(seed):
            problems.append(f"{name}: {field} is not the public half of its published seed")
    for signed in SIGNED:
        if _has(decoded, signed.name, signed.field) and decoded[signed.name].signature != signed.signature(decoded[signed.name]):
            problems.append(f"{signed.name}: signature is not the published seed's over its {signed.field}")
    for sealed in SEALED:
        if sealed.name not in decoded or sealed.plaintext not in encoded:
            problems.append(f"{sealed.name}: it or {sealed.plaintext} is missing or does not decode")
            continue
        try:
            if sealed.open(decoded[sealed.name]) != encoded[sealed.plaintext]:
                problems.append(f"{sealed.name}: opens, but not to {sealed.plaintext}.bin")
        except sealing.SealError:
            problems.append(f"{sealed.name}: does not open with the test secrets")
    return problems


def check(vectors_dir: Path = VECTORS_DIR) -> list[str]:
    """Problems found in the vectors (empty when every one holds)."""
    problems = []
    decoded: dict[str, message.Message] = {}
    encoded: dict[str, bytes] = {}
    for vector in load(vectors_dir):
        expected = vector.from_json()
        try:
            decoded[vector.name] = vector.decoded()
        except DecodeError:
            problems.append(f"{vector.name}: .bin does not decode")
            continue
        encoded[vector.name] = vector.encoded
        if decoded[vector.name] != expected:
            problems.append(f"{vector.name}: .bin does not decode to .json")
        if encode(expected) != vector.encoded:
            problems.append(f"{vector.name}: .json does not re-encode to .bin byte for byte")
    problems += _nesting_problems(decoded, encoded)
    recorded = json.loads((vectors_dir / "contract.json").read_text())
    if recorded != contract_layouts():
        problems.append("contract.json: byte layouts differ from shared_proto.contract")
    return problems


def _write_json(path: Path, msg: message.Message) -> None:
    document = {"message": msg.DESCRIPTOR.full_name, "value": json_format.MessageToDict(msg)}
    path.write_text(json.dumps(document, indent=2) + "\n")


def write(vectors_dir: Path = VECTORS_DIR) -> None:
    """Re-encode every ``.bin`` from its ``.json`` and rewrite ``contract.json``."""
    for vector in load(vectors_dir):
        (vectors_dir / f"{vector.name}.bin").write_bytes(encode(vector.from_json()))
    (vectors_dir / "contract.json").write_text(json.dumps(contract_layouts(), indent=2) + "\n")


def resign(vectors_dir: Path = VECTORS_DIR) -> None:
    """Put the published seeds' public keys into the vectors, re-nest them and sign them afresh (in
    nesting order), then :func:`reseal`: after changing a plaintext vector on purpose."""
    by_name = {vector.name: vector for vector in load(vectors_dir)}
    messages = {name: vector.from_json() for name, vector in by_name.items()}
    for name, field, seed in _PUBLIC_KEYS:
        setattr(messages[name], field, ed25519_public(seed))
    order = ("booking_public_key", "ride_ticket", "signed_ride_ticket", "vehicle_public_key", "consent_grant", "signed_grant",
             "revocation", "signed_revocation", "match_result", "signed_match_result", "gesture", "show_request",
             "signed_show_request")
    signed_by_name = {signed.name: signed for signed in SIGNED}
    for name in order:
        for outer, field, inner in _NESTED:
            if outer == name:
                target = getattr(messages[outer], field)
                if isinstance(target, bytes):
                    setattr(messages[outer], field, encode(messages[inner]))
                else:
                    target.CopyFrom(messages[inner])
        if name in signed_by_name:
            messages[name].signature = signed_by_name[name].signature(messages[name])
    for name in order:
        _write_json(vectors_dir / f"{name}.json", messages[name])
        (vectors_dir / f"{name}.bin").write_bytes(encode(messages[name]))
    reseal(vectors_dir)


def reseal(vectors_dir: Path = VECTORS_DIR) -> None:
    """Seal every :data:`SEALED` vector afresh from its plaintext vector's ``.bin``; rewrite its ``.json`` and ``.bin``."""
    by_name = {vector.name: vector for vector in load(vectors_dir)}
    for sealed in SEALED:
        msg = sealed.seal(by_name[sealed.plaintext].encoded)
        _write_json(vectors_dir / f"{sealed.name}.json", msg)
        (vectors_dir / f"{sealed.name}.bin").write_bytes(encode(msg))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Check or rewrite the golden vectors.")
    parser.add_argument("action", choices=["check", "write", "reseal", "resign"])
    parser.add_argument("--dir", type=Path, default=VECTORS_DIR, help="vectors folder (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.action == "write":
        write(args.dir)
        return 0
    if args.action == "reseal":
        reseal(args.dir)
        return 0
    if args.action == "resign":
        resign(args.dir)
        return 0
    problems = check(args.dir)
    for problem in problems:
        print(problem, file=sys.stderr)
    print(f"{len(load(args.dir))} vectors, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
