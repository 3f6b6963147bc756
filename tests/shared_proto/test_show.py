"""shared_proto.show: what a well-formed ShowRequest is, and sealing and opening one (both sides' one implementation)."""

import pytest
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from rendezvous.v1 import match_pb2

from shared_proto import contract, vectors
from shared_proto.sealing import seal_bytes
from shared_proto.show import ShowRequestError, check_gesture, open_show_request, seal_show_request

SEED = Ed25519PrivateKey.from_private_bytes(vectors.VEHICLE_ED25519_PRIVATE)
PUBLIC = vectors.ed25519_public(vectors.VEHICLE_ED25519_PRIVATE)


def _request(**fields) -> match_pb2.ShowRequest:
    vector = next(v for v in vectors.load() if v.name == "show_request").decoded()
    for name, value in fields.items():
        if name == "gesture":
            vector.gesture.CopyFrom(value)
        else:
            setattr(vector, name, value)
    return vector


def test_the_vector_request_seals_and_opens_and_the_vector_seal_opens_to_it():
    request = _request()
    payload = seal_show_request(request, SEED, vectors.BATCH_KEY)
    assert open_show_request(payload, vectors.BATCH_KEY, vectors.RIDE_ID, vectors.GRANT_ID, PUBLIC) == request
    sealed = next(v for v in vectors.load() if v.name == "sealed_show_request").encoded
    assert open_show_request(sealed, vectors.BATCH_KEY, vectors.RIDE_ID, vectors.GRANT_ID, PUBLIC) == request


def test_a_request_opens_only_under_its_key_ride_grant_kind_and_vehicle():
    request = _request()
    payload = seal_show_request(request, SEED, vectors.BATCH_KEY)
    for args in ((bytes(32), vectors.RIDE_ID, vectors.GRANT_ID, PUBLIC), (vectors.BATCH_KEY, "ride-other", vectors.GRANT_ID, PUBLIC),
                 (vectors.BATCH_KEY, vectors.RIDE_ID, bytes(16), PUBLIC),
                 (vectors.BATCH_KEY, vectors.RIDE_ID, vectors.GRANT_ID, vectors.ed25519_public(vectors.RIDER_ED25519_PRIVATE))):
        with pytest.raises(ShowRequestError) as caught:
            open_show_request(payload, *args)
        assert caught.value.forged
    # The same signed bytes sealed as a match result never open as a show request.
    signed = match_pb2.SignedShowRequest(request=request.SerializeToString(), signature=bytes(64)).SerializeToString()
    as_match = seal_bytes(contract.SEAL_MATCH, vectors.BATCH_KEY, vectors.RIDE_ID, vectors.GRANT_ID, signed)
    with pytest.raises(ShowRequestError):
        open_show_request(as_match, vectors.BATCH_KEY, vectors.RIDE_ID, vectors.GRANT_ID, PUBLIC)


@pytest.mark.parametrize("beats", [[], [100, 900], [0, 900, 900], [0, 900, 400], [0, 9000], list(range(0, 9000, 1000))])
def test_gestures_the_protocol_does_not_allow_are_refused(beats):
    with pytest.raises(ShowRequestError):
        check_gesture(match_pb2.GESTURE_KIND_RAISE, beats)


def test_malformed_requests_are_refused_before_they_are_signed():
    assert check_gesture(match_pb2.GESTURE_KIND_SHAKE, [0, 700, 1900]) == (0, 700, 1900)
    with pytest.raises(ShowRequestError):
        check_gesture(match_pb2.GESTURE_KIND_UNSPECIFIED, [0, 700])
    request = _request()
    for bad in (_request(nonce=b"short"), _request(deadline_utc_ns=request.start_utc_ns + 1000),
                _request(deadline_utc_ns=request.start_utc_ns + contract.MAX_SHOW_WINDOW_NS + 1)):
        with pytest.raises(ShowRequestError) as caught:
            seal_show_request(bad, SEED, vectors.BATCH_KEY)
        assert not caught.value.forged
