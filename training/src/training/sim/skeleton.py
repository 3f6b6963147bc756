"""Articulated bodies: joint positions over time from a ground track, a gait and arm poses.

Joints are world points in metres ([T, J, 3], order :data:`JOINTS`). Walking follows the usual
kinematic description of gait: the pelvis bobs at the step frequency and sways at the stride
frequency, the arms swing opposite to the legs, the knees bend in the swing phase. The right arm
can be posed holding a phone in front (texting) or at the ear, blended smoothly with the swinging
arm when the placement changes, and raised above the head (a show-request answer, a wave).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from training.sim.geometry import rot_x, rot_y, rot_z
from training.sim.paths import RootMotion

JOINTS: tuple[str, ...] = (
    "pelvis",
    "neck",
    "head",
    "l_shoulder",
    "l_elbow",
    "l_hand",
    "r_shoulder",
    "r_elbow",
    "r_hand",
    "l_hip",
    "l_knee",
    "l_ankle",
    "r_hip",
    "r_knee",
    "r_ankle",
)
J = {name: index for index, name in enumerate(JOINTS)}

_TEXTING_STABILISATION = np.array([0.7, 0.65, 0.62])
"""Fraction of the pelvis's gait oscillation (forward, left, up) a hand holding a phone in front cancels."""

_SWINGING_HAND_COMPLIANCE = np.array([0.0, 0.0, 0.3])
"""Fraction of the pelvis's vertical gait oscillation that a loosely hanging arm (elbow and wrist) absorbs."""


_HEEL_STRIKE_SHARPNESS = 0.12


def _vault(theta: np.ndarray) -> np.ndarray:
    """Vertical pelvis excursion over the stride phase, in [-1, 1].

    The pelvis vaults over the stance leg like an inverted pendulum: highest at mid-stance (θ = 0,
    π), with a rounded cusp at each heel strike (θ = ±π/2) where the leading leg catches the fall.
    The cusp gives the sharp upward jolt once per step that dominates real walking accelerometry,
    which a plain sinusoid would lack.
    """
    eps = _HEEL_STRIKE_SHARPNESS
    arc = np.sqrt(np.cos(theta) ** 2 + eps * eps)
    return 2.0 * (arc - eps) / (np.sqrt(1.0 + eps * eps) - eps) - 1.0


@dataclass(frozen=True)
class Body:
    """Proportions and gait style of one person (lengths in metres, angles in radians)."""

    height_m: float
    arm_swing_rad: float
    hip_swing_rad: float
    bob_m: float
    sway_m: float
    lean_rad: float
    two_handed_texting: bool

    @property
    def scale(self) -> float:
        """Height relative to a 1.75 m adult."""
        return self.height_m / 1.75


def random_body(rng: np.random.Generator) -> Body:
    """A body from adult ranges: height 1.50–1.95 m, arm swing 9–18°, hip swing 18–26°,
    vertical bob 1.5–2.8 cm, lateral sway 1.5–3 cm, forward lean 2–6°."""
    return Body(
        height_m=float(rng.uniform(1.5, 1.95)),
        arm_swing_rad=float(np.radians(rng.uniform(9.0, 18.0))),
        hip_swing_rad=float(np.radians(rng.uniform(18.0, 26.0))),
        bob_m=float(rng.uniform(0.015, 0.028)),
        sway_m=float(rng.uniform(0.015, 0.03)),
        lean_rad=float(np.radians(rng.uniform(2.0, 6.0))),
        two_handed_texting=bool(rng.random() < 0.4),
    )


@dataclass(frozen=True)
class Pose:
    """A body over time.

    Attributes:
        joints_m: [T, J, 3] world positions of :data:`JOINTS`, metres.
        trunk: [T, 3, 3] trunk frame (columns forward, left, up) in the world.
        head: [T, 3, 3] head frame (columns forward, left, up).
        r_forearm: [T, 3, 3] right forearm frame (columns: along the forearm toward the hand,
            the body's left made perpendicular, their cross product).
        r_thigh: [T, 3, 3] right thigh frame (columns forward, left, up along the thigh).
    """

    joints_m: np.ndarray
    trunk: np.ndarray
    head: np.ndarray
    r_forearm: np.ndarray
    r_thigh: np.ndarray


def _apply(rotation: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    return np.einsum("tij,tj->ti", rotation, vectors)


def _limb_dirs(swing_rad: np.ndarray, abduction_rad: float, side: float) -> np.ndarray:
    """[T, 3] unit directions (body frame) of a limb hanging down, swung forward by ``swing_rad``."""
    return np.stack(
        [
            np.sin(swing_rad) * np.cos(abduction_rad),
            np.full_like(swing_rad, side * np.sin(abduction_rad)),
            -np.cos(swing_rad) * np.cos(abduction_rad),
        ],
        axis=-1,
    )


def _frame_along(along: np.ndarray, left: np.ndarray) -> np.ndarray:
    """[T, 3, 3] frames with first column ``along`` and second ``left`` made perpendicular."""
    a = along / np.linalg.norm(along, axis=-1, keepdims=True)
    lat = left - np.sum(left * a, axis=-1, keepdims=True) * a
    lat /= np.linalg.norm(lat, axis=-1, keepdims=True)
    return np.stack([a, lat, np.cross(a, lat)], axis=-1)


def articulate(body: Body, root: RootMotion, hold_front: np.ndarray, hold_ear: np.ndarray,
               raise_right: np.ndarray | None = None) -> Pose:
    """Joint positions of ``body`` following ``root``.

    Args:
        body: proportions and gait style.
        root: ground track on the fine grid (T samples).
        hold_front: [T] weight in [0, 1] of the right hand holding a phone in front of the chest.
        hold_ear: [T] weight in [0, 1] of the right hand holding a phone at the ear.
        raise_right: [T] weight in [0, 1] of the right hand raised in front of and above the head, over
            whatever else it does (``training.sim.gestures``); None: never raised.
    """
    s = body.scale
    theta, amp = root.phase_rad, root.amplitude
    hold_front = np.asarray(hold_front, dtype=np.float64)
    hold_ear = np.asarray(hold_ear, dtype=np.float64)
    free = np.clip(1.0 - hold_front - hold_ear, 0.0, 1.0)
    count = theta.shape[0]
    base = rot_z(root.heading_rad)
    hip_height = 0.53 * body.height_m * (1.0 - 0.012 * amp)
    gait_local = np.stack(
        [0.01 * amp * np.sin(2.0 * theta), body.sway_m * amp * np.cos(theta), body.bob_m * amp * _vault(theta)],
        axis=-1,
    )
    pelvis_local = gait_local + root.fidget_m
    pelvis_local[:, 2] += hip_height
    pelvis = np.concatenate([root.xy_m, np.zeros((count, 1))], axis=-1) + _apply(base, pelvis_local)
    texting_lean = 0.08 * hold_front
    stiff = 1.0 - 0.6 * hold_front
    trunk = (
        base
        @ rot_z(np.radians(4.0) * amp * stiff * np.sin(theta))
        @ rot_x(np.radians(2.0) * amp * stiff * np.cos(theta))
        @ rot_y(body.lean_rad * (0.5 + 0.5 * amp) + texting_lean)
    )
    neck = pelvis + _apply(trunk, np.tile([0.0, 0.0, 0.31 * body.height_m], (count, 1)))
    head_frame = trunk @ rot_y(0.45 * hold_front - 0.05 * hold_ear)
    head = neck + _apply(head_frame, np.tile([0.02 * s, 0.0, 0.10 * body.height_m], (count, 1)))
    half_shoulder = 0.115 * body.height_m
    shoulders = [neck + _apply(trunk, np.tile([0.0, side * half_shoulder, -0.02 * s], (count, 1))) for side in (1, -1)]
    upper_len, fore_len = 0.186 * body.height_m, 0.25 * body.height_m
    arm_joints = []
    for side_index, side in enumerate((1.0, -1.0)):
        swing = side * body.arm_swing_rad * amp * np.sin(theta) + np.radians(3.0)
        flex = np.radians(14.0) + np.radians(6.0) * amp * np.sin(side * theta)
        elbow = shoulders[side_index] + upper_len * _apply(trunk, _limb_dirs(swing, np.radians(6.0), side))
        hand = elbow + fore_len * _apply(trunk, _limb_dirs(swing + flex, np.radians(4.0), side))
        hand = hand - _apply(base, gait_local * _SWINGING_HAND_COMPLIANCE)
        arm_joints.append([elbow, hand])
    l_elbow, l_hand = arm_joints[0]
    r_elbow_free, r_hand_free = arm_joints[1]
    # A hand holding a screen to read it cancels most of the body's bounce (most of all the vertical
    # bob), which is why a texting phone moves so much less than the trunk.
    front_hand = (
        neck
        + _apply(trunk, np.tile([0.30 * s, -0.05 * s, -0.24 * s], (count, 1)))
        - _apply(base, gait_local * _TEXTING_STABILISATION)
    )
    front_elbow = shoulders[1] + _apply(trunk, np.tile([0.06 * s, -0.04 * s, -0.26 * s], (count, 1)))
    ear_hand = head + _apply(head_frame, np.tile([0.0, -0.09 * s, -0.01 * s], (count, 1)))
    ear_elbow = shoulders[1] + _apply(trunk, np.tile([0.14 * s, -0.10 * s, -0.12 * s], (count, 1)))
    r_hand = free[:, None] * r_hand_free + hold_front[:, None] * front_hand + hold_ear[:, None] * ear_hand
    r_elbow = free[:, None] * r_elbow_free + hold_front[:, None] * front_elbow + hold_ear[:, None] * ear_elbow
    if raise_right is not None:
        lift = np.clip(np.asarray(raise_right, dtype=np.float64), 0.0, 1.0)[:, None]
        raised_hand = head + _apply(trunk, np.tile([0.22 * s, -0.12 * s, 0.16 * s], (count, 1)))
        raised_elbow = shoulders[1] + _apply(trunk, np.tile([0.14 * s, -0.10 * s, 0.16 * s], (count, 1)))
        r_hand = (1.0 - lift) * r_hand + lift * raised_hand
        r_elbow = (1.0 - lift) * r_elbow + lift * raised_elbow
    if body.two_handed_texting:
        support = hold_front[:, None]
        l_hand = (1.0 - support) * l_hand + support * (front_hand + _apply(trunk, np.tile([0.0, 0.07 * s, 0.0], (count, 1))))
        l_elbow = (1.0 - support) * l_elbow + support * (
            shoulders[0] + _apply(trunk, np.tile([0.06 * s, 0.04 * s, -0.26 * s], (count, 1)))
        )
    legs = []
    half_hip = 0.06 * body.height_m
    thigh_len, shin_len = 0.245 * body.height_m, 0.25 * body.height_m
    thigh_frames = []
    for side in (1.0, -1.0):
        phase = theta if side > 0 else theta + np.pi
        swing = -body.hip_swing_rad * amp * np.sin(phase)
        knee_flex = amp * (0.08 + 0.9 * np.clip(np.cos(phase), 0.0, 1.0) ** 2)
        hip = pelvis + _apply(base, np.tile([0.0, side * half_hip, 0.0], (count, 1)))
        thigh_dir = _apply(base, _limb_dirs(swing, np.radians(2.0), side))
        knee = hip + thigh_len * thigh_dir
        ankle = knee + shin_len * _apply(base, _limb_dirs(swing - knee_flex, np.radians(1.0), side))
        legs.append([hip, knee, ankle])
        left_axis = base[:, :, 1]
        thigh_frames.append(_frame_along(-thigh_dir, left_axis)[:, :, [2, 1, 0]] * np.array([-1.0, 1.0, 1.0]))
    joints = np.stack(
        [pelvis, neck, head, shoulders[0], l_elbow, l_hand, shoulders[1], r_elbow, r_hand, *legs[0], *legs[1]], axis=1
    )
    forearm = _frame_along(r_hand - r_elbow, trunk[:, :, 1])
    return Pose(joints_m=joints, trunk=trunk, head=head_frame, r_forearm=forearm, r_thigh=thigh_frames[1])
