"""Where each simulated person goes: ground paths, headings, speeds and gait phase over time.

A :class:`RootMotion` is the pelvis's ground track on the simulator's uniform grid. Behaviours
(walking with turns, stop-and-go, standing and fidgeting, groups side by side, crossing paths,
leaving the view and coming back) are planned on a coarse 30 Hz loop that steers people back
toward the visible stage when they wander off it, then resampled and smoothed to the fine grid so
that positions have finite, continuous-looking second derivatives (what the phone's
accelerometer sees).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from training.sim.signals import smooth_noise

Behaviour = Literal["walk", "stop_and_go", "stand", "wander"]

PLAN_HZ = 30.0


@dataclass(frozen=True)
class Stage:
    """The ground area people use: in front of the camera, ``near_m``–``far_m`` ahead, and sideways
    up to the edge of the view plus ``margin_m`` (beyond the edge a person is out of frame)."""

    tan_half_fov: float
    near_m: float = 2.5
    far_m: float = 25.0
    margin_m: float = 2.0

    def half_width_m(self, forward_m: np.ndarray | float) -> np.ndarray:
        """Half width of the visible strip at ``forward_m`` ahead, metres."""
        return np.asarray(forward_m) * self.tan_half_fov

    def contains(self, xy_m: np.ndarray, slack_m: float = 0.0) -> bool:
        """Whether ground point ``xy_m`` [2] lies on the stage (edges widened by ``slack_m``)."""
        x, y = float(xy_m[0]), float(xy_m[1])
        half = float(self.half_width_m(y)) + self.margin_m + slack_m
        return self.near_m - slack_m <= y <= self.far_m + slack_m and abs(x) <= half

    def random_point(self, rng: np.random.Generator, visible: bool = True) -> np.ndarray:
        """A ground point [2] on the stage, inside the view when ``visible``; depth uniform in
        1/distance-ish (more people near than far, as a kerb-side camera sees them)."""
        y = float(np.exp(rng.uniform(np.log(self.near_m + 0.5), np.log(self.far_m - 1.0))))
        half = float(self.half_width_m(y)) * (0.85 if visible else 1.0)
        return np.array([rng.uniform(-half, half), y])


@dataclass(frozen=True)
class RootMotion:
    """Ground track of one person on the fine grid of T samples.

    Attributes:
        xy_m: [T, 2] pelvis ground position, metres (world x, y).
        heading_rad: [T] facing direction, radians from world +x toward +y.
        speed_mps: [T] ground speed, m/s.
        phase_rad: [T] stride phase (one cycle = two steps), radians, non-decreasing.
        amplitude: [T] gait amplitude in [0, 1] (0 standing, 1 full walking).
        fidget_m: [T, 3] small standing sway of the pelvis (forward, left, up), metres.
    """

    xy_m: np.ndarray
    heading_rad: np.ndarray
    speed_mps: np.ndarray
    phase_rad: np.ndarray
    amplitude: np.ndarray
    fidget_m: np.ndarray


@dataclass(frozen=True)
class Plan:
    """Coarse (30 Hz) plan of one person: speed and heading per plan tick, start position."""

    start_xy_m: np.ndarray
    speed_mps: np.ndarray
    heading_rad: np.ndarray


def _wrap(angle: float) -> float:
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)


def plan_person(
    rng: np.random.Generator,
    stage: Stage,
    seconds: float,
    behaviour: Behaviour,
    walk_speed_mps: float,
    start_xy_m: np.ndarray | None = None,
    start_heading_rad: float | None = None,
) -> Plan:
    """Plan one person's speed and heading at 30 Hz for ``seconds``.

    Walkers pick a new heading every few seconds (gentle turns, or sharp ones for "wander"), and
    steer back toward a random visible point once they are off the stage, which makes them leave
    the frame and come back; "stop_and_go" alternates walking and standing; "stand" stays put with
    occasional turns on the spot.
    """
    ticks = int(round(seconds * PLAN_HZ)) + 1
    dt = 1.0 / PLAN_HZ
    xy = stage.random_point(rng) if start_xy_m is None else np.asarray(start_xy_m, dtype=np.float64).copy()
    heading = float(rng.uniform(-np.pi, np.pi)) if start_heading_rad is None else float(start_heading_rad)
    start = xy.copy()
    speed_target = 0.0 if behaviour == "stand" else walk_speed_mps
    heading_target = heading
    speed, speed_rate, head_rate = speed_target, 0.0, 0.0
    speeds, headings = np.empty(ticks), np.empty(ticks)
    next_decision = rng.uniform(1.0, 4.0)
    returning = False
    for tick in range(ticks):
        now = tick * dt
        off_stage = not stage.contains(xy)
        if off_stage and not returning and behaviour != "stand":
            goal = stage.random_point(rng)
            heading_target = heading + _wrap(float(np.arctan2(goal[1] - xy[1], goal[0] - xy[0])) - heading)
            speed_target, returning = walk_speed_mps, True
            next_decision = now + rng.uniform(3.0, 6.0)
        elif now >= next_decision:
            returning = False
            if behaviour == "stand":
                heading_target = heading + rng.uniform(-0.8, 0.8)
                next_decision = now + rng.uniform(3.0, 8.0)
            elif behaviour == "stop_and_go" and speed_target > 0.0:
                speed_target = 0.0
                next_decision = now + rng.uniform(1.0, 3.5)
            else:
                speed_target = walk_speed_mps * rng.uniform(0.9, 1.1)
                turn = rng.uniform(-2.5, 2.5) if behaviour == "wander" else rng.normal(0.0, 0.4)
                heading_target = heading + turn
                next_decision = now + rng.uniform(2.0, 6.0)
        omega_speed, omega_head = 1.0 / 0.35, 1.0 / 0.7
        speed_rate += (omega_speed**2 * (speed_target - speed) - 2.0 * omega_speed * speed_rate) * dt
        speed = max(0.0, speed + speed_rate * dt)
        head_rate += (omega_head**2 * (heading_target - heading) - 2.0 * omega_head * head_rate) * dt
        heading += head_rate * dt
        speeds[tick], headings[tick] = speed, heading
        xy = xy + speed * dt * np.array([np.cos(heading), np.sin(heading)])
    return Plan(start_xy_m=start, speed_mps=speeds, heading_rad=headings)


def _resample(values: np.ndarray, fine_t: np.ndarray, smooth_samples: int) -> np.ndarray:
    coarse_t = np.arange(values.shape[0]) / PLAN_HZ
    fine = np.interp(fine_t, coarse_t, values)
    if smooth_samples <= 1:
        return fine
    kernel = np.hanning(smooth_samples + 2)[1:-1]
    kernel /= kernel.sum()
    padded = np.pad(fine, (smooth_samples, smooth_samples), mode="edge")
    return np.convolve(padded, kernel, mode="same")[smooth_samples:-smooth_samples]


def root_motion(
    rng: np.random.Generator,
    plan: Plan,
    fine_t_s: np.ndarray,
    step_hz: float,
    walk_speed_mps: float,
    lateral_offset_m: float = 0.0,
) -> RootMotion:
    """The fine-grid ground track that follows ``plan``.

    ``lateral_offset_m`` places the person that far to the left of the planned path (a group
    member walking beside the leader: same speed profile and heading, own gait).
    """
    dt = float(fine_t_s[1] - fine_t_s[0])
    smooth = max(1, int(round(0.12 / dt)))
    speed = np.maximum(_resample(plan.speed_mps, fine_t_s, smooth), 0.0)
    heading = _resample(plan.heading_rad, fine_t_s, smooth)
    direction = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    step = (speed[:, None] * direction) * dt
    xy = plan.start_xy_m + np.concatenate([np.zeros((1, 2)), np.cumsum(0.5 * (step[1:] + step[:-1]), axis=0)])
    if lateral_offset_m:
        left = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
        xy = xy + lateral_offset_m * left
        velocity = np.gradient(xy, dt, axis=0)
        speed = np.linalg.norm(velocity, axis=-1)
    relative = np.clip(speed / walk_speed_mps, 0.0, 1.4)
    phase = np.concatenate([[0.0], np.cumsum(np.pi * step_hz * relative[1:] ** 0.6 * dt)]) + rng.uniform(0, 2 * np.pi)
    amplitude = np.clip(speed / (0.6 * walk_speed_mps), 0.0, 1.0)
    count = fine_t_s.shape[0]
    still = 1.0 - amplitude
    fidget = np.stack(
        [
            smooth_noise(rng, count, dt, 0.2, 0.006),
            smooth_noise(rng, count, dt, 0.2, 0.008),
            smooth_noise(rng, count, dt, 0.3, 0.0015),
        ],
        axis=-1,
    ) * still[:, None]
    heading = heading + smooth_noise(rng, count, dt, 0.2, 0.05) * still
    return RootMotion(xy_m=xy, heading_rad=heading, speed_mps=speed, phase_rad=phase, amplitude=amplitude, fidget_m=fidget)
