"""A dashcam on a vehicle that drives toward the pickup, brakes and stops, or stands parked.

World frame as the rest of the simulator (x right, y forward, z up, ground z = 0); the vehicle drives along +y and
stops with its camera at y = 0, so the pickup area lies ahead of the final position. Per frame the camera has its
own position and rotation: the drive (cruise, braking at a constant deceleration, stop), suspension bounce, engine
and road vibration, and the nose dip under braking.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from training.sim.geometry import intrinsic_matrix, pinhole_project, rot_x, rot_z
from training.sim.signals import smooth_noise

_WORLD_TO_LEVEL_CAMERA = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

VIDEO_SIZES_PX: tuple[tuple[int, int], ...] = ((640, 480), (1280, 720), (1920, 1080))
"""Video sizes the street world records at (what dashcams write)."""


@dataclass(frozen=True)
class StreetCamera:
    """A pinhole dashcam whose pose changes per frame.

    Attributes:
        width_px, height_px: video size.
        hfov_rad: horizontal field of view.
        fx_px, fy_px, cx_px, cy_px: intrinsics at the video size.
        height_m: mounting height above the ground when at rest.
        pitch_rad: mounting pitch (positive looks down).
        yaw_rad: mounting yaw (positive looks right).
        position_m: float [F, 3] camera centre per frame, metres.
        world_to_camera: float [F, 3, 3] rotation per frame (world vectors to OpenCV camera vectors).
        speed_mps: float [F] vehicle speed per frame.
    """

    width_px: int
    height_px: int
    hfov_rad: float
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    height_m: float
    pitch_rad: float
    yaw_rad: float
    position_m: np.ndarray
    world_to_camera: np.ndarray
    speed_mps: np.ndarray

    @property
    def intrinsics(self) -> np.ndarray:
        """[3, 3] camera matrix K."""
        return intrinsic_matrix(self.fx_px, self.fy_px, self.cx_px, self.cy_px)

    def to_camera(self, frame: int, points_world_m: np.ndarray) -> np.ndarray:
        """Camera-frame coordinates [..., 3] (metres, z = depth) of world points [..., 3] at ``frame``."""
        return (np.asarray(points_world_m) - self.position_m[frame]) @ self.world_to_camera[frame].T

    def project(self, frame: int, points_world_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pixels [..., 2], depth_m [...]) of world points at ``frame``; depth floored at 0.05 m for the division."""
        return pinhole_project(self.to_camera(frame, points_world_m), self.fx_px, self.fy_px, self.cx_px, self.cy_px)

    def ground_homography(self, frame: int) -> np.ndarray:
        """[3, 3] map from ground-plane metres (x, y, 1) to pixels at ``frame``."""
        rotation, centre = self.world_to_camera[frame], self.position_m[frame]
        columns = np.stack([rotation[:, 0], rotation[:, 1], -rotation @ centre], axis=1)
        return self.intrinsics @ columns

    def as_json(self) -> dict[str, object]:
        """A JSON-able description for truth.json."""
        moving = self.speed_mps > 0.05
        return {
            "model": "street/moving-dashcam",
            "width_px": self.width_px,
            "height_px": self.height_px,
            "hfov_deg": float(np.degrees(self.hfov_rad)),
            "intrinsics_px": self.intrinsics.tolist(),
            "height_m": self.height_m,
            "pitch_deg": float(np.degrees(self.pitch_rad)),
            "yaw_deg": float(np.degrees(self.yaw_rad)),
            "start_distance_m": float(-self.position_m[0, 1]),
            "max_speed_mps": float(self.speed_mps.max()),
            "moving_frames": int(np.count_nonzero(moving)),
        }


def drive_profile(rng: np.random.Generator, t_s: np.ndarray, parked: bool) -> tuple[np.ndarray, np.ndarray]:
    """Forward position (metres, ending at 0 once stopped) and speed over ``t_s`` [F].

    The vehicle cruises at 2–8 m/s, brakes at 1–3 m/s² and stops 2–60 % of the way into the scene
    (so some windows are all driving, some all standing); parked vehicles never move.
    """
    if parked:
        return np.zeros_like(t_s), np.zeros_like(t_s)
    cruise = float(rng.uniform(2.0, 8.0))
    decel = float(rng.uniform(1.0, 3.0))
    stop_s = float(rng.uniform(0.02, 0.6) * t_s[-1]) + cruise / decel
    brake_s = stop_s - cruise / decel
    speed = np.where(t_s < brake_s, cruise, np.clip(cruise - decel * (t_s - brake_s), 0.0, None))
    travelled = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t_s))])
    return travelled - travelled[-1], speed


def random_street_camera(rng: np.random.Generator, seconds: float, fps: float) -> StreetCamera:
    """A dashcam from the street world's ranges: height 0.8–1.8 m, pitch 0–10°, HFOV 45–100°, video 640x480,
    1280x720 or 1920x1080; a quarter of vehicles parked, the rest driving up and stopping."""
    width, height = VIDEO_SIZES_PX[int(rng.choice(3, p=[0.35, 0.5, 0.15]))]
    hfov = float(np.radians(rng.uniform(45.0, 100.0)))
    fx = (width / 2.0) / np.tan(hfov / 2.0)
    frames = int(round(seconds * fps))
    t_s = np.arange(frames) / fps
    forward, speed = drive_profile(rng, t_s, parked=rng.random() < 0.25)
    mount_height = float(rng.uniform(0.8, 1.8))
    pitch = float(np.radians(rng.uniform(0.0, 10.0)))
    yaw = float(np.radians(rng.uniform(-4.0, 4.0)))
    dt = 1.0 / fps
    accel = np.gradient(speed, dt)
    moving = np.clip(speed / 2.0, 0.0, 1.0)
    bounce = smooth_noise(rng, frames, dt, 1.5, 0.006) * (0.3 + moving)
    vibration = smooth_noise(rng, frames, dt, 6.0, np.radians(0.12)) * (0.25 + moving)
    nose = np.radians(0.5) * np.clip(-accel, 0.0, None) + smooth_noise(rng, frames, dt, 1.2, np.radians(0.25)) * moving
    roll = smooth_noise(rng, frames, dt, 1.0, np.radians(0.3)) * (0.2 + moving) + smooth_noise(rng, frames, dt, 5.0, np.radians(0.08))
    lateral = smooth_noise(rng, frames, dt, 0.15, 0.15) * moving
    position = np.stack([lateral, forward, mount_height + bounce], axis=-1)
    heading = yaw + smooth_noise(rng, frames, dt, 0.2, np.radians(0.6)) * moving
    roll_m = np.stack([np.stack([np.cos(roll), -np.sin(roll), 0 * roll], -1),
                       np.stack([np.sin(roll), np.cos(roll), 0 * roll], -1),
                       np.stack([0 * roll, 0 * roll, 1 + 0 * roll], -1)], axis=-2)
    rotation = roll_m @ rot_x(pitch + nose + vibration) @ _WORLD_TO_LEVEL_CAMERA @ rot_z(-heading)
    return StreetCamera(
        width_px=width,
        height_px=height,
        hfov_rad=hfov,
        fx_px=float(fx),
        fy_px=float(fx),
        cx_px=float(width / 2.0 + rng.uniform(-0.02, 0.02) * width),
        cy_px=float(height / 2.0 + rng.uniform(-0.02, 0.02) * height),
        height_m=mount_height,
        pitch_rad=pitch,
        yaw_rad=yaw,
        position_m=position,
        world_to_camera=rotation,
        speed_mps=speed,
    )

