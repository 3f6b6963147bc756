"""One simulated scene, written as a recording folder (docs/contracts.md, "Recording folder").

    seed -> camera, background, people (paths, bodies, phones) on a 300 Hz grid
         -> video.mp4 + frames.csv (30 fps), imu/<device>.csv (Core Motion style),
            detections.txt + keypoints.csv (a detector's and tracker's view), truth.json
            (+ requests.jsonl in a standing scene: the vehicle's show request to the rider)

Everything follows from the seed: the same options give the same folder.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from shared_proto.imu.recording import write_recording_csv
from vehicle_sdk.gesture import rhythm_ms
from vehicle_sdk.perception.recording import Scene, write_frames_csv, write_keypoints, write_mot_detections, write_scene
from vehicle_sdk.show_requests_file import RecordedShowRequest, write_show_requests

from training.sim.annotate import Annotations, annotate
from training.sim.appearance import random_appearance, render_background
from training.sim.camera import VIDEO_SIZE_PX, random_camera
from training.sim.cast import Person, cast_scene, cast_standing
from training.sim.gestures import plan_request
from training.sim.imu import random_clock, random_errors, simulate_imu
from training.sim.render import FrameRenderer, person_textures

FINE_HZ = 300.0
"""Rate of the simulator's physics grid (IMU samples are interpolated from it)."""

GENERATOR = "training.sim/1"


@dataclass(frozen=True)
class SceneOptions:
    """What to simulate.

    Attributes:
        seed: everything random follows from it.
        people: number of people (2–8 drawn from the seed when None).
        seconds: scene length.
        fps: video frame rate.
        video_size_px: (width, height) of the video.
        phone_probability: chance that a person carries a phone (at least one always does).
        start_utc_ns: UTC of frame 0 (drawn from the seed, within 2026, when None).
        standing: everyone stands, and the vehicle sends the rider (one phone, held in front) a show request that
            the rider answers or not, while bystanders may wave or answer another vehicle
            (:func:`training.sim.cast.cast_standing`); the request goes to ``requests.jsonl``.
        rider_answer: in a standing scene, how the rider answers (``training.sim.gestures.RIDER_ANSWERS``);
            None: drawn.
    """

    seed: int
    people: int | None = None
    seconds: float = 30.0
    fps: float = 30.0
    video_size_px: tuple[int, int] = VIDEO_SIZE_PX
    phone_probability: float = 0.6
    start_utc_ns: int | None = None
    standing: bool = False
    rider_answer: str | None = None


@dataclass(frozen=True)
class SceneSummary:
    """What was written, and how long it took (seconds of wall time per stage)."""

    folder: Path
    people: int
    devices: list[str]
    frames: int
    timings_s: dict[str, float] = field(default_factory=dict)


def device_name(person: Person) -> str:
    """File stem of a person's phone under imu/."""
    return f"phone{person.index}"


def simulate_scene(options: SceneOptions, out: str | Path) -> SceneSummary:
    """Simulate ``options`` and write the recording folder ``out`` (created; files replaced)."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "imu").mkdir(exist_ok=True)
    timings: dict[str, float] = {}
    clock = time.perf_counter()
    rng = np.random.default_rng(options.seed)
    people = options.people if options.people is not None else int(rng.integers(2, 9))
    start_utc_ns = options.start_utc_ns
    if start_utc_ns is None:
        start_utc_ns = 1_767_225_600_000_000_000 + int(rng.integers(0, 360 * 86400)) * 1_000_000_000
    camera = random_camera(rng, options.video_size_px)
    t_s = np.arange(int(round(options.seconds * FINE_HZ)) + 1) / FINE_HZ
    request = plan_request(rng, options.seconds) if options.standing else None
    if request is not None:
        cast, rider = cast_standing(rng, camera, t_s, people, request, options.phone_probability, options.rider_answer)
    else:
        cast = cast_scene(rng, camera, t_s, people, options.phone_probability)
    timings["motion"] = time.perf_counter() - clock

    clock = time.perf_counter()
    devices: dict[str, dict[str, object]] = {}
    for person in cast:
        if person.phone is None:
            continue
        name = device_name(person)
        phone_clock, errors = random_clock(rng, start_utc_ns), random_errors(rng)
        log = simulate_imu(rng, person.phone, t_s, start_utc_ns, phone_clock, errors)
        write_recording_csv(
            folder / "imu" / f"{name}.csv",
            log.seconds_since_boot,
            log.received_utc_ns,
            log.user_acceleration_g,
            log.rotation_rate_radps,
            gravity_g=log.gravity_g,
            attitude_wxyz=log.attitude_wxyz,
        )
        devices[name] = {
            "person": person.index,
            "platform": "ios",
            "sample_rate_hz": round(phone_clock.sample_rate_hz, 3),
            "boot_utc_ns": phone_clock.boot_utc_ns,
            "wall_clock_offset_ms": round(phone_clock.wall_offset_ns / 1e6, 3),
            "wall_clock_drift_ppm": round(phone_clock.wall_drift_ppm, 3),
            "sensor_clock_drift_ppm": round(phone_clock.clock_drift_ppm, 3),
            "samples": int(len(log.seconds_since_boot)),
        }
    timings["imu"] = time.perf_counter() - clock

    clock = time.perf_counter()
    frame_count = int(round(options.seconds * options.fps))
    step = FINE_HZ / options.fps
    fine_index = np.minimum(np.round(np.arange(frame_count) * step).astype(int), len(t_s) - 1)
    background = render_background(rng, camera)
    renderer = FrameRenderer(rng, camera, background, frame_count, options.fps)
    looks = [random_appearance(rng) for _ in cast]
    textures = [person_textures(look) for look in looks]
    heights = [person.body.height_m for person in cast]
    boxes = np.full((frame_count, len(cast), 4), np.nan)
    depth = np.zeros((frame_count, len(cast)))
    shoulders = np.zeros((frame_count, len(cast), 2, 2))
    width, height = options.video_size_px
    writer = cv2.VideoWriter(str(folder / "video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), options.fps, (width, height))
    if not writer.isOpened():
        raise RuntimeError(f"OpenCV cannot write MPEG-4 video to {folder / 'video.mp4'}")
    try:
        for frame_index, fine in enumerate(fine_index):
            joints = [person.pose.joints_m[fine] for person in cast]
            phones = [_phone_in_hand(person, fine) for person in cast]
            image, drawn = renderer.render(frame_index, joints, heights, looks, textures, phones)
            writer.write(image)
            boxes[frame_index], depth[frame_index], shoulders[frame_index] = drawn.box_xyxy_px, drawn.depth_m, drawn.shoulders_px
    finally:
        writer.release()
    frame_utc_ns = start_utc_ns + np.rint(np.arange(frame_count) / options.fps * 1e9).astype(np.int64)
    write_scene(folder, Scene(options.fps, width, height))
    write_frames_csv(folder / "frames.csv", frame_utc_ns)
    timings["render"] = time.perf_counter() - clock

    clock = time.perf_counter()
    annotations = annotate(rng, boxes, depth, shoulders, width, height, options.fps)
    write_mot_detections(folder / "detections.txt", annotations.detections)
    write_keypoints(folder / "keypoints.csv", annotations.detections)
    truth = _truth(options, camera.as_json(), cast, devices, annotations, start_utc_ns)
    if request is not None:
        write_show_requests(folder, [RecordedShowRequest(device_name(cast[rider]), 1,
                                                         start_utc_ns + int(round(request.start_s * 1e9)),
                                                         tuple(rhythm_ms(request.beats_s)))])
    (folder / "truth.json").write_text(json.dumps(truth, indent=1) + "\n")
    timings["annotate"] = time.perf_counter() - clock
    return SceneSummary(folder, len(cast), sorted(devices), frame_count, timings)


def _phone_in_hand(person: Person, fine: int) -> np.ndarray | None:
    """The phone's position when it is visible in the hand (not in the pocket)."""
    if person.phone is None or person.schedule is None:
        return None
    weights = person.schedule.weights(np.array([fine / FINE_HZ]))
    return None if weights["pocket"][0] > 0.5 else person.phone.position_m[fine]


def _truth(
    options: SceneOptions,
    camera: dict[str, object],
    cast: list[Person],
    devices: dict[str, dict[str, object]],
    annotations: Annotations,
    start_utc_ns: int,
) -> dict[str, object]:
    carriers: dict[str, int] = {}
    carrier_tracks: dict[str, list[dict[str, int]]] = {}
    people = []
    for person in cast:
        spans = annotations.track_spans(person.index)
        entry: dict[str, object] = {
            "person": person.index,
            "behaviour": person.behaviour,
            "role": person.role,
            "group": person.group,
            "height_m": round(person.body.height_m, 3),
            "step_hz": round(person.step_hz, 3),
            "device": None,
            "placements": [],
            "tracks": spans,
        }
        if person.gesture is not None:
            entry["gesture"] = person.gesture.as_json()
        if person.phone is not None and person.schedule is not None:
            name = device_name(person)
            entry["device"], entry["placements"] = name, person.schedule.as_json()
            carrier_tracks[name] = spans
            majority = annotations.majority_track(person.index)
            if majority is not None:
                carriers[name] = majority
        people.append(entry)
    return {
        "carriers": carriers,
        "carrier_tracks": carrier_tracks,
        "people": people,
        "devices": devices,
        "simulation": {
            "generator": GENERATOR,
            "seed": options.seed,
            "seconds": options.seconds,
            "fps": options.fps,
            "start_utc_ns": start_utc_ns,
            "camera": camera,
            "simulated": True,
        },
    }
