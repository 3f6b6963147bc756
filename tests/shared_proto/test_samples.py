import numpy as np
import pytest

from shared_proto.imu.samples import (
    STANDARD_GRAVITY_MPS2,
    FixedBootClock,
    ImuSamples,
    core_motion_user_acceleration_to_mps2,
    from_android,
    from_core_motion,
    gravity_g_from_attitude,
    physical_acceleration_to_core_motion_g,
)

CLOCK = FixedBootClock(1_700_000_000_000_000_000)


def test_core_motion_user_acceleration_is_the_negative_of_physical_in_g():
    user = np.array([[0.1, -0.2, 0.5]])
    assert np.allclose(core_motion_user_acceleration_to_mps2(user), -user * STANDARD_GRAVITY_MPS2)
    assert np.allclose(physical_acceleration_to_core_motion_g(core_motion_user_acceleration_to_mps2(user)), user)


def test_from_core_motion_stamps_utc_and_converts_units():
    samples = from_core_motion(np.array([1.5, 1.51]), np.array([[1.0, 0, 0], [0, 0, 0]]), np.zeros((2, 3)), CLOCK)
    assert samples.utc_ns.tolist() == [CLOCK.boot_utc_ns + 1_500_000_000, CLOCK.boot_utc_ns + 1_510_000_000]
    assert samples.acceleration_mps2[0, 0] == pytest.approx(-STANDARD_GRAVITY_MPS2)


def test_from_android_keeps_the_physical_sign():
    samples = from_android(np.array([10, 20]), np.array([[1.0, 2, 3], [4, 5, 6]]), np.ones((2, 3)), CLOCK)
    assert samples.acceleration_mps2.tolist() == [[1, 2, 3], [4, 5, 6]]
    assert samples.utc_ns[1] == CLOCK.boot_utc_ns + 20


def test_shapes_are_checked():
    with pytest.raises(ValueError, match="acceleration_mps2"):
        ImuSamples(np.zeros(2, np.int64), np.zeros((3, 3)), np.zeros((2, 3)))


def test_indexing_and_empty():
    samples = ImuSamples(np.arange(4), np.ones((4, 3)), np.zeros((4, 3)))
    assert len(samples[1:3]) == 2
    assert len(samples[np.array([True, False, True, False])]) == 2
    assert len(ImuSamples.empty()) == 0


def test_gravity_from_identity_attitude_points_down_the_screen():
    assert np.allclose(gravity_g_from_attitude(np.array([[1.0, 0, 0, 0]])), [[0, 0, -1]])
    # Rolled 90° about y: the device x axis now points down.
    half = np.sqrt(0.5)
    assert np.allclose(np.abs(gravity_g_from_attitude(np.array([[half, 0, half, 0]]))), [[1, 0, 0]])
