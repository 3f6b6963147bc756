"""Who is in a scene: people with bodies, paths, poses and (for some) a phone.

A scene mixes solo walkers (with turns, stop-and-go, wandering), people standing and fidgeting,
groups of two or three walking side by side at one speed and heading (the hard case: their whole
bodies move alike, only arms and phones differ), and pairs on crossing paths at different depths
(so one passes in front of the other). People who walk off the stage turn back, so they leave
the frame and re-enter it. Not everyone carries a phone.

A standing scene (:func:`cast_standing`) is the case a show request is for: everyone stands, one rider
holds a phone in front and answers the vehicle's request (or not), bystanders wave, raise their phones or
answer another vehicle's request (:mod:`training.sim.gestures`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from training.sim.camera import Camera
from training.sim.gestures import GestureAnswer, ShowRequestPlan, bystander_answer, rider_answer
from training.sim.paths import Behaviour, Plan, RootMotion, Stage, plan_person, root_motion
from training.sim.phone import PhoneTrajectory, PlacementSchedule, phone_trajectory, random_schedule
from training.sim.skeleton import Body, Pose, articulate, random_body

TEXTING_CADENCE = 0.85
"""Step frequency of a person texting while walking relative to their normal cadence (people slow
down and shorten their steps while looking at a screen)."""


@dataclass(frozen=True)
class Person:
    """One simulated person.

    Attributes:
        index: 0-based person number in the scene.
        behaviour: what they do ("walk", "stop_and_go", "stand", "wander"; group members and
            crossers walk).
        role: "solo", "group" or "crossing".
        group: group number for people walking together, else None.
        body: proportions and gait style.
        step_hz: their walking step frequency.
        root: ground track on the fine grid.
        pose: articulated body on the fine grid.
        schedule: phone placement over time, None for people without a phone.
        phone: phone pose on the fine grid, None without a phone.
        gesture: what their right hand does beside it (standing scenes), None: nothing.
    """

    index: int
    behaviour: Behaviour
    role: str
    group: int | None
    body: Body
    step_hz: float
    root: RootMotion
    pose: Pose
    schedule: PlacementSchedule | None
    phone: PhoneTrajectory | None
    gesture: GestureAnswer | None = None


def _gait(rng: np.random.Generator, body: Body, texting: bool) -> tuple[float, float]:
    step_hz = float(rng.uniform(1.6, 2.2))
    step_length = 0.37 * body.height_m * float(rng.uniform(0.9, 1.1))
    if texting:
        step_hz *= TEXTING_CADENCE
        step_length *= 0.9
    return step_hz, step_hz * step_length


def _finish(
    rng: np.random.Generator,
    index: int,
    behaviour: Behaviour,
    role: str,
    group: int | None,
    body: Body,
    plan: Plan,
    t_s: np.ndarray,
    step_hz: float,
    speed_mps: float,
    schedule: PlacementSchedule | None,
    lateral_offset_m: float = 0.0,
    gesture: GestureAnswer | None = None,
) -> Person:
    root = root_motion(rng, plan, t_s, step_hz, speed_mps, lateral_offset_m)
    if schedule is None:
        hold_front = hold_ear = np.zeros_like(t_s)
    else:
        weights = schedule.weights(t_s)
        hold_front, hold_ear = weights["front"], weights["ear"]
    raise_right = gesture.raise_weight(t_s) if gesture is not None else None
    pose = articulate(body, root, hold_front, hold_ear, raise_right)
    phone = None if schedule is None else phone_trajectory(rng, pose, schedule, t_s)
    return Person(index, behaviour, role, group, body, step_hz, root, pose, schedule, phone, gesture)


def single_walker(
    rng: np.random.Generator, stage: Stage, t_s: np.ndarray, schedule: PlacementSchedule, behaviour: Behaviour = "walk"
) -> Person:
    """One person with a phone doing ``behaviour`` (used alone by the realism check)."""
    body = random_body(rng)
    step_hz, speed = _gait(rng, body, schedule.first == "front")
    plan = plan_person(rng, stage, float(t_s[-1]), behaviour, speed)
    return _finish(rng, 0, behaviour, "solo", None, body, plan, t_s, step_hz, speed, schedule)


def cast_scene(
    rng: np.random.Generator, camera: Camera, t_s: np.ndarray, people: int, phone_probability: float = 0.6
) -> list[Person]:
    """``people`` people for one scene on the fine grid ``t_s`` (seconds), at least one with a phone."""
    seconds = float(t_s[-1])
    stage = Stage(tan_half_fov=float(np.tan(camera.hfov_rad / 2.0)))
    carries = rng.random(people) < phone_probability
    if not carries.any():
        carries[int(rng.integers(people))] = True
    cast: list[Person] = []
    remaining = people
    group_count = 0
    if people >= 2 and rng.random() < 0.55:
        size = int(min(remaining, rng.integers(2, 4)))
        start = stage.random_point(rng)
        heading = float(rng.uniform(-np.pi, np.pi))
        members = []
        for _ in range(size):
            index = len(cast) + len(members)
            members.append((index, random_body(rng), _schedule(rng, carries[index], seconds, True)))
        texting = any(s is not None and s.first == "front" for _, _, s in members)
        step_hz_lead, speed = _gait(rng, members[0][1], texting)
        plan = plan_person(rng, stage, seconds, "walk", speed, start, heading)
        spacing = float(rng.uniform(0.55, 0.8))
        for slot, (index, body, schedule) in enumerate(members):
            step_hz = step_hz_lead * float(rng.uniform(0.95, 1.05))
            offset = (slot - (size - 1) / 2.0) * spacing
            cast.append(
                _finish(rng, index, "walk", "group", group_count, body, plan, t_s, step_hz, speed, schedule, offset)
            )
        group_count += 1
        remaining -= size
    if remaining >= 2 and rng.random() < 0.5:
        depth = float(rng.uniform(4.0, 14.0))
        depths = (depth, depth + float(rng.uniform(1.0, 3.0)))
        for side, y in zip((-1.0, 1.0), depths):
            index = len(cast)
            body = random_body(rng)
            schedule = _schedule(rng, carries[index], seconds, True)
            step_hz, speed = _gait(rng, body, schedule is not None and schedule.first == "front")
            x = side * (float(stage.half_width_m(y)) + 0.5)
            plan = plan_person(rng, stage, seconds, "walk", speed, np.array([x, y]), 0.0 if side < 0 else np.pi)
            cast.append(_finish(rng, index, "walk", "crossing", None, body, plan, t_s, step_hz, speed, schedule))
        remaining -= 2
    behaviours: tuple[Behaviour, ...] = ("walk", "stop_and_go", "stand", "wander")
    for _ in range(remaining):
        index = len(cast)
        behaviour = behaviours[int(rng.choice(4, p=[0.4, 0.2, 0.15, 0.25]))]
        body = random_body(rng)
        schedule = _schedule(rng, carries[index], seconds, behaviour != "stand")
        step_hz, speed = _gait(rng, body, schedule is not None and schedule.first == "front")
        plan = plan_person(rng, stage, seconds, behaviour, speed)
        cast.append(_finish(rng, index, behaviour, "solo", None, body, plan, t_s, step_hz, speed, schedule))
    return cast


def cast_standing(
    rng: np.random.Generator, camera: Camera, t_s: np.ndarray, people: int, request: ShowRequestPlan,
    phone_probability: float = 0.6, rider_kind: str | None = None,
) -> tuple[list[Person], int]:
    """``people`` people standing, one of them the rider (who holds a phone in front and answers ``request`` as
    :func:`~training.sim.gestures.rider_answer` draws, or as ``rider_kind`` says); returns the cast and the
    rider's index. A bystander with a phone keeps it as a stander does; what their hand does is drawn by
    :func:`~training.sim.gestures.bystander_answer`."""
    seconds = float(t_s[-1])
    stage = Stage(tan_half_fov=float(np.tan(camera.hfov_rad / 2.0)))
    rider = int(rng.integers(people))
    cast: list[Person] = []
    for index in range(people):
        body = random_body(rng)
        if index == rider:
            schedule: PlacementSchedule | None = PlacementSchedule("front")
            gesture = rider_answer(rng, request, rider_kind)
        else:
            schedule = _schedule(rng, bool(rng.random() < phone_probability), seconds, False)
            gesture = bystander_answer(rng, seconds)
        step_hz, speed = _gait(rng, body, schedule is not None and schedule.first == "front")
        plan = plan_person(rng, stage, seconds, "stand", speed)
        cast.append(_finish(rng, index, "stand", "solo", None, body, plan, t_s, step_hz, speed, schedule,
                            gesture=gesture))
    return cast, rider


def _schedule(rng: np.random.Generator, carries: bool, seconds: float, walking: bool) -> PlacementSchedule | None:
    return random_schedule(rng, seconds, walking) if carries else None
