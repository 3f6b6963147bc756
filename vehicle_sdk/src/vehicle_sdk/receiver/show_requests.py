"""The vehicle's show requests: ask a rider's phone to prompt a gesture (docs/protocol.md, "Show requests").

Pure (no I/O): :func:`build_show_request` makes the ``ShowRequest`` (a fresh 16-byte nonce, the rhythm, its
start and deadline on the vehicle's clock), :class:`ShowSequences` numbers them per grant the way results
are numbered (strictly increasing across restarts without a stored counter), and
:func:`shared_proto.show.seal_show_request` signs and seals it; ``VehicleReceiver.send_show_request`` puts it
on ``show/{grant_id}``.
"""

from __future__ import annotations

import os
import threading

from rendezvous.v1 import match_pb2
from shared_proto import contract
from shared_proto.show import check_show_request

DEFAULT_LEAD_NS = 1_500_000_000
"""How long after sending the first beat lies by default: time for the phone to show the prompt and the rider to read it."""

ANSWER_ALLOWANCE_NS = 4_000_000_000
"""How long after the last beat an answer still counts by default: a human reaction time (0.5-3 s) and the last move."""


def build_show_request(
    ride_id: str,
    grant_id: bytes,
    vehicle_id: str,
    beat_offsets_ms,
    kind: int,
    *,
    start_utc_ns: int,
    sequence: int,
    deadline_utc_ns: int | None = None,
    nonce: bytes | None = None,
) -> match_pb2.ShowRequest:
    """A well-formed ShowRequest (``ValueError``, a ``ShowRequestError``, otherwise).

    ``beat_offsets_ms`` are ms after ``start_utc_ns`` (the first 0, e.g. ``vehicle_sdk.gesture.random_rhythm``'s
    seconds times 1000); ``kind`` a ``rendezvous.v1.GestureKind``; the deadline defaults to the last beat plus
    :data:`ANSWER_ALLOWANCE_NS`; the nonce to 16 fresh random bytes.
    """
    beats = [int(round(beat)) for beat in beat_offsets_ms]
    if deadline_utc_ns is None:
        deadline_utc_ns = start_utc_ns + (beats[-1] if beats else 0) * 1_000_000 + ANSWER_ALLOWANCE_NS
    request = match_pb2.ShowRequest(
        ride_id=ride_id,
        vehicle_id=vehicle_id,
        grant_id=bytes(grant_id),
        nonce=os.urandom(contract.SHOW_NONCE_BYTES) if nonce is None else bytes(nonce),
        gesture=match_pb2.Gesture(kind=kind, beat_offsets_ms=beats),
        start_utc_ns=int(start_utc_ns),
        deadline_utc_ns=int(deadline_utc_ns),
        sequence=int(sequence),
    )
    return check_show_request(request)


class ShowSequences:
    """Per-grant sequence numbers of show requests: the later of the last one plus one and the vehicle's clock
    in microseconds, so they keep increasing across a vehicle restart (the phone accepts only requests above
    the last it accepted). Thread-safe; :meth:`forget_except` drops the grants no longer held."""

    def __init__(self) -> None:
        self._last: dict[tuple[str, bytes], int] = {}
        self._lock = threading.Lock()

    def next(self, ride_id: str, grant_id: bytes, now_utc_ns: int) -> int:
        """The next sequence number of the grant's requests."""
        key = (ride_id, bytes(grant_id))
        with self._lock:
            sequence = max(self._last.get(key, -1) + 1, now_utc_ns // 1000)
            self._last[key] = sequence
            return sequence

    def forget_except(self, held: set[tuple[str, bytes]]) -> None:
        """Keep only the grants in ``held`` ((ride id, grant id) pairs)."""
        with self._lock:
            for key in [key for key in self._last if key not in held]:
                del self._last[key]
