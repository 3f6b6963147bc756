"""Golden vectors: every .bin decodes to its .json and re-encodes byte for byte; nested and sealed
vectors hold exactly the bytes of the vectors they carry."""

import base64
import json
import shutil
from pathlib import Path

import pytest
from google.protobuf import descriptor_pool, json_format

from shared_proto import contract, vectors

ALL_VECTORS = vectors.load()
BY_NAME = {vector.name: vector for vector in ALL_VECTORS}


def _copy(tmp_path: Path) -> Path:
    for path in vectors.VECTORS_DIR.iterdir():
        shutil.copy(path, tmp_path / path.name)
    return tmp_path


def test_vectors_exist_for_every_message_of_the_contract() -> None:
    pool = descriptor_pool.Default()
    names = set()
    for module in ("booking", "common", "imu", "consent", "match", "clock"):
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


def test_the_committed_vectors_have_no_problems() -> None:
    assert vectors.check() == []


@pytest.mark.parametrize("sealed", vectors.SEALED, ids=lambda sealed: sealed.name)
def test_sealed_vectors_open_with_the_published_secrets_to_their_plaintext_vector(sealed: vectors.SealedVector) -> None:
    assert sealed.open(BY_NAME[sealed.name].decoded()) == BY_NAME[sealed.plaintext].encoded


def test_the_grant_travels_sealed_with_the_test_secrets_and_its_ticket() -> None:
    grant = BY_NAME["consent_grant"].decoded()
    assert grant.batch_key == vectors.BATCH_KEY
    assert grant.vehicle == BY_NAME["vehicle_public_key"].decoded()
    assert grant.vehicle.encryption_key_x25519 == vectors.vehicle_encryption_key()
    assert grant.ticket == BY_NAME["signed_ride_ticket"].decoded()
    ticket = BY_NAME["ride_ticket"].decoded()
    assert (ticket.ride_id, ticket.vehicle_id, ticket.rider_public_key_ed25519) == (
        grant.ride_id, grant.vehicle.vehicle_id, grant.rider_public_key_ed25519)
    assert ticket.not_before_utc_ns <= grant.not_before_utc_ns < grant.not_after_utc_ns <= ticket.not_after_utc_ns
    assert BY_NAME["clock_reply"].decoded().challenge == BY_NAME["clock_probe"].decoded().challenge
    assert len(BY_NAME["clock_probe"].decoded().challenge) == contract.CHALLENGE_BYTES


def test_the_padded_batch_is_the_plain_one_with_zero_padding_to_a_padded_size() -> None:
    padded = BY_NAME["imu_batch_padded"]
    assert len(padded.encoded) in contract.PADDED_BATCH_BYTES
    assert len(padded.encoded) == contract.padded_batch_bytes(len(BY_NAME["imu_batch"].encoded))
    batch = padded.decoded()
    assert batch.padding == bytes(len(batch.padding)) and batch.padding
    batch.ClearField("padding")
    assert batch == BY_NAME["imu_batch"].decoded()


def test_contract_byte_layouts_match_the_recorded_hex() -> None:
    recorded = json.loads((vectors.VECTORS_DIR / "contract.json").read_text())
    assert recorded == vectors.contract_layouts()
    assert "batch_key_info" not in json.dumps(recorded)
    assert all(recorded[f"padded_batch_bytes({size})"] == size for size in contract.PADDED_BATCH_BYTES)


def test_check_reports_a_tampered_vector(tmp_path) -> None:
    _copy(tmp_path)
    blob = bytearray((tmp_path / "imu_batch.bin").read_bytes())
    blob[-1] ^= 0x01
    (tmp_path / "imu_batch.bin").write_bytes(bytes(blob))
    problems = vectors.check(tmp_path)
    assert any(problem.startswith("imu_batch:") for problem in problems)


def test_check_reports_a_sealed_vector_that_no_longer_opens(tmp_path) -> None:
    _copy(tmp_path)
    sealed = BY_NAME["sealed"].decoded()
    sealed.ciphertext = bytes([sealed.ciphertext[0] ^ 0x01]) + sealed.ciphertext[1:]
    document = json.loads((tmp_path / "sealed.json").read_text())
    (tmp_path / "sealed.json").write_text(json.dumps({**document, "value": json_format.MessageToDict(sealed)}))
    (tmp_path / "sealed.bin").write_bytes(vectors.encode(sealed))
    assert vectors.check(tmp_path) == ["sealed: does not open with the test secrets"]


def test_check_reports_a_nested_vector_out_of_step(tmp_path) -> None:
    _copy(tmp_path)
    (tmp_path / "ride_ticket.json").write_text((tmp_path / "revocation.json").read_text())
    (tmp_path / "ride_ticket.bin").write_bytes((tmp_path / "revocation.bin").read_bytes())
    assert vectors.check(tmp_path) == ["signed_ride_ticket: ticket is not ride_ticket.bin"]


def test_reseal_makes_fresh_seals_that_still_open(tmp_path) -> None:
    _copy(tmp_path)
    vectors.reseal(tmp_path)
    assert vectors.check(tmp_path) == []
    for sealed in vectors.SEALED:
        assert (tmp_path / f"{sealed.name}.bin").read_bytes() != BY_NAME[sealed.name].encoded


def test_every_signature_is_the_published_seeds_and_check_catches_a_forged_one(tmp_path) -> None:
    assert all(BY_NAME[s.name].decoded().signature == s.signature(BY_NAME[s.name].decoded()) for s in vectors.SIGNED)
    _copy(tmp_path)
    signed = BY_NAME["signed_grant"].decoded()
    signed.signature = bytes(64)
    (tmp_path / "signed_grant.bin").write_bytes(vectors.encode(signed))
    document = json.loads((tmp_path / "signed_grant.json").read_text())
    document["value"]["signature"] = base64.b64encode(bytes(64)).decode()
    (tmp_path / "signed_grant.json").write_text(json.dumps(document))
    assert "signed_grant: signature is not the published seed's over its grant" in vectors.check(tmp_path)
