"""Show requests: the vehicle asks the rider's phone to prompt a gesture (docs/protocol.md, "Show requests").

One implementation for both sides: what a well-formed ``ShowRequest`` is (:func:`check_show_request`),
how the vehicle signs and seals one (:func:`seal_show_request`), and how the phone opens one and checks
that the grant's vehicle signed it (:func:`open_show_request`). Freshness (nonce, sequence, deadline) and
how often the rider is prompted are the phone's (``phone_sdk.show``).

A request is a ``ShowRequest`` signed by the vehicle's Ed25519 key over ``signing_input(SHOW_CONTEXT,
request)``, the ``SignedShowRequest`` sealed under the grant's batch key with kind ``SEAL_SHOW``: an
outsider can neither read nor make one, a match result never opens as a request (nor a request as a
result), and only the grant's vehicle can sign one.
"""

from __future__ import annotations

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from google.protobuf.message import DecodeError
from rendezvous.v1 import match_pb2

from shared_proto import contract
from shared_proto.sealing import SealError, open_sealed, seal_bytes

GESTURE_KINDS = frozenset({match_pb2.GESTURE_KIND_RAISE, match_pb2.GESTURE_KIND_SHAKE})
"""The gesture kinds a request may ask for."""


class ShowRequestError(ValueError):
    """A show request is not well formed (:attr:`forged` False) or not the grant's vehicle's (:attr:`forged` True)."""

    def __init__(self, message: str, *, forged: bool = False) -> None:
        super().__init__(message)
        self.forged = forged


def check_gesture(kind: int, beat_offsets_ms) -> tuple[int, ...]:
    """The beat offsets as a tuple if they make a gesture the protocol allows; :class:`ShowRequestError` otherwise.

    1 to ``MAX_SHOW_BEATS`` beats, the first at 0 ms, strictly increasing, the last at most
    ``MAX_SHOW_SPAN_MS``; ``kind`` one of :data:`GESTURE_KINDS`.
    """
    if kind not in GESTURE_KINDS:
        raise ShowRequestError(f"unknown gesture kind {kind}")
    beats = tuple(int(beat) for beat in beat_offsets_ms)
    if not 1 <= len(beats) <= contract.MAX_SHOW_BEATS:
        raise ShowRequestError(f"{len(beats)} beats, not 1 to {contract.MAX_SHOW_BEATS}")
    if beats[0] != 0:
        raise ShowRequestError("the first beat is not at 0 ms")
    if any(later <= earlier for earlier, later in zip(beats, beats[1:])):
        raise ShowRequestError("beat offsets do not increase strictly")
    if beats[-1] > contract.MAX_SHOW_SPAN_MS:
        raise ShowRequestError(f"the last beat lies {beats[-1]} ms after the start, over {contract.MAX_SHOW_SPAN_MS}")
    return beats


def check_show_request(request: match_pb2.ShowRequest) -> match_pb2.ShowRequest:
    """``request`` if well formed: a 16-byte grant id and nonce, a gesture :func:`check_gesture` allows, and a
    deadline after its last beat but at most ``MAX_SHOW_WINDOW_NS`` after its start; :class:`ShowRequestError` otherwise."""
    if len(request.grant_id) != contract.GRANT_ID_BYTES:
        raise ShowRequestError("grant id is not 16 bytes")
    if len(request.nonce) != contract.SHOW_NONCE_BYTES:
        raise ShowRequestError(f"nonce is not {contract.SHOW_NONCE_BYTES} bytes")
    beats = check_gesture(request.gesture.kind, request.gesture.beat_offsets_ms)
    last_beat_utc_ns = request.start_utc_ns + beats[-1] * 1_000_000
    if not last_beat_utc_ns < request.deadline_utc_ns <= request.start_utc_ns + contract.MAX_SHOW_WINDOW_NS:
        raise ShowRequestError("the deadline is not after the last beat and within MAX_SHOW_WINDOW_NS of the start")
    return request


def sign_show_request(request: match_pb2.ShowRequest, signing_key: Ed25519PrivateKey) -> bytes:
    """The serialised SignedShowRequest of a well-formed ``request``, signed with the vehicle's Ed25519 key."""
    check_show_request(request)
    body = request.SerializeToString(deterministic=True)
    signature = signing_key.sign(contract.signing_input(contract.SHOW_CONTEXT, body))
    return match_pb2.SignedShowRequest(request=body, signature=signature).SerializeToString(deterministic=True)


def seal_show_request(
    request: match_pb2.ShowRequest, signing_key: Ed25519PrivateKey, batch_key: bytes
) -> bytes:
    """What the vehicle puts on ``show/{grant_id}``: the signed request sealed under the grant's key (``SEAL_SHOW``)."""
    signed = sign_show_request(request, signing_key)
    return seal_bytes(contract.SEAL_SHOW, batch_key, request.ride_id, request.grant_id, signed)


def open_show_request(
    payload: bytes, batch_key: bytes, ride_id: str, grant_id: bytes, vehicle_signing_key: bytes
) -> match_pb2.ShowRequest:
    """The ShowRequest of ``payload`` if it opens under the grant's key, the vehicle's Ed25519 key
    (``vehicle_signing_key``, 32 bytes) signed it and it is well formed.

    Raises :class:`ShowRequestError`: ``forged`` when it does not open or its signature does not verify
    (nobody but the grant's vehicle made it), not ``forged`` when it is malformed. Whether it names this
    ride, vehicle and grant, and whether it is fresh, is the caller's to check.
    """
    if len(payload) > contract.MAX_MESSAGE_BYTES:
        raise ShowRequestError("show request larger than MAX_MESSAGE_BYTES")
    try:
        signed_bytes = open_sealed(contract.SEAL_SHOW, batch_key, ride_id, grant_id, payload)
    except SealError as error:
        raise ShowRequestError(f"does not open under the grant's key: {error}", forged=True) from error
    try:
        signed = match_pb2.SignedShowRequest.FromString(signed_bytes)
    except DecodeError as error:
        raise ShowRequestError(f"holds no SignedShowRequest: {error}") from error
    try:
        Ed25519PublicKey.from_public_bytes(vehicle_signing_key).verify(
            signed.signature, contract.signing_input(contract.SHOW_CONTEXT, signed.request)
        )
    except InvalidSignature as error:
        raise ShowRequestError("not signed by the grant's vehicle", forged=True) from error
    try:
        request = match_pb2.ShowRequest.FromString(signed.request)
    except DecodeError as error:
        raise ShowRequestError(f"holds no ShowRequest: {error}") from error
    return check_show_request(request)
