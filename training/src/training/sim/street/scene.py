"""One street-world scene, written as a recording folder (the same layout as the studio world's).

    seed -> moving dashcam, street layout, people (routes, joint-angle gait, placements, bags)
         -> video.mp4 + frames.csv, imu/<device>.csv, detections.txt + keypoints.csv (id-less rows),
            truth_boxes.txt (who is where: MOT rows whose id is the person number + 1), truth.json

``truth.json`` names ``identity_boxes: "truth_boxes.txt"``: its carrier ids are person ids in that file, not
track ids, so training and evaluation run the vehicle's own tracker and map its tracks to people by overlap
(:mod:`vehicle_sdk.track_truth`).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from shared_proto.imu.recording import write_recording_csv
from vehicle_sdk.perception.recording import Scene, write_frames_csv, write_keypoints, write_mot_detections, write_scene
from vehicle_sdk.perception.types import Detections

from training.sim.skeleton import J
from training.sim.street.camera import random_street_camera
from training.sim.street.detector import detect_street
from training.sim.street.people import (
    Arms,
    Street,
    Waypoint,
    articulate_street,
    follow_route,
    plan_route,
    random_build,
)
from training.sim.street.phones import IN_HAND, Carry, random_carry, street_phone
from training.sim.street.render import StreetRenderer, random_layout, random_look
from training.sim.street.sensor import random_sensor, simulate_street_imu

FINE_HZ = 300.0
GENERATOR = "training.sim.street/1"
IDENTITY_BOXES = "truth_boxes.txt"


@dataclass(frozen=True)
class StreetSummary:
    """What was written, and how long it took (seconds of wall time per stage)."""

    folder: Path
    people: int
    devices: list[str]
    frames: int
    timings_s: dict[str, float] = field(default_factory=dict)


def _behaviours(rng: np.random.Generator, people: int) -> list[tuple[str, int | None]]:
    """(behaviour, group) per person: a group of 2–3 shares one route and pace in half the scenes."""
    out: list[tuple[str, int | None]] = []
    if people >= 2 and rng.random() < 0.5:
        size = int(min(people, rng.integers(2, 4)))
        out += [("group", 0)] * size
    choices = ("sidewalk", "cross", "kerb_wait", "approach", "stroll")
    weights = np.array([0.35, 0.15, 0.22, 0.13, 0.15])
    while len(out) < people:
        out.append((choices[int(rng.choice(5, p=weights))], None))
    return out


def simulate_street_scene(seed: int, out: str | Path, people: int | None = None, seconds: float = 30.0,
                          phone_probability: float = 0.6) -> StreetSummary:
    """Simulate one street scene from ``seed`` into the recording folder ``out``."""
    folder = Path(out)
    (folder / "imu").mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    clock = time.perf_counter()
    rng = np.random.default_rng(seed)
    count = people if people is not None else int(rng.integers(2, 9))
    start_utc_ns = 1_767_225_600_000_000_000 + int(rng.integers(0, 360 * 86400)) * 1_000_000_000
    fps = 30.0 if rng.random() < 0.6 else 25.0
    camera = random_street_camera(rng, seconds, fps)
    layout = random_layout(rng, camera)
    street = Street(layout.kerb_x_m, layout.facade_x_m)
    t_s = np.arange(int(round(seconds * FINE_HZ)) + 1) / FINE_HZ
    carries_phone = rng.random(count) < phone_probability
    if not carries_phone.any():
        carries_phone[int(rng.integers(count))] = True
    plans = _behaviours(rng, count)
    looks = [random_look(rng) for _ in range(count)]
    group_route = None
    group_speed = float(rng.uniform(0.9, 1.5))
    cast = []
    for index, (behaviour, group) in enumerate(plans):
        build = random_build(rng)
        speed = group_speed if group is not None else float(rng.uniform(0.8, 1.6))
        if group is not None:
            if group_route is None:
                group_route = plan_route(rng, street, "sidewalk", seconds, speed)
            start, route, heading = group_route
            offset = (sum(1 for b, g in plans[:index] if g is not None) - 0.5) * float(rng.uniform(0.5, 0.75))
            start = start + np.array([offset, 0.0])
            route = [Waypoint(w.xy_m + np.array([offset, 0.0]), w.speed_mps, w.dwell_s) for w in route]
        else:
            start, route, heading = plan_route(rng, street, behaviour, seconds, speed)
        track = follow_route(rng, start, route, seconds, t_s, build, heading)
        walking = behaviour not in ("kerb_wait",)
        carry = random_carry(rng, seconds, walking, looks[index].shoulder_bag) if carries_phone[index] else None
        idle = np.zeros_like(t_s)
        arms = Arms(carry.weight("text", t_s), carry.weight("call", t_s)) if carry is not None else Arms(idle, idle)
        pose = articulate_street(rng, build, track, arms, float(rng.uniform(0.0, 1.0)))
        anchor = pose.joints_m[:, J["l_shoulder"]] if looks[index].shoulder_bag else None
        phone, bag = street_phone(rng, pose, carry, t_s, anchor) if carry is not None else (None, None)
        if bag is None and anchor is not None:
            bag = anchor + np.array([0.0, 0.0, -0.55])
        cast.append({"index": index, "behaviour": behaviour, "group": group, "build": build, "pose": pose,
                     "carry": carry, "phone": phone, "bag": bag})
    timings["motion"] = time.perf_counter() - clock

    clock = time.perf_counter()
    devices: dict[str, dict[str, object]] = {}
    for person in cast:
        if person["phone"] is None:
            continue
        name = f"phone{person['index']}"
        sensor = random_sensor(rng, start_utc_ns)
        log = simulate_street_imu(rng, person["phone"], t_s, start_utc_ns, sensor)
        write_recording_csv(folder / "imu" / f"{name}.csv", log.seconds_since_boot, log.received_utc_ns,
                            log.user_acceleration_g, log.rotation_rate_radps, gravity_g=log.gravity_g,
                            attitude_wxyz=log.attitude_wxyz)
        devices[name] = {"person": person["index"], "platform": "ios-format", "samples": int(len(log.seconds_since_boot)),
                         **sensor.as_json()}
    timings["imu"] = time.perf_counter() - clock

    clock = time.perf_counter()
    frame_count = int(round(seconds * fps))
    fine_index = np.minimum(np.round(np.arange(frame_count) * FINE_HZ / fps).astype(int), len(t_s) - 1)
    renderer = StreetRenderer(rng, camera, layout, frame_count, fps)
    boxes = np.full((frame_count, count, 4), np.nan)
    visible = np.zeros((frame_count, count))
    shoulders = np.zeros((frame_count, count, 2, 2))
    clutter = []
    heights = [p["build"].height_m for p in cast]
    writer = cv2.VideoWriter(str(folder / "video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), fps, (camera.width_px, camera.height_px))
    if not writer.isOpened():
        raise RuntimeError(f"OpenCV cannot write MPEG-4 video to {folder / 'video.mp4'}")
    try:
        for frame, fine in enumerate(fine_index):
            joints = [p["pose"].joints_m[fine] for p in cast]
            phones = [None if p["phone"] is None or not _in_hand(p["carry"], fine / FINE_HZ) else p["phone"].position_m[fine]
                      for p in cast]
            bags = [None if p["bag"] is None else p["bag"][fine] for p in cast]
            drawn = renderer.render(frame, joints, heights, looks, phones, bags)
            writer.write(drawn.image)
            boxes[frame], visible[frame], shoulders[frame] = drawn.box_xyxy_px, drawn.visible_fraction, drawn.shoulders_px
            object_boxes, _, kinds = layout.object_boxes_px(camera, frame)
            clutter.append((object_boxes, kinds))
    finally:
        writer.release()
    frame_utc_ns = start_utc_ns + np.rint(np.arange(frame_count) / fps * 1e9).astype(np.int64)
    write_scene(folder, Scene(fps, camera.width_px, camera.height_px))
    write_frames_csv(folder / "frames.csv", frame_utc_ns)
    timings["render"] = time.perf_counter() - clock

    clock = time.perf_counter()
    found = detect_street(rng, boxes, visible, shoulders, clutter, camera.width_px, camera.height_px, fps)
    write_mot_detections(folder / "detections.txt", found.detections)
    write_keypoints(folder / "keypoints.csv", found.detections)
    write_mot_detections(folder / IDENTITY_BOXES, _identity_boxes(boxes, visible, camera.width_px, camera.height_px))
    truth = {
        "carriers": {f"phone{p['index']}": p["index"] + 1 for p in cast if p["phone"] is not None},
        "identity_boxes": IDENTITY_BOXES,
        "people": [
            {"person": p["index"], "behaviour": p["behaviour"], "group": p["group"],
             "height_m": round(p["build"].height_m, 3), "step_hz": round(p["build"].step_hz, 3),
             "device": f"phone{p['index']}" if p["phone"] is not None else None,
             "placements": p["carry"].as_json() if p["carry"] is not None else [],
             "bag": p["bag"] is not None and looks[p["index"]].shoulder_bag}
            for p in cast
        ],
        "devices": devices,
        "simulation": {"generator": GENERATOR, "world": "street", "seed": seed, "seconds": seconds, "fps": fps,
                       "start_utc_ns": start_utc_ns, "camera": camera.as_json(), "light": layout.light,
                       "simulated": True},
    }
    (folder / "truth.json").write_text(json.dumps(truth, indent=1) + "\n")
    timings["annotate"] = time.perf_counter() - clock
    return StreetSummary(folder, count, sorted(devices), frame_count, timings)


def _in_hand(carry: Carry | None, t: float) -> bool:
    return carry is not None and sum(float(carry.weight(p, np.array([t]))[0]) for p in IN_HAND) > 0.5


def _identity_boxes(boxes: np.ndarray, visible: np.ndarray, width: int, height: int) -> dict[int, Detections]:
    """Each person's drawn box (clipped) per frame wherever at least a tenth of them shows, id = person + 1."""
    out: dict[int, Detections] = {}
    for frame in range(boxes.shape[0]):
        rows = [p for p in range(boxes.shape[1]) if np.isfinite(boxes[frame, p]).all() and visible[frame, p] >= 0.1]
        if not rows:
            continue
        found = Detections(boxes[frame, rows], np.ones(len(rows)), np.array(rows) + 1, np.zeros((len(rows), 2, 3)))
        clipped = found.clipped(width, height)
        if len(clipped):
            out[frame] = clipped
    return out
