"""When the vehicle asks a rider's phone for a gesture (issue #21, "When the vehicle asks").

Pure: decisions in, requests out. A rider who stands still, or stands among others who move alike, gives the
encoders nothing to tell them apart; a show request (docs/protocol.md, "Show requests") makes that rider move
in a rhythm nobody else follows (:mod:`vehicle_sdk.gesture`). The vehicle asks a grant's phone when all hold:

- the phone's IMU is held and usable in the window (the engine gave a verdict) and at least one person is in
  view (a candidate), one of them near enough for a raised arm to show (``min_person_height_px``: in the
  simulated standing scenes the answer named 9 of 11 riders 137 px tall or more in the front end's 691x389
  frames, 3 of 12 under 105 px: benchmarks/standing_riders.py);
- no ``match`` for it yet;
- the still-phone rule holds (the phone moved too little to match, or moved like a phone at rest among several
  candidates), or the phone has had people in view for ``unmatched_s`` without a ``match``;
- no request went to it in the last ``min_interval_s`` (the phone prompts its rider at most that often:
  ``PhoneSenderOptions.show_min_interval_s``), and it was asked fewer than ``max_requests`` times.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from vehicle_sdk.engine import Decided
from vehicle_sdk.gesture import random_rhythm
from vehicle_sdk.matching import Decision

SECOND_NS = 1_000_000_000


class AskReason(str, Enum):
    """Why a request went out."""

    STILL_PHONE = "still_phone"
    NO_MATCH = "no_match"
    RECORDED = "recorded"
    """A recording played live asks again what the recorded vehicle asked (``Vehicle.schedule_show_request``)."""


@dataclass(frozen=True)
class ShowPolicyOptions:
    """Attributes:
        enabled: whether the vehicle asks at all.
        unmatched_s: seconds with people in view and no ``match`` before the vehicle asks a phone that moves.
        min_interval_s: seconds between two requests to one grant (the phone's default prompt interval).
        max_requests: requests per grant at most (a rider who never answers is not asked forever).
        min_person_height_px: the tallest candidate's box height (front end pixels) a request waits for; 0: any.
    """

    enabled: bool = True
    unmatched_s: float = 4.0
    min_interval_s: float = 10.0
    max_requests: int = 3
    min_person_height_px: float = 120.0

    def __post_init__(self) -> None:
        if self.unmatched_s < 0 or self.min_interval_s < 0 or self.max_requests < 0 or self.min_person_height_px < 0:
            raise ValueError("unmatched_s, min_interval_s, max_requests and min_person_height_px must not be negative")


@dataclass(frozen=True)
class Ask:
    """One request the policy calls for: the rhythm (beat offsets, s after the start, the first 0) and why."""

    beats_s: tuple[float, ...]
    reason: AskReason


@dataclass
class _PhoneState:
    first_in_view_ns: int | None = None
    last_asked_ns: int | None = None
    requests: int = 0
    matched: bool = False


@dataclass
class ShowPolicy:
    """Per phone (results-line device name), when to ask; :meth:`consider` after each of its decisions."""

    options: ShowPolicyOptions = field(default_factory=ShowPolicyOptions)
    rng: np.random.Generator = field(default_factory=np.random.default_rng)
    _phones: dict[str, _PhoneState] = field(default_factory=dict)

    def consider(self, device: str, decided: Decided, now_utc_ns: int,
                 tallest_person_px: float = float("inf")) -> Ask | None:
        """The request to send ``device``'s phone after this decision (its window ending about ``now_utc_ns``, the
        vehicle's clock; ``tallest_person_px`` the tallest candidate's box height at its end, front end pixels),
        or None. A returned :class:`Ask` counts as sent."""
        state = self._phones.setdefault(device, _PhoneState())
        result = decided.result
        if result.decision is Decision.MATCH:
            state.matched = True
        if not self.options.enabled or state.matched or decided.verdict is None or not result.distances:
            return None
        if state.first_in_view_ns is None:
            state.first_in_view_ns = now_utc_ns
        still = result.decision is Decision.INSUFFICIENT_MOTION or decided.verdict.still_phone
        waited = now_utc_ns - state.first_in_view_ns >= self.options.unmatched_s * SECOND_NS
        interval_ns = self.options.min_interval_s * SECOND_NS
        rested = state.last_asked_ns is None or now_utc_ns - state.last_asked_ns >= interval_ns
        near = tallest_person_px >= self.options.min_person_height_px
        if not (still or waited) or not rested or not near or state.requests >= self.options.max_requests:
            return None
        state.last_asked_ns, state.requests = now_utc_ns, state.requests + 1
        reason = AskReason.STILL_PHONE if still else AskReason.NO_MATCH
        return Ask(tuple(float(b) for b in random_rhythm(self.rng)), reason)

    def requests(self, device: str) -> int:
        """How many requests went to ``device``'s phone."""
        state = self._phones.get(device)
        return 0 if state is None else state.requests

    def forget(self, device: str) -> None:
        """Drop a phone's state (its grant was deleted)."""
        self._phones.pop(device, None)
