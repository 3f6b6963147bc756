"""Where a simulated person keeps the phone, and the phone's pose over time.

Placements: ``swing`` (in the right hand, arm swinging), ``front`` (held in front of the chest,
texting), ``ear`` (right hand at the ear), ``pocket`` (right front trouser pocket). A schedule may
change placement once during a scene; the change takes about a second and the phone's pose is
blended across it, so the IMU sees the hand moving the phone from one place to the other.

Phone frame as Core Motion's: x to the right of the screen, y toward its top, z out of the screen.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from training.sim.geometry import axis_angle, orthonormalise, rot_x, rot_y
from training.sim.signals import raised_cosine, smooth_noise
from training.sim.skeleton import J, Pose

Placement = Literal["swing", "front", "ear", "pocket"]
PLACEMENTS: tuple[Placement, ...] = ("swing", "front", "ear", "pocket")


@dataclass(frozen=True)
class PlacementSchedule:
    """Placement over the scene: ``first`` until ``change_s``, then ``second`` (no change when
    ``second`` is None). The change is blended over ``blend_s`` seconds."""

    first: Placement
    second: Placement | None = None
    change_s: float = 0.0
    blend_s: float = 1.0

    def weights(self, t_s: np.ndarray) -> dict[Placement, np.ndarray]:
        """Weight [T] of each placement at times ``t_s`` [T]; the weights sum to 1."""
        out = {name: np.zeros_like(t_s, dtype=np.float64) for name in PLACEMENTS}
        if self.second is None or self.second == self.first:
            out[self.first][:] = 1.0
            return out
        ramp = raised_cosine(t_s, self.change_s, self.blend_s)
        out[self.first] += 1.0 - ramp
        out[self.second] += ramp
        return out

    def as_json(self) -> list[dict[str, float | str]]:
        """[{"start_s", "placement"}, ...] for truth.json."""
        spans: list[dict[str, float | str]] = [{"start_s": 0.0, "placement": self.first}]
        if self.second is not None and self.second != self.first:
            spans.append({"start_s": round(self.change_s, 3), "placement": self.second})
        return spans


def random_schedule(rng: np.random.Generator, seconds: float, walking: bool) -> PlacementSchedule:
    """A schedule: walkers mostly swing or text, standers mostly text or call; a quarter change once."""
    weights = np.array([0.4, 0.35, 0.1, 0.15]) if walking else np.array([0.1, 0.5, 0.3, 0.1])
    first = PLACEMENTS[int(rng.choice(len(PLACEMENTS), p=weights))]
    if rng.random() < 0.25 and seconds > 8.0:
        others = [p for p in PLACEMENTS if p != first]
        second = others[int(rng.integers(len(others)))]
        return PlacementSchedule(first, second, float(rng.uniform(0.3, 0.7) * seconds), float(rng.uniform(0.8, 1.5)))
    return PlacementSchedule(first)


@dataclass(frozen=True)
class PhoneTrajectory:
    """The phone's pose on the fine grid.

    Attributes:
        position_m: [T, 3] world position, metres.
        rotation: [T, 3, 3] phone-to-world rotation.
    """

    position_m: np.ndarray
    rotation: np.ndarray


def _frame(y_axis: np.ndarray, z_hint: np.ndarray) -> np.ndarray:
    """[T, 3, 3] phone-to-world with y along ``y_axis`` and z as close to ``z_hint`` as possible."""
    y = y_axis / np.linalg.norm(y_axis, axis=-1, keepdims=True)
    z = z_hint - np.sum(z_hint * y, axis=-1, keepdims=True) * y
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    return np.stack([np.cross(y, z), y, z], axis=-1)


def _tremor(rng: np.random.Generator, count: int, dt_s: float, angle_rad: float, cutoff_hz: float) -> np.ndarray:
    angles = np.stack([smooth_noise(rng, count, dt_s, cutoff_hz, angle_rad) for _ in range(3)], axis=-1)
    size = np.linalg.norm(angles, axis=-1)
    axis = angles / np.maximum(size, 1e-12)[:, None]
    axis[size < 1e-12] = (1.0, 0.0, 0.0)
    return axis_angle(axis, size)


def phone_trajectory(
    rng: np.random.Generator, pose: Pose, schedule: PlacementSchedule, t_s: np.ndarray
) -> PhoneTrajectory:
    """The phone's pose for a person in ``pose`` keeping it by ``schedule``.

    Args:
        rng: randomness for the grip (screen tilt, twist, hand tremor).
        pose: the carrier's articulated body on the fine grid t_s [T].
        schedule: placement over time.
        t_s: [T] fine grid, seconds.
    """
    count = t_s.shape[0]
    dt = float(t_s[1] - t_s[0])
    joints = pose.joints_m
    trunk, head, forearm, thigh = pose.trunk, pose.head, pose.r_forearm, pose.r_thigh
    hand = joints[:, J["r_hand"]]
    candidates: dict[Placement, tuple[np.ndarray, np.ndarray]] = {}
    twist = rng.uniform(0.2, 0.5) * _swing_angle_rad(pose)
    along = forearm[:, :, 0]
    swing_rot = _frame(along, -forearm[:, :, 1]) @ rot_y(twist)
    candidates["swing"] = (hand - 0.1 * along, swing_rot)
    tilt = np.radians(rng.uniform(35.0, 55.0))
    front_y = np.einsum("tij,j->ti", trunk, [np.cos(tilt), 0.0, np.sin(tilt)])
    front_z = np.einsum("tij,j->ti", trunk, [-np.sin(tilt), 0.0, np.cos(tilt)])
    front_rot = _frame(front_y, front_z) @ _tremor(rng, count, dt, np.radians(0.6), 1.2)
    front_pos = hand + np.stack([smooth_noise(rng, count, dt, 1.0, 0.0007) for _ in range(3)], axis=-1)
    candidates["front"] = (front_pos, front_rot)
    ear_y = np.einsum("tij,j->ti", head, [0.3, 0.0, 0.95])
    ear_z = head[:, :, 1]
    candidates["ear"] = (hand, _frame(ear_y, ear_z) @ _tremor(rng, count, dt, np.radians(0.8), 1.5))
    hip = joints[:, J["r_hip"]]
    pocket_pos = hip + np.einsum("tij,j->ti", thigh, [0.07, -0.01, -0.12])
    candidates["pocket"] = (pocket_pos, _frame(thigh[:, :, 2], thigh[:, :, 0]) @ rot_x(np.radians(rng.uniform(-10, 10))))
    weights = schedule.weights(t_s)
    position = sum(weights[name][:, None] * candidates[name][0] for name in PLACEMENTS)
    blended = sum(weights[name][:, None, None] * candidates[name][1] for name in PLACEMENTS)
    return PhoneTrajectory(position_m=np.asarray(position), rotation=orthonormalise(np.asarray(blended)))


def _swing_angle_rad(pose: Pose) -> np.ndarray:
    """Swing angle of the right forearm about the body's left axis, radians [T] (the wrist's
    pronation follows the arm swing)."""
    along = pose.r_forearm[:, :, 0]
    forward = np.sum(along * pose.trunk[:, :, 0], axis=-1)
    down = -np.sum(along * pose.trunk[:, :, 2], axis=-1)
    return np.arctan2(forward, down)
