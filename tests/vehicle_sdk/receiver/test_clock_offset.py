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


def test_one_outlier_with_a_small_delay_does_not_move_the_estimate():
    """A phone whose clock stepped once, or a reply held on one leg, can look like the best exchange."""
    honest = [_exchange(1_000_000_000 * i, out_ns, back_ns)
              for i, (out_ns, back_ns) in enumerate([(300_000, 300_000), (250_000, 400_000), (500_000, 200_000)])]
    # 50 ms off with a 100 µs round trip: the minimum-delay rule alone would take it.
    outlier = ClockExchange(10_000_000_000, 10_000_000_000 + OFFSET_NS + 50_000_000 + 50_000,
                            10_000_000_000 + OFFSET_NS + 50_000_000 + 100_000, 10_000_000_000 + 150_000)
    assert outlier.delay_ns == 100_000 and abs(outlier.offset_ns - OFFSET_NS) > 40_000_000

    estimator = ClockOffsetEstimator(history=8)
    for exchange in honest:
        estimator.add(exchange)
    before = estimator.estimate()
    estimator.add(outlier)
    after = estimator.estimate()
    assert after.offset_ns == before.offset_ns and after.delay_ns == before.delay_ns == 600_000
    assert abs(after.offset_ns - OFFSET_NS) <= after.uncertainty_ns
    assert after.exchanges == 4  # kept, only set aside

    # Where it lands matters not: before, between or after the honest exchanges.
    for position in range(4):
        estimator = ClockOffsetEstimator(history=8)
        for exchange in honest[:position] + [outlier] + honest[position:]:
            estimator.add(exchange)
        assert estimator.estimate().offset_ns == before.offset_ns, position


def test_with_fewer_than_three_exchanges_there_is_no_majority_to_set_one_aside():
    estimator = ClockOffsetEstimator()
    estimator.add(_exchange(0, 300_000, 300_000))
    estimator.add(ClockExchange(1_000_000_000, 1_000_000_000 + OFFSET_NS + 50_050_000,
                                1_000_000_000 + OFFSET_NS + 50_100_000, 1_000_150_000))
    assert estimator.estimate().delay_ns == 100_000  # the minimum-delay rule, as documented


def test_a_real_clock_step_is_followed_once_it_is_the_majority():
    estimator = ClockOffsetEstimator(history=5)
    for i in range(2):
        estimator.add(_exchange(1_000_000_000 * i, 200_000, 200_000))
    stepped = lambda t1, delay_ns: ClockExchange(t1, t1 + delay_ns // 2 + OFFSET_NS + 80_000_000,
                                                 t1 + delay_ns // 2 + OFFSET_NS + 80_050_000, t1 + delay_ns + 50_000)
    for i in range(3):
        estimator.add(stepped(10_000_000_000 + 1_000_000_000 * i, 600_000 + 100_000 * i))
    estimate = estimator.estimate()
    assert abs(estimate.offset_ns - (OFFSET_NS + 80_000_000)) <= estimate.uncertainty_ns
    assert estimate.delay_ns == 600_000
