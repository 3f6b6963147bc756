"""PhoneSender over real Zenoh on loopback, with a vehicle-side session in the same process.

The two-process tests (phone process and subscriber process) are in test_sender_two_process.py.
"""

import threading
import time

import numpy as np
import pytest
import zenoh

from shared_proto.batch import BATCH_SAMPLES, decode_batch
from shared_proto.imu.checks import ChunkError, LikelyUnitsError
from phone_sdk.consent import ConsentError, DeviceKey, InvalidVehicleKeyError
from shared_proto.sealing import open_sealed_batch
from phone_sdk.sender import PhoneSender, PhoneSenderOptions
from rendezvous.v1 import clock_pb2, consent_pb2
from shared_proto import contract
from shared_proto.keys import match_key
from shared_proto.sealing import open_sealed, seal_bytes

from ..waiting import wait_until
from .conftest import Vehicle, free_port, zenoh_peer
from .wire import opened_grant, sealed_result, ticket_for

pytestmark = pytest.mark.slow
RIDE = "ride-sender-1"


def _options(vehicle: Vehicle, **overrides) -> PhoneSenderOptions:
    """Options for a sender on RIDE with a fresh ride key and its booking ticket."""
    device_key = DeviceKey.generate()
    values = dict(ride_id=RIDE, vehicle_key=vehicle.text, device_key=device_key, ticket=ticket_for(device_key, RIDE, vehicle))
    return PhoneSenderOptions(**(values | overrides))



@pytest.fixture
def link(vehicle):
    """A PhoneSender listening on a fresh port and a vehicle session connected to it."""
    port = free_port()
    heard = {"matches": [], "motion": []}
    sender = PhoneSender.create(_options(vehicle, listen_endpoints=(f"tcp/127.0.0.1:{port}",), history_s=2.0,
                                  on_match=heard["matches"].append, on_motion=heard["motion"].append))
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


def _replies(session: zenoh.Session, key: str, payload: bytes | None = None, timeout_s: float = 2.0) -> list[bytes]:
    return [
        r.ok.payload.to_bytes()
        for r in session.get(key, payload=payload, timeout=timeout_s, consolidation=zenoh.ConsolidationMode.NONE)
        if r.ok is not None
    ]


def _probe(sender: PhoneSender, probe_id: int, challenge: bytes, key: bytes | None = None) -> bytes:
    """A ClockProbe sealed as the vehicle seals it (under the grant's key unless ``key`` is given)."""
    grant = sender.grant
    probe = clock_pb2.ClockProbe(probe_id=probe_id, vehicle_send_utc_ns=123, challenge=challenge).SerializeToString()
    return seal_bytes(contract.SEAL_CLOCK_PROBE, key or grant.batch_key, grant.ride_id, grant.grant_id, probe)


def test_grant_is_put_and_served_sealed_then_served_with_the_sealed_revocation(link, vehicle):
    """After revoke() the queryable serves the grant and its revocation, so a vehicle that was away learns
    of both and refuses the grant; the phone answers no clock probe any more."""
    sender, session, _ = link
    [reply] = _replies(session, sender.grant_key)
    assert opened_grant(vehicle, reply, RIDE, sender.grant.grant_id) == sender.grant.signed_grant
    sender.revoke()
    [served_grant, reply] = _replies(session, sender.grant_key)
    assert opened_grant(vehicle, served_grant, RIDE, sender.grant.grant_id) == sender.grant.signed_grant
    assert _replies(session, sender.clock_key, _probe(sender, 1, bytes(16))) == []
    message = consent_pb2.ConsentMessage.FromString(reply)
    assert message.WhichOneof("body") == "sealed_revocation"
    grant = sender.grant
    signed = consent_pb2.SignedRevocation.FromString(
        open_sealed(contract.SEAL_REVOCATION, grant.batch_key, RIDE, grant.grant_id, message.sealed_revocation))
    assert consent_pb2.Revocation.FromString(signed.revocation).grant_id == grant.grant_id
    assert sender.push_core_motion(*_walk(1.0), _receipts(_walk(1.0)[0])) == 0
    assert _replies(session, sender.imu_key) == []


def test_history_serves_the_recent_sealed_padded_batches_oldest_first(link, vehicle):
    sender, session, _ = link
    times, user_g, rotation = _walk(5.0)
    _push_live(sender, times, user_g, rotation, _receipts(times))
    replies = _replies(session, sender.imu_key)
    key = consent_pb2.ConsentGrant.FromString(opened_grant(vehicle, _replies(session, sender.grant_key)[0], RIDE,
                                                           sender.grant.grant_id).grant).batch_key
    opened = [open_sealed_batch(reply, key, RIDE) for reply in replies]
    assert {batch.ByteSize() for batch in opened} <= set(contract.PADDED_BATCH_BYTES)
    batches = [decode_batch(batch) for batch in opened]
    sequences = [batch.sequence for batch in batches]
    assert sequences == sorted(sequences) and len(set(sequences)) == len(sequences)
    # history_s = 2: about 2 s of the 5 s pushed (plus the batch that reaches back past it).
    span_s = (batches[-1].start_utc_ns - batches[0].start_utc_ns) / 1e9
    assert 1.6 <= span_s <= 2.3
    assert sender.stats.history_replies == 1


def test_sealed_clock_probes_are_answered_sealed_and_others_counted(link):
    sender, session, _ = link
    grant = sender.grant
    challenge = bytes(range(40, 56))
    [reply] = _replies(session, sender.clock_key, _probe(sender, 77, challenge))
    answer = clock_pb2.ClockReply.FromString(open_sealed(contract.SEAL_CLOCK_REPLY, grant.batch_key, RIDE, grant.grant_id, reply))
    assert (answer.probe_id, answer.vehicle_send_utc_ns, answer.challenge) == (77, 123, challenge)
    assert answer.phone_receive_utc_ns <= answer.phone_send_utc_ns
    assert abs(answer.phone_send_utc_ns - time.time_ns()) < 5e9
    unsealed = clock_pb2.ClockProbe(probe_id=78, vehicle_send_utc_ns=123, challenge=challenge).SerializeToString()
    for payload in (b"\xff\xff\xff", unsealed, _probe(sender, 79, challenge, key=bytes(32))):
        assert _replies(session, sender.clock_key, payload, timeout_s=0.5) == []
    assert _replies(session, sender.clock_key, None, timeout_s=0.5) == []
    assert _replies(session, sender.clock_key, b"\x00" * (contract.MAX_MESSAGE_BYTES + 1), timeout_s=0.5) == []
    assert sender.rejections["clock_probe_unsealed"] == 3
    assert sender.rejections["clock_probe_malformed"] == 2
    assert sender.stats.clock_replies == 1


def test_only_fresh_results_sealed_and_signed_for_this_grant_reach_the_app(link, vehicle):
    sender, session, heard = link
    grant = sender.grant
    publisher = session.declare_publisher(match_key(RIDE, grant.grant_id))
    genuine = sealed_result(vehicle, grant, track_id=12, sequence=50)
    payloads = [
        genuine,
        genuine,  # replayed
        sealed_result(vehicle, grant, track_id=13, sequence=49),
        sealed_result(vehicle, grant, signer=Vehicle.generate(vehicle.public.vehicle_id), sequence=60),
        sealed_result(vehicle, grant, grant_id=bytes(16), sequence=61),
        sealed_result(vehicle, grant, seal_key=bytes(32), sequence=62),
        sealed_result(vehicle, grant, window_end_utc_ns=grant.not_after_utc_ns + 10**11, sequence=63),
        b"not a message",
        sealed_result(vehicle, grant, track_id=14, sequence=51),
    ]
    for payload in payloads:
        publisher.put(payload)
    assert wait_until(lambda: sender.stats.matches_delivered + sum(
        count for reason, count in sender.rejections.items() if reason.startswith("match_")) == len(payloads))
    assert [result.track_id for result in heard["matches"]] == [12, 14]
    assert {reason: count for reason, count in sender.rejections.items() if reason.startswith("match_")} == {
        "match_stale": 2, "match_bad_signature": 1, "match_other_grant": 1, "match_unsealed": 2, "match_outside_grant": 1}


def test_nothing_on_the_wire_names_the_ride_the_vehicle_the_rider_or_the_grant(link, vehicle):
    """A sniffer subscribed to ``**``, asking every queryable and watching every token sees only tags,
    grant ids and sealed bytes."""
    sender, session, _ = link
    seen: list[tuple[str, bytes]] = []
    lock = threading.Lock()

    def record(sample: zenoh.Sample) -> None:
        with lock:
            seen.append((str(sample.key_expr), sample.payload.to_bytes()))

    sniffers = [session.declare_subscriber("**", record), session.liveliness().declare_subscriber("**", record, history=True)]
    times, user_g, rotation = _walk(3.0)
    _push_live(sender, times, user_g, rotation, _receipts(times))
    session.put(match_key(RIDE, sender.grant.grant_id), sealed_result(vehicle, sender.grant))
    for reply in session.get("**", timeout=2.0, consolidation=zenoh.ConsolidationMode.NONE):
        if reply.ok is not None:
            record(reply.ok)
    [reply] = _replies(session, sender.clock_key, _probe(sender, 1, bytes(16)))
    seen.append((sender.clock_key, reply))
    sender.revoke()
    assert wait_until(lambda: any(consent_pb2.ConsentMessage.FromString(p).WhichOneof("body") == "sealed_revocation"
                             for k, p in list(seen) if "/grant/" in k))
    for sniffer in sniffers:
        sniffer.undeclare()
    grant = consent_pb2.ConsentGrant.FromString(sender.grant.signed_grant.grant)
    secrets = {
        "ride id": RIDE.encode(),
        "vehicle id": vehicle.public.vehicle_id.encode(),
        "vehicle encryption key": vehicle.public.encryption_key_x25519,
        "vehicle signing key": vehicle.public.signing_key_ed25519,
        "rider key": grant.rider_public_key_ed25519,
        "batch key": grant.batch_key,
        "ticket": grant.ticket.ticket,
        "ticket signature": grant.ticket.signature,
        "grant signature": sender.grant.signed_grant.signature,
        "validity": consent_pb2.ConsentGrant(not_before_utc_ns=grant.not_before_utc_ns, not_after_utc_ns=grant.not_after_utc_ns).SerializeToString(),
    }
    kinds = {key.split("/")[4] for key, _ in seen}
    assert kinds == {"grant", "imu", "match", "clock", "alive"}, kinds
    leaks = [(what, key) for key, payload in seen for what, secret in secrets.items() if secret in payload or secret in key.encode()]
    assert leaks == []
    assert all(RIDE not in key and vehicle.public.vehicle_id not in key for key, _ in seen)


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
    assert sender.stats.batches_sent >= len(times) // BATCH_SAMPLES


@pytest.mark.parametrize("key", ["", "rdzv-vehicle-v1:AAAA", "ssh-ed25519 AAAA"])
def test_a_vehicle_key_that_is_not_a_key_fails_before_anything_opens(vehicle, key):
    with pytest.raises(InvalidVehicleKeyError):
        _options(vehicle, vehicle_key=key)


def test_a_ticket_that_is_not_this_ride_keys_fails_before_anything_opens(vehicle):
    with pytest.raises(ConsentError):
        PhoneSenderOptions(ride_id=RIDE, vehicle_key=vehicle.text, device_key=DeviceKey.generate(), ticket="rdzv-ticket-v1:AAAA")
    with pytest.raises(ConsentError):
        PhoneSenderOptions(ride_id=RIDE, vehicle_key=vehicle.text, device_key=DeviceKey.generate(),
                           ticket=ticket_for(DeviceKey.generate(), RIDE, vehicle))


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
        probes += len(_replies(session, sender.clock_key, _probe(sender, probes + 1, bytes(16)), timeout_s=1.0))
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
    assert sender.stats.batches_sent >= 150 // BATCH_SAMPLES - 1  # 1.5 s of input, the last batch still filling


def test_nothing_is_sent_past_the_grant_expiry(vehicle):
    now = time.time_ns()
    with PhoneSender(_options(vehicle, validity_minutes=1, now_utc_ns=lambda: now)) as sender:
        times, user_g, rotation = _walk(3.0)
        # Receipt times 59 s after the grant began: only the first second fits in its minute.
        received = (now + 59e9 + (times - times[0]) * 1e9).astype(np.int64)
        sender.push_core_motion(times, user_g, rotation, received)
        sender.flush()
        sender.close()
        # The grant's last second (~100 grid samples, up to the sample at not-after), cut on sequence multiples.
        assert sender.stats.batches_sent in (-(-100 // BATCH_SAMPLES), -(-100 // BATCH_SAMPLES) + 1)
        assert 180 <= sender.rejections["after_grant_expiry"] <= 210  # the last ~2 s of grid samples
        last = decode_batch(open_sealed_batch(sender.history()[-1], sender.grant.batch_key, RIDE))
        assert last.utc_ns()[-1] <= sender.grant.not_after_utc_ns < last.utc_ns()[-1] + 10_000_000


def test_a_failing_app_callback_does_not_stop_the_stream(vehicle):
    def broken(status):
        raise RuntimeError("app bug")

    with PhoneSender(_options(vehicle, on_motion=broken)) as sender:
        times, user_g, rotation = _walk(8.0)
        _push_live(sender, times, user_g, rotation, _receipts(times))
        assert sender.motion.status is not None and sender.stats.batches_sent >= 800 // BATCH_SAMPLES - 2


def test_close_releases_the_session_even_when_the_buffered_samples_are_refused(vehicle):
    sender = PhoneSender.create(_options(vehicle))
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
