"""Golden vectors: every .bin decodes to its .json and re-encodes byte for byte."""

import json

import pytest
from google.protobuf import descriptor_pool

from shared_proto import vectors

ALL_VECTORS = vectors.load()


def test_vectors_exist_for_every_message_of_the_contract() -> None:
    pool = descriptor_pool.Default()
    names = set()
    for module in ("common", "imu", "consent", "match", "clock"):
        file = pool.FindFileByName(f"rendezvous/v1/{module}.proto")
        names |= {message.full_name for message in file.message_types_by_name.values()}
    covered = {vector.message_type for vector in ALL_VECTORS}
    assert names <= covered, f"messages without a golden vector: {sorted(names - covered)}"


@pytest.mark.parametrize("vector", ALL_VECTORS, ids=lambda vector: vector.name)
def test_bin_decodes_to_json_and_reencodes_byte_for_byte(vector: vectors.Vector) -> None:
    assert vector.encoded, f"{vector.name}.bin missing or empty"
    decoded = vector.decoded()
    assert decoded == vector.from_json()
    assert vectors.encode(decoded) == vector.encoded


def test_contract_byte_layouts_match_the_recorded_hex() -> None:
    recorded = json.loads((vectors.VECTORS_DIR / "contract.json").read_text())
    assert recorded == vectors.contract_layouts()


def test_check_reports_a_tampered_vector(tmp_path) -> None:
    for path in vectors.VECTORS_DIR.iterdir():
        (tmp_path / path.name).write_bytes(path.read_bytes())
    blob = bytearray((tmp_path / "imu_batch.bin").read_bytes())
    blob[-1] ^= 0x01
    (tmp_path / "imu_batch.bin").write_bytes(bytes(blob))
    problems = vectors.check(tmp_path)
    assert any(problem.startswith("imu_batch:") for problem in problems)
