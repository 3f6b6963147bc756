"""Replay and reorder protection for one grant's batch sequence numbers (pure).

A batch's ``sequence`` is the grid index of its first sample (docs/protocol.md): it grows strictly
along the stream and across app restarts. The window accepts each sequence once, allows batches to
arrive out of order by up to ``tolerance`` grid steps behind the newest one seen, and refuses the
rest. The tolerance defaults to the phone's history span (10 s of 100 Hz samples), so the history a
late follower fetches after live batches already arrived is still accepted.
"""

from __future__ import annotations

from vehicle_sdk.receiver.rejections import RejectReason, Rejected

DEFAULT_REORDER_TOLERANCE_STEPS = 1000


class SequenceWindow:
    """Which sequence numbers of one grant were accepted (memory bounded by the tolerance)."""

    def __init__(self, tolerance_steps: int = DEFAULT_REORDER_TOLERANCE_STEPS) -> None:
        if tolerance_steps < 0:
            raise ValueError("tolerance_steps must be >= 0")
        self._tolerance = tolerance_steps
        self._newest: int | None = None
        self._seen: set[int] = set()

    @property
    def newest(self) -> int | None:
        """The highest sequence accepted so far, or None."""
        return self._newest

    def check(self, sequence: int) -> None:
        """Raise :class:`Rejected` (replayed / reordered beyond tolerance) if ``sequence`` may not be accepted."""
        if sequence in self._seen:
            raise Rejected(RejectReason.REPLAYED, f"sequence {sequence} already accepted")
        if self._newest is not None and sequence < self._newest - self._tolerance:
            raise Rejected(
                RejectReason.REORDERED_BEYOND_TOLERANCE,
                f"sequence {sequence} is {self._newest - sequence} steps behind {self._newest}",
            )

    def accept(self, sequence: int) -> None:
        """Record ``sequence`` as accepted (call only after :meth:`check` and authentication passed)."""
        self.check(sequence)
        self._seen.add(sequence)
        if self._newest is None or sequence > self._newest:
            self._newest = sequence
            floor = sequence - self._tolerance
            self._seen = {seen for seen in self._seen if seen >= floor}
