"""Golden byte vectors: the contract a phone SDK in another language is held to.

``vectors/<name>.json`` holds ``{"message": "<full protobuf name>", "value": <proto3 JSON>}``
and ``vectors/<name>.bin`` the same message's deterministic serialisation. ``vectors/contract.json``
holds the byte layouts of :mod:`shared_proto.contract` for fixed inputs, as hex.

``python -m shared_proto.vectors write`` re-encodes every ``.bin`` from its ``.json`` (run it only
when adding a vector on purpose); ``python -m shared_proto.vectors check`` verifies them.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from google.protobuf import json_format, message, symbol_database
from rendezvous.v1 import clock_pb2, common_pb2, consent_pb2, imu_pb2, match_pb2

from shared_proto import contract

VECTORS_DIR = Path(__file__).resolve().parents[2] / "vectors"

# Importing the generated modules registers every message type of the contract.
_CONTRACT_MODULES = (clock_pb2, common_pb2, consent_pb2, imu_pb2, match_pb2)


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


def contract_layouts() -> dict[str, str]:
    """The contract byte layouts for the fixed inputs of ``contract.json``, as hex."""
    ride_id = "ride-7Qx2"
    grant_id = bytes(range(16))
    return {
        "batch_associated_data(ride-7Qx2, 000102..0f, 42)": contract.batch_associated_data(ride_id, grant_id, 42).hex(),
        "batch_key_info(ride-7Qx2, 000102..0f)": contract.batch_key_info(ride_id, grant_id).hex(),
        "signing_input(GRANT_CONTEXT, 0a0b0c)": contract.signing_input(contract.GRANT_CONTEXT, b"\x0a\x0b\x0c").hex(),
    }


def check(vectors_dir: Path = VECTORS_DIR) -> list[str]:
    """Problems found in the vectors (empty when every one holds)."""
    problems = []
    for vector in load(vectors_dir):
        expected = vector.from_json()
        if vector.decoded() != expected:
            problems.append(f"{vector.name}: .bin does not decode to .json")
        if encode(expected) != vector.encoded:
            problems.append(f"{vector.name}: .json does not re-encode to .bin byte for byte")
    recorded = json.loads((vectors_dir / "contract.json").read_text())
    if recorded != contract_layouts():
        problems.append("contract.json: byte layouts differ from shared_proto.contract")
    return problems


def write(vectors_dir: Path = VECTORS_DIR) -> None:
    """Re-encode every ``.bin`` from its ``.json`` and rewrite ``contract.json``."""
    for vector in load(vectors_dir):
        (vectors_dir / f"{vector.name}.bin").write_bytes(encode(vector.from_json()))
    (vectors_dir / "contract.json").write_text(json.dumps(contract_layouts(), indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Check or rewrite the golden vectors.")
    parser.add_argument("action", choices=["check", "write"])
    parser.add_argument("--dir", type=Path, default=VECTORS_DIR, help="vectors folder (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.action == "write":
        write(args.dir)
        return 0
    problems = check(args.dir)
    for problem in problems:
        print(problem, file=sys.stderr)
    print(f"{len(load(args.dir))} vectors, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
