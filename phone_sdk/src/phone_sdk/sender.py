"""``PhoneSender``: the rider's phone on Zenoh (the thin adapter around the pure core).

It owns one Zenoh session, opened by :meth:`PhoneSender.start` (or :meth:`PhoneSender.create`, or
entering ``with``), never by constructing it. On start it signs a grant for the one vehicle the rider chose (with
the booking's ride ticket inside), puts it sealed to that vehicle on ``grant/{grant_id}`` and
serves it from a queryable there; declares the liveliness token ``alive/{grant_id}``; answers the
vehicle's sealed ClockProbes on ``clock/{grant_id}``; and delivers fresh, verified MatchResults from
``match/{grant_id}`` to the app as :class:`~phone_sdk.match_notice.MatchNotice` values, and fresh, verified show
requests from ``show/{grant_id}`` as :class:`~phone_sdk.show.ShowPrompt` values (at most one every
``show_min_interval_s``). Pushed motion samples go
through :class:`shared_proto.imu.pipeline.ImuPipeline`, are cut into batches, sealed and put on
``imu/{grant_id}``; the last ``history_s`` of sealed batches is served by a queryable on that
key, so a vehicle that arrives late (or reconnects) still gets a full window.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeAlias

import numpy as np
import zenoh
from rendezvous.v1 import booking_pb2, common_pb2
from shared_proto.batch import BATCH_SAMPLES, Batcher
from shared_proto.contract import MAX_MESSAGE_BYTES
from shared_proto.grant_id import GrantId
from shared_proto.imu.checks import MAX_CHUNK_SAMPLES, ChunkError, ImuInputError
from shared_proto.imu.filters import DEFAULT_CUTOFF_HZ
from shared_proto.imu.grid import UniformImuSeries
from shared_proto.imu.pipeline import ImuPipeline, PipelineOptions
from shared_proto.keys import check_id, clock_key, grant_key, imu_key, match_key, phone_alive_key, show_key
from shared_proto.sealing import BatchSealer
from shared_proto.zenoh_config import config_of

from phone_sdk.consent import (
    ConsentError,
    DeviceKey,
    Grant,
    MatchResultError,
    MatchResultGate,
    answer_clock_probe,
    check_ticket,
    create_grant,
    create_revocation,
    parse_fields,
    parse_ticket,
    parse_vehicle_key,
)
from phone_sdk.match_notice import MatchNotice
from phone_sdk.motion import MotionMonitor, MotionStatus
from phone_sdk.show import DEFAULT_MIN_PROMPT_INTERVAL_S, ShowPrompt, ShowRejectReason, ShowRequestGate, ShowRequestRejected

LOGGER = logging.getLogger("phone_sdk.sender")

MatchCallback: TypeAlias = Callable[[MatchNotice], None]
"""``on_match(notice)``: gets each :class:`MatchNotice` that the granted vehicle signed for this grant, fresher
than the last one delivered. Called on a Zenoh thread: return quickly; an exception it raises is logged and
never stops the sender."""

ShowCallback: TypeAlias = Callable[[ShowPrompt], None]
"""``on_show_request(prompt)``: gets each :class:`ShowPrompt` the granted vehicle asked for, verified and fresh, at most
one every ``show_min_interval_s``: show ``prompt.text`` and pulse haptics and the screen at ``prompt.beat_utc_ns``.
Called on a Zenoh thread: return quickly (schedule the beats); an exception it raises is logged and never stops
the sender."""

MotionCallback: TypeAlias = Callable[[MotionStatus], None]
"""``on_motion(status)``: called on the thread that pushes samples whenever the last 5 s change between enough
and too little motion (``status.sufficient`` False: ask the rider to move the phone). An exception it
raises is logged and never stops the stream."""

UtcClock: TypeAlias = Callable[[], int]
"""``now_utc_ns()``: the phone's UTC clock, integer nanoseconds (its wall clock, ``time.time_ns``)."""

PROMPTS_KEPT = 32
"""Prompts shown that :meth:`PhoneSender.prompts` keeps (the latest)."""

MAX_BUFFERED_SAMPLES = 100
"""Samples held before the pipeline runs regardless (1 s at 100 Hz): bounds latency if the
completion estimate is off (a clock step, a stalled sensor)."""


def _rows(values, width: int | None, dtype=np.float64) -> np.ndarray:
    """``values`` as [N] (width None) or [N, width] of ``dtype``; raises :class:`ChunkError`."""
    try:
        array = np.asarray(values, dtype=dtype)
        array = array.reshape(-1) if width is None else array.reshape(-1, width)
    except (TypeError, ValueError) as error:
        raise ChunkError(f"chunk is not numeric arrays of the documented shapes: {error}") from error
    if len(array) > MAX_CHUNK_SAMPLES:
        raise ChunkError(f"chunk of {len(array)} samples exceeds {MAX_CHUNK_SAMPLES}: split it")
    return array


def _same_length(first: np.ndarray, *others: np.ndarray | None) -> None:
    if any(other is not None and len(other) != len(first) for other in others):
        raise ChunkError("every array of a chunk must have one row per sample")


@dataclass(frozen=True)
class PhoneSenderOptions:
    """How a :class:`PhoneSender` connects, what it shares and for how long.

    Attributes:
        ride_id: the ride's id from the booking.
        vehicle_key: the vehicle's public identity (``rdzv-vehicle-v1:...`` text or message).
        device_key: the rider's Ed25519 ride key, fresh for this ride (:meth:`DeviceKey.generate`).
        ticket: the booking's SignedRideTicket for ``device_key``'s public key, this ride and this
            vehicle (``rdzv-ticket-v1:...`` text or message): the vehicle refuses a grant without it.
        fields: what is shared: ``"acceleration"``, ``"rotation_rate"`` (nothing else exists).
        validity_minutes: how long the grant lasts (at most 30 minutes).
        cutoff_hz: low-pass cut-off of the IMU pipeline.
        boot_utc_ns: known UTC of boot for samples pushed without receipt times (replays).
        mode: Zenoh mode (``peer``, ``client``); None keeps ``zenoh_config_file``'s mode.
        connect_endpoints, listen_endpoints: Zenoh locators, e.g. ``tcp/127.0.0.1:7447``.
        zenoh_config_file: a full Zenoh JSON5 config (TLS, credentials) to start from.
        multicast_scouting: off by default (explicit endpoints).
        lease_ms: Zenoh link lease: a vanished peer is noticed within about this long.
        history_s: how much of the sealed stream the history queryable serves.
        batch_samples: samples per ImuBatch (40 = 400 ms, docs/protocol.md).
        on_match: a :data:`MatchCallback`, called with each :class:`MatchNotice` that the granted vehicle
            signed for this grant.
        on_motion: a :data:`MotionCallback`, called when the last 5 s change between enough and too little motion.
        on_show_request: a :data:`ShowCallback`, called with each :class:`ShowPrompt` to show the rider.
        show_min_interval_s: the rider is prompted at most once in this many seconds (requests in between are
            counted ``too_frequent``).
        now_utc_ns: a :data:`UtcClock`, the phone's UTC clock (its wall clock).
    """

    ride_id: str
    vehicle_key: str | common_pb2.VehiclePublicKey
    device_key: DeviceKey
    ticket: str | booking_pb2.SignedRideTicket
    fields: tuple[str, ...] = ("acceleration", "rotation_rate")
    validity_minutes: float = 10.0
    cutoff_hz: float = DEFAULT_CUTOFF_HZ
    boot_utc_ns: int | None = None
    mode: str | None = "peer"
    connect_endpoints: tuple[str, ...] = ()
    listen_endpoints: tuple[str, ...] = ()
    zenoh_config_file: Path | None = None
    multicast_scouting: bool = False
    lease_ms: int = 2000
    history_s: float = 10.0
    batch_samples: int = BATCH_SAMPLES
    on_match: MatchCallback | None = None
    on_motion: MotionCallback | None = None
    on_show_request: ShowCallback | None = None
    show_min_interval_s: float = DEFAULT_MIN_PROMPT_INTERVAL_S
    now_utc_ns: UtcClock = time.time_ns

    def __post_init__(self) -> None:
        check_id(self.ride_id, "ride id")
        vehicle = parse_vehicle_key(self.vehicle_key)
        check_ticket(parse_ticket(self.ticket), self.device_key.public_bytes, self.ride_id, vehicle.vehicle_id)
        parse_fields(self.fields)
        if self.history_s < 0 or self.batch_samples < 1 or self.lease_ms < 100:
            raise ValueError("history_s >= 0, batch_samples >= 1 and lease_ms >= 100 are required")
        if not self.show_min_interval_s >= 0:
            raise ValueError("show_min_interval_s >= 0 is required")

    def zenoh_config(self) -> zenoh.Config:
        """The session's config: the file's (if any) with the settings of ../shared/notes/zenoh.md."""
        return config_of(self)


@dataclass
class SenderStats:
    """What the sender did, for the app and for benchmarks.

    ``show_rejections`` counts the show requests not prompted by :class:`ShowRejectReason` (``rejections``
    holds the rest, by name); :attr:`PhoneSender.rejections` shows both, these as ``show_<reason>``.
    """

    batches_sent: int = 0
    payload_bytes_sent: int = 0
    history_replies: int = 0
    clock_replies: int = 0
    matches_delivered: int = 0
    prompts_shown: int = 0
    last_sequence_sent: int | None = None
    rejections: Counter = field(default_factory=Counter)
    show_rejections: Counter = field(default_factory=Counter)


class PhoneSender:
    """The rider's phone end: ``with PhoneSender.create(options) as sender:`` (or ``with PhoneSender(options)``).

    Constructing opens nothing; :meth:`start` (which :meth:`create` and entering ``with`` call) signs the
    grant, opens the Zenoh session and publishes the grant; :meth:`close` (leaving ``with``) sends what is
    pending and closes the session. Thread-safe: samples may be pushed from one app thread while Zenoh's
    threads serve queries and deliver results.
    """

    def __init__(self, options: PhoneSenderOptions) -> None:
        self.options = options
        self.device_key = options.device_key
        self.stats = SenderStats()
        self.pipeline = ImuPipeline(PipelineOptions(cutoff_hz=options.cutoff_hz, boot_utc_ns=options.boot_utc_ns))
        self.motion = MotionMonitor(options.on_motion)
        self.grant: Grant | None = None
        self.imu_key: str | None = None
        self.grant_key: str | None = None
        self.clock_key: str | None = None
        self._history: deque[tuple[int, int, bytes]] = deque()  # (sequence, first sample utc, sealed bytes)
        self._prompts: deque[ShowPrompt] = deque(maxlen=PROMPTS_KEPT)
        self._revocation: bytes | None = None
        self._lock = threading.RLock()
        self._started = False
        self._closed = False
        self._revoked = False
        self._buffer: list[tuple] = []
        self._buffer_kind: tuple | None = None
        self._buffered = 0
        self._drain_at_since_boot_ns: float | None = None

    @classmethod
    def create(cls, options: PhoneSenderOptions) -> PhoneSender:
        """A started sender: ``PhoneSender(options).start()``."""
        return cls(options).start()

    def start(self) -> PhoneSender:
        """Sign the grant (valid from now), open the Zenoh session, declare the phone's keys and publish the
        grant sealed to the vehicle; returns the sender. A no-op once started.

        Raises:
            RuntimeError: the sender was closed.
            ConsentError, InvalidVehicleKeyError: the grant cannot be made (an expired ticket, ...).
            zenoh.ZError: the session cannot be opened (a bad endpoint or config file).
        """
        with self._lock:
            if self._closed:
                raise RuntimeError("the PhoneSender is closed: make a new one")
            if self._started:
                return self
            self._open()
            self._started = True
        return self

    def _open(self) -> None:
        options = self.options
        self.grant = create_grant(
            self.device_key,
            options.ride_id,
            options.vehicle_key,
            options.ticket,
            fields=options.fields,
            validity_minutes=options.validity_minutes,
            now_utc_ns=options.now_utc_ns(),
        )
        self._batcher = Batcher(
            self.grant.not_before_utc_ns, self.grant.fields, options.batch_samples, self.grant.not_after_utc_ns
        )
        self._sealer = BatchSealer(self.grant.batch_key, self.grant.ride_id, self.grant.grant_id)
        self._results = MatchResultGate(self.grant)
        self._show_gate = ShowRequestGate(self.grant, int(round(options.show_min_interval_s * 1e9)))
        self._consent_message = self.grant.consent_message()
        ride, grant_id = options.ride_id, self.grant.grant_id
        self.imu_key = imu_key(ride, grant_id)
        self.grant_key = grant_key(ride, grant_id)
        self.clock_key = clock_key(ride, grant_id)
        self._session = zenoh.open(options.zenoh_config())
        try:
            session = self._session
            self._entities = [
                session.declare_queryable(self.grant_key, self._on_grant_query),
                session.declare_queryable(self.imu_key, self._on_history_query),
                session.declare_queryable(self.clock_key, self._on_clock_query),
                session.declare_subscriber(match_key(ride, grant_id), self._on_match_sample),
                session.declare_subscriber(show_key(ride, grant_id), self._on_show_sample),
                session.liveliness().declare_token(phone_alive_key(ride, grant_id)),
            ]
            self._imu_publisher = session.declare_publisher(
                self.imu_key, congestion_control=zenoh.CongestionControl.BLOCK, express=True
            )
            self._grant_publisher = session.declare_publisher(self.grant_key, congestion_control=zenoh.CongestionControl.BLOCK)
            self._grant_publisher.put(self._consent_message)
        except Exception:
            self._session.close()
            raise

    # -- lifecycle ----------------------------------------------------------------------------
    def __enter__(self) -> PhoneSender:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        """Send what is pending, undeclare everything and close the session (idempotent, < 1 s; a sender
        never started just closes)."""
        with self._lock:
            if self._closed:
                return
            if not self._started:
                self._closed = True
                return
            try:
                self._drain()
                if not self._revoked:
                    self._publish(self._batcher.flush())
            except ImuInputError as error:
                # The buffered samples were refused; closing must still release the session.
                LOGGER.warning("samples buffered at close were refused: %s", error)
            finally:
                self._closed = True
        for entity in (*self._entities, self._imu_publisher, self._grant_publisher):
            entity.undeclare()
        self._session.close()

    @property
    def started(self) -> bool:
        """Whether :meth:`start` has run (the session is open until :meth:`close`)."""
        return self._started

    @property
    def grant_id(self) -> GrantId | None:
        """This sender's grant id (None before :meth:`start`)."""
        return None if self.grant is None else GrantId(self.grant.grant_id)

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed

    @property
    def rejections(self) -> Counter:
        """Everything rejected so far, by reason: input samples and messages from the network.

        ``before_grant`` and ``after_grant_expiry`` count grid samples not sent because they lie
        outside the grant's validity; ``show_<reason>`` the show requests not prompted (``stats.show_rejections``).
        """
        batcher = self._batcher if self._started else None
        outside = Counter({"before_grant": batcher.early_samples, "after_grant_expiry": batcher.expired_samples} if batcher else {})
        shows = Counter({f"show_{reason.value}": count for reason, count in self.stats.show_rejections.items()})
        return self.pipeline.rejections + self.stats.rejections + outside + shows

    def prompts(self) -> tuple[ShowPrompt, ...]:
        """The show prompts handed to the app so far (the latest :data:`PROMPTS_KEPT`), oldest first: each with the
        request's ``nonce`` and ``shown_utc_ns``, when the SDK handed it to the app."""
        with self._lock:
            return tuple(self._prompts)

    # -- the app's side -----------------------------------------------------------------------
    def push_core_motion(
        self,
        seconds_since_boot,
        user_acceleration_g,
        rotation_rate_radps,
        received_utc_ns=None,
        *,
        gravity_g=None,
    ) -> int:
        """Push CMDeviceMotion-like samples, one or many (see :meth:`ImuPipeline.push_core_motion`).

        ``received_utc_ns`` defaults to now for every sample (a live app calls this as Core
        Motion delivers). Samples wait in a small buffer until they complete a batch, then run
        through the pipeline together (same result, a fraction of the CPU). Returns the number
        of batches sent by this call.

        Raises:
            ChunkError: shapes disagree or the chunk is too large (nothing of it is kept).
            LikelyUnitsError: the buffered samples look like m/s² passed as g (they are dropped).
        """
        seconds = _rows(seconds_since_boot, None)
        columns = (_rows(user_acceleration_g, 3), _rows(rotation_rate_radps, 3), None if gravity_g is None else _rows(gravity_g, 3))
        received = self._receipts(received_utc_ns, len(seconds))
        _same_length(seconds, received, *columns)
        newest_ns = seconds[-1] * 1e9 if len(seconds) and np.isfinite(seconds[-1]) else None
        return self._buffer_push(("core_motion", received is None, gravity_g is None), (seconds, *columns[:2], received, columns[2]), newest_ns)

    def push_android(self, elapsed_realtime_ns, linear_acceleration_mps2, gyroscope_radps, received_utc_ns=None) -> int:
        """Push Android-style samples (see :meth:`ImuPipeline.push_android`); returns batches sent."""
        elapsed = _rows(elapsed_realtime_ns, None, np.int64)
        columns = (_rows(linear_acceleration_mps2, 3), _rows(gyroscope_radps, 3))
        received = self._receipts(received_utc_ns, len(elapsed))
        _same_length(elapsed, received, *columns)
        newest_ns = float(elapsed[-1]) if len(elapsed) else None
        return self._buffer_push(("android", received is None), (elapsed, *columns, received), newest_ns)

    def flush(self) -> int:
        """Run everything buffered through the pipeline now (a partial batch stays pending)."""
        with self._lock:
            self._check_open()
            return self._drain()

    def _receipts(self, received_utc_ns, count: int) -> np.ndarray | None:
        if received_utc_ns is not None:
            return _rows(received_utc_ns, None, np.int64)
        if self.options.boot_utc_ns is not None:
            return None
        return np.full(count, self.options.now_utc_ns(), dtype=np.int64)

    def _buffer_push(self, kind: tuple, arrays: tuple, newest_since_boot_ns: float | None) -> int:
        with self._lock:
            self._check_open()
            if len(arrays[0]) == 0:
                return 0
            sent = 0
            if self._buffer and kind != self._buffer_kind:
                sent += self._drain()
            self._buffer.append(arrays)
            self._buffer_kind = kind
            self._buffered += len(arrays[0])
            due = (
                self._drain_at_since_boot_ns is None
                or self._buffered >= MAX_BUFFERED_SAMPLES
                or (newest_since_boot_ns is not None and newest_since_boot_ns >= self._drain_at_since_boot_ns)
            )
            if due:
                sent += self._drain()
            return sent

    def _drain(self) -> int:
        if not self._buffer:
            return 0
        parts, kind = self._buffer, self._buffer_kind
        self._buffer, self._buffered = [], 0
        joined = [None if part[0] is None else np.concatenate(part) for part in zip(*parts)]
        if kind[0] == "core_motion":
            seconds, user, rotation, received, gravity = joined
            runs = self.pipeline.push_core_motion(seconds, user, rotation, received, gravity_g=gravity)
            last_since_boot_ns = int(round(seconds[-1] * 1e9)) if np.isfinite(seconds[-1]) else None
        else:
            elapsed, linear, gyroscope, received = joined
            runs = self.pipeline.push_android(elapsed, linear, gyroscope, received)
            last_since_boot_ns = int(elapsed[-1])
        sent = self._send_runs(runs)
        self._drain_at_since_boot_ns = self._next_drain(last_since_boot_ns)
        return sent

    def _next_drain(self, last_since_boot_ns: int | None) -> float | None:
        """Since-boot time of the input sample that will complete the pending batch."""
        completion_utc_ns = self._batcher.next_completion_utc_ns()
        if completion_utc_ns is None or last_since_boot_ns is None:
            return None
        if self.pipeline.clock.ready:
            offset_ns = self.pipeline.clock.offset_ns(last_since_boot_ns)
        elif self.options.boot_utc_ns is not None:
            offset_ns = self.options.boot_utc_ns
        else:
            return None
        return float(completion_utc_ns - offset_ns)

    def revoke(self) -> None:
        """Withdraw the grant: publish the revocation, serve it beside the grant (so that a vehicle which
        was away learns of both and refuses the grant), answer no more clock probes, send no more."""
        with self._lock:
            self._check_open()
            self._revoked = True
            self._revocation = create_revocation(self.device_key, self.grant, now_utc_ns=self.options.now_utc_ns())
            self._history.clear()
            self._grant_publisher.put(self._revocation)

    # -- internals ----------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the PhoneSender is closed")
        if not self._started:
            raise RuntimeError("the PhoneSender is not started: call start(), use PhoneSender.create(options) or `with`")

    def _send_runs(self, runs: list[UniformImuSeries]) -> int:
        sent = 0
        for run in runs:
            if not self._revoked:
                sent += self._publish(self._batcher.push(run))
            try:
                self.motion.push(run)
            except Exception:  # noqa: BLE001 - an app callback's failure must not stop the stream
                LOGGER.exception("on_motion callback raised")
        return sent

    def _publish(self, batches) -> int:
        sent = 0
        for batch in batches:
            payload = self._sealer.seal(batch).SerializeToString()
            self._imu_publisher.put(payload)
            self.stats.batches_sent += 1
            self.stats.payload_bytes_sent += len(payload)
            self.stats.last_sequence_sent = batch.sequence
            self._remember(batch.sequence, batch.first_sample_utc_ns, payload)
            sent += 1
        return sent

    def _remember(self, sequence: int, first_utc_ns: int, payload: bytes) -> None:
        self._history.append((sequence, first_utc_ns, payload))
        horizon = first_utc_ns - int(self.options.history_s * 1e9)
        while self._history and self._history[0][1] < horizon:
            self._history.popleft()

    # -- Zenoh callbacks (Zenoh's threads: never block, never raise) -----------------------------
    def wait_for_subscriber(self, timeout_s: float) -> bool:
        """Block until something subscribes to this grant's batches (or the timeout); True if so."""
        if not self._started:
            raise RuntimeError("the PhoneSender is not started: call start(), use PhoneSender.create(options) or `with`")
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self._imu_publisher.matching_status.matching:
                return True
            time.sleep(0.01)
        return self._imu_publisher.matching_status.matching

    def _on_grant_query(self, query: zenoh.Query) -> None:
        try:
            query.reply(self.grant_key, self._consent_message)
            if self._revocation is not None:
                query.reply(self.grant_key, self._revocation)
        except zenoh.ZError as error:
            LOGGER.debug("grant reply failed: %s", error)

    def history(self) -> list[bytes]:
        """The SealedBatch bytes the history queryable serves now, oldest first."""
        with self._lock:
            return [payload for _, _, payload in self._history]

    def _on_history_query(self, query: zenoh.Query) -> None:
        batches = self.history()
        try:
            for payload in batches:
                query.reply(self.imu_key, payload)
            self.stats.history_replies += 1
        except zenoh.ZError as error:
            LOGGER.debug("history reply failed: %s", error)

    def _on_clock_query(self, query: zenoh.Query) -> None:
        receive_utc_ns = self.options.now_utc_ns()
        if self._revoked:
            return
        payload = query.payload
        if payload is None or len(payload) > MAX_MESSAGE_BYTES:
            self.stats.rejections["clock_probe_malformed"] += 1
            return
        try:
            reply = answer_clock_probe(self.grant, payload.to_bytes(), receive_utc_ns, self.options.now_utc_ns())
        except ConsentError:
            self.stats.rejections["clock_probe_unsealed"] += 1
            return
        try:
            query.reply(self.clock_key, reply)
            self.stats.clock_replies += 1
        except zenoh.ZError as error:
            LOGGER.debug("clock reply failed: %s", error)

    def _on_match_sample(self, sample: zenoh.Sample) -> None:
        if len(sample.payload) > MAX_MESSAGE_BYTES:
            self.stats.rejections["match_too_large"] += 1
            return
        try:
            with self._lock:
                notice = MatchNotice.from_result(self._results.accept(sample.payload.to_bytes()))
        except MatchResultError as error:
            self.stats.rejections[f"match_{error}"] += 1
            return
        self.stats.matches_delivered += 1
        if self.options.on_match is not None:
            try:
                self.options.on_match(notice)
            except Exception:  # noqa: BLE001 - an app callback's failure must not kill Zenoh's thread
                LOGGER.exception("on_match callback raised")

    def _on_show_sample(self, sample: zenoh.Sample) -> None:
        payload = sample.payload
        with self._lock:
            if self._revoked:
                self.stats.show_rejections[ShowRejectReason.REVOKED] += 1
                return
            if len(payload) > MAX_MESSAGE_BYTES:
                self.stats.show_rejections[ShowRejectReason.MALFORMED] += 1
                return
            try:
                prompt = self._show_gate.accept(payload.to_bytes(), self.options.now_utc_ns())
            except ShowRequestRejected as rejected:
                self.stats.show_rejections[rejected.reason] += 1
                LOGGER.debug("show request refused: %s", rejected)
                return
            self._prompts.append(prompt)
            self.stats.prompts_shown += 1
        if self.options.on_show_request is not None:
            try:
                self.options.on_show_request(prompt)
            except Exception:  # noqa: BLE001 - an app callback's failure must not kill Zenoh's thread
                LOGGER.exception("on_show_request callback raised")
