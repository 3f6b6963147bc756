"""The receiver's state machine without any I/O: consent messages, sealed batches and clock replies
in (bytes plus the vehicle's clock), per-grant IMU buffers, clock estimates and counted rejections out.

The Zenoh adapter (:mod:`vehicle_sdk.receiver.vehicle_receiver`) feeds it; tests drive it directly.
Every public method is thread-safe (one lock) and never raises for anything a peer sent: a bad
message becomes a counted :class:`Rejected`.
"""

from __future__ import annotations

import hashlib
import os
import threading
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum

from google.protobuf.message import DecodeError
from rendezvous.v1 import booking_pb2, clock_pb2, match_pb2
from shared_proto.contract import (
    CHALLENGE_BYTES,
    CLOCK_TOLERANCE_NS,
    MAX_GRANT_VALIDITY_NS,
    MAX_MESSAGE_BYTES,
    SEAL_CLOCK_PROBE,
    SEAL_CLOCK_REPLY,
    SEAL_MATCH,
)
from shared_proto.grant_id import GrantId, InvalidGrantIdError
from shared_proto.keys import PREFIX, grant_id_hex, ride_tag
from shared_proto.sealing import SealError, open_sealed, seal_bytes

from vehicle_sdk.imu_window import ENCODER_IMU_SAMPLES, ImuWindow, imu_window
from vehicle_sdk.receiver.batches import OpenedBatch, open_batch, parse_sealed_batch
from vehicle_sdk.receiver.clock_offset import ClockExchange, ClockExchangeError, ClockOffset, ClockOffsetEstimator
from vehicle_sdk.receiver.consent import (
    VerifiedGrant,
    open_signed_grant,
    parse_consent_message,
    verify_grant,
    verify_revocation,
)
from vehicle_sdk.receiver.imu_buffer import DEFAULT_CAPACITY_SAMPLES, DEFAULT_PERIOD_NS, ImuBuffer
from vehicle_sdk.receiver.rejections import LOGGER, RejectionLog, RejectReason, Rejected
from vehicle_sdk.receiver.result_signing import sign_match_result
from vehicle_sdk.receiver.sequence_window import DEFAULT_REORDER_TOLERANCE_STEPS, SequenceWindow
from vehicle_sdk.receiver.tombstones import Tombstone, TombstoneStore
from vehicle_sdk.vehicle_keys import VehicleKeys


class DeletionReason(str, Enum):
    """Why a grant's IMU was deleted (docs/receiver.md, "Retention")."""

    REVOKED = "revoked"
    EXPIRED = "expired"
    RENDEZVOUS_COMPLETE = "rendezvous_complete"
    UNFOLLOWED = "unfollowed"


@dataclass(frozen=True)
class CoreLimits:
    """The receiver's checks and bounds (all times in ns).

    ``max_grants_per_ride``: a shared ride has a few riders, each phone one grant at a time (a
    restarted app makes a new one); ``max_grants_total`` bounds all rides together. Grants past
    either are refused and counted (``too_many_grants``), so memory and matching cost stay bounded.
    ``max_grants_per_rider``: how many grants one ticketed rider key may have accepted on a ride in all,
    so that a booked rider cannot churn grant after grant (each leaves a tombstone).
    ``max_pending_revocations``: revocations of grants not (yet) seen, kept per ride to refuse the grant
    should it arrive later (a vehicle that was away when the rider revoked).
    """

    max_grants_per_ride: int = 4
    max_grants_total: int = 64
    max_grants_per_rider: int = 16
    max_pending_revocations: int = 64
    clock_tolerance_ns: int = CLOCK_TOLERANCE_NS
    max_validity_ns: int = MAX_GRANT_VALIDITY_NS
    reorder_tolerance_steps: int = DEFAULT_REORDER_TOLERANCE_STEPS
    buffer_capacity_samples: int = DEFAULT_CAPACITY_SAMPLES
    sample_period_ns: int = DEFAULT_PERIOD_NS
    retain_after_final_match_ns: int = 30_000_000_000
    clock_history: int = 16


@dataclass(frozen=True)
class ParsedKey:
    """A Rendezvous key expression split into its parts (``kind`` is grant, imu, match, clock, alive).

    ``ride_tag`` is the key's ride chunk (:func:`shared_proto.keys.ride_tag`), never a ride id.
    """

    ride_tag: str
    kind: str
    item: str


def parse_key(key: str) -> ParsedKey | None:
    """``rendezvous/v1/ride/{ride_tag}/{kind}/{item}`` split, or None for any other key."""
    head, _, rest = key.partition(PREFIX + "/")
    if head or not rest:
        return None
    parts = rest.split("/")
    if len(parts) != 3 or not all(parts):
        return None
    return ParsedKey(parts[0], parts[1], parts[2])


@dataclass(frozen=True)
class ReceivedImuWindow:
    """An IMU window on the vehicle's clock, with the clock offset it was mapped through.

    ``clock`` is None while no clock exchange succeeded: the phone's timestamps were then taken as is.
    """

    window: ImuWindow
    clock: ClockOffset | None


@dataclass(frozen=True)
class ClockProbeSent:
    """A probe on its way: what its sealed reply must echo, and t1 on the vehicle's clock."""

    ride_id: str
    grant_hex: str
    probe_id: int
    vehicle_send_utc_ns: int
    challenge: bytes


@dataclass
class _GrantState:
    grant: VerifiedGrant
    sealed_grant: bytes
    sequence: SequenceWindow
    buffer: ImuBuffer
    clock: ClockOffsetEstimator
    batches_accepted: int = 0
    final_match_utc_ns: int | None = None
    result_sequence: int = 0
    # Challenges of the probes whose reply was taken: a copy of a reply put back on the wire is not a
    # second exchange (a probe lives 1 s, one goes out per second: 64 is ample).
    answered_challenges: deque = field(default_factory=lambda: deque(maxlen=ANSWERED_CHALLENGES_REMEMBERED))


@dataclass
class _RideState:
    tag: str
    grants: dict[str, _GrantState] = field(default_factory=dict)
    # Grant id hex -> why it is gone: a grant, once deleted, is never taken back.
    tombstones: dict[str, tuple[DeletionReason, int]] = field(default_factory=dict)
    # Grant ids refused for good (another vehicle's, unbooked, forged, ...), so their phones' liveliness
    # does not trigger new fetches, each with the SHA-256 of the sealed grant refused and why: those
    # bytes are not opened or verified again, other bytes under the id are (junk put under a rider's
    # grant id must not block the real grant).
    refused: dict[str, tuple[bytes, RejectReason]] = field(default_factory=dict)
    # Sealed revocations of grant ids not held, oldest first: checked when a grant under the id opens.
    pending_revocations: dict[str, object] = field(default_factory=dict)
    # Ticketed rider key -> grants of it accepted on this ride.
    grants_per_rider: dict[bytes, int] = field(default_factory=dict)


MAX_REFUSED_REMEMBERED = 10_000
# Refusals that the same sealed bytes would earn again whenever they come back.
_PERMANENT_REFUSALS = frozenset({
    RejectReason.FOREIGN, RejectReason.GARBAGE, RejectReason.WRONG_RIDE, RejectReason.FORGED_SIGNATURE,
    RejectReason.UNBOOKED, RejectReason.BAD_PURPOSE, RejectReason.BAD_FIELDS, RejectReason.VALIDITY_TOO_LONG,
    RejectReason.EXPIRED, RejectReason.BAD_KEY,
})
ANSWERED_CHALLENGES_REMEMBERED = 64


_TOMBSTONE_REASON = {
    DeletionReason.REVOKED: RejectReason.REVOKED,
    DeletionReason.EXPIRED: RejectReason.EXPIRED,
    DeletionReason.RENDEZVOUS_COMPLETE: RejectReason.EXPIRED,
    DeletionReason.UNFOLLOWED: RejectReason.UNKNOWN_GRANT,
}

# Deletions that a restarted vehicle must remember (unfollowing a ride is the vehicle's own choice).
_DURABLE_REASONS = frozenset({DeletionReason.REVOKED, DeletionReason.EXPIRED, DeletionReason.RENDEZVOUS_COMPLETE})
COMPACT_INTERVAL_NS = 60_000_000_000

DeletionCallback = Callable[[str, bytes, DeletionReason], None]
BatchCallback = Callable[[str, bytes, OpenedBatch], None]


class ReceiverCore:
    """Grants, buffers and clock estimates for the rides a vehicle follows.

    ``booking_keys``: the booking services whose ride tickets this vehicle trusts (a grant without a
    valid ticket is refused as ``unbooked``). ``tombstones``: the durable store of deleted grants
    (None keeps them in memory only, for tests and tools).
    """

    def __init__(
        self,
        vehicle: VehicleKeys,
        booking_keys: Sequence[booking_pb2.BookingPublicKey],
        limits: CoreLimits = CoreLimits(),
        rejections: RejectionLog | None = None,
        on_deleted: DeletionCallback | None = None,
        on_batch: BatchCallback | None = None,
        tombstones: TombstoneStore | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.booking_keys = tuple(booking_keys)
        self.limits = limits
        self.rejections = rejections or RejectionLog()
        self._on_deleted = on_deleted
        self._on_batch = on_batch
        self._store = tombstones
        self._rides: dict[str, _RideState] = {}
        self._by_tag: dict[str, str] = {}
        self._lock = threading.RLock()
        self._next_compact_utc_ns = 0
        self.history_duplicates = 0

    # -- rides ---------------------------------------------------------------------------------
    def follow(self, ride_id: str) -> None:
        """Start accepting grants for ``ride_id`` (idempotent); deletions remembered on disk apply at once."""
        with self._lock:
            if ride_id in self._rides:
                return
            ride = _RideState(ride_tag(ride_id))
            if self._store is not None:
                for stone in self._store.entries():
                    if stone.ride_tag == ride.tag:
                        ride.tombstones[stone.grant_hex] = (DeletionReason(stone.reason), stone.not_after_utc_ns)
            self._rides[ride_id] = ride
            self._by_tag[ride.tag] = ride_id

    def ride_for_tag(self, tag: str) -> str | None:
        """The followed ride whose keys live under ``tag``, or None."""
        with self._lock:
            return self._by_tag.get(tag)

    def unfollow(self, ride_id: str) -> None:
        """Stop following ``ride_id``; everything held for it is deleted."""
        with self._lock:
            ride = self._rides.get(ride_id)
            if ride is not None:
                for grant_hex in list(ride.grants):
                    self._delete(ride_id, ride, grant_hex, DeletionReason.UNFOLLOWED, 0)
                del self._rides[ride_id]
                del self._by_tag[ride.tag]

    def rides(self) -> list[str]:
        """The rides followed."""
        with self._lock:
            return list(self._rides)

    # -- inputs --------------------------------------------------------------------------------
    def _reject(self, rejection: Rejected, ride_id: str, kind: str, item: str | None = None) -> None:
        self.rejections.record(rejection, ride_id=ride_id, kind=kind, item=item)

    def handle_consent(self, ride_id: str, grant_hex: str, payload: bytes, now_utc_ns: int) -> str | None:
        """Process a ConsentMessage from ``grant/{grant_hex}``. Returns "granted", "revoked" or None."""
        try:
            if len(payload) > MAX_MESSAGE_BYTES:
                raise Rejected(RejectReason.OVERSIZED, f"{len(payload)} bytes")
            with self._lock:
                ride = self._rides.get(ride_id)
                if ride is None:
                    raise Rejected(RejectReason.UNKNOWN_GRANT, "ride not followed")
                try:
                    grant_id = GrantId.from_hex(grant_hex)
                except InvalidGrantIdError:
                    raise Rejected(RejectReason.BAD_KEY, "key names no grant id") from None
                message = parse_consent_message(payload)
                if message.WhichOneof("body") == "sealed_grant":
                    return self._grant(ride_id, ride, grant_id, message.sealed_grant, now_utc_ns)
                return self._revoke(ride_id, ride, grant_hex, message.sealed_revocation, now_utc_ns)
        except Rejected as rejection:
            self._reject(rejection, ride_id, "grant", grant_hex)
            return None

    def _grant(self, ride_id: str, ride: _RideState, grant_id: GrantId, sealed: bytes, now_utc_ns: int) -> str | None:
        grant_hex = grant_id.hex()
        existing = ride.grants.get(grant_hex)
        if existing is not None and existing.sealed_grant == sealed:
            return None
        if grant_hex in ride.tombstones:
            reason, _ = ride.tombstones[grant_hex]
            raise Rejected(_TOMBSTONE_REASON[reason], f"grant was deleted ({reason.value})")
        digest = hashlib.sha256(sealed).digest()
        refused = ride.refused.get(grant_hex)
        if refused is not None and refused[0] == digest:
            raise Rejected(refused[1], "the same sealed grant was refused before")
        try:
            signed = open_signed_grant(sealed, self.vehicle, ride_id, bytes(grant_id))
            if existing is not None:
                if existing.grant.grant_bytes == signed.grant:
                    return None
                raise Rejected(RejectReason.CONFLICTING_GRANT, "another grant under an id already held")
            grant = verify_grant(
                signed,
                vehicle=self.vehicle,
                booking_keys=self.booking_keys,
                ride_id=ride_id,
                now_utc_ns=now_utc_ns,
                clock_tolerance_ns=self.limits.clock_tolerance_ns,
                max_validity_ns=self.limits.max_validity_ns,
            )
        except Rejected as rejection:
            if rejection.reason in _PERMANENT_REFUSALS and existing is None:
                if len(ride.refused) >= MAX_REFUSED_REMEMBERED:
                    ride.refused.clear()
                ride.refused[grant_hex] = (digest, rejection.reason)
            raise
        if grant_id_hex(grant.grant_id) != grant_hex:
            raise Rejected(RejectReason.BAD_KEY, "grant published under another grant's key")
        self._refuse_if_revoked_before(ride, grant_hex, grant)
        if ride.grants_per_rider.get(grant.rider_public_key_ed25519, 0) >= self.limits.max_grants_per_rider:
            raise Rejected(RejectReason.TOO_MANY_GRANTS, "this rider's key had its grants on the ride already")
        if len(ride.grants) >= self.limits.max_grants_per_ride:
            raise Rejected(RejectReason.TOO_MANY_GRANTS, f"ride holds {len(ride.grants)} grants already")
        if sum(len(other.grants) for other in self._rides.values()) >= self.limits.max_grants_total:
            raise Rejected(RejectReason.TOO_MANY_GRANTS, f"{self.limits.max_grants_total} grants held already")
        ride.grants[grant_hex] = _GrantState(
            grant,
            sealed,
            SequenceWindow(self.limits.reorder_tolerance_steps),
            ImuBuffer(self.limits.buffer_capacity_samples, self.limits.sample_period_ns),
            ClockOffsetEstimator(self.limits.clock_history),
        )
        rider = grant.rider_public_key_ed25519
        ride.grants_per_rider[rider] = ride.grants_per_rider.get(rider, 0) + 1
        return "granted"

    def _refuse_if_revoked_before(self, ride: _RideState, grant_hex: str, grant: VerifiedGrant) -> None:
        """Refuse (and tombstone) a grant whose revocation came before it, if that revocation is its rider's."""
        sealed = ride.pending_revocations.pop(grant_hex, None)
        if sealed is None:
            return
        try:
            verify_revocation(sealed, grant)
        except Rejected:
            return  # not this grant's rider's revocation: junk under its id
        self._bury(ride, grant_hex, DeletionReason.REVOKED, grant.not_after_utc_ns)
        raise Rejected(RejectReason.REVOKED, "the rider revoked this grant before the vehicle saw it")

    def _revoke(self, ride_id: str, ride: _RideState, grant_hex: str, sealed, now_utc_ns: int) -> str | None:
        state = ride.grants.get(grant_hex)
        if state is None:
            if grant_hex in ride.tombstones:
                return None
            # Kept, bounded, until the grant itself shows up: then it is checked under the grant's key.
            ride.pending_revocations.pop(grant_hex, None)
            ride.pending_revocations[grant_hex] = sealed
            while len(ride.pending_revocations) > self.limits.max_pending_revocations:
                del ride.pending_revocations[next(iter(ride.pending_revocations))]
            raise Rejected(RejectReason.UNKNOWN_GRANT, "revocation of a grant not held (kept should it come)")
        verify_revocation(sealed, state.grant)
        self._delete(ride_id, ride, grant_hex, DeletionReason.REVOKED, now_utc_ns)
        return "revoked"

    def handle_batch(
        self, ride_id: str, grant_hex: str, payload: bytes, now_utc_ns: int, *, from_history: bool = False
    ) -> bool:
        """Process a SealedBatch from ``imu/{grant_hex}``; True if its samples were stored.

        ``from_history``: the batch came from the phone's history queryable, where repeats of batches
        already received live are expected; those are counted in ``history_duplicates``, not as replays.
        """
        try:
            if len(payload) > MAX_MESSAGE_BYTES:
                raise Rejected(RejectReason.OVERSIZED, f"{len(payload)} bytes")
            with self._lock:
                ride = self._rides.get(ride_id)
                state = ride.grants.get(grant_hex) if ride is not None else None
                if state is None:
                    # The common case in a busy zone: not ours. Nothing is parsed or decrypted.
                    tomb = ride.tombstones.get(grant_hex) if ride is not None else None
                    reason = _TOMBSTONE_REASON[tomb[0]] if tomb else RejectReason.UNKNOWN_GRANT
                    raise Rejected(reason, "batch of a grant not held")
                if now_utc_ns > state.grant.not_after_utc_ns + self.limits.clock_tolerance_ns:
                    self._delete(ride_id, ride, grant_hex, DeletionReason.EXPIRED, now_utc_ns)
                    raise Rejected(RejectReason.EXPIRED, "batch after the grant's end")
                opened = open_batch(
                    parse_sealed_batch(payload),
                    state.grant,
                    state.sequence,
                    period_ns=self.limits.sample_period_ns,
                    clock_tolerance_ns=self.limits.clock_tolerance_ns,
                )
                state.sequence.accept(opened.sequence)
                state.buffer.insert(opened.first_grid_index, opened.samples, opened.is_gap)
                state.batches_accepted += 1
            if self._on_batch is not None:
                self._on_batch(ride_id, state.grant.grant_id, opened)
            return True
        except Rejected as rejection:
            if from_history and rejection.reason == RejectReason.REPLAYED:
                with self._lock:
                    self.history_duplicates += 1
                return False
            self._reject(rejection, ride_id, "imu", grant_hex)
            return False

    def clock_probe(self, ride_id: str, grant_hex: str, probe_id: int, now_utc_ns: int) -> tuple[bytes, ClockProbeSent] | None:
        """A sealed ClockProbe for a held grant (the get's payload) and what its reply must echo; None if not held."""
        with self._lock:
            ride = self._rides.get(ride_id)
            state = ride.grants.get(grant_hex) if ride is not None else None
            if state is None:
                return None
            grant = state.grant
        sent = ClockProbeSent(ride_id, grant_hex, probe_id, now_utc_ns, os.urandom(CHALLENGE_BYTES))
        probe = clock_pb2.ClockProbe(probe_id=probe_id, vehicle_send_utc_ns=now_utc_ns, challenge=sent.challenge)
        payload = seal_bytes(SEAL_CLOCK_PROBE, grant.batch_key, ride_id, grant.grant_id, probe.SerializeToString())
        return payload, sent

    def handle_clock_reply(self, payload: bytes, probe: ClockProbeSent, received_utc_ns: int) -> bool:
        """Add the exchange of ``probe`` answered by ``payload`` (a sealed ClockReply) received at t4.

        Only the grant's phone holds the key the reply must be sealed under, and the reply must echo
        the probe's fresh challenge: a forger can neither make one nor replay an old one.
        """
        ride_id = probe.ride_id
        try:
            if len(payload) > MAX_MESSAGE_BYTES:
                raise Rejected(RejectReason.OVERSIZED, f"{len(payload)} bytes")
            with self._lock:
                ride = self._rides.get(ride_id)
                state = ride.grants.get(probe.grant_hex) if ride is not None else None
                if state is None:
                    raise Rejected(RejectReason.UNKNOWN_GRANT, "clock reply for a grant not held")
                grant = state.grant
            try:
                plaintext = open_sealed(SEAL_CLOCK_REPLY, grant.batch_key, ride_id, grant.grant_id, payload)
                reply = clock_pb2.ClockReply.FromString(plaintext)
            except SealError as error:
                raise Rejected(RejectReason.BAD_CLOCK_REPLY, f"reply not sealed by the grant's phone: {error}") from error
            except (DecodeError, ValueError) as error:
                raise Rejected(RejectReason.GARBAGE, f"not a ClockReply: {error}") from error
            if (
                reply.probe_id != probe.probe_id
                or reply.vehicle_send_utc_ns != probe.vehicle_send_utc_ns
                or reply.challenge != probe.challenge
            ):
                raise Rejected(RejectReason.BAD_CLOCK_REPLY, "reply does not echo the probe")
            exchange = ClockExchange(
                probe.vehicle_send_utc_ns, reply.phone_receive_utc_ns, reply.phone_send_utc_ns, received_utc_ns
            )
            with self._lock:
                if probe.challenge in state.answered_challenges:
                    raise Rejected(RejectReason.BAD_CLOCK_REPLY, "the probe was answered already (a replayed reply)")
                try:
                    state.clock.add(exchange)
                except ClockExchangeError as error:
                    raise Rejected(RejectReason.BAD_CLOCK_REPLY, str(error)) from error
                state.answered_challenges.append(probe.challenge)
            return True
        except Rejected as rejection:
            self._reject(rejection, ride_id, "clock", probe.grant_hex)
            return False

    # -- retention -----------------------------------------------------------------------------
    def _delete(self, ride_id: str, ride: _RideState, grant_hex: str, reason: DeletionReason, now_utc_ns: int) -> None:
        state = ride.grants.pop(grant_hex)
        state.buffer.clear()
        self._bury(ride, grant_hex, reason, state.grant.not_after_utc_ns)
        if self._on_deleted is not None:
            self._on_deleted(ride_id, state.grant.grant_id, reason)

    def _bury(self, ride: _RideState, grant_hex: str, reason: DeletionReason, not_after_utc_ns: int) -> None:
        """Record that a grant id is gone for good (in memory, and on disk for the durable reasons)."""
        ride.tombstones[grant_hex] = (reason, not_after_utc_ns)
        if self._store is None or reason not in _DURABLE_REASONS:
            return
        try:
            self._store.add(Tombstone(ride.tag, grant_hex, reason.value, not_after_utc_ns))
        except (OSError, ValueError):
            # The deletion itself has happened; only its memory across a restart is lost. Say so loudly.
            LOGGER.exception('{"event": "tombstone_write_failed", "grant": "%s"}', grant_hex)

    def mark_final_match(self, ride_id: str, grant_id: GrantId | bytes, now_utc_ns: int) -> None:
        """The rendezvous is decided: delete the grant's IMU ``retain_after_final_match_ns`` from now."""
        with self._lock:
            state = self._state(ride_id, grant_id)
            if state is not None and state.final_match_utc_ns is None:
                state.final_match_utc_ns = now_utc_ns

    def enforce_retention(self, now_utc_ns: int) -> list[tuple[str, bytes, DeletionReason]]:
        """Delete what may no longer be held (expired grants, rendezvous settled long enough ago)."""
        deleted = []
        with self._lock:
            for ride_id, ride in self._rides.items():
                for grant_hex, state in list(ride.grants.items()):
                    reason = None
                    if now_utc_ns > state.grant.not_after_utc_ns + self.limits.clock_tolerance_ns:
                        reason = DeletionReason.EXPIRED
                    elif (
                        state.final_match_utc_ns is not None
                        and now_utc_ns >= state.final_match_utc_ns + self.limits.retain_after_final_match_ns
                    ):
                        reason = DeletionReason.RENDEZVOUS_COMPLETE
                    if reason is not None:
                        self._delete(ride_id, ride, grant_hex, reason, now_utc_ns)
                        deleted.append((ride_id, state.grant.grant_id, reason))
                # A tombstone outlives its grant's validity by the tolerance: after that the grant
                # would be rejected as expired anyway.
                horizon = now_utc_ns - 2 * self.limits.clock_tolerance_ns
                for grant_hex, (_, not_after) in list(ride.tombstones.items()):
                    if not_after < horizon:
                        del ride.tombstones[grant_hex]
            if self._store is not None and now_utc_ns >= self._next_compact_utc_ns:
                self._next_compact_utc_ns = now_utc_ns + COMPACT_INTERVAL_NS
                self._store.compact(now_utc_ns, 2 * self.limits.clock_tolerance_ns)
        return deleted

    # -- queries -------------------------------------------------------------------------------
    def _state(self, ride_id: str, grant_id: GrantId | bytes) -> _GrantState | None:
        ride = self._rides.get(ride_id)
        return None if ride is None else ride.grants.get(grant_id_hex(grant_id))

    def grants(self, ride_id: str | None = None) -> list[VerifiedGrant]:
        """The grants held (on one ride, or on all)."""
        with self._lock:
            return [
                state.grant
                for rid, ride in self._rides.items()
                if ride_id is None or rid == ride_id
                for state in ride.grants.values()
            ]

    def is_known(self, ride_id: str, grant_hex: str) -> bool:
        """Whether the grant is held or was deleted (no need to fetch it).

        A grant id refused before still counts as unknown: junk put under a rider's id must not stop the
        vehicle from asking for the real grant (asking again is cheap: refused bytes are not reopened).
        """
        with self._lock:
            ride = self._rides.get(ride_id)
            return ride is not None and (grant_hex in ride.grants or grant_hex in ride.tombstones)

    def accepted_batches(self, ride_id: str, grant_id: GrantId | bytes) -> int:
        """How many batches of a held grant were accepted (0 if not held)."""
        with self._lock:
            state = self._state(ride_id, grant_id)
            return 0 if state is None else state.batches_accepted

    def reset_clock(self, ride_id: str, grant_id: GrantId | bytes) -> None:
        """Forget a grant's clock exchanges (its phone left: a phone that comes back may run another clock)."""
        with self._lock:
            state = self._state(ride_id, grant_id)
            if state is not None:
                state.clock = ClockOffsetEstimator(self.limits.clock_history)

    def clock_offset(self, ride_id: str, grant_id: GrantId | bytes) -> ClockOffset | None:
        """The phone-minus-vehicle clock estimate of a grant's phone, or None."""
        with self._lock:
            state = self._state(ride_id, grant_id)
            return None if state is None else state.clock.estimate()

    def buffered_samples(self, ride_id: str, grant_id: GrantId | bytes) -> tuple:
        """(``utc_ns`` [M] phone clock, ``samples`` [M, 6], ``is_gap`` [M]) held for a grant; empty if none."""
        with self._lock:
            state = self._state(ride_id, grant_id)
            if state is None:
                empty = ImuBuffer(1, self.limits.sample_period_ns)
                return empty.series()
            return state.buffer.series()

    def imu_window(
        self, ride_id: str, grant_id: GrantId | bytes, t0_utc_ns: int, t1_utc_ns: int, n_samples: int = ENCODER_IMU_SAMPLES
    ) -> ReceivedImuWindow | None:
        """The grant's IMU over the vehicle-clock interval [t0, t1] resampled to ``n_samples``; None if not held."""
        with self._lock:
            state = self._state(ride_id, grant_id)
            if state is None:
                return None
            clock = state.clock.estimate()
            offset = clock.offset_ns if clock is not None else 0
            margin = 2 * self.limits.sample_period_ns
            utc_ns, samples, is_gap = state.buffer.series(t0_utc_ns + offset - margin, t1_utc_ns + offset + margin)
        window = imu_window(utc_ns - offset, samples, is_gap, t0_utc_ns, t1_utc_ns, n_samples)
        return ReceivedImuWindow(window, clock)

    def next_result(self, result: match_pb2.MatchResult, now_utc_ns: int, final: bool) -> tuple[match_pb2.MatchResult, bytes]:
        """``result`` completed with this vehicle's id and the grant's next result sequence, and its
        wire form: the SignedMatchResult sealed under the grant's key (kind ``SEAL_MATCH``).

        The sequence is the later of the last one plus one and the vehicle's clock in microseconds, so
        it keeps increasing across a restart of the vehicle without any stored counter (the phone
        accepts only results above the last it accepted). Raises KeyError if the grant is not held (a
        result about deleted IMU must not go out).
        """
        with self._lock:
            state = self._state(result.ride_id, result.grant_id)
            if state is None:
                raise KeyError(f"grant {result.grant_id.hex()} of ride {result.ride_id} is not held")
            completed = match_pb2.MatchResult()
            completed.CopyFrom(result)
            completed.vehicle_id = self.vehicle.vehicle_id
            state.result_sequence = max(state.result_sequence + 1, now_utc_ns // 1000)
            completed.sequence = state.result_sequence
            if final and state.final_match_utc_ns is None:
                state.final_match_utc_ns = now_utc_ns
            batch_key = state.grant.batch_key
        signed = sign_match_result(completed, self.vehicle)
        return completed, seal_bytes(SEAL_MATCH, batch_key, completed.ride_id, completed.grant_id, signed)
