"""``VehicleReceiver``: the thin Zenoh adapter around :class:`ReceiverCore`.

It owns one Zenoh session and the vehicle's keys. For every ride it follows it subscribes to the
ride's grants and phone liveliness, and to the sealed batches of each grant it holds (so Zenoh never
even delivers the batches of grants to other vehicles), declares the vehicle's own liveliness token,
fetches grants and batch history a late start missed, probes the phone's clock, enforces retention,
and publishes signed MatchResults. Everything a peer sends goes through the core's checks; nothing a
peer sends can stop it.
"""

from __future__ import annotations

import itertools
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from phone_sdk.zenoh_config import session_config
from rendezvous.v1 import clock_pb2, common_pb2, match_pb2
from shared_proto.contract import MAX_MESSAGE_BYTES
from shared_proto.keys import alive_key, check_id, clock_key, grant_key, imu_key, match_key, ride_wildcard

from vehicle_sdk.imu_window import WINDOW_SAMPLES
from vehicle_sdk.receiver.batches import OpenedBatch
from vehicle_sdk.receiver.clock_offset import ClockOffset
from vehicle_sdk.receiver.core import CoreLimits, DeletionReason, ReceivedImuWindow, ReceiverCore, parse_key
from vehicle_sdk.receiver.debug_recording import DebugRecorder
from vehicle_sdk.receiver.rejections import LOGGER, RejectionLog, RejectReason, Rejected
from vehicle_sdk.receiver.results import sign_match_result
from vehicle_sdk.vehicle_keys import VehicleKeys

PresenceCallback = Callable[[str, str, bool], None]


@dataclass(frozen=True)
class VehicleReceiverOptions:
    """How a :class:`VehicleReceiver` connects and what it enforces.

    ``keys`` (or ``key_file``, written by ``python -m vehicle_sdk keygen``) is the vehicle's identity.
    ``rides`` are followed from the start; more can be followed later. ``mode`` is Zenoh's (peer,
    client, router); None keeps the config file's, or peer without a file. ``connect_endpoints`` /
    ``listen_endpoints`` are Zenoh locators (``tcp/127.0.0.1:7447``, ``tls/...``); ``zenoh_config_file``
    is a full Zenoh JSON5 config (TLS, credentials) to start from. ``lease_ms`` bounds how long a
    vanished phone goes unnoticed. ``debug_recording_dir`` switches on the only disk writes there are.
    """

    keys: VehicleKeys | None = None
    key_file: Path | None = None
    rides: tuple[str, ...] = ()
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
    debug_recording_dir: Path | None = None
    log_lines_per_second: float = 20.0
    on_batch: Callable[[str, bytes, OpenedBatch], None] | None = None
    on_presence: PresenceCallback | None = None
    on_deleted: Callable[[str, bytes, DeletionReason], None] | None = None
    now_utc_ns: Callable[[], int] = time.time_ns

    def __post_init__(self) -> None:
        if (self.keys is None) == (self.key_file is None):
            raise ValueError("give exactly one of keys and key_file")
        for ride_id in self.rides:
            check_id(ride_id, "ride id")

    def zenoh_config(self) -> zenoh.Config:
        """The session's Zenoh config (the settings of ../shared/notes/zenoh.md over the file, if any)."""
        return session_config(
            mode=self.mode,
            listen=self.listen_endpoints,
            connect=self.connect_endpoints,
            lease_ms=self.lease_ms,
            multicast_scouting=self.multicast_scouting,
            config_file=self.zenoh_config_file,
        )


def _call_app(callback: Callable | None, *args: object) -> None:
    """Run an app callback on a Zenoh or worker thread; its failure is logged, never raised there."""
    if callback is None:
        return
    try:
        callback(*args)
    except Exception:  # noqa: BLE001 - an app bug must not stop the receiver
        LOGGER.exception('{"event": "callback_error", "callback": "%s"}', getattr(callback, "__name__", "?"))


def _is_grant_hex(text: str) -> bool:
    return len(text) == 32 and all(c in "0123456789abcdef" for c in text)


@dataclass
class _RideHandles:
    subscribers: list
    token: object
    match_publisher: object
    # Grant hex of each phone whose liveliness token is up -> True; gone -> UTC ns it left.
    presence: dict[str, bool | int] = field(default_factory=dict)
    # Grant hex -> the subscriber to that grant's batches (held grants only).
    batch_subscribers: dict[str, object] = field(default_factory=dict)


class VehicleReceiver:
    """A vehicle's receiving end. Use as a context manager, or call :meth:`close`."""

    def __init__(self, options: VehicleReceiverOptions) -> None:
        self.options = options
        self.keys = options.keys or VehicleKeys.load(options.key_file)
        self._recorder = DebugRecorder(options.debug_recording_dir) if options.debug_recording_dir else None
        self.core = ReceiverCore(
            self.keys,
            options.limits,
            RejectionLog(LOGGER, options.log_lines_per_second),
            on_deleted=self._deleted,
            on_batch=self._batch,
        )
        self._rides: dict[str, _RideHandles] = {}
        self._lock = threading.RLock()
        self._tasks: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = threading.Event()
        self._probe_ids = itertools.count(1)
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
        self._tasks.put(None)
        self._worker.join(timeout=5)
        with self._lock:
            for ride_id in list(self._rides):
                self._undeclare(ride_id)
        self._session.close()

    # -- rides --------------------------------------------------------------------------------
    def follow(self, ride_id: str) -> None:
        """Start receiving for ``ride_id`` (from the booking): grants, batches, liveliness, clock."""
        check_id(ride_id, "ride id")
        with self._lock:
            if ride_id in self._rides:
                return
            self.core.follow(ride_id)
            session = self._session
            subscribers = [
                session.declare_subscriber(ride_wildcard(ride_id, "grant"), self._on_grant_sample),
            ]
            handles = _RideHandles(
                subscribers=subscribers,
                token=session.liveliness().declare_token(alive_key(ride_id, self.keys.vehicle_id)),
                match_publisher=session.declare_publisher(
                    match_key(ride_id, self.keys.vehicle_id), congestion_control=zenoh.CongestionControl.BLOCK
                ),
            )
            self._rides[ride_id] = handles
            subscribers.append(
                session.liveliness().declare_subscriber(
                    ride_wildcard(ride_id, "alive"), self._on_alive_sample, history=True
                )
            )
        self._tasks.put(("grants", ride_id, None))

    def unfollow(self, ride_id: str) -> None:
        """Stop receiving for ``ride_id`` and delete everything held for it."""
        with self._lock:
            if ride_id in self._rides:
                self._undeclare(ride_id)
        self.core.unfollow(ride_id)

    def _undeclare(self, ride_id: str) -> None:
        handles = self._rides.pop(ride_id)
        for entity in (*handles.subscribers, *handles.batch_subscribers.values(), handles.token, handles.match_publisher):
            entity.undeclare()

    # -- Zenoh callbacks (Zenoh's threads: no blocking, no gets) ---------------------------------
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
        parsed = parse_key(key)
        if parsed is None or parsed.kind != "grant":
            return
        data = self._payload(payload, parsed.ride_id, "grant")
        if data is None:
            return
        outcome = self.core.handle_consent(parsed.ride_id, parsed.item, data, self.options.now_utc_ns())
        if outcome == "granted":
            LOGGER.info('{"event": "granted", "ride_id": "%s", "grant": "%s"}', parsed.ride_id, parsed.item)
            self._tasks.put(("history", parsed.ride_id, parsed.item))
        elif outcome == "revoked":
            LOGGER.info('{"event": "revoked", "ride_id": "%s", "grant": "%s"}', parsed.ride_id, parsed.item)

    def _on_imu_sample(self, sample: zenoh.Sample) -> None:
        self._imu(str(sample.key_expr), sample.payload, from_history=False)

    def _imu(self, key: str, payload: zenoh.ZBytes, from_history: bool) -> None:
        parsed = parse_key(key)
        if parsed is None or parsed.kind != "imu":
            return
        data = self._payload(payload, parsed.ride_id, "imu")
        if data is not None:
            self.core.handle_batch(parsed.ride_id, parsed.item, data, self.options.now_utc_ns(), from_history=from_history)

    def _on_alive_sample(self, sample: zenoh.Sample) -> None:
        parsed = parse_key(str(sample.key_expr))
        if parsed is None or not _is_grant_hex(parsed.item):
            return  # vehicles' tokens (this one's included) name no grant
        present = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            handles = self._rides.get(parsed.ride_id)
            if handles is None:
                return
            handles.presence[parsed.item] = True if present else self.options.now_utc_ns()
        LOGGER.info(
            '{"event": "%s", "ride_id": "%s", "grant": "%s"}',
            "phone_present" if present else "phone_gone",
            parsed.ride_id,
            parsed.item,
        )
        if not present:
            self.core.reset_clock(parsed.ride_id)
        if present:
            # A phone that (re)appears may carry a grant this vehicle has not seen, and history
            # published while the link was down.
            self._tasks.put(("grant", parsed.ride_id, parsed.item))
        _call_app(self.options.on_presence, parsed.ride_id, parsed.item, present)

    # -- worker: queries, clock probes, retention ---------------------------------------------
    def _work(self) -> None:
        next_probe_s = time.monotonic()
        while not self._stop.is_set():
            timeout_s = max(0.0, min(self.options.housekeeping_interval_s, next_probe_s - time.monotonic()))
            try:
                task = self._tasks.get(timeout=timeout_s)
            except queue.Empty:
                task = ()
            try:
                if task:
                    self._run_task(*task)
                if time.monotonic() >= next_probe_s:
                    next_probe_s = time.monotonic() + self.options.clock_probe_interval_s
                    for ride_id in self.rides():
                        if self.core.grants(ride_id):
                            self._probe_clock(ride_id)
                self.core.enforce_retention(self.options.now_utc_ns())
            except zenoh.ZError as error:
                if not self._stop.is_set():
                    LOGGER.warning('{"event": "zenoh_error", "detail": "%s"}', error)
            except Exception:  # noqa: BLE001 - the worker outlives any bug; retention must keep running
                LOGGER.exception('{"event": "worker_error"}')

    def _run_task(self, kind: str, ride_id: str, grant_hex: str | None) -> None:
        if ride_id not in self.rides():
            return
        if grant_hex is not None and not _is_grant_hex(grant_hex):
            return  # a liveliness token that names no grant: nothing to fetch
        if kind == "grants":
            self._query(ride_wildcard(ride_id, "grant"), self._consent)
        elif kind == "grant":
            if any(g.grant_id.hex() == grant_hex for g in self.core.grants(ride_id)):
                self._tasks.put(("history", ride_id, grant_hex))
            elif not self.core.is_known(ride_id, grant_hex):
                self._query(grant_key(ride_id, bytes.fromhex(grant_hex)), self._consent)
        elif kind == "unsubscribe":
            with self._lock:
                subscriber = self._rides[ride_id].batch_subscribers.pop(grant_hex, None)
            if subscriber is not None:
                subscriber.undeclare()
        elif kind == "history":
            # Subscribe first, then ask for the history: nothing published in between is missed.
            self._subscribe_batches(ride_id, grant_hex)
            self._query(
                imu_key(ride_id, bytes.fromhex(grant_hex)),
                lambda key, payload: self._imu(key, payload, from_history=True),
            )

    def _subscribe_batches(self, ride_id: str, grant_hex: str) -> None:
        if not any(grant.grant_id.hex() == grant_hex for grant in self.core.grants(ride_id)):
            return
        with self._lock:
            handles = self._rides[ride_id]
            if grant_hex not in handles.batch_subscribers:
                handles.batch_subscribers[grant_hex] = self._session.declare_subscriber(
                    imu_key(ride_id, bytes.fromhex(grant_hex)), self._on_imu_sample
                )

    def _query(self, key: str, handle: Callable[[str, zenoh.ZBytes], None], payload: bytes | None = None) -> None:
        # No consolidation: the history queryable answers one reply per batch on the same key, and
        # Zenoh's default would keep only the last of them.
        replies = self._session.get(
            key, payload=payload, timeout=self.options.query_timeout_s, consolidation=zenoh.ConsolidationMode.NONE
        )
        for reply in replies:
            if reply.ok is not None:
                handle(str(reply.ok.key_expr), reply.ok.payload)

    def _probe_clock(self, ride_id: str) -> None:
        probe = clock_pb2.ClockProbe(probe_id=next(self._probe_ids), vehicle_send_utc_ns=self.options.now_utc_ns())
        replies = self._session.get(
            clock_key(ride_id, self.keys.vehicle_id), payload=probe.SerializeToString(), timeout=1.0
        )
        for reply in replies:
            if reply.ok is not None:
                received_utc_ns = self.options.now_utc_ns()
                data = self._payload(reply.ok.payload, ride_id, "clock")
                if data is not None:
                    self.core.handle_clock_reply(ride_id, data, probe, received_utc_ns)

    # -- core hooks ---------------------------------------------------------------------------
    def _batch(self, ride_id: str, grant_id: bytes, batch: OpenedBatch) -> None:
        if self._recorder is not None:
            self._recorder.record(ride_id, grant_id, batch)
        _call_app(self.options.on_batch, ride_id, grant_id, batch)

    def _deleted(self, ride_id: str, grant_id: bytes, reason: DeletionReason) -> None:
        LOGGER.info('{"event": "deleted", "ride_id": "%s", "grant": "%s", "reason": "%s"}', ride_id, grant_id.hex(), reason.value)
        if self._recorder is not None:
            self._recorder.delete(ride_id, grant_id)
        self._tasks.put(("unsubscribe", ride_id, grant_id.hex()))
        _call_app(self.options.on_deleted, ride_id, grant_id, reason)

    # -- what the matcher and the app use -----------------------------------------------------
    def rides(self) -> list[str]:
        """The rides followed."""
        with self._lock:
            return list(self._rides)

    def grants(self, ride_id: str | None = None) -> list[bytes]:
        """Ids of the grants held (valid, not revoked, not expired)."""
        return [grant.grant_id for grant in self.core.grants(ride_id)]

    def phone_present(self, ride_id: str, grant_id: bytes) -> bool:
        """Whether the phone of ``grant_id`` currently holds its liveliness token."""
        with self._lock:
            handles = self._rides.get(ride_id)
            return handles is not None and handles.presence.get(grant_id.hex()) is True

    def clock_offset(self, ride_id: str) -> ClockOffset | None:
        """The phone-minus-vehicle clock offset of a ride, with its uncertainty; None before the first probe."""
        return self.core.clock_offset(ride_id)

    def imu_window(
        self, ride_id: str, grant_id: bytes, t0_utc_ns: int, t1_utc_ns: int, n_samples: int = WINDOW_SAMPLES
    ) -> ReceivedImuWindow | None:
        """The grant's IMU over [t0, t1] on the vehicle's clock (camera frame stamps), resampled; gaps reported."""
        return self.core.imu_window(ride_id, grant_id, t0_utc_ns, t1_utc_ns, n_samples)

    def rejection_counts(self) -> dict[str, int]:
        """How many messages were refused, by reason."""
        return self.core.rejections.counts()

    def publish_result(
        self,
        ride_id: str,
        grant_id: bytes,
        decision: int,
        *,
        track_id: int = 0,
        box: common_pb2.Box | None = None,
        confidence: float = 0.0,
        window_start_utc_ns: int = 0,
        window_end_utc_ns: int = 0,
        final: bool = False,
    ) -> match_pb2.MatchResult:
        """Sign and publish a MatchResult on ``match/{vehicle_id}``; returns the result as sent.

        ``decision`` is a ``rendezvous.v1.Decision``. ``final=True`` marks the rendezvous decided: the
        grant's IMU is deleted ``limits.retain_after_final_match_ns`` later. Raises KeyError when the
        grant is not held (revoked, expired or never granted): no result about it may go out.
        """
        result = match_pb2.MatchResult(
            ride_id=ride_id,
            grant_id=grant_id,
            decision=decision,
            track_id=track_id,
            box=box,
            confidence=confidence,
            window_start_utc_ns=window_start_utc_ns,
            window_end_utc_ns=window_end_utc_ns,
        )
        completed = self.core.next_result(result, self.options.now_utc_ns(), final)
        with self._lock:
            handles = self._rides.get(ride_id)
            if handles is None:
                raise KeyError(f"ride {ride_id} is not followed")
            handles.match_publisher.put(sign_match_result(completed, self.keys))
        return completed


