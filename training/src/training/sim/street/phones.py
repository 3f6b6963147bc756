"""Where the street world's people keep their phones, and the phone's pose over time.

Eight placements: ``hand`` (swinging in the right hand), ``text`` (read in front; the arm acts as a suspension, so
the phone follows the chest through a second-order low-pass at 1–2.5 Hz instead of rigidly), ``call`` (at the ear),
``front_pocket``, ``back_pocket`` (on the right thigh, facing forward or back), ``jacket`` (an inner chest pocket on
the trunk), ``bag`` (inside a shoulder bag that swings as a damped pendulum from the shoulder, driven by the body's
own motion). A third of carriers take the phone out or put it away once during a scene.

Phone frame as Core Motion's: x to the right of the screen, y toward its top, z out of the screen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from training.sim.geometry import orthonormalise, rot_x, rot_y, rot_z
from training.sim.phone import PhoneTrajectory
from training.sim.signals import raised_cosine, smooth_noise
from training.sim.skeleton import J, Pose

PLACEMENTS = ("hand", "text", "call", "front_pocket", "back_pocket", "jacket", "bag")
IN_HAND = ("hand", "text", "call")
GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True)
class Carry:
    """A placement schedule: ``first`` until ``change_s`` then ``second`` (None: no change), blended over 1.2 s."""

    first: str
    second: str | None = None
    change_s: float = 0.0

    def weight(self, placement: str, t_s: np.ndarray) -> np.ndarray:
        """Weight [T] of ``placement`` at ``t_s``."""
        if self.second is None:
            return np.full_like(t_s, 1.0 if placement == self.first else 0.0)
        ramp = raised_cosine(t_s, self.change_s, 1.2)
        return (placement == self.first) * (1.0 - ramp) + (placement == self.second) * ramp

    def as_json(self) -> list[dict[str, object]]:
        spans: list[dict[str, object]] = [{"start_s": 0.0, "placement": self.first}]
        if self.second is not None:
            spans.append({"start_s": round(self.change_s, 3), "placement": self.second})
        return spans


def random_carry(rng: np.random.Generator, seconds: float, walking: bool, has_bag: bool) -> Carry:
    """Walkers: hand, text, pockets, jacket, bag; standers: text and calls above all."""
    weights = np.array([0.22, 0.22, 0.06, 0.16, 0.1, 0.1, 0.14]) if walking else np.array([0.06, 0.42, 0.22, 0.1, 0.05, 0.07, 0.08])
    if not has_bag:
        weights[PLACEMENTS.index("bag")] = 0.0
    weights /= weights.sum()
    first = PLACEMENTS[int(rng.choice(len(PLACEMENTS), p=weights))]
    if rng.random() < 0.33 and seconds > 8.0:
        pick = [p for p in PLACEMENTS if p != first and (has_bag or p != "bag")]
        if first in IN_HAND:
            pick = [p for p in pick if p not in IN_HAND] + ["text"] * (first != "text")
        else:
            pick = ["text", "call", "hand"]
        return Carry(first, pick[int(rng.integers(len(pick)))], float(rng.uniform(0.25, 0.75) * seconds))
    return Carry(first)


def _frame(y_axis: np.ndarray, z_hint: np.ndarray) -> np.ndarray:
    y = y_axis / np.linalg.norm(y_axis, axis=-1, keepdims=True)
    z = z_hint - np.sum(z_hint * y, axis=-1, keepdims=True) * y
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    return np.stack([np.cross(y, z), y, z], axis=-1)


def _low_pass_2nd(x: np.ndarray, dt_s: float, cutoff_hz: float, damping: float) -> np.ndarray:
    """A critically-ish damped second-order follower of ``x`` [T, D] (semi-implicit Euler)."""
    omega = 2.0 * np.pi * cutoff_hz
    y, v = x[0].copy(), np.zeros(x.shape[1])
    out = np.empty_like(x)
    for index in range(x.shape[0]):
        v += (omega * omega * (x[index] - y) - 2.0 * damping * omega * v) * dt_s
        y = y + v * dt_s
        out[index] = y
    return out


def bag_pendulum(rng: np.random.Generator, anchor_m: np.ndarray, trunk: np.ndarray, dt_s: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(position [T, 3], rotation [T, 3, 3]) of a bag on a 0.45–0.7 m strap from ``anchor_m`` [T, 3].

    A spherical pendulum in the anchor's accelerating frame, damped by the bag rubbing on the hip, integrated
    with semi-implicit Euler on the physics grid.
    """
    length = float(rng.uniform(0.45, 0.7))
    damping = float(rng.uniform(2.0, 5.0))
    accel = np.gradient(np.gradient(anchor_m, dt_s, axis=0), dt_s, axis=0)
    direction = np.array([0.0, 0.0, -1.0])
    velocity = np.zeros(3)
    out = np.empty_like(anchor_m)
    for index in range(anchor_m.shape[0]):
        force = np.array([0.0, 0.0, -GRAVITY_MPS2]) - accel[index] - damping * velocity * length
        tangential = force - np.dot(force, direction) * direction
        velocity = velocity + tangential / length * dt_s
        velocity -= np.dot(velocity, direction) * direction
        direction = direction + velocity * dt_s
        direction /= np.linalg.norm(direction)
        out[index] = direction
    position = anchor_m + length * out
    rotation = _frame(-out, trunk[:, :, 0])
    return position, rotation


def street_phone(rng: np.random.Generator, pose: Pose, carry: Carry, t_s: np.ndarray, bag_anchor_m: np.ndarray | None
                 ) -> tuple[PhoneTrajectory, np.ndarray | None]:
    """The phone's pose for ``carry``, and the bag's position [T, 3] (None without a bag)."""
    dt = float(t_s[1] - t_s[0])
    count = t_s.shape[0]
    joints, trunk, head = pose.joints_m, pose.trunk, pose.head
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    along = pose.r_forearm[:, :, 0]
    grip = rot_y(rng.uniform(-0.5, 0.5)) @ rot_z(rng.uniform(-0.3, 0.3))
    poses["hand"] = (joints[:, J["r_hand"]] + 0.05 * along, _frame(along, pose.r_forearm[:, :, 1]) @ grip)
    tilt = float(np.radians(rng.uniform(20.0, 60.0)))
    chest = joints[:, J["neck"]] + np.einsum("tij,j->ti", trunk, [0.3, -0.03, -0.3])
    cutoff = float(rng.uniform(1.0, 2.5))
    held = _low_pass_2nd(chest, dt, cutoff, 0.7) + np.stack([smooth_noise(rng, count, dt, 2.0, 0.001) for _ in range(3)], -1)
    face_y = np.einsum("tij,j->ti", trunk, [np.cos(tilt), 0.0, np.sin(tilt)])
    face_z = np.einsum("tij,j->ti", trunk, [-np.sin(tilt), 0.0, np.cos(tilt)])
    wobble = smooth_noise(rng, count, dt, 1.5, np.radians(1.5))
    poses["text"] = (held, _frame(face_y, face_z) @ rot_x(wobble))
    poses["call"] = (joints[:, J["r_hand"]], _frame(np.einsum("tij,j->ti", head, [0.25, 0.0, 0.97]), head[:, :, 1]))
    thigh = pose.r_thigh
    hip = joints[:, J["r_hip"]]
    down_thigh = -thigh[:, :, 2]
    facing = 1.0 if rng.random() < 0.5 else -1.0
    poses["front_pocket"] = (hip + np.einsum("tij,j->ti", thigh, [0.06, -0.02, -0.1]), _frame(down_thigh * facing, thigh[:, :, 0]))
    poses["back_pocket"] = (hip + np.einsum("tij,j->ti", thigh, [-0.07, -0.01, -0.02]), _frame(-down_thigh, -thigh[:, :, 0] * facing))
    poses["jacket"] = (joints[:, J["neck"]] + np.einsum("tij,j->ti", trunk, [0.08, 0.08, -0.22]),
                       _frame(trunk[:, :, 2], trunk[:, :, 0] * (1.0 if rng.random() < 0.5 else -1.0)))
    bag = None
    if bag_anchor_m is not None:
        bag, bag_rot = bag_pendulum(rng, bag_anchor_m, trunk, dt)
        poses["bag"] = (bag, bag_rot @ rot_x(rng.uniform(-np.pi, np.pi)) @ rot_y(rng.uniform(-0.5, 0.5)))
    names = [name for name in PLACEMENTS if name in poses]
    weights = {name: carry.weight(name, t_s) for name in names}
    total = np.maximum(sum(weights.values()), 1e-9)
    position = sum(weights[n][:, None] * poses[n][0] for n in names) / total[:, None]
    rotation = sum(weights[n][:, None, None] * poses[n][1] for n in names)
    return PhoneTrajectory(np.asarray(position), orthonormalise(np.asarray(rotation))), bag
