"""shared_proto.imu.motion: the one motion-sufficiency rule of phone and vehicle."""

import numpy as np

from shared_proto.imu.motion import LOW_MOTION_STD_MPS2, acceleration_magnitude_std, has_sufficient_motion, is_sufficient_motion


def test_threshold_is_the_papers():
    rng = np.random.default_rng(0)
    still = rng.normal(0, 0.005, (500, 3))
    moving = rng.normal(0, 0.5, (500, 3))
    assert LOW_MOTION_STD_MPS2 == 0.02
    assert not has_sufficient_motion(still) and has_sufficient_motion(moving)
    assert acceleration_magnitude_std(np.full((10, 3), np.nan)) == 0.0
    assert is_sufficient_motion(0.02) and not is_sufficient_motion(0.0199)


def test_the_still_phone_rule_is_one_threshold_for_both_sides():
    from shared_proto.imu.motion import STILL_PHONE_STD_MPS2, is_still_phone

    assert STILL_PHONE_STD_MPS2 == 0.1
    assert is_still_phone(0.0999) and is_still_phone(0.05) and not is_still_phone(0.1)
    assert is_still_phone(0.15, threshold_mps2=0.2)
