"""Show requests on the phone: the vehicle asks the rider to move the phone to a beat (docs/protocol.md, "Show requests").

:class:`ShowRequestGate` is the phone's whole check of what arrives on ``show/{grant_id}`` (pure, no Zenoh): a
request is prompted only if it opens under the grant's key and the grant's vehicle signed it
(:func:`shared_proto.show.open_show_request`), it names this ride, vehicle and grant, its nonce was never seen
and its sequence is above the last accepted, its deadline has not passed and its first beat is not too far
ahead, and the rider was not prompted in the last ``min_interval_ns``. Every rejection has a
:class:`ShowRejectReason`. What the app hears is a :class:`ShowPrompt`, a plain value.
"""

from __future__ import annotations

import enum
from collections import OrderedDict
from dataclasses import dataclass

from rendezvous.v1 import match_pb2
from shared_proto import contract
from shared_proto.grant_id import GrantId
from shared_proto.show import ShowRequestError, open_show_request

from phone_sdk.consent import Grant

DEFAULT_MIN_PROMPT_INTERVAL_S = 10.0
"""The rider is prompted at most once in this many seconds, whatever the vehicle asks."""

SEEN_NONCES = 256
"""Nonces remembered per grant (a request is prompted at most once per nonce; older ones also fail the sequence)."""


class Gesture(enum.Enum):
    """The motion asked for on each beat (``rendezvous.v1.GestureKind``)."""

    RAISE = "raise"
    """Raise the phone and lower it again on each beat."""
    SHAKE = "shake"
    """Give the phone a short shake on each beat."""


_GESTURES = {match_pb2.GESTURE_KIND_RAISE: Gesture.RAISE, match_pb2.GESTURE_KIND_SHAKE: Gesture.SHAKE}

PROMPT_TEXT = {
    Gesture.RAISE: "Raise your phone and move it to the beat",
    Gesture.SHAKE: "Raise your phone and shake it to the beat",
}
"""What the app shows the rider, per gesture."""


class ShowRejectReason(str, enum.Enum):
    """Why a show request was not prompted (counted in ``SenderStats.show_rejections``)."""

    FORGED = "forged"
    """It does not open under the grant's key, or the grant's vehicle did not sign it."""
    MALFORMED = "malformed"
    """Signed and sealed, but not a well-formed request (or larger than any message may be)."""
    OTHER_RIDE = "other_ride"
    """It names another ride, vehicle or grant."""
    REPLAYED = "replayed"
    """Its nonce was seen before, or its sequence is not above the last accepted one."""
    STALE = "stale"
    """Its deadline has passed (beyond the clock tolerance)."""
    TOO_EARLY = "too_early"
    """Its first beat lies further ahead than ``MAX_SHOW_LEAD_NS`` (beyond the clock tolerance)."""
    TOO_FREQUENT = "too_frequent"
    """Valid, but the rider was prompted less than the minimum interval ago."""
    REVOKED = "revoked"
    """The rider has revoked the grant: nothing more is shown."""


class ShowRequestRejected(ValueError):
    """A show request was not prompted; :attr:`reason` says why."""

    def __init__(self, reason: ShowRejectReason, detail: str = "") -> None:
        super().__init__(f"{reason.value}: {detail}" if detail else reason.value)
        self.reason = reason


@dataclass(frozen=True)
class ShowPrompt:
    """What the app shows when the vehicle asks the rider to move the phone to a beat.

    Pulse haptics and the screen at :attr:`beat_utc_ns` (the phone's UTC clock, which the vehicle's matches
    within NTP's accuracy); the vehicle looks for the rhythm in the phone's motion and in one person's
    motion in its video until :attr:`deadline_utc_ns`.

    Attributes:
        text: what to tell the rider, e.g. "Raise your phone and move it to the beat".
        gesture: the motion asked for on each beat (:class:`Gesture`).
        beat_offsets_ms: the beats in ms after :attr:`start_utc_ns` (the first is 0).
        beat_utc_ns: the beats as UTC ns.
        start_utc_ns: the first beat, UTC ns.
        deadline_utc_ns: after this the vehicle no longer counts an answer, UTC ns.
        nonce: the request's 16 fresh bytes (prompted once per nonce).
        sequence: the request's sequence number (strictly increasing per grant).
        shown_utc_ns: when the SDK handed the prompt to the app (the phone's clock, UTC ns).
        grant_id: the grant the request came for.
    """

    text: str
    gesture: Gesture
    beat_offsets_ms: tuple[int, ...]
    beat_utc_ns: tuple[int, ...]
    start_utc_ns: int
    deadline_utc_ns: int
    nonce: bytes
    sequence: int
    shown_utc_ns: int
    grant_id: GrantId

    @classmethod
    def from_request(cls, request: match_pb2.ShowRequest, shown_utc_ns: int) -> ShowPrompt:
        """The prompt of a verified, well-formed ShowRequest."""
        gesture = _GESTURES[request.gesture.kind]
        offsets = tuple(int(beat) for beat in request.gesture.beat_offsets_ms)
        start = int(request.start_utc_ns)
        return cls(
            text=PROMPT_TEXT[gesture],
            gesture=gesture,
            beat_offsets_ms=offsets,
            beat_utc_ns=tuple(start + beat * 1_000_000 for beat in offsets),
            start_utc_ns=start,
            deadline_utc_ns=int(request.deadline_utc_ns),
            nonce=bytes(request.nonce),
            sequence=int(request.sequence),
            shown_utc_ns=int(shown_utc_ns),
            grant_id=GrantId(request.grant_id),
        )


class ShowRequestGate:
    """The phone's check of what arrives on ``show/{grant_id}`` for one grant (not thread-safe: the sender locks).

    Checks, in order, each failing one its :class:`ShowRejectReason`: opens under the grant's key and is signed
    by the grant's vehicle (``forged``); well formed (``malformed``); names this ride, vehicle and grant
    (``other_ride``); a nonce not seen and a sequence above the last accepted (``replayed``); deadline not
    passed (``stale``); first beat at most ``MAX_SHOW_LEAD_NS`` ahead (``too_early``), both judged on the
    phone's clock with ``clock_tolerance_ns`` of slack; and the last prompt at least ``min_interval_ns`` ago
    (``too_frequent``). A request that passes the replay check is remembered even if a later check refuses
    it, so it can never be prompted afterwards.
    """

    def __init__(
        self,
        grant: Grant,
        min_interval_ns: int = int(DEFAULT_MIN_PROMPT_INTERVAL_S * 1e9),
        clock_tolerance_ns: int = contract.CLOCK_TOLERANCE_NS,
    ) -> None:
        if min_interval_ns < 0:
            raise ValueError("min_interval_ns must be >= 0")
        self.grant = grant
        self.min_interval_ns = int(min_interval_ns)
        self.clock_tolerance_ns = int(clock_tolerance_ns)
        self.last_sequence: int | None = None
        self.last_prompt_utc_ns: int | None = None
        self._nonces: OrderedDict[bytes, None] = OrderedDict()

    def accept(self, payload: bytes, now_utc_ns: int) -> ShowPrompt:
        """The :class:`ShowPrompt` of ``payload``, shown at ``now_utc_ns``; :class:`ShowRequestRejected` otherwise."""
        grant = self.grant
        try:
            request = open_show_request(
                payload, grant.batch_key, grant.ride_id, grant.grant_id, grant.vehicle.signing_key_ed25519
            )
        except ShowRequestError as error:
            reason = ShowRejectReason.FORGED if error.forged else ShowRejectReason.MALFORMED
            raise ShowRequestRejected(reason, str(error)) from error
        if (request.ride_id, request.vehicle_id, request.grant_id) != (grant.ride_id, grant.vehicle.vehicle_id, grant.grant_id):
            raise ShowRequestRejected(ShowRejectReason.OTHER_RIDE)
        if request.nonce in self._nonces or (self.last_sequence is not None and request.sequence <= self.last_sequence):
            raise ShowRequestRejected(ShowRejectReason.REPLAYED)
        self._nonces[request.nonce] = None
        while len(self._nonces) > SEEN_NONCES:
            self._nonces.popitem(last=False)
        self.last_sequence = request.sequence
        tolerance = self.clock_tolerance_ns
        if now_utc_ns > request.deadline_utc_ns + tolerance:
            raise ShowRequestRejected(ShowRejectReason.STALE)
        if request.start_utc_ns > now_utc_ns + contract.MAX_SHOW_LEAD_NS + tolerance:
            raise ShowRequestRejected(ShowRejectReason.TOO_EARLY)
        if self.last_prompt_utc_ns is not None and now_utc_ns - self.last_prompt_utc_ns < self.min_interval_ns:
            raise ShowRequestRejected(ShowRejectReason.TOO_FREQUENT)
        self.last_prompt_utc_ns = now_utc_ns
        return ShowPrompt.from_request(request, now_utc_ns)
