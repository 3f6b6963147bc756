"""``MatchNotice``: what the app hears from the vehicle, as a plain Python value (not a protobuf).

The sender builds one from each ``MatchResult`` that passed :class:`phone_sdk.consent.MatchResultGate`
(sealed under the grant's key, signed by the granted vehicle, for this ride, vehicle and grant, fresh).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from rendezvous.v1 import match_pb2
from shared_proto.grant_id import GrantId


class Decision(enum.Enum):
    """The vehicle's decision for one window (``rendezvous.v1.Decision``)."""

    UNSPECIFIED = "unspecified"
    MATCH = "match"
    """The track named carries this phone: the vehicle has found the rider."""
    UNCERTAIN = "uncertain"
    """A nearest candidate exists but the evidence does not settle it yet."""
    INSUFFICIENT_MOTION = "insufficient_motion"
    """The phone moved too little in the window to be matched: ask the rider to move it."""
    NOT_VISIBLE = "not_visible"
    """No candidate in view matches: the rider may be out of the camera's view."""


_DECISIONS = {
    match_pb2.DECISION_UNSPECIFIED: Decision.UNSPECIFIED,
    match_pb2.DECISION_MATCH: Decision.MATCH,
    match_pb2.DECISION_UNCERTAIN: Decision.UNCERTAIN,
    match_pb2.DECISION_INSUFFICIENT_MOTION: Decision.INSUFFICIENT_MOTION,
    match_pb2.DECISION_NOT_VISIBLE: Decision.NOT_VISIBLE,
}


@dataclass(frozen=True)
class PixelBox:
    """A person's box in the vehicle camera's image, in pixels of that camera (origin top-left, y down).

    Attributes:
        x_px, y_px: the top-left corner, px.
        width_px, height_px: the size, px.
    """

    x_px: float
    y_px: float
    width_px: float
    height_px: float


@dataclass(frozen=True)
class MatchNotice:
    """One verified result of the vehicle for this phone's grant.

    Attributes:
        decision: what the vehicle decided for the window (:class:`Decision`).
        track_id: the vehicle's track id of the nearest candidate (meaningful for MATCH and UNCERTAIN).
        confidence: probability in [0, 1] that ``track_id`` is the rider.
        box: that candidate's box in the camera's pixels, or None when the result carries none.
        window_start_utc_ns, window_end_utc_ns: the matched window, UTC ns (the phone's clock).
        sequence: strictly increasing per grant; each notice has a higher one than the last.
        ride_id, vehicle_id: the ride and the vehicle that signed the result.
        grant_id: the grant it answers.
    """

    decision: Decision
    track_id: int
    confidence: float
    box: PixelBox | None
    window_start_utc_ns: int
    window_end_utc_ns: int
    sequence: int
    ride_id: str
    vehicle_id: str
    grant_id: GrantId

    @property
    def is_match(self) -> bool:
        """Whether the vehicle has found the rider in this window."""
        return self.decision is Decision.MATCH

    @classmethod
    def from_result(cls, result: match_pb2.MatchResult) -> MatchNotice:
        """The notice of a verified MatchResult (an unknown decision number reads as UNSPECIFIED)."""
        box = result.box
        return cls(
            decision=_DECISIONS.get(result.decision, Decision.UNSPECIFIED),
            track_id=int(result.track_id),
            confidence=float(result.confidence),
            box=PixelBox(box.x_px, box.y_px, box.width_px, box.height_px) if result.HasField("box") else None,
            window_start_utc_ns=int(result.window_start_utc_ns),
            window_end_utc_ns=int(result.window_end_utc_ns),
            sequence=int(result.sequence),
            ride_id=result.ride_id,
            vehicle_id=result.vehicle_id,
            grant_id=GrantId(result.grant_id),
        )
