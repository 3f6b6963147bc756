import pytest
from rendezvous.v1 import match_pb2

from vehicle_sdk.matching import Decision


def test_every_decision_round_trips_through_its_wire_value() -> None:
    for decision in Decision:
        assert Decision.from_wire(decision.to_wire()) is decision
    assert Decision.MATCH.to_wire() == match_pb2.DECISION_MATCH


def test_unspecified_is_not_a_decision() -> None:
    with pytest.raises(ValueError):
        Decision.from_wire(match_pb2.DECISION_UNSPECIFIED)
