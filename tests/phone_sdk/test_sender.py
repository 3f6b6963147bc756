"""PhoneSender over real Zenoh on loopback, with a vehicle-side session in the same process.

The two-process tests (phone process and subscriber process) are in test_sender_two_process.py.
"""

import threading
import time

import numpy as np
import pytest
import zenoh

from phone_sdk.batch import decode_batch
from phone_sdk.checks import ChunkError, LikelyUnitsError
from phone_sdk.consent import InvalidVehicleKeyError, open_batch_key, open_sealed_batch
from phone_sdk.sender import PhoneSender, PhoneSenderOptions
from rendezvous.v1 import clock_pb2, consent_pb2, match_pb2
from shared_proto import contract
from shared_proto.keys import clock_key, match_key

from .conftest import Vehicle, free_port, zenoh_peer

pytestmark = pytest.mark.slow
RIDE = "ride-sender-1"


@pytest.fixture
def link(vehicle):
    """A PhoneSender listening on a fresh port and a vehicle session connected to it."""
    port = free_port()
    heard = {"matches": [], "motion": []}
    options = PhoneSenderOptions(
        ride_id=RIDE,
        vehicle_key=vehicle.text,
        listen_endpoints=(f"tcp/127.0.0.1:{port}",),
        history_s=2.0,
        on_match=heard["matches"].append,
        on_motion=heard["motion"].append,
    )
    sender = PhoneSender(options)
    session = zenoh_peer(connect=f"tcp/127.0.0.1:{port}")
    _wait_for_the_phone(session, sender)
    yield sender, session, heard
    session.close()
    sender.close()


def _wait_for_the_phone(session: zenoh.Session, sender: PhoneSender, timeout_s: float = 30.0) -> None:
    """Block until the vehicle session is connected and sees the phone's queryables (its grant answers).

    A fixed sleep here raced the link's set-up on a loaded machine; this is a hang guard, not a timing.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(r.ok is not None for r in session.get(sender.grant_key, timeout=0.5)):
            return
        time.sleep(0.05)
    pytest.fail(f"the vehicle session saw no grant from the phone within {timeout_s} s")


def _walk(seconds: float, start_s: float = 100.0, seed: int = 0):
    rng = np.random.default_rng(seed)
    times = start_s + np.cumsum(rng.uniform(0.0099, 0.0106, int(seconds * 97)))
    user_g = 0.05 * np.stack([np.sin(2 * np.pi * 1.8 * times), np.cos(2 * np.pi * 1.1 * times), np.sin(times)], axis=1)
    rotation = 0.3 * np.stack([np.cos(2 * np.pi * 0.9 * times), np.sin(times), 0 * times], axis=1)
    return times, user_g, rotation


def _push_live(sender: PhoneSender, times, user_g, rotation, received_utc_ns) -> None:
    for i in range(len(times)):
        sender.push_core_motion(times[i : i + 1], user_g[i : i + 1], rotation[i : i + 1], received_utc_ns[i : i + 1])


def _receipts(times) -> np.ndarray:
    return (time.time_ns() + (times - times[0]) * 1e9 + 1e6).astype(np.int64)


def test_grant_is_put_and_served_then_replaced_by_the_revocation(link):
    sender, session, _ = link
    replies = [r.ok.payload.to_bytes() for r in session.get(sender.grant_key, timeout=2.0) if r.ok is not None]
    assert replies == [sender.grant.consent_message()]
    sender.revoke()
    replies = [r.ok.payload.to_bytes() for r in session.get(sender.grant_key, timeout=2.0) if r.ok is not None]
    assert consent_pb2.ConsentMessage.FromString(replies[0]).WhichOneof("body") == "revocation"
    assert sender.push_core_motion(*_walk(1.0), _receipts(_walk(1.0)[0])) == 0


def test_history_serves_the_recent_sealed_batches_oldest_first(link, vehicle):
    sender, session, _ = link
    times, user_g, rotation = _walk(5.0)
    _push_live(sender, times, user_g, rotation, _receipts(times))
    replies = [
        r.ok.payload.to_bytes()
        for r in session.get(sender.imu_key, timeout=2.0, consolidation=zenoh.ConsolidationMode.NONE)
        if r.ok is not None
    ]
    key = open_batch_key(consent_pb2.ConsentGrant.FromString(sender.grant.signed_grant.grant), vehicle.encryption_private)
    batches = [decode_batch(open_sealed_batch(reply, key, RIDE)) for reply in replies]
    sequences = [batch.sequence for batch in batches]
    assert sequences == sorted(sequences) and len(set(sequences)) == len(sequences)
    # history_s = 2: about 2 s of the 5 s pushed (plus the batch that reaches back past it).
    span_s = (batches[-1].start_utc_ns - batches[0].start_utc_ns) / 1e9
    assert 1.6 <= span_s <= 2.3
    assert sender.stats.history_replies == 1


def test_clock_probes_are_answered_and_garbage_counted(link, vehicle):
    sender, session, _ = link
    key = clock_key(RIDE, vehicle.public.vehicle_id)
    probe = clock_pb2.ClockProbe(probe_id=77, vehicle_send_utc_ns=123)
    replies = [r.ok for r in session.get(key, payload=probe.SerializeToString(), timeout=2.0) if r.ok is not None]
    answer = clock_pb2.ClockReply.FromString(replies[0].payload.to_bytes())
    assert answer.probe_id == 77 and answer.vehicle_send_utc_ns == 123
    assert answer.phone_receive_utc_ns <= answer.phone_send_utc_ns
    assert abs(answer.phone_send_utc_ns - time.time_ns()) < 5e9
    list(session.get(key, payload=b"\xff\xff\xff", timeout=0.5))
    assert sender.rejections["clock_probe_malformed"] == 1


def _signed(vehicle: Vehicle, sender: PhoneSender, signer=None, **overrides) -> bytes:
    fields = dict(ride_id=RIDE, vehicle_id=vehicle.public.vehicle_id, grant_id=sender.grant.grant_id, decision=match_pb2.DECISION_MATCH, track_id=12, confidence=0.93)
    fields.update(overrides)
    result = match_pb2.MatchResult(**fields).SerializeToString()
    signature = (signer or vehicle.signing_private).sign(contract.signing_input(contract.MATCH_CONTEXT, result))
    return match_pb2.SignedMatchResult(result=result, signature=signature).SerializeToString()


def test_only_verified_match_results_reach_the_app(link, vehicle):
    sender, session, heard = link
    publisher = session.declare_publisher(match_key(RIDE, vehicle.public.vehicle_id))
    publisher.put(_signed(vehicle, sender))
    publisher.put(_signed(vehicle, sender, signer=Vehicle.generate().signing_private))
    publisher.put(_signed(vehicle, sender, grant_id=bytes(16)))
    publisher.put(b"not a message")
    deadline = time.monotonic() + 3
    while sum(sender.rejections[k] for k in ("match_bad_signature", "match_other_grant", "match_malformed")) < 3 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert [result.track_id for result in heard["matches"]] == [12]
    assert sender.rejections["match_bad_signature"] == 1
    assert sender.rejections["match_other_grant"] == 1
    assert sender.rejections["match_malformed"] == 1


def test_motion_sufficiency_reaches_the_app(link):
    sender, _, heard = link
    times, user_g, rotation = _walk(6.0)
    still = np.full_like(user_g, 0.0001)
    received = _receipts(times)
    half = len(times) // 2
    _push_live(sender, times[:half], user_g[:half], rotation[:half], received[:half])
    _push_live(sender, times[half:], still[half:], rotation[half:], received[half:])
    assert [status.sufficient for status in heard["motion"]][:1] == [True]
    sender.flush()
    times2 = times[-1] + 0.01 + np.arange(600) * 0.01
    _push_live(sender, times2, np.full((600, 3), 0.0001), np.zeros((600, 3)), received[-1] + 10_000_000 + np.arange(600) * 10_000_000)
    assert [status.sufficient for status in heard["motion"]] == [True, False]


def test_bad_input_is_typed_or_counted_and_the_stream_goes_on(link):
    sender, _, _ = link
    times, user_g, rotation = _walk(2.0)
    received = _receipts(times)
    user_g[50] = np.nan
    rotation[60] = 1e6
    _push_live(sender, times, user_g, rotation, received)
    sender.flush()
    assert sender.rejections["non_finite"] == 1 and sender.rejections["impossible_magnitude"] == 1
    with pytest.raises(ChunkError):
        sender.push_core_motion(times[:3], user_g[:2], rotation[:3])
    # Half of the last 200 samples in m/s² (gravity included) tips the median over 2 g.
    later = times[-1] + 0.01 * np.arange(1, 151)
    with pytest.raises(LikelyUnitsError):
        sender.push_core_motion(later, np.tile([0.0, 0.0, 9.81], (150, 1)), np.zeros((150, 3)), received[-1] + (later - times[-1]) * 1e9)
        sender.flush()
    assert sender.push_core_motion([], np.zeros((0, 3)), np.zeros((0, 3))) == 0
    assert sender.stats.batches_sent > 5


@pytest.mark.parametrize("key", ["", "rdzv-vehicle-v1:AAAA", "ssh-ed25519 AAAA"])
def test_a_vehicle_key_that_is_not_a_key_fails_before_anything_opens(key):
    with pytest.raises(InvalidVehicleKeyError):
        PhoneSenderOptions(ride_id=RIDE, vehicle_key=key)


def test_callbacks_run_while_the_app_pushes(link):
    sender, session, _ = link
    times, user_g, rotation = _walk(3.0)
    received = _receipts(times)
    def push_paced() -> None:
        for start in range(0, len(times), 10):
            rows = slice(start, start + 10)
            sender.push_core_motion(times[rows], user_g[rows], rotation[rows], received[rows])
            time.sleep(0.01)

    pusher = threading.Thread(target=push_paced)
    pusher.start()
    probes = 0
    while pusher.is_alive() or probes == 0:
        probes += len(list(session.get(clock_key(RIDE, sender.grant.vehicle.vehicle_id), payload=clock_pb2.ClockProbe(probe_id=1).SerializeToString(), timeout=1.0)))
    pusher.join()
    assert probes >= 1 and sender.stats.clock_replies == probes


def test_android_samples_are_sent_too(link):
    sender, _, _ = link
    elapsed_ns = 5_000_000_000 + np.arange(300, dtype=np.int64) * 5_000_000  # 200 Hz, as the Nexus 5
    linear = 0.3 * np.sin(np.arange(300) / 20.0)[:, None] * np.ones((1, 3))
    received = time.time_ns() + (elapsed_ns - elapsed_ns[0]) + 1_000_000
    for start in range(0, 300, 7):
        sender.push_android(elapsed_ns[start : start + 7], linear[start : start + 7], np.zeros((len(linear[start : start + 7]), 3)), received[start : start + 7])
    sender.flush()
    assert sender.stats.batches_sent >= 6  # 1.5 s of input = 7 batches of 200 ms, the last still filling


def test_nothing_is_sent_past_the_grant_expiry(vehicle):
    now = time.time_ns()
    with PhoneSender(PhoneSenderOptions(ride_id=RIDE, vehicle_key=vehicle.text, validity_minutes=1, now_utc_ns=lambda: now)) as sender:
        times, user_g, rotation = _walk(3.0)
        # Receipt times 59 s after the grant began: only the first second fits in its minute.
        received = (now + 59e9 + (times - times[0]) * 1e9).astype(np.int64)
        sender.push_core_motion(times, user_g, rotation, received)
        sender.flush()
        sender.close()
        assert sender.stats.batches_sent in (5, 6)
        assert 180 <= sender.rejections["after_grant_expiry"] <= 210  # the last ~2 s of grid samples
        last = decode_batch(open_sealed_batch(sender.history()[-1], sender.grant.batch_key, RIDE))
        assert last.utc_ns()[-1] <= sender.grant.not_after_utc_ns < last.utc_ns()[-1] + 10_000_000


def test_a_failing_app_callback_does_not_stop_the_stream(vehicle):
    def broken(status):
        raise RuntimeError("app bug")

    with PhoneSender(PhoneSenderOptions(ride_id=RIDE, vehicle_key=vehicle.text, on_motion=broken)) as sender:
        times, user_g, rotation = _walk(8.0)
        _push_live(sender, times, user_g, rotation, _receipts(times))
        assert sender.motion.status is not None and sender.stats.batches_sent >= 35


def test_close_releases_the_session_even_when_the_buffered_samples_are_refused(vehicle):
    sender = PhoneSender(PhoneSenderOptions(ride_id=RIDE, vehicle_key=vehicle.text))
    times = 10.0 + 0.01 * np.arange(400)
    refused = 0
    for i in range(400):  # m/s² passed as g, one sample at a time, as a buggy app would
        try:
            sender.push_core_motion(times[i : i + 1], [[0.0, 0.0, 9.81]], [[0.0, 0.0, 0.0]])
        except LikelyUnitsError:
            refused += 1
    assert refused >= 1
    sender.close()  # the last, still buffered samples are refused too: logged, and the session closes
    assert sender.closed
