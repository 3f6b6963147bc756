import numpy as np

from vehicle_sdk.receiver.imu_buffer import ImuBuffer


def test_samples_land_on_their_grid_slot_and_old_ones_roll_out():
    buffer = ImuBuffer(capacity_samples=50, period_ns=10)
    rows = np.arange(60, dtype=float)[:, None].repeat(6, axis=1)
    assert buffer.insert(100, rows[20:30], np.zeros(10, bool)) == 10
    assert buffer.insert(90, rows[10:20], np.zeros(10, bool)) == 10  # late batch, still in span
    utc_ns, samples, _ = buffer.series()
    assert list(utc_ns) == [10 * g for g in range(90, 110)]
    assert np.array_equal(samples, rows[10:30])
    buffer.insert(140, rows[:10], np.zeros(10, bool))
    assert buffer.insert(95, rows[:5], np.zeros(5, bool)) == 0  # older than the ring's span
    assert len(buffer) == 20 and buffer.newest_utc_ns == 1490  # 90..99 were overwritten by 140..149


def test_clear_forgets_values_too():
    buffer = ImuBuffer(capacity_samples=8, period_ns=10)
    buffer.insert(0, np.ones((4, 6)), np.zeros(4, bool))
    buffer.clear()
    assert len(buffer) == 0 and not buffer._samples.any()
