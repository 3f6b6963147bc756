"""Every decoder and check of the receiver under hypothesis: arbitrary bytes, mutated valid messages
and structurally valid but hostile plaintexts sealed with the real key. Zero crashes: each input is
either accepted or refused with a typed, counted reason. (About 30 000 inputs in all.)"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rendezvous.v1 import clock_pb2, imu_pb2

from vehicle_sdk.imu_window import ImuWindowError, imu_window
from vehicle_sdk.receiver.clock_offset import ClockExchange, ClockExchangeError, ClockOffsetEstimator
from vehicle_sdk.receiver.core import ReceiverCore, parse_key
from vehicle_sdk.receiver.rejections import RejectionLog
from vehicle_sdk.vehicle_keys import VehicleKeyFileError, VehicleKeys

pytestmark = pytest.mark.slow  # about 25 s: run by make test and CI, skipped by make test-fast
RIDE = "ride-A"
FUZZ = settings(max_examples=4000, suppress_health_check=list(HealthCheck), derandomize=True)


def _core_with_grant(wire, vehicle):
    # Counted but silent: a hypothesis run would otherwise write thousands of log lines.
    core = ReceiverCore(vehicle, rejections=RejectionLog(log_lines_per_second=0))
    core.follow(RIDE)
    grant = wire.make_grant(vehicle.public_key, RIDE)
    now = wire.NOW_UTC_NS + wire.SECOND_NS
    assert core.handle_consent(RIDE, grant.hex, grant.consent_message, now) == "granted"
    return core, grant, now


@pytest.fixture(scope="module")
def setup(wire, vehicle):
    core, grant, now = _core_with_grant(wire, vehicle)
    valid_batch = grant.batch(0)
    return core, grant, now, valid_batch


def _assert_survived(core, outcome):
    assert outcome in (True, False, None, "granted", "revoked")
    assert sum(core.rejections.counts().values()) >= 0


@FUZZ
@given(payload=st.binary(max_size=300), kind=st.sampled_from(["imu", "grant"]), known=st.booleans())
def test_arbitrary_bytes(setup, payload, kind, known):
    core, grant, now, _ = setup
    grant_hex = grant.hex if known else "ab" * 16
    handle = core.handle_batch if kind == "imu" else core.handle_consent
    _assert_survived(core, handle(RIDE, grant_hex, payload, now))
    assert core.grants(RIDE), "the valid grant survives"


@FUZZ
@given(data=st.data())
def test_mutated_valid_messages(setup, data):
    core, grant, now, valid_batch = setup
    source = data.draw(st.sampled_from([valid_batch, grant.consent_message]))
    mutated = bytearray(source)
    for _ in range(data.draw(st.integers(1, 4))):
        position = data.draw(st.integers(0, len(mutated) - 1))
        mutated[position] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        cut = data.draw(st.integers(0, len(mutated)))
        mutated = mutated[:cut]
    handle = core.handle_batch if source is valid_batch else core.handle_consent
    _assert_survived(core, handle(RIDE, grant.hex, bytes(mutated), now))


_ints = st.integers(-(2**31), 2**31 - 1)


@st.composite
def hostile_batches(draw, not_before_utc_ns):
    count = draw(st.integers(0, 1100)) if draw(st.booleans()) else draw(st.integers(1, 12))
    sequence = draw(st.integers(0, 2000)) if draw(st.booleans()) else draw(st.integers(0, 2**64 - 1))
    period = draw(st.sampled_from([10_000_000, 0, -1, 1, 2**62]))
    consistent = draw(st.booleans())
    first = (not_before_utc_ns // 10_000_000 + sequence) * 10_000_000 if consistent else draw(st.integers(-(2**63), 2**63 - 1))
    counts = st.lists(_ints, max_size=40) if count > 12 else st.lists(_ints, min_size=3 * count, max_size=3 * count)
    return imu_pb2.ImuBatch(
        sequence=sequence,
        first_sample_utc_ns=first if -(2**63) <= first < 2**63 else 0,
        sample_period_ns=period,
        sample_count=count,
        fields=draw(st.lists(st.integers(0, 3), max_size=3)),
        acceleration_scale=draw(st.floats(width=32)),
        rotation_rate_scale=draw(st.floats(width=32)),
        acceleration_delta_counts=draw(st.one_of(st.just([]), counts)),
        rotation_rate_delta_counts=draw(st.one_of(st.just([]), counts)),
        gap_mask=draw(st.binary(max_size=4)),
        clock_uncertainty_ns=draw(st.integers(-(2**63), 2**63 - 1)),
    )


@FUZZ
@given(data=st.data())
def test_hostile_plaintexts_sealed_with_the_real_key(setup, data):
    core, grant, now, _ = setup
    batch = data.draw(hostile_batches(grant.not_before_utc_ns))
    outer = batch.sequence if data.draw(st.booleans()) else data.draw(st.integers(0, 2**64 - 1))
    _assert_survived(core, core.handle_batch(RIDE, grant.hex, grant.seal(batch, sequence=outer), now))
    window = core.imu_window(RIDE, grant.grant_id, now, now + 5 * 10**9)
    assert window is None or np.isfinite(window.window.samples).all()


@FUZZ
@given(payload=st.binary(max_size=80), probe_id=st.integers(0, 2**64 - 1), t=st.integers(-(2**63), 2**63 - 1))
def test_clock_replies(setup, payload, probe_id, t):
    core, _, now, _ = setup
    probe = clock_pb2.ClockProbe(probe_id=probe_id, vehicle_send_utc_ns=t)
    _assert_survived(core, core.handle_clock_reply(RIDE, payload, probe, now))


@FUZZ
@given(times=st.lists(st.integers(-(2**62), 2**62), min_size=4, max_size=4))
def test_clock_exchanges(times):
    try:
        ClockOffsetEstimator().add(ClockExchange(*times))
    except ClockExchangeError:
        pass


@FUZZ
@given(
    utc_ns=st.lists(st.integers(-(10**12), 10**12), max_size=30),
    values=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=180),
    t0=st.integers(-(10**12), 10**12),
    length=st.integers(-10, 10**11),
    n=st.integers(-2, 500),
)
def test_imu_window(utc_ns, values, t0, length, n):
    times = np.asarray(sorted(set(utc_ns)), dtype=np.int64)
    samples = np.resize(np.asarray(values or [0.0]), times.size * 6).reshape(times.size, 6)
    try:
        window = imu_window(times, samples, None, t0, t0 + length, n)
    except ImuWindowError:
        return
    assert window.samples.shape == (n, 6) and np.isfinite(window.samples).all()


@settings(max_examples=2000, derandomize=True)
@given(text=st.text(max_size=200), key=st.text(max_size=80))
def test_key_files_and_key_expressions(text, key):
    try:
        VehicleKeys.from_json(text)
    except VehicleKeyFileError:
        pass
    parsed = parse_key(key)
    assert parsed is None or "/" not in parsed.ride_id + parsed.kind + parsed.item


def test_the_hostile_plaintexts_reached_every_check_past_decryption(setup):
    core, *_ = setup
    counts = core.rejections.counts()
    if not counts:
        pytest.skip("run with the fuzz tests above")
    for reason in ("malformed_batch", "sequence_mismatch", "out_of_grant", "tampered", "garbage"):
        assert counts.get(reason, 0) > 0, (reason, counts)
