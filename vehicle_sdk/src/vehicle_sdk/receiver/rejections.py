"""Why the receiver refused a message: one reason per failed check, a counter per reason, and a
structured JSON log line per rejection (rate-limited, so a flood cannot flood the log too)."""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import Counter
from enum import Enum

LOGGER = logging.getLogger("vehicle_sdk.receiver")


class RejectReason(str, Enum):
    """Every way a message can fail the receiver's checks (the value is the counter's name)."""

    OVERSIZED = "oversized"
    GARBAGE = "garbage"
    BAD_KEY = "bad_key"
    WRONG_RIDE = "wrong_ride"
    FOREIGN = "foreign"
    FORGED_SIGNATURE = "forged_signature"
    BAD_PURPOSE = "bad_purpose"
    BAD_FIELDS = "bad_fields"
    VALIDITY_TOO_LONG = "validity_too_long"
    EXPIRED = "expired"
    NOT_YET_VALID = "not_yet_valid"
    UNBOOKED = "unbooked"
    TOO_MANY_GRANTS = "too_many_grants"
    CONFLICTING_GRANT = "conflicting_grant"
    REVOKED = "revoked"
    UNKNOWN_GRANT = "unknown_grant"
    REPLAYED = "replayed"
    REORDERED_BEYOND_TOLERANCE = "reordered_beyond_tolerance"
    TAMPERED = "tampered"
    MALFORMED_BATCH = "malformed_batch"
    SEQUENCE_MISMATCH = "sequence_mismatch"
    OUT_OF_GRANT = "out_of_grant"
    BAD_CLOCK_REPLY = "bad_clock_reply"
    TOO_MANY_PEERS = "too_many_peers"


# Batches of grants this vehicle does not hold are the normal traffic of a busy network, not an
# attack: counted, never logged above DEBUG.
QUIET_REASONS = frozenset({RejectReason.UNKNOWN_GRANT})


class Rejected(Exception):
    """A message failed a check. ``reason`` names the check, ``detail`` says what was seen."""

    def __init__(self, reason: RejectReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail


class RejectionLog:
    """Thread-safe counters by reason, plus one JSON log line per rejection.

    At most ``log_lines_per_second`` lines per reason are written (0: none above DEBUG); the next line
    written for that reason carries ``"suppressed": n`` for the ones left out.
    """

    def __init__(self, logger: logging.Logger = LOGGER, log_lines_per_second: float = 20.0) -> None:
        self._logger = logger
        self._interval_s = 1.0 / log_lines_per_second if log_lines_per_second > 0 else float("inf")
        self._counts: Counter[str] = Counter()
        self._last_line_s: dict[RejectReason, float] = {}
        self._suppressed: Counter[RejectReason] = Counter()
        self._lock = threading.Lock()

    def record(self, rejection: Rejected, **context: object) -> None:
        """Count ``rejection`` and log it as ``{"event": "rejected", "reason", "detail", ...context}``."""
        reason = rejection.reason
        now_s = time.monotonic()
        with self._lock:
            self._counts[reason.value] += 1
            if reason in QUIET_REASONS or self._interval_s == float("inf"):
                level = logging.DEBUG
            elif now_s - self._last_line_s.get(reason, -float("inf")) >= self._interval_s:
                level = logging.WARNING
                self._last_line_s[reason] = now_s
            else:
                self._suppressed[reason] += 1
                return
            suppressed = self._suppressed.pop(reason, 0)
        if not self._logger.isEnabledFor(level):
            return
        line = {"event": "rejected", "reason": reason.value, "detail": rejection.detail}
        line.update({key: value for key, value in context.items() if value is not None})
        if suppressed:
            line["suppressed"] = suppressed
        self._logger.log(level, json.dumps(line, sort_keys=True, default=str))

    def counts(self) -> dict[str, int]:
        """A snapshot of the counters, by reason value (reasons never seen are absent)."""
        with self._lock:
            return dict(self._counts)
