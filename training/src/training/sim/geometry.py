"""Rotations for the simulator: batched rotation matrices, quaternions and body rates.

World frame: x to the camera's right, y forward (away from the camera along the ground), z up;
the ground is z = 0. A rotation matrix ``R`` [..., 3, 3] maps body-frame vectors to world-frame
vectors (``v_world = R @ v_body``).
"""

from __future__ import annotations

import numpy as np


def rot_x(angle_rad: np.ndarray | float) -> np.ndarray:
    """Rotation about x by ``angle_rad`` (any shape S): [*S, 3, 3]."""
    a = np.asarray(angle_rad, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([one, zero, zero, zero, c, -s, zero, s, c], axis=-1).reshape(a.shape + (3, 3))


def rot_y(angle_rad: np.ndarray | float) -> np.ndarray:
    """Rotation about y by ``angle_rad`` (any shape S): [*S, 3, 3]."""
    a = np.asarray(angle_rad, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, zero, s, zero, one, zero, -s, zero, c], axis=-1).reshape(a.shape + (3, 3))


def rot_z(angle_rad: np.ndarray | float) -> np.ndarray:
    """Rotation about z by ``angle_rad`` (any shape S): [*S, 3, 3]."""
    a = np.asarray(angle_rad, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, zero, s, c, zero, zero, zero, one], axis=-1).reshape(a.shape + (3, 3))


def axis_angle(axis: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Rotation by ``angle_rad`` [N] about unit ``axis`` [N, 3] (Rodrigues): [N, 3, 3]."""
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle_rad, dtype=np.float64)[..., None, None]
    k = np.zeros(axis.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2] = -axis[..., 2], axis[..., 1]
    k[..., 1, 0], k[..., 1, 2] = axis[..., 2], -axis[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -axis[..., 1], axis[..., 0]
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def body_rate_radps(rotation: np.ndarray, dt_s: float) -> np.ndarray:
    """Angular velocity in the body frame, rad/s, from rotations sampled every ``dt_s`` seconds.

    Args:
        rotation: [T, 3, 3] body-to-world rotations on a uniform grid.
        dt_s: grid step, seconds.

    Returns:
        [T, 3]: ω such that dR/dt = R [ω]×, by central differences (one-sided at the ends).
    """
    derivative = np.gradient(rotation, dt_s, axis=0)
    skew = np.swapaxes(rotation, -1, -2) @ derivative
    return 0.5 * np.stack(
        [skew[:, 2, 1] - skew[:, 1, 2], skew[:, 0, 2] - skew[:, 2, 0], skew[:, 1, 0] - skew[:, 0, 1]], axis=-1
    )


def quaternion_wxyz(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z), w ≥ 0, of rotations [N, 3, 3]: [N, 4]."""
    r = np.asarray(rotation, dtype=np.float64)
    w = 0.5 * np.sqrt(np.maximum(1.0 + r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2], 0.0))
    x = 0.5 * np.sqrt(np.maximum(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2], 0.0))
    y = 0.5 * np.sqrt(np.maximum(1.0 - r[:, 0, 0] + r[:, 1, 1] - r[:, 2, 2], 0.0))
    z = 0.5 * np.sqrt(np.maximum(1.0 - r[:, 0, 0] - r[:, 1, 1] + r[:, 2, 2], 0.0))
    x = np.copysign(x, r[:, 2, 1] - r[:, 1, 2])
    y = np.copysign(y, r[:, 0, 2] - r[:, 2, 0])
    z = np.copysign(z, r[:, 1, 0] - r[:, 0, 1])
    q = np.stack([w, x, y, z], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def orthonormalise(rotation: np.ndarray) -> np.ndarray:
    """Nearest rotation matrices (by SVD) to [..., 3, 3] near-rotations, e.g. after blending."""
    u, _, vt = np.linalg.svd(rotation)
    fixed = u @ vt
    flip = np.linalg.det(fixed) < 0
    if np.any(flip):
        u[flip, :, -1] *= -1.0
        fixed = u @ vt
    return fixed


def intrinsic_matrix(fx_px: float, fy_px: float, cx_px: float, cy_px: float) -> np.ndarray:
    """[3, 3] pinhole camera matrix K."""
    return np.array([[fx_px, 0.0, cx_px], [0.0, fy_px, cy_px], [0.0, 0.0, 1.0]])


def pinhole_project(camera_points_m: np.ndarray, fx_px: float, fy_px: float, cx_px: float, cy_px: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(pixels [..., 2], depth_m [...]) of camera-frame points [..., 3] (OpenCV axes, z = depth).

    Points at depth ≤ 0.05 m are divided by 0.05 m so the result stays finite (callers drop them by depth).
    """
    depth = np.maximum(camera_points_m[..., 2], 0.05)
    px = np.stack([fx_px * camera_points_m[..., 0] / depth + cx_px, fy_px * camera_points_m[..., 1] / depth + cy_px], -1)
    return px, camera_points_m[..., 2]
