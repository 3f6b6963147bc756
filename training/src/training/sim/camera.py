"""The static pinhole dashcam of a simulated scene.

World frame as in :mod:`training.sim.geometry` (x right, y forward, z up, ground z = 0). The camera
frame is OpenCV's (x right, y down, z along the optical axis). The camera stands at
(0, 0, ``height_m``), yawed and pitched slightly, and images at the video's resolution; the
nominal sensor resolution is kept for the record (the video is the sensor image scaled down to
the vehicle's working size, as the paper scaled 1920x1080 to 691x389).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from training.sim.geometry import intrinsic_matrix, pinhole_project, rot_x

_WORLD_TO_LEVEL_CAMERA = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

VIDEO_SIZE_PX: tuple[int, int] = (690, 388)
"""Default (width, height) of the video: the vehicle's 691x389 working size rounded down to even,
because every MPEG-4 encoder OpenCV ships truncates odd sizes (a 691x389 video reads back 690x388)."""


@dataclass(frozen=True)
class Camera:
    """A pinhole camera; all lengths in metres, angles in radians, image quantities in pixels.

    Attributes:
        width_px, height_px: image size of the video.
        sensor_width_px, sensor_height_px: nominal sensor resolution the video is scaled from.
        hfov_rad: horizontal field of view.
        fx_px, fy_px, cx_px, cy_px: intrinsics at the video's resolution.
        height_m: camera height above the ground.
        pitch_rad: downward tilt of the optical axis (positive looks down).
        yaw_rad: rotation of the optical axis about the vertical (positive looks right).
        roll_rad: rotation about the optical axis.
    """

    width_px: int
    height_px: int
    sensor_width_px: int
    sensor_height_px: int
    hfov_rad: float
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    height_m: float
    pitch_rad: float
    yaw_rad: float
    roll_rad: float

    @property
    def world_to_camera(self) -> np.ndarray:
        """[3, 3] rotation taking world vectors to camera-frame vectors."""
        level = _WORLD_TO_LEVEL_CAMERA @ np.array(
            [
                [np.cos(self.yaw_rad), -np.sin(self.yaw_rad), 0.0],
                [np.sin(self.yaw_rad), np.cos(self.yaw_rad), 0.0],
                [0.0, 0.0, 1.0],
            ]
        )
        return np.asarray(_roll(self.roll_rad) @ rot_x(self.pitch_rad) @ level)

    @property
    def position_m(self) -> np.ndarray:
        """[3] camera centre in the world."""
        return np.array([0.0, 0.0, self.height_m])

    @property
    def intrinsics(self) -> np.ndarray:
        """[3, 3] camera matrix K."""
        return intrinsic_matrix(self.fx_px, self.fy_px, self.cx_px, self.cy_px)

    def to_camera(self, points_world_m: np.ndarray) -> np.ndarray:
        """Camera-frame coordinates [..., 3] (metres, z = depth) of world points [..., 3]."""
        return (np.asarray(points_world_m) - self.position_m) @ self.world_to_camera.T

    def project(self, points_world_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates and depth of world points.

        Args:
            points_world_m: [..., 3] world points, metres.

        Returns:
            (pixels [..., 2] (x, y), depth_m [...]); points at depth ≤ 0.05 m get depth 0.05 m so
            the division stays finite (callers drop them by depth).
        """
        return pinhole_project(self.to_camera(points_world_m), self.fx_px, self.fy_px, self.cx_px, self.cy_px)

    def as_json(self) -> dict[str, float | int | list[list[float]]]:
        """A JSON-able description for scene.json."""
        return {
            "width_px": self.width_px,
            "height_px": self.height_px,
            "sensor_width_px": self.sensor_width_px,
            "sensor_height_px": self.sensor_height_px,
            "hfov_deg": float(np.degrees(self.hfov_rad)),
            "intrinsics_px": self.intrinsics.tolist(),
            "height_m": self.height_m,
            "pitch_deg": float(np.degrees(self.pitch_rad)),
            "yaw_deg": float(np.degrees(self.yaw_rad)),
            "roll_deg": float(np.degrees(self.roll_rad)),
        }


def _roll(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def random_camera(rng: np.random.Generator, video_size_px: tuple[int, int] = VIDEO_SIZE_PX) -> Camera:
    """A dashcam drawn from the simulator's ranges: height 0.8–1.5 m, pitch 0–6° down, yaw ±5°,
    roll ±1.5°, HFOV 60–90°, sensor 1280x720 or 1920x1080, principal point within 1% of the centre."""
    width, height = video_size_px
    sensor = (1920, 1080) if rng.random() < 0.5 else (1280, 720)
    hfov = np.radians(rng.uniform(60.0, 90.0))
    fx = (width / 2.0) / np.tan(hfov / 2.0)
    return Camera(
        width_px=width,
        height_px=height,
        sensor_width_px=sensor[0],
        sensor_height_px=sensor[1],
        hfov_rad=float(hfov),
        fx_px=float(fx),
        fy_px=float(fx * rng.uniform(0.995, 1.005)),
        cx_px=float(width / 2.0 + rng.uniform(-0.01, 0.01) * width),
        cy_px=float(height / 2.0 + rng.uniform(-0.01, 0.01) * height),
        height_m=float(rng.uniform(0.8, 1.5)),
        pitch_rad=float(np.radians(rng.uniform(0.0, 6.0))),
        yaw_rad=float(np.radians(rng.uniform(-5.0, 5.0))),
        roll_rad=float(np.radians(rng.uniform(-1.5, 1.5))),
    )
