"""``VehicleReceiver``: the thin Zenoh adapter around :class:`ReceiverCore`.

It owns one Zenoh session and the vehicle's keys. For every ride it follows it subscribes to the
ride's grants and phone liveliness (under the ride's tag, never its id), and to the sealed batches of
each grant it holds (so Zenoh never even delivers the batches of grants to other vehicles), declares
the vehicle's own liveliness token, fetches grants and batch history a late start missed, probes each
phone's clock, enforces retention, and puts sealed, signed MatchResults and ShowRequests.

No query ever waits on a peer: every get is asynchronous (its replies are handled on Zenoh's
threads as they come, and Zenoh ends it at its timeout), and there is at most one grant query per
ride, one history query and one unanswered clock probe per grant in flight at a time (an answered
probe may still wait out a silent peer's 1 s timeout beside the next one), so a silent or slow peer
delays nothing else and the number of pending queries is bounded by the rides and grants held.
Everything a peer sends goes through the core's checks; nothing a peer sends can stop it.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from shared_proto.zenoh_config import config_of
from rendezvous.v1 import booking_pb2, common_pb2, match_pb2
from shared_proto.booking import TicketError, booking_key_from_text
from shared_proto.contract import MAX_MESSAGE_BYTES
from shared_proto.grant_id import GrantId, InvalidGrantIdError
from shared_proto.show import seal_show_request
from shared_proto.keys import (
    check_id,
    clock_key,
    grant_key,
    imu_key,
    match_key,
    ride_wildcard,
    show_key,
    vehicle_alive_key,
)

from vehicle_sdk.imu_window import ENCODER_IMU_SAMPLES
from vehicle_sdk.receiver.batches import OpenedBatch
from vehicle_sdk.receiver.clock_offset import ClockOffset
from vehicle_sdk.receiver.core import (
    ClockProbeSent,
    CoreLimits,
    DeletionReason,
    ReceivedImuWindow,
    ReceiverCore,
    parse_key,
)
from vehicle_sdk.receiver.debug_recording import DebugRecorder
from vehicle_sdk.receiver.rejections import LOGGER, RejectionLog, RejectReason, Rejected
from vehicle_sdk.receiver.show_requests import DEFAULT_LEAD_NS, ShowSequences, build_show_request
from vehicle_sdk.receiver.tombstones import TombstoneStore
from vehicle_sdk.vehicle_keys import VehicleKeys

PresenceCallback = Callable[[str, GrantId, bool], None]
BookingKeyInput = str | booking_pb2.BookingPublicKey


def parse_booking_keys(keys: tuple[BookingKeyInput, ...]) -> tuple[booking_pb2.BookingPublicKey, ...]:
    """Booking public keys from their ``rdzv-booking-v1:`` text or messages; ``ValueError`` if none or bad."""
    if not keys:
        raise ValueError("give at least one booking key (rdzv-booking-v1:...): without one no rider can be trusted")
    try:
        return tuple(key if isinstance(key, booking_pb2.BookingPublicKey) else booking_key_from_text(key) for key in keys)
    except TicketError as error:
        raise ValueError(f"booking key: {error}") from error


@dataclass(frozen=True)
class VehicleReceiverOptions:
    """How a :class:`VehicleReceiver` connects and what it enforces.

    ``keys`` (or ``key_file``, written by ``python -m vehicle_sdk keygen``) is the vehicle's identity.
    ``booking_keys`` are the booking services whose ride tickets it trusts (at least one). ``rides``
    are followed from the start; more can be followed later. ``tombstones_file`` keeps the grants it
    deleted across restarts (revoked, expired, rendezvous complete), so none of them is accepted again
    (None: in memory only). ``mode`` is Zenoh's (peer, client, router); None keeps the config file's,
    or peer without a file. ``connect_endpoints`` / ``listen_endpoints`` are Zenoh locators
    (``tcp/127.0.0.1:7447``, ``tls/...``); ``zenoh_config_file`` is a full Zenoh JSON5 config (TLS,
    credentials) to start from. ``lease_ms`` bounds how long a vanished phone goes unnoticed.
    ``max_presence_per_ride`` bounds the phone liveliness tokens tracked per ride (more are counted
    as ``too_many_peers``). ``debug_recording_dir`` switches on the only IMU disk writes there are.
    """

    keys: VehicleKeys | None = None
    key_file: Path | None = None
    booking_keys: tuple[BookingKeyInput, ...] = ()
    rides: tuple[str, ...] = ()
    tombstones_file: Path | None = None
    mode: str | None = None
    connect_endpoints: tuple[str, ...] = ()
    listen_endpoints: tuple[str, ...] = ()
    zenoh_config_file: Path | None = None
    multicast_scouting: bool = False
    lease_ms: int = 2000
    limits: CoreLimits = field(default_factory=CoreLimits)
    clock_probe_interval_s: float = 1.0
    query_timeout_s: float = 2.0
    housekeeping_interval_s: float = 0.2
    max_presence_per_ride: int = 64
    debug_recording_dir: Path | None = None
    log_lines_per_second: float = 20.0
    on_batch: Callable[[str, GrantId, OpenedBatch], None] | None = None
    on_presence: PresenceCallback | None = None
    on_deleted: Callable[[str, GrantId, DeletionReason], None] | None = None
    now_utc_ns: Callable[[], int] = time.time_ns

    def __post_init__(self) -> None:
        if (self.keys is None) == (self.key_file is None):
            raise ValueError("give exactly one of keys and key_file")
        parse_booking_keys(self.booking_keys)
        for ride_id in self.rides:
            check_id(ride_id, "ride id")

    def zenoh_config(self) -> zenoh.Config:
        """The session's Zenoh config (the settings of ../shared/notes/zenoh.md over the file, if any)."""
        return config_of(self)


def _call_app(callback: Callable | None, *args: object) -> None:
    """Run an app callback on a Zenoh or worker thread; its failure is logged, never raised there."""
    if callback is None:
        return
    try:
        callback(*args)
    except Exception:  # noqa: BLE001 - an app bug must not stop the receiver
        LOGGER.exception('{"event": "callback_error", "callback": "%s"}', getattr(callback, "__name__", "?"))


@dataclass
class _RideHandles:
    subscribers: list
    token: object
    # Grant hex of each phone whose liveliness token is up -> True; gone -> UTC ns it left.
    presence: dict[str, bool | int] = field(default_factory=dict)
    # Grant hex -> the subscriber to that grant's batches (held grants only).
    batch_subscribers: dict[str, object] = field(default_factory=dict)
    # The ride's grant query: in flight, and asked for again while in flight.
    grant_query_in_flight: bool = False
    grant_query_again: bool = False


class VehicleReceiver:
    """A vehicle's receiving end. Use as a context manager, or call :meth:`close`."""

    def __init__(self, options: VehicleReceiverOptions) -> None:
        self.options = options
        self.keys = options.keys or VehicleKeys.load(options.key_file)
        self._recorder = DebugRecorder(options.debug_recording_dir) if options.debug_recording_dir else None
        self._tombstones = TombstoneStore.open(Path(options.tombstones_file)) if options.tombstones_file else None
        self.core = ReceiverCore(
            self.keys,
            parse_booking_keys(options.booking_keys),
            options.limits,
            RejectionLog(LOGGER, options.log_lines_per_second),
            on_deleted=self._deleted,
            on_batch=self._batch,
            tombstones=self._tombstones,
        )
        self._rides: dict[str, _RideHandles] = {}
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._probe_ids = itertools.count(1)
        self._show_sequences = ShowSequences()
        # Queries in flight by what they are for, ("history" | "clock", ride_id, grant_hex) -> their claim.
        self._in_flight: dict[tuple[str, str, str], object] = {}
        self._session = zenoh.open(options.zenoh_config())
        self._worker = threading.Thread(target=self._work, name="vehicle-receiver", daemon=True)
        self._worker.start()
        for ride_id in options.rides:
            self.follow(ride_id)

    # -- lifecycle ----------------------------------------------------------------------------
    def __enter__(self) -> VehicleReceiver:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the worker, undeclare everything and close the session (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._worker.join(timeout=5)
        with self._lock:
            for ride_id in list(self._rides):
                self._undeclare(ride_id)
        self._session.close()
        if self._tombstones is not None:
            self._tombstones.close()

    # -- rides --------------------------------------------------------------------------------
    def follow(self, ride_id: str) -> None:
        """Start receiving for ``ride_id`` (from the booking): grants, batches, liveliness, clock."""
        check_id(ride_id, "ride id")
        # The core first, outside this adapter's lock: the core calls back into the adapter (deletions)
        # while holding its own lock, so the two are only ever taken in that order.
        self.core.follow(ride_id)
        with self._lock:
            if ride_id in self._rides:
                return
            session = self._session
            handles = _RideHandles(
                subscribers=[session.declare_subscriber(ride_wildcard(ride_id, "grant"), self._on_grant_sample)],
                token=session.liveliness().declare_token(vehicle_alive_key(ride_id, self.keys.vehicle_id)),
            )
            self._rides[ride_id] = handles
            handles.subscribers.append(
                session.liveliness().declare_subscriber(
                    ride_wildcard(ride_id, "alive"), self._on_alive_sample, history=True
                )
            )
        self._query_grants(ride_id)

    def unfollow(self, ride_id: str) -> None:
        """Stop receiving for ``ride_id`` and delete everything held for it."""
        with self._lock:
            if ride_id in self._rides:
                self._undeclare(ride_id)
        self.core.unfollow(ride_id)

    def _undeclare(self, ride_id: str) -> None:
        handles = self._rides.pop(ride_id)
        for entity in (*handles.subscribers, *handles.batch_subscribers.values(), handles.token):
            entity.undeclare()

    # -- Zenoh callbacks (Zenoh's threads: no blocking) ------------------------------------------
    def _ride_of(self, key: str, kind: str) -> tuple[str, str] | None:
        """(ride id, item) of a key of ``kind`` on a followed ride, else None."""
        parsed = parse_key(key)
        if parsed is None or parsed.kind != kind:
            return None
        ride_id = self.core.ride_for_tag(parsed.ride_tag)
        return None if ride_id is None else (ride_id, parsed.item)

    def _on_grant_sample(self, sample: zenoh.Sample) -> None:
        self._consent(str(sample.key_expr), sample.payload)

    def _payload(self, payload: zenoh.ZBytes, ride_id: str, kind: str) -> bytes | None:
        """The payload's bytes, or None (counted) when it is over the limit: never copied whole."""
        size = len(payload)
        if size > MAX_MESSAGE_BYTES:
            self.core.rejections.record(Rejected(RejectReason.OVERSIZED, f"{size} bytes"), ride_id=ride_id, kind=kind)
            return None
        return payload.to_bytes()

    def _consent(self, key: str, payload: zenoh.ZBytes) -> None:
        found = self._ride_of(key, "grant")
        if found is None:
            return
        ride_id, grant_hex = found
        data = self._payload(payload, ride_id, "grant")
        if data is None:
            return
        outcome = self.core.handle_consent(ride_id, grant_hex, data, self.options.now_utc_ns())
        if outcome == "granted":
            LOGGER.info('{"event": "granted", "ride_id": "%s", "grant": "%s"}', ride_id, grant_hex)
            self._start_history(ride_id, grant_hex)
        elif outcome == "revoked":
            LOGGER.info('{"event": "revoked", "ride_id": "%s", "grant": "%s"}', ride_id, grant_hex)

    def _on_imu_sample(self, sample: zenoh.Sample) -> None:
        self._imu(str(sample.key_expr), sample.payload, from_history=False)

    def _imu(self, key: str, payload: zenoh.ZBytes, from_history: bool) -> None:
        found = self._ride_of(key, "imu")
        if found is None:
            return
        ride_id, grant_hex = found
        data = self._payload(payload, ride_id, "imu")
        if data is not None:
            self.core.handle_batch(ride_id, grant_hex, data, self.options.now_utc_ns(), from_history=from_history)

    def _on_alive_sample(self, sample: zenoh.Sample) -> None:
        found = self._ride_of(str(sample.key_expr), "alive")
        if found is None:
            return
        ride_id, grant_hex = found
        try:
            grant_id = GrantId.from_hex(grant_hex)
        except InvalidGrantIdError:
            return  # a vehicle's token (alive/v{tag}) or junk
        held_grants = {grant.grant_id.hex() for grant in self.core.grants(ride_id)}  # before this adapter's lock
        held = grant_hex in held_grants
        present = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            handles = self._rides.get(ride_id)
            if handles is None:
                return
            if grant_hex not in handles.presence and len(handles.presence) >= self.options.max_presence_per_ride:
                self._make_room(ride_id, handles, grant_hex, held_grants)
            handles.presence[grant_hex] = True if present else self.options.now_utc_ns()
        LOGGER.info(
            '{"event": "%s", "ride_id": "%s", "grant": "%s"}',
            "phone_present" if present else "phone_gone",
            ride_id,
            grant_hex,
        )
        if not present:
            self.core.reset_clock(ride_id, grant_id)
        elif held:
            # A phone that comes back may have published history while the link was down.
            self._start_history(ride_id, grant_hex)
        elif not self.core.is_known(ride_id, grant_hex):
            self._query_grants(ride_id)
        _call_app(self.options.on_presence, ride_id, grant_id, present)

    def _make_room(self, ride_id: str, handles: _RideHandles, grant_hex: str, held_grants: set[str]) -> None:
        """Keep the presence table within its bound: drop phones that left, then the oldest token of a grant
        not held (tokens are anyone's to declare, so unknown ones must not crowd out a real phone)."""
        for other, state in list(handles.presence.items()):
            if state is not True:
                del handles.presence[other]
        if len(handles.presence) < self.options.max_presence_per_ride:
            return
        unheld = next((other for other in handles.presence if other not in held_grants), None)
        if unheld is not None:
            del handles.presence[unheld]
        self.core.rejections.record(
            Rejected(RejectReason.TOO_MANY_PEERS, f"{len(handles.presence)} phones tracked"),
            ride_id=ride_id, kind="alive", item=unheld or grant_hex,
        )

    # -- queries (asynchronous: replies on Zenoh's threads, ended by Zenoh's timeout) -------------
    def _get(self, key: str, on_reply: Callable[[zenoh.Reply], None], on_done: Callable[[], None],
             payload: bytes | None = None, timeout_s: float | None = None) -> bool:
        """Send a get whose replies go to ``on_reply``; ``on_done`` runs when it ends. False if it could not start."""
        # No consolidation: the history queryable answers one reply per batch on the same key, and
        # Zenoh's default would keep only the last of them.
        try:
            self._session.get(
                key,
                zenoh.handlers.Callback(on_reply, on_done),
                payload=payload,
                timeout=self.options.query_timeout_s if timeout_s is None else timeout_s,
                consolidation=zenoh.ConsolidationMode.NONE,
            )
        except zenoh.ZError as error:
            if not self._stop.is_set():
                LOGGER.warning('{"event": "zenoh_error", "detail": "%s"}', error)
            on_done()
            return False
        return True

    def _query_grants(self, ride_id: str) -> None:
        """Ask the ride's grant queryables once; a request while one is in flight runs once after it."""
        with self._lock:
            handles = self._rides.get(ride_id)
            if handles is None or self._stop.is_set():
                return
            if handles.grant_query_in_flight:
                handles.grant_query_again = True
                return
            handles.grant_query_in_flight = True

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                self._consent(str(reply.ok.key_expr), reply.ok.payload)

        def on_done() -> None:
            with self._lock:
                again = handles.grant_query_again
                handles.grant_query_in_flight = handles.grant_query_again = False
            if again:
                self._query_grants(ride_id)

        self._get(ride_wildcard(ride_id, "grant"), on_reply, on_done)

    def _claim(self, kind: str, ride_id: str, grant_hex: str) -> Callable[[], None] | None:
        """Mark a per-grant query in flight; its release, or None if one is in flight already.

        The release frees the slot only while this claim still holds it (a probe answered early frees its
        slot, and the next probe's claim must not be freed by the first probe's late end)."""
        slot = (kind, ride_id, grant_hex)
        token = object()
        with self._lock:
            if slot in self._in_flight:
                return None
            self._in_flight[slot] = token

        def release() -> None:
            with self._lock:
                if self._in_flight.get(slot) is token:
                    del self._in_flight[slot]

        return release

    def _start_history(self, ride_id: str, grant_hex: str) -> None:
        """Subscribe to a held grant's batches, then ask its phone for the history a late start missed."""
        self._subscribe_batches(ride_id, grant_hex)
        release = self._claim("history", ride_id, grant_hex)
        if release is None:
            return

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                self._imu(str(reply.ok.key_expr), reply.ok.payload, from_history=True)

        self._get(imu_key(ride_id, GrantId.from_hex(grant_hex)), on_reply, release)

    def _subscribe_batches(self, ride_id: str, grant_hex: str) -> None:
        if not self._holds(ride_id, grant_hex):
            return
        with self._lock:
            handles = self._rides.get(ride_id)
            if handles is not None and grant_hex not in handles.batch_subscribers:
                handles.batch_subscribers[grant_hex] = self._session.declare_subscriber(
                    imu_key(ride_id, GrantId.from_hex(grant_hex)), self._on_imu_sample
                )
        if not self._holds(ride_id, grant_hex):
            # Deleted meanwhile (its deletion may have run before the subscriber was there to undeclare).
            with self._lock:
                handles = self._rides.get(ride_id)
                subscriber = handles.batch_subscribers.pop(grant_hex, None) if handles is not None else None
            if subscriber is not None:
                subscriber.undeclare()

    def _probe_clock(self, ride_id: str, grant_id: bytes) -> None:
        grant_hex = grant_id.hex()
        release = self._claim("clock", ride_id, grant_hex)
        if release is None:
            return
        made = self.core.clock_probe(ride_id, grant_hex, next(self._probe_ids), self.options.now_utc_ns())
        if made is None:
            release()
            return
        payload, sent = made

        def on_reply(reply: zenoh.Reply) -> None:
            # The phone's answer frees the slot at once: a silent peer on the key must not slow the probes.
            if reply.ok is not None and self._clock_reply(reply.ok.payload, sent):
                release()

        self._get(clock_key(ride_id, grant_id), on_reply, release, payload=payload, timeout_s=1.0)

    def _clock_reply(self, payload: zenoh.ZBytes, sent: ClockProbeSent) -> bool:
        """Hand one reply to the core; True if it was the phone's valid answer."""
        received_utc_ns = self.options.now_utc_ns()
        data = self._payload(payload, sent.ride_id, "clock")
        return data is not None and self.core.handle_clock_reply(data, sent, received_utc_ns)

    # -- worker: clock probes, retention --------------------------------------------------------
    def _work(self) -> None:
        next_probe_s = time.monotonic()
        while not self._stop.wait(max(0.0, min(self.options.housekeeping_interval_s, next_probe_s - time.monotonic()))):
            try:
                if time.monotonic() >= next_probe_s:
                    next_probe_s = time.monotonic() + self.options.clock_probe_interval_s
                    for ride_id in self.rides():
                        for grant in self.core.grants(ride_id):
                            self._probe_clock(ride_id, grant.grant_id)
                self.core.enforce_retention(self.options.now_utc_ns())
            except zenoh.ZError as error:
                if not self._stop.is_set():
                    LOGGER.warning('{"event": "zenoh_error", "detail": "%s"}', error)
            except Exception:  # noqa: BLE001 - the worker outlives any bug; retention must keep running
                LOGGER.exception('{"event": "worker_error"}')

    # -- core hooks ---------------------------------------------------------------------------
    def _batch(self, ride_id: str, grant_id: bytes, batch: OpenedBatch) -> None:
        if self._recorder is not None:
            try:
                self._recorder.record(ride_id, grant_id, batch)
            except OSError:
                LOGGER.exception('{"event": "debug_recording_failed", "grant": "%s"}', grant_id.hex())
        _call_app(self.options.on_batch, ride_id, GrantId(grant_id), batch)

    def _deleted(self, ride_id: str, grant_id: bytes, reason: DeletionReason) -> None:
        LOGGER.info('{"event": "deleted", "ride_id": "%s", "grant": "%s", "reason": "%s"}', ride_id, grant_id.hex(), reason.value)
        if self._recorder is not None:
            self._recorder.delete(ride_id, grant_id)
        with self._lock:
            handles = self._rides.get(ride_id)
            subscriber = handles.batch_subscribers.pop(grant_id.hex(), None) if handles is not None else None
        if subscriber is not None:
            subscriber.undeclare()
        _call_app(self.options.on_deleted, ride_id, GrantId(grant_id), reason)

    # -- what the matcher and the app use -----------------------------------------------------
    def _holds(self, ride_id: str, grant_hex: str) -> bool:
        return any(grant.grant_id.hex() == grant_hex for grant in self.core.grants(ride_id))

    def rides(self) -> list[str]:
        """The rides followed."""
        with self._lock:
            return list(self._rides)

    def grants(self, ride_id: str | None = None) -> list[GrantId]:
        """Ids of the grants held (valid, not revoked, not expired)."""
        return [GrantId(grant.grant_id) for grant in self.core.grants(ride_id)]

    def phone_present(self, ride_id: str, grant_id: GrantId | bytes) -> bool:
        """Whether the phone of ``grant_id`` currently holds its liveliness token."""
        with self._lock:
            handles = self._rides.get(ride_id)
            return handles is not None and handles.presence.get(grant_id.hex()) is True

    def pending_queries(self) -> int:
        """Gets in flight now (grant queries, history, clock probes): bounded by the rides and grants held."""
        with self._lock:
            return len(self._in_flight) + sum(h.grant_query_in_flight for h in self._rides.values())

    def clock_offset(self, ride_id: str, grant_id: GrantId | bytes) -> ClockOffset | None:
        """The phone-minus-vehicle clock offset of a grant's phone, with its uncertainty; None before the first probe."""
        return self.core.clock_offset(ride_id, grant_id)

    def imu_window(
        self, ride_id: str, grant_id: GrantId | bytes, t0_utc_ns: int, t1_utc_ns: int, n_samples: int = ENCODER_IMU_SAMPLES
    ) -> ReceivedImuWindow | None:
        """The grant's IMU over [t0, t1] on the vehicle's clock (camera frame stamps), resampled; gaps reported."""
        return self.core.imu_window(ride_id, grant_id, t0_utc_ns, t1_utc_ns, n_samples)

    def rejection_counts(self) -> dict[str, int]:
        """How many messages were refused, by reason."""
        return self.core.rejections.counts()

    def publish_result(
        self,
        ride_id: str,
        grant_id: GrantId | bytes,
        decision: int,
        *,
        track_id: int = 0,
        box: common_pb2.Box | None = None,
        confidence: float = 0.0,
        window_start_utc_ns: int | None = None,
        window_end_utc_ns: int | None = None,
        final: bool = False,
    ) -> match_pb2.MatchResult:
        """Sign, seal and put a MatchResult on ``match/{grant_id}``; returns the result as sent.

        ``decision`` is a ``rendezvous.v1.Decision``; the window (vehicle clock, UTC ns) defaults to now, as
        the phone refuses a result whose window lies outside its grant. ``final=True`` marks the rendezvous decided: the
        grant's IMU is deleted ``limits.retain_after_final_match_ns`` later. Raises KeyError when the
        grant is not held (revoked, expired or never granted): no result about it may go out.
        """
        grant_id = bytes(GrantId.of(grant_id))
        with self._lock:
            if ride_id not in self._rides:
                raise KeyError(f"ride {ride_id} is not followed")
        now_utc_ns = self.options.now_utc_ns()
        result = match_pb2.MatchResult(
            ride_id=ride_id,
            grant_id=grant_id,
            decision=decision,
            track_id=track_id,
            box=box,
            confidence=confidence,
            window_start_utc_ns=now_utc_ns if window_start_utc_ns is None else window_start_utc_ns,
            window_end_utc_ns=now_utc_ns if window_end_utc_ns is None else window_end_utc_ns,
        )
        completed, payload = self.core.next_result(result, now_utc_ns, final)
        self._session.put(match_key(ride_id, grant_id), payload, congestion_control=zenoh.CongestionControl.BLOCK)
        return completed

    def send_show_request(
        self,
        ride_id: str,
        grant_id: GrantId | bytes,
        beat_offsets_ms,
        kind: int = match_pb2.GESTURE_KIND_RAISE,
        *,
        start_utc_ns: int | None = None,
        deadline_utc_ns: int | None = None,
    ) -> match_pb2.ShowRequest:
        """Ask the grant's phone to prompt a gesture: sign, seal and put a ShowRequest on ``show/{grant_id}``;
        returns the request as sent (its nonce, sequence, start and deadline).

        ``beat_offsets_ms``: the rhythm, ms after the start, the first 0 (``vehicle_sdk.gesture.random_rhythm``);
        ``kind`` a ``rendezvous.v1.GestureKind``. The start (vehicle clock, UTC ns) defaults to now plus
        ``DEFAULT_LEAD_NS``, the deadline to the last beat plus ``ANSWER_ALLOWANCE_NS``. The phone prompts its
        rider at most once every few seconds (10 s by default) and drops the requests in between. Raises KeyError
        when the grant is not held (no request may go to a phone whose grant is gone), ``ValueError`` for a
        rhythm the protocol does not allow.
        """
        grant_id = bytes(GrantId.of(grant_id))
        grants = self.core.grants(ride_id)
        grant = next((held for held in grants if held.grant_id == grant_id), None)
        if grant is None:
            raise KeyError(f"grant {grant_id.hex()} of ride {ride_id} is not held")
        self._show_sequences.forget_except({(held.ride_id, held.grant_id) for held in self.core.grants()})
        now_utc_ns = self.options.now_utc_ns()
        request = build_show_request(
            ride_id,
            grant_id,
            self.keys.vehicle_id,
            beat_offsets_ms,
            kind,
            start_utc_ns=now_utc_ns + DEFAULT_LEAD_NS if start_utc_ns is None else start_utc_ns,
            deadline_utc_ns=deadline_utc_ns,
            sequence=self._show_sequences.next(ride_id, grant_id, now_utc_ns),
        )
        payload = seal_show_request(request, self.keys.signing_private_key, grant.batch_key)
        self._session.put(show_key(ride_id, grant_id), payload, congestion_control=zenoh.CongestionControl.BLOCK)
        return request
