import pytest

from vehicle_sdk.receiver.rejections import RejectReason, Rejected
from vehicle_sdk.receiver.sequence_window import SequenceWindow


def test_each_sequence_is_accepted_once_and_late_ones_within_tolerance():
    window = SequenceWindow(tolerance_steps=30)
    for sequence in (0, 10, 30, 20):
        window.accept(sequence)
    assert window.newest == 30
    with pytest.raises(Rejected) as replay:
        window.check(20)
    assert replay.value.reason == RejectReason.REPLAYED
    window.accept(100)
    with pytest.raises(Rejected) as late:
        window.check(60)
    assert late.value.reason == RejectReason.REORDERED_BEYOND_TOLERANCE
    window.accept(70)


def test_memory_stays_bounded_by_the_tolerance():
    window = SequenceWindow(tolerance_steps=50)
    for sequence in range(0, 100_000, 10):
        window.accept(sequence)
    assert len(window._seen) <= 6
