"""The street world's people: routes on a street, and bodies whose gait comes from joint-angle curves.

Behaviour: people walk along the sidewalks, cross the road, wait at the kerb, walk up to where the vehicle stops,
stroll and stop at shop windows, or walk in groups that share one pace. Each follows a route of waypoints (some
out of view, so people leave and come back) with dwell times; speed and heading change under acceleration and
turn-rate limits.

Gait: hip and knee angles over the stride follow the shape of clinical gait curves (hip flexion at heel strike,
extension at push-off; a small knee flexion in loading and a large one in swing); the pelvis height is whatever
the longer (stance) leg reaches, so the vertical bounce and its cusp at each heel strike follow from the leg
geometry instead of being prescribed. Arms swing with the opposite leg, a little late. Standers shift their weight
from leg to leg, sway, and turn on the spot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from training.sim.geometry import rot_y, rot_z
from training.sim.signals import smooth_noise
from training.sim.skeleton import JOINTS, Pose

ROUTE_HZ = 50.0
"""Rate of the route follower's loop before resampling to the physics grid."""

BEHAVIOURS = ("sidewalk", "cross", "kerb_wait", "approach", "stroll", "group")


@dataclass(frozen=True)
class Street:
    """What the people need to know of the street: kerbs (x, metres) and the stretch of it in use (y, metres)."""

    kerb_x_m: tuple[float, float]
    facade_x_m: tuple[float, float]
    near_y_m: float = 2.5
    far_y_m: float = 30.0


@dataclass(frozen=True)
class Waypoint:
    """Go to ``xy_m`` [2] at ``speed_mps``, then stay ``dwell_s`` seconds."""

    xy_m: np.ndarray
    speed_mps: float
    dwell_s: float = 0.0


@dataclass(frozen=True)
class Build:
    """Body proportions and gait style (metres, radians, Hz)."""

    height_m: float
    leg_fraction: float
    step_hz: float
    arm_gain: float
    arm_lag_cycles: float
    pelvis_yaw_rad: float
    sway_m: float
    lean_rad: float
    knee_swing_rad: float
    two_hands: bool

    @property
    def thigh_m(self) -> float:
        return 0.49 * self.leg_fraction * self.height_m

    @property
    def shin_m(self) -> float:
        return 0.46 * self.leg_fraction * self.height_m


def random_build(rng: np.random.Generator) -> Build:
    """Adult proportions (height 1.45–2.0 m, legs 45–50 % of height) and gait styles."""
    return Build(
        height_m=float(np.clip(rng.normal(1.71, 0.1), 1.45, 2.0)),
        leg_fraction=float(rng.uniform(0.45, 0.5)),
        step_hz=float(rng.uniform(1.5, 2.3)),
        arm_gain=float(rng.uniform(0.3, 1.0)),
        arm_lag_cycles=float(rng.uniform(0.0, 0.06)),
        pelvis_yaw_rad=float(np.radians(rng.uniform(2.0, 8.0))),
        sway_m=float(rng.uniform(0.01, 0.035)),
        lean_rad=float(np.radians(rng.uniform(0.0, 8.0))),
        knee_swing_rad=float(np.radians(rng.uniform(50.0, 68.0))),
        two_hands=bool(rng.random() < 0.35),
    )


@dataclass(frozen=True)
class Track:
    """A person's ground track on the fine grid [T] of step ``dt_s``: position (m), heading (rad), speed (m/s),
    stride phase (cycles)."""

    dt_s: float
    xy_m: np.ndarray
    heading_rad: np.ndarray
    speed_mps: np.ndarray
    stride_cycles: np.ndarray


def follow_route(rng: np.random.Generator, start_xy_m: np.ndarray, route: list[Waypoint], seconds: float,
                 t_fine_s: np.ndarray, build: Build, start_heading_rad: float | None = None) -> Track:
    """Walk ``route`` from ``start_xy_m`` under acceleration (0.8 m/s²) and turn-rate (1.5 rad/s) limits."""
    dt = 1.0 / ROUTE_HZ
    ticks = int(seconds * ROUTE_HZ) + 2
    xy = np.asarray(start_xy_m, float).copy()
    heading = float(rng.uniform(-np.pi, np.pi)) if start_heading_rad is None else start_heading_rad
    speed, index, dwell_left = 0.0, 0, 0.0
    out_xy, out_heading, out_speed = np.empty((ticks, 2)), np.empty(ticks), np.empty(ticks)
    for tick in range(ticks):
        target_speed = 0.0
        if index < len(route):
            goal = route[index]
            delta = goal.xy_m - xy
            distance = float(np.hypot(*delta))
            if dwell_left > 0.0:
                dwell_left -= dt
                if dwell_left <= 0.0:
                    index += 1
            elif distance < 0.3:
                dwell_left = goal.dwell_s if goal.dwell_s > 0 else 1e-9
            else:
                target_speed = min(goal.speed_mps, 1.2 * distance + 0.2)
                wanted = float(np.arctan2(delta[1], delta[0]))
                turn = (wanted - heading + np.pi) % (2 * np.pi) - np.pi
                heading += float(np.clip(turn, -1.5 * dt, 1.5 * dt)) * (1.0 if speed > 0.1 else 3.0)
        speed += float(np.clip(target_speed - speed, -0.8 * dt, 0.8 * dt))
        xy = xy + speed * dt * np.array([np.cos(heading), np.sin(heading)])
        out_xy[tick], out_heading[tick], out_speed[tick] = xy, heading, speed
    coarse_t = np.arange(ticks) * dt
    fine_xy = np.stack([np.interp(t_fine_s, coarse_t, out_xy[:, axis]) for axis in range(2)], axis=-1)
    fine_heading = np.interp(t_fine_s, coarse_t, np.unwrap(out_heading))
    fine_dt = float(t_fine_s[1] - t_fine_s[0])
    width = max(3, int(0.4 / fine_dt))
    kernel = np.hanning(width + 2)[1:-1]
    kernel /= kernel.sum()
    fine_xy = np.stack([np.convolve(np.pad(fine_xy[:, a], width, mode="edge"), kernel, "same")[width:-width] for a in range(2)], -1)
    fine_heading = np.convolve(np.pad(fine_heading, width, mode="edge"), kernel, "same")[width:-width]
    fine_speed = np.linalg.norm(np.gradient(fine_xy, fine_dt, axis=0), axis=-1)
    # Cadence grows with speed roughly as its square root; the stride is two steps.
    typical = 0.75 * build.height_m * build.step_hz / 1.9
    cadence = build.step_hz * np.clip(fine_speed / max(typical, 0.3), 0.0, 1.5) ** 0.5
    stride = np.cumsum(cadence * fine_dt) / 2.0 + rng.uniform(0.0, 1.0)
    return Track(fine_dt, fine_xy, fine_heading, fine_speed, stride)


def _bump(u: np.ndarray, centre: float, width: float) -> np.ndarray:
    d = (u - centre + 0.5) % 1.0 - 0.5
    return np.exp(-0.5 * (d / width) ** 2)


def leg_angles(u: np.ndarray, walking: np.ndarray, build: Build, step_length_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hip flexion and knee flexion (radians, [T]) of one leg at stride phase ``u`` (cycles; 0 = its heel strike)."""
    leg = build.thigh_m + build.shin_m
    amplitude = 0.8 * np.arcsin(np.clip(step_length_m / (2.0 * leg), 0.0, 0.6))
    hip = walking * (amplitude * np.cos(2 * np.pi * u) + 0.25 * amplitude + 0.08 * amplitude * np.cos(4 * np.pi * u - 0.6))
    knee = np.radians(4.0) + walking * (np.radians(12.0) * _bump(u, 0.14, 0.09) + build.knee_swing_rad * _bump(u, 0.72, 0.1))
    return hip, knee


def _rocker(hip_rad: np.ndarray, foot_m: float) -> np.ndarray:
    """Extra reach of a leg from its foot: the heel under a leading leg, the toes (push-off) under a trailing one."""
    reach = np.sin(hip_rad) / 0.05
    return 0.05 * foot_m * (0.25 * np.logaddexp(0.0, reach) + 0.6 * np.logaddexp(0.0, -reach))


def _soft_max(a: np.ndarray, b: np.ndarray, sharpness_m: float) -> np.ndarray:
    top = np.maximum(a, b)
    return top + sharpness_m * np.log(np.exp((a - top) / sharpness_m) + np.exp((b - top) / sharpness_m))


@dataclass(frozen=True)
class Arms:
    """Right-arm postures over time [T] in [0, 1]: texting (phone in front), call (at the ear)."""

    text: np.ndarray
    call: np.ndarray


def articulate_street(rng: np.random.Generator, build: Build, track: Track, arms: Arms, standing_style: float) -> Pose:
    """Joints [T, 15, 3] and body frames of ``build`` walking or standing along ``track``.

    ``standing_style`` in [0, 1] scales weight shifts and sway while standing (0 calm, 1 restless).
    """
    count = track.xy_m.shape[0]
    walking = np.clip(track.speed_mps / 0.5, 0.0, 1.0)
    cadence = np.gradient(track.stride_cycles) * 2.0
    step_length = np.where(cadence > 1e-6, track.speed_mps / np.maximum(cadence / track.dt_s, 1e-6), 0.0)
    u_right = track.stride_cycles % 1.0
    hip_r, knee_r = leg_angles(u_right, walking, build, step_length)
    hip_l, knee_l = leg_angles((u_right + 0.5) % 1.0, walking, build, step_length)
    still = 1.0 - walking
    fine_dt = track.dt_s
    shift = np.tanh(3.0 * smooth_noise(rng, count, fine_dt, 0.12, 1.0)) * (0.02 + 0.03 * standing_style)
    unload_r = np.clip(-shift / 0.05, 0.0, 1.0) * still
    unload_l = np.clip(shift / 0.05, 0.0, 1.0) * still
    knee_r = knee_r + np.radians(14.0) * unload_r
    knee_l = knee_l + np.radians(14.0) * unload_l
    thigh, shin = build.thigh_m, build.shin_m
    foot = 0.15 * build.height_m
    vertical_r = thigh * np.cos(hip_r) + shin * np.cos(hip_r - knee_r) + _rocker(hip_r, foot)
    vertical_l = thigh * np.cos(hip_l) + shin * np.cos(hip_l - knee_l) + _rocker(hip_l, foot)
    ankle_height = 0.045 * build.height_m
    pelvis_height = _soft_max(vertical_r, vertical_l, 0.035) + ankle_height
    sway = build.sway_m * walking * np.sin(2 * np.pi * track.stride_cycles) + shift * still
    sway = sway + smooth_noise(rng, count, fine_dt, 0.4, 0.004 + 0.006 * standing_style) * still
    surge = 0.35 * (pelvis_height - np.mean(pelvis_height)) * walking
    surge = surge + smooth_noise(rng, count, fine_dt, 0.3, 0.004 + 0.005 * standing_style) * still
    heading = track.heading_rad + smooth_noise(rng, count, fine_dt, 0.1, 0.15 * standing_style) * still
    base = rot_z(heading)
    local = np.stack([surge, sway, pelvis_height], axis=-1)
    pelvis = np.concatenate([track.xy_m, np.zeros((count, 1))], -1) + np.einsum("tij,tj->ti", base, local)
    pelvis_yaw = build.pelvis_yaw_rad * walking * np.sin(2 * np.pi * track.stride_cycles)
    pelvis_frame = base @ rot_z(pelvis_yaw)
    lean = build.lean_rad * (0.4 + 0.6 * walking) + 0.12 * arms.text
    trunk = base @ rot_z(-0.8 * pelvis_yaw) @ rot_y(lean)
    torso = 0.3 * build.height_m
    neck = pelvis + np.einsum("tij,j->ti", trunk, [0.0, 0.0, torso])
    head_frame = trunk @ rot_y(0.5 * arms.text + smooth_noise(rng, count, fine_dt, 0.3, 0.05))
    head = neck + np.einsum("tij,j->ti", head_frame, [0.015, 0.0, 0.11 * build.height_m])
    half_shoulder = 0.12 * build.height_m
    half_hip = 0.055 * build.height_m
    joints = {"pelvis": pelvis, "neck": neck, "head": head}
    thighs: dict[str, np.ndarray] = {}
    for side, sign, hip_angle, knee_angle in (("l", 1.0, hip_l, knee_l), ("r", -1.0, hip_r, knee_r)):
        hip = pelvis + np.einsum("tij,j->ti", pelvis_frame, [0.0, sign * half_hip, 0.0])
        thigh_dir = np.einsum("tij,tj->ti", pelvis_frame, np.stack([np.sin(hip_angle), 0 * hip_angle, -np.cos(hip_angle)], -1))
        shin_angle = hip_angle - knee_angle
        shin_dir = np.einsum("tij,tj->ti", pelvis_frame, np.stack([np.sin(shin_angle), 0 * shin_angle, -np.cos(shin_angle)], -1))
        knee = hip + thigh * thigh_dir
        joints[f"{side}_hip"], joints[f"{side}_knee"], joints[f"{side}_ankle"] = hip, knee, knee + shin * shin_dir
        thighs[side] = _frame_from(-thigh_dir, pelvis_frame[:, :, 1])
    upper, fore = 0.17 * build.height_m, 0.155 * build.height_m + 0.08 * build.height_m
    for side, sign, opposite_hip in (("l", 1.0, hip_r), ("r", -1.0, hip_l)):
        shoulder = neck + np.einsum("tij,j->ti", trunk, [0.0, sign * half_shoulder, -0.03 * build.height_m])
        lag = int(round(build.arm_lag_cycles * 2.0 / (build.step_hz * track.dt_s)))
        swing = build.arm_gain * np.roll(opposite_hip, lag) * walking
        upper_dir = np.einsum("tij,tj->ti", trunk, np.stack([np.sin(swing), sign * 0.08 + 0 * swing, -np.cos(swing)], -1))
        elbow_flex = np.radians(12.0) + 0.6 * np.clip(swing, 0.0, None)
        fore_angle = swing + elbow_flex
        fore_dir = np.einsum("tij,tj->ti", trunk, np.stack([np.sin(fore_angle), sign * 0.05 + 0 * swing, -np.cos(fore_angle)], -1))
        elbow = shoulder + upper * upper_dir
        hand = elbow + fore * fore_dir
        joints[f"{side}_shoulder"], joints[f"{side}_elbow"], joints[f"{side}_hand"] = shoulder, elbow, hand
    text_hand = neck + np.einsum("tij,j->ti", trunk, [0.3 * build.height_m / 1.75, -0.04, -0.27 * build.height_m / 1.75])
    text_elbow = joints["r_shoulder"] + np.einsum("tij,j->ti", trunk, [0.08, -0.05, -0.25 * build.height_m / 1.75])
    ear_hand = head + np.einsum("tij,j->ti", head_frame, [0.0, -0.085, -0.015])
    ear_elbow = joints["r_shoulder"] + np.einsum("tij,j->ti", trunk, [0.12, -0.12, -0.1])
    free = np.clip(1.0 - arms.text - arms.call, 0.0, 1.0)[:, None]
    joints["r_hand"] = free * joints["r_hand"] + arms.text[:, None] * text_hand + arms.call[:, None] * ear_hand
    joints["r_elbow"] = free * joints["r_elbow"] + arms.text[:, None] * text_elbow + arms.call[:, None] * ear_elbow
    if build.two_hands:
        both = arms.text[:, None]
        joints["l_hand"] = (1 - both) * joints["l_hand"] + both * (text_hand + np.einsum("tij,j->ti", trunk, [0.0, 0.08, 0.0]))
        joints["l_elbow"] = (1 - both) * joints["l_elbow"] + both * (
            joints["l_shoulder"] + np.einsum("tij,j->ti", trunk, [0.08, 0.05, -0.25 * build.height_m / 1.75]))
    stacked = np.stack([joints[name] for name in JOINTS], axis=1)
    forearm = _frame_from(joints["r_hand"] - joints["r_elbow"], trunk[:, :, 1])
    return Pose(joints_m=stacked, trunk=trunk, head=head_frame, r_forearm=forearm, r_thigh=thighs["r"])


def _frame_from(along: np.ndarray, left: np.ndarray) -> np.ndarray:
    a = along / np.linalg.norm(along, axis=-1, keepdims=True)
    lateral = left - np.sum(left * a, axis=-1, keepdims=True) * a
    lateral /= np.linalg.norm(lateral, axis=-1, keepdims=True)
    return np.stack([a, lateral, np.cross(a, lateral)], axis=-1)


def _sidewalk_x(rng: np.random.Generator, street: Street, side: int) -> float:
    kerb, facade = street.kerb_x_m[side], street.facade_x_m[side]
    return float(kerb + rng.uniform(0.3, 0.9) * (facade - kerb))


def plan_route(rng: np.random.Generator, street: Street, behaviour: str, seconds: float, speed_mps: float
               ) -> tuple[np.ndarray, list[Waypoint], float | None]:
    """(start [2], route, start heading) for ``behaviour`` on ``street``."""
    side = int(rng.integers(2))
    near, far = street.near_y_m, street.far_y_m
    if behaviour == "cross":
        y = float(rng.uniform(near + 2.0, far * 0.7))
        route = [Waypoint(np.array([street.kerb_x_m[side], y]), speed_mps, float(rng.uniform(0.0, 4.0))),
                 Waypoint(np.array([street.kerb_x_m[1 - side], y + rng.uniform(-1, 1)]), speed_mps * 1.15),
                 Waypoint(np.array([_sidewalk_x(rng, street, 1 - side), y + rng.uniform(-3, 3)]), speed_mps),
                 Waypoint(np.array([_sidewalk_x(rng, street, 1 - side), far + 10.0]), speed_mps)]
        return np.array([_sidewalk_x(rng, street, side), y - rng.uniform(2.0, 8.0)]), route, None
    if behaviour in ("kerb_wait", "approach"):
        x = float(street.kerb_x_m[side] + np.sign(street.facade_x_m[side] - street.kerb_x_m[side]) * rng.uniform(0.2, 0.8))
        y = float(rng.uniform(near + 1.0, 12.0))
        if behaviour == "kerb_wait":
            return np.array([x, y]), [Waypoint(np.array([x, y]), speed_mps, seconds + 10.0)], float(rng.uniform(-np.pi, np.pi))
        start = np.array([_sidewalk_x(rng, street, side), y + rng.uniform(6.0, 18.0) * rng.choice([-1.0, 1.0])])
        return start, [Waypoint(np.array([x, y]), speed_mps, seconds + 10.0)], None
    # walkers and strollers go up and down the sidewalk, some beyond the view and back
    x = _sidewalk_x(rng, street, side)
    forward = rng.random() < 0.5
    y0 = float(rng.uniform(near, far))
    route: list[Waypoint] = []
    y = y0
    for _ in range(6):
        y = float(np.clip(y + (1.0 if forward else -1.0) * rng.uniform(6.0, 20.0), near - 8.0, far + 12.0))
        dwell = float(rng.uniform(1.0, 6.0)) if behaviour == "stroll" and rng.random() < 0.6 else 0.0
        route.append(Waypoint(np.array([x + rng.uniform(-0.4, 0.4), y]), speed_mps * (0.7 if behaviour == "stroll" else 1.0), dwell))
        if y >= far + 10.0 or y <= near - 6.0 or rng.random() < 0.3:
            forward = not forward
    return np.array([x, y0]), route, (np.pi / 2 if forward else -np.pi / 2)
