"""Phone-to-vehicle clock offset, NTP style, from ClockProbe/ClockReply exchanges (pure).

For one exchange (t1 vehicle send, t2 phone receive, t3 phone send, t4 vehicle receive):
``offset = ((t2 - t1) + (t3 - t4)) / 2`` (phone time = vehicle time + offset) and
``delay = (t4 - t1) - (t3 - t2)``. Whatever the path asymmetry, the true offset lies within
``offset ± delay / 2``; the exchange with the smallest delay gives the tightest bound, so the estimator
keeps the recent exchanges and reports the one of minimum delay (NTP's clock filter, RFC 5905 §10).

Replies are authenticated (sealed under the grant's key, bound to the probe's challenge), so a forger
cannot add exchanges at all. The estimate is robust besides: with three or more exchanges, one whose
offset lies further from their median than its own half-delay plus ``outlier_margin_ns`` is set aside,
so that a single bad exchange (a phone whose clock stepped, a reply stuck in a queue on one leg) cannot
move the estimate even when its delay happens to look small.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

# An exchange slower than this is not a clock measurement worth keeping.
DEFAULT_MAX_DELAY_NS = 1_000_000_000
# How far an exchange's offset may lie from the median beyond its own half-delay (clock drift over a
# 16-probe history, and scheduling noise).
DEFAULT_OUTLIER_MARGIN_NS = 2_000_000


class ClockExchangeError(ValueError):
    """An exchange's four timestamps are not consistent (negative delay, phone time running backwards)."""


@dataclass(frozen=True)
class ClockExchange:
    """One probe's four timestamps (UTC ns: t1, t4 on the vehicle's clock; t2, t3 on the phone's)."""

    vehicle_send_utc_ns: int
    phone_receive_utc_ns: int
    phone_send_utc_ns: int
    vehicle_receive_utc_ns: int

    @property
    def offset_ns(self) -> int:
        """Phone clock minus vehicle clock, ns."""
        return (
            (self.phone_receive_utc_ns - self.vehicle_send_utc_ns)
            + (self.phone_send_utc_ns - self.vehicle_receive_utc_ns)
        ) // 2

    @property
    def delay_ns(self) -> int:
        """Round-trip time spent on the network, ns."""
        return (self.vehicle_receive_utc_ns - self.vehicle_send_utc_ns) - (
            self.phone_send_utc_ns - self.phone_receive_utc_ns
        )


@dataclass(frozen=True)
class ClockOffset:
    """The current estimate: phone time = vehicle time + ``offset_ns``, true within ± ``uncertainty_ns``."""

    offset_ns: int
    uncertainty_ns: int
    delay_ns: int
    exchanges: int

    def phone_to_vehicle_utc_ns(self, phone_utc_ns: int) -> int:
        """A phone timestamp on the vehicle's clock."""
        return phone_utc_ns - self.offset_ns

    def vehicle_to_phone_utc_ns(self, vehicle_utc_ns: int) -> int:
        """A vehicle timestamp on the phone's clock."""
        return vehicle_utc_ns + self.offset_ns


class ClockOffsetEstimator:
    """Keeps the last ``history`` exchanges and estimates from the one of minimum delay."""

    def __init__(
        self,
        history: int = 16,
        max_delay_ns: int = DEFAULT_MAX_DELAY_NS,
        outlier_margin_ns: int = DEFAULT_OUTLIER_MARGIN_NS,
    ) -> None:
        if history < 1:
            raise ValueError("history must be >= 1")
        self._exchanges: deque[ClockExchange] = deque(maxlen=history)
        self._max_delay_ns = max_delay_ns
        self._outlier_margin_ns = outlier_margin_ns

    def add(self, exchange: ClockExchange) -> None:
        """Add one exchange; :class:`ClockExchangeError` if its timestamps cannot be a real exchange."""
        if exchange.vehicle_receive_utc_ns < exchange.vehicle_send_utc_ns:
            raise ClockExchangeError("vehicle clock ran backwards during the exchange")
        if exchange.phone_send_utc_ns < exchange.phone_receive_utc_ns:
            raise ClockExchangeError("phone replied before it received the probe")
        if not 0 <= exchange.delay_ns <= self._max_delay_ns:
            raise ClockExchangeError(f"delay {exchange.delay_ns} ns outside [0, {self._max_delay_ns}]")
        self._exchanges.append(exchange)

    def _consistent(self) -> list[ClockExchange]:
        """The kept exchanges whose offsets agree with their median (all of them when fewer than three)."""
        exchanges = list(self._exchanges)
        if len(exchanges) < 3:
            return exchanges
        offsets = sorted(exchange.offset_ns for exchange in exchanges)
        middle = len(offsets) // 2
        median = offsets[middle] if len(offsets) % 2 else (offsets[middle - 1] + offsets[middle]) // 2
        kept = [e for e in exchanges if abs(e.offset_ns - median) <= e.delay_ns // 2 + self._outlier_margin_ns]
        return kept or exchanges

    def estimate(self) -> ClockOffset | None:
        """The minimum-delay estimate over the consistent kept exchanges, or None before the first one."""
        if not self._exchanges:
            return None
        best = min(self._consistent(), key=lambda exchange: exchange.delay_ns)
        return ClockOffset(
            offset_ns=best.offset_ns,
            uncertainty_ns=(best.delay_ns + 1) // 2,
            delay_ns=best.delay_ns,
            exchanges=len(self._exchanges),
        )
