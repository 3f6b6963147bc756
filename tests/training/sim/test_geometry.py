import numpy as np
from shared_proto.imu.samples import gravity_g_from_attitude

from training.sim.geometry import axis_angle, body_rate_radps, orthonormalise, quaternion_wxyz, rot_x, rot_z


def test_body_rate_of_a_steady_spin_is_its_rate_in_the_body_frame() -> None:
    dt = 1 / 300
    t = np.arange(600) * dt
    tilt = rot_x(0.4)
    rotation = tilt @ rot_z(1.5 * t)
    rate = body_rate_radps(rotation, dt)
    np.testing.assert_allclose(rate[5:-5], np.tile([0.0, 0.0, 1.5], (590, 1)), atol=1e-4)


def test_quaternion_matches_core_motion_gravity_convention() -> None:
    rotation = axis_angle(np.array([[1.0, 0.0, 0.0]]), np.array([0.3]))
    quaternion = quaternion_wxyz(rotation)
    expected = rotation[0].T @ np.array([0.0, 0.0, -1.0])
    np.testing.assert_allclose(gravity_g_from_attitude(quaternion)[0], expected, atol=1e-12)


def test_orthonormalise_returns_proper_rotations() -> None:
    blended = 0.5 * rot_z(np.array([0.0])) + 0.5 * rot_z(np.array([1.0]))
    fixed = orthonormalise(blended)
    np.testing.assert_allclose(fixed[0] @ fixed[0].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(fixed[0]) > 0
