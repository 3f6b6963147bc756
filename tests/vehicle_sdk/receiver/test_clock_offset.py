import pytest

from vehicle_sdk.receiver.clock_offset import ClockExchange, ClockExchangeError, ClockOffsetEstimator

OFFSET_NS = 37_000_000  # phone ahead of the vehicle by 37 ms


def _exchange(t1, out_ns, back_ns, processing_ns=50_000):
    t2 = t1 + out_ns + OFFSET_NS
    t3 = t2 + processing_ns
    t4 = t3 - OFFSET_NS + back_ns
    return ClockExchange(t1, t2, t3, t4)


def test_minimum_delay_exchange_wins_and_bounds_the_error():
    estimator = ClockOffsetEstimator(history=8)
    assert estimator.estimate() is None
    # Asymmetric, slow exchanges are far off; the fastest one is within half its delay.
    for i, (out_ns, back_ns) in enumerate([(9_000_000, 1_000_000), (200_000, 300_000), (5_000_000, 20_000_000)]):
        estimator.add(_exchange(1_000_000_000 * i, out_ns, back_ns))
    estimate = estimator.estimate()
    assert estimate.delay_ns == 500_000
    assert abs(estimate.offset_ns - OFFSET_NS) <= estimate.uncertainty_ns
    assert estimate.exchanges == 3
    assert estimate.phone_to_vehicle_utc_ns(estimate.vehicle_to_phone_utc_ns(123)) == 123


def test_old_exchanges_leave_the_filter():
    estimator = ClockOffsetEstimator(history=2)
    estimator.add(_exchange(0, 100_000, 100_000))
    estimator.add(_exchange(1, 4_000_000, 4_000_000))
    estimator.add(_exchange(2, 3_000_000, 3_000_000))
    assert estimator.estimate().delay_ns == 6_000_000


@pytest.mark.parametrize(
    "exchange",
    [ClockExchange(100, 50, 60, 90), ClockExchange(0, 50, 40, 100), ClockExchange(0, 10, 20, 5_000_000_000)],
    ids=["vehicle-backwards", "phone-backwards", "too-slow"],
)
def test_impossible_exchanges_are_refused(exchange):
    with pytest.raises(ClockExchangeError):
        ClockOffsetEstimator().add(exchange)
