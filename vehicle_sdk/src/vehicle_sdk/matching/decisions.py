"""The four decisions a window can get, by their results-file names and their wire values."""

from __future__ import annotations

import enum

from rendezvous.v1 import match_pb2


class Decision(str, enum.Enum):
    """A window's decision, valued by its name in the offline results format (docs/contracts.md, "Offline results")."""

    MATCH = "match"
    UNCERTAIN = "uncertain"
    INSUFFICIENT_MOTION = "insufficient_motion"
    NOT_VISIBLE = "not_visible"

    def to_wire(self) -> int:
        """The ``rendezvous.v1.Decision`` value of this decision."""
        return _WIRE[self]

    @classmethod
    def from_wire(cls, value: int) -> "Decision":
        """Inverse of :meth:`to_wire`; ``ValueError`` for ``DECISION_UNSPECIFIED`` or unknown values."""
        for decision, wire in _WIRE.items():
            if wire == value:
                return decision
        raise ValueError(f"no decision has wire value {value}")


_WIRE = {
    Decision.MATCH: match_pb2.DECISION_MATCH,
    Decision.UNCERTAIN: match_pb2.DECISION_UNCERTAIN,
    Decision.INSUFFICIENT_MOTION: match_pb2.DECISION_INSUFFICIENT_MOTION,
    Decision.NOT_VISIBLE: match_pb2.DECISION_NOT_VISIBLE,
}
