"""shared_proto.sealing: what a sealed message opens to, and everything it refuses to open as."""

import itertools
import os

import pytest
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat
from rendezvous.v1 import common_pb2

from shared_proto import contract
from shared_proto.sealing import SealError, open_grant, open_sealed, seal, seal_bytes, seal_grant

RIDE = "ride-seal-1"
GRANT_ID = bytes(range(16))
KEY = bytes(range(32))
PLAINTEXT = b"a serialised message of the grant"
KINDS = sorted(contract.SEAL_KINDS)


def _public(private: X25519PrivateKey) -> bytes:
    return private.public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)


@pytest.fixture(scope="module")
def vehicle() -> X25519PrivateKey:
    return X25519PrivateKey.generate()


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_round_trips_as_bytes_and_as_a_message(kind: bytes) -> None:
    sealed = seal(kind, KEY, RIDE, GRANT_ID, PLAINTEXT)
    assert len(sealed.nonce) == contract.NONCE_BYTES
    assert len(sealed.ciphertext) == len(PLAINTEXT) + contract.TAG_BYTES
    assert PLAINTEXT not in sealed.ciphertext
    assert open_sealed(kind, KEY, RIDE, GRANT_ID, sealed) == PLAINTEXT
    assert open_sealed(kind, KEY, RIDE, GRANT_ID, sealed.SerializeToString()) == PLAINTEXT
    assert open_sealed(kind, KEY, RIDE, GRANT_ID, seal_bytes(kind, KEY, RIDE, GRANT_ID, b"")) == b""


def test_nonces_are_fresh() -> None:
    nonces = {seal(contract.SEAL_MATCH, KEY, RIDE, GRANT_ID, PLAINTEXT).nonce for _ in range(200)}
    assert len(nonces) == 200


@pytest.mark.parametrize(("sealed_as", "opened_as"), list(itertools.permutations(KINDS, 2)))
def test_a_message_of_one_kind_never_opens_as_another(sealed_as: bytes, opened_as: bytes) -> None:
    payload = seal_bytes(sealed_as, KEY, RIDE, GRANT_ID, PLAINTEXT)
    with pytest.raises(SealError):
        open_sealed(opened_as, KEY, RIDE, GRANT_ID, payload)


def _tampered(payload: bytes, index: int) -> bytes:
    return payload[:index] + bytes([payload[index] ^ 0x01]) + payload[index + 1 :]


def _refusals() -> dict[str, tuple[bytes, str, bytes, bytes]]:
    """(key, ride, grant id, payload) that must not open as SEAL_REVOCATION under KEY, RIDE, GRANT_ID."""
    good = seal_bytes(contract.SEAL_REVOCATION, KEY, RIDE, GRANT_ID, PLAINTEXT)
    message = common_pb2.Sealed.FromString(good)
    cases = {
        "wrong_ride": (KEY, "ride-seal-2", GRANT_ID, good),
        "wrong_grant": (KEY, RIDE, bytes(16), good),
        "wrong_key": (os.urandom(32), RIDE, GRANT_ID, good),
        "truncated_message": (KEY, RIDE, GRANT_ID, good[:-1]),
        "ciphertext_shorter_than_a_tag": (KEY, RIDE, GRANT_ID, common_pb2.Sealed(
            nonce=message.nonce, ciphertext=message.ciphertext[: contract.TAG_BYTES - 1]).SerializeToString()),
        "ciphertext_cut": (KEY, RIDE, GRANT_ID, common_pb2.Sealed(
            nonce=message.nonce, ciphertext=message.ciphertext[:-1]).SerializeToString()),
        "short_nonce": (KEY, RIDE, GRANT_ID, common_pb2.Sealed(
            nonce=message.nonce[:-1], ciphertext=message.ciphertext).SerializeToString()),
        "oversized": (KEY, RIDE, GRANT_ID, good + bytes(contract.MAX_MESSAGE_BYTES)),
        "empty": (KEY, RIDE, GRANT_ID, b""),
        "garbage": (KEY, RIDE, GRANT_ID, b"\xff\xff\xff\x00garbage"),
        "random": (KEY, RIDE, GRANT_ID, os.urandom(80)),
    }
    for index in range(len(good)):
        cases[f"byte_{index}_flipped"] = (KEY, RIDE, GRANT_ID, _tampered(good, index))
    return cases


@pytest.mark.parametrize(("key", "ride_id", "grant_id", "payload"), list(_refusals().values()), ids=list(_refusals()))
def test_anything_but_the_intact_message_for_this_key_ride_and_grant_is_a_seal_error(key, ride_id, grant_id, payload) -> None:
    with pytest.raises(SealError):
        open_sealed(contract.SEAL_REVOCATION, key, ride_id, grant_id, payload)


def test_an_unknown_kind_is_refused_on_both_sides() -> None:
    with pytest.raises(ValueError):
        seal(b"rendezvous/v1/sealed/other", KEY, RIDE, GRANT_ID, PLAINTEXT)
    with pytest.raises(ValueError):
        open_sealed(b"rendezvous/v1/sealed/other", KEY, RIDE, GRANT_ID, seal_bytes(contract.SEAL_MATCH, KEY, RIDE, GRANT_ID, PLAINTEXT))


def test_a_grant_sealed_to_a_vehicle_opens_only_with_its_key_for_that_ride_and_grant(vehicle) -> None:
    sealed = seal_grant(PLAINTEXT, _public(vehicle), RIDE, GRANT_ID)
    assert len(sealed) == contract.X25519_KEY_BYTES + len(PLAINTEXT) + contract.TAG_BYTES  # enc || ciphertext
    assert PLAINTEXT not in sealed
    assert open_grant(sealed, vehicle, RIDE, GRANT_ID) == PLAINTEXT
    assert seal_grant(PLAINTEXT, _public(vehicle), RIDE, GRANT_ID) != sealed  # a fresh ephemeral key each time
    refused = {
        "another_vehicle": (sealed, X25519PrivateKey.generate(), RIDE, GRANT_ID),
        "another_ride": (sealed, vehicle, "ride-seal-2", GRANT_ID),
        "another_grant": (sealed, vehicle, RIDE, bytes(16)),
        "truncated": (sealed[:-1], vehicle, RIDE, GRANT_ID),
        "enc_only": (sealed[: contract.X25519_KEY_BYTES], vehicle, RIDE, GRANT_ID),
        "empty": (b"", vehicle, RIDE, GRANT_ID),
        "garbage": (os.urandom(len(sealed)), vehicle, RIDE, GRANT_ID),
    }
    refused |= {f"byte_{i}_flipped": (_tampered(sealed, i), vehicle, RIDE, GRANT_ID) for i in range(len(sealed))}
    opened = []
    for case, arguments in refused.items():
        try:
            open_grant(*arguments)
            opened.append(case)
        except SealError:
            pass
    assert opened == []


def test_a_grant_sealed_to_another_vehicle_is_refused_by_this_one(vehicle) -> None:
    other = X25519PrivateKey.generate()
    sealed = seal_grant(PLAINTEXT, _public(other), RIDE, GRANT_ID)
    with pytest.raises(SealError):
        open_grant(sealed, vehicle, RIDE, GRANT_ID)
    assert open_grant(sealed, other, RIDE, GRANT_ID) == PLAINTEXT
