import numpy as np

from phone_sdk.grid import SAMPLE_PERIOD_NS, UniformImuSeries
from phone_sdk.motion import (
    LOW_MOTION_STD_MPS2,
    MotionMonitor,
    acceleration_magnitude_std,
    has_sufficient_motion,
    is_sufficient_motion,
)


def _series(acceleration: np.ndarray, start_index: int = 0) -> UniformImuSeries:
    count = len(acceleration)
    return UniformImuSeries(start_index * SAMPLE_PERIOD_NS, SAMPLE_PERIOD_NS, acceleration, np.zeros((count, 3)), np.zeros(count, bool))


def test_threshold_is_the_papers():
    rng = np.random.default_rng(0)
    still = rng.normal(0, 0.005, (500, 3))
    moving = rng.normal(0, 0.5, (500, 3))
    assert LOW_MOTION_STD_MPS2 == 0.02
    assert not has_sufficient_motion(still) and has_sufficient_motion(moving)
    assert acceleration_magnitude_std(np.full((10, 3), np.nan)) == 0.0
    assert is_sufficient_motion(0.02) and not is_sufficient_motion(0.0199)


def test_monitor_reports_changes_once_the_window_is_full():
    heard = []
    monitor = MotionMonitor(heard.append)
    rng = np.random.default_rng(1)
    moving = rng.normal(0, 0.5, (600, 3))
    still = np.full((1000, 3), 0.01)
    index = 0
    for block in np.split(np.concatenate([moving, still]), 160):
        monitor.push(_series(block, index))
        index += len(block)
    assert [status.sufficient for status in heard] == [True, False]
    assert heard[0].window_end_utc_ns == 499 * SAMPLE_PERIOD_NS
    assert heard[1].acceleration_std_mps2 < LOW_MOTION_STD_MPS2
