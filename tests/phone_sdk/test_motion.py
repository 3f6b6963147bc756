import numpy as np

from shared_proto.imu.grid import SAMPLE_PERIOD_NS, UniformImuSeries
from phone_sdk.motion import MotionMonitor
from shared_proto.imu.motion import LOW_MOTION_STD_MPS2


def _series(acceleration: np.ndarray, start_index: int = 0) -> UniformImuSeries:
    count = len(acceleration)
    return UniformImuSeries(start_index * SAMPLE_PERIOD_NS, SAMPLE_PERIOD_NS, acceleration, np.zeros((count, 3)), np.zeros(count, bool))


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


def test_a_phone_the_vehicle_calls_still_is_asked_to_move():
    """The issue's case: |a| std 0.05 m/s² is above the paper's 0.02 but under the vehicle's still-phone 0.1, so the
    vehicle never matches it among several people; the app must hear "move your phone a little"."""
    import json
    from pathlib import Path

    from shared_proto.imu.motion import STILL_PHONE_STD_MPS2, acceleration_magnitude_std

    heard = []
    monitor = MotionMonitor(heard.append)
    rng = np.random.default_rng(2)
    moving = rng.normal(0, 0.5, (600, 3))
    fidget = np.column_stack([0.3 + 0.05 * np.sign(np.sin(np.arange(1000) / 7.0)), np.zeros(1000), np.zeros(1000)])
    assert LOW_MOTION_STD_MPS2 < acceleration_magnitude_std(fidget) < STILL_PHONE_STD_MPS2
    index = 0
    for block in np.split(np.concatenate([moving, fidget]), 160):
        monitor.push(_series(block, index))
        index += len(block)
    assert [status.sufficient for status in heard] == [True, False]
    assert monitor.threshold_mps2 == STILL_PHONE_STD_MPS2
    # The vehicle's rule reads the same threshold: the shipped matching parameters and the evidence default.
    matching = json.loads((Path(__file__).resolve().parents[2] / "models" / "matching.json").read_text())
    assert matching["evidence"]["still_phone_std_mps2"] == STILL_PHONE_STD_MPS2
    from vehicle_sdk.matching.evidence import EvidenceOptions

    assert EvidenceOptions().still_phone_std_mps2 == STILL_PHONE_STD_MPS2
    assert EvidenceOptions().still_phone(0.05, candidates=2) and not EvidenceOptions().still_phone(0.1, candidates=2)
