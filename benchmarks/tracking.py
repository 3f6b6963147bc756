"""Trackers on a moving dashcam: ByteTrack against BoT-SORT, with and without camera-motion compensation.

    .venv/bin/python benchmarks/tracking.py [--street /work/cache/worlds/street] [--split test] [--scenes 4]
        [--shake 0 4] [--real ../shared/data/real_video] [--variants NAME ...] [--json out.json]
    taskset -c 0 .venv/bin/python benchmarks/tracking.py --front-end-fps RECORDING [--rates 1:1 3:6]

SIMULATED part: the street world's scenes (a dashcam on a vehicle that drives up and stops), fed their
``detections.txt`` (the simulator's id-less detector boxes) and scored against ``truth_boxes.txt`` (identity boxes)
with :func:`vehicle_sdk.perception.track_metrics.score_identities`: identity switches per minute, track ids per
person, interruptions per person (longer than the 15 frames the features bridge, and any), coverage of the truth
boxes and precision of the track boxes (IoU ≥ 0.5). The street camera moves gently (a median 0.5 px/frame of
image motion at the people), so ``--shake`` adds a rough road on top: every frame and box shifted by an AR(1)
jitter of that many px per frame at 691x389 (:func:`shake_offsets`).

Real part: every clip of ``--real`` (the MP4 cut at 300 frames) through the default detector (MoveNet MultiPose).
There is no identity truth, so only proxies: track ids against the most people MoveNet finds in one frame
(confidence ≥ 0.25; people who come and go one at a time make this too low), median track length, fragments found
by re-linking an id that starts within 30 frames at the box where another ended (IoU ≥ 0.3), and tracked boxes per
MoveNet box. These clips are filmed by still cameras.

Every tracker sees the same frames at the front end's working size, the same detections and the same DIS flow;
ms/frame is each tracker's own cost (its camera-motion estimate included, the shared dense flow not).

``--front-end-fps``: the whole live front end (MoveNet's cost, the recording's true boxes as its output, the first
of ``--variants`` as tracker, BlazePose, superpixels) in frames per second, the median of ``--repeats`` runs per
detect-every:pose-every pair. One thread; the defaults take a few minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from vehicle_sdk.perception.detectors import DEFAULT_DETECTOR, PersonDetector, create_detector  # noqa: E402
from vehicle_sdk.perception.flow import WORKING_SIZE_PX, DenseFlow, resize_to_working  # noqa: E402
from vehicle_sdk.perception.pipeline import FrontEnd, FrontEndOptions  # noqa: E402
from vehicle_sdk.perception.recording import Recording, read_mot_detections  # noqa: E402
from vehicle_sdk.perception.shoulders import create_shoulder_estimator  # noqa: E402
from vehicle_sdk.perception.sources import VideoFileSource  # noqa: E402
from vehicle_sdk.perception.track_metrics import IdentityScore, score_identities, summarise_tracks  # noqa: E402
from vehicle_sdk.perception.trackers import Tracker, create_tracker  # noqa: E402
from vehicle_sdk.perception.types import Detections, Frame  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "data" / "real_video"
STREET = Path("/work/cache/worlds/street")
MAX_REAL_FRAMES = 300
WARM_UP_FRAMES = 5
PEOPLE_CONFIDENCE = 0.25
"""MoveNet boxes at or above this count as a person in view for the real clips' people count (the trackers'
activation threshold)."""

VARIANTS: dict[str, tuple[str, dict[str, object]]] = {
    "bytetrack": ("bytetrack", {}),
    "bytetrack+flow": ("bytetrack", {"camera_motion": "flow"}),
    "bytetrack+ring": ("bytetrack", {"camera_motion": "flow-ring"}),
    "bytetrack+cmc": ("bytetrack", {"camera_motion": "features"}),
    "botsort": ("botsort", {"camera_motion": "none"}),
    "botsort+cmc": ("botsort", {"camera_motion": "features"}),
    "botsort+flow": ("botsort", {"camera_motion": "flow"}),
    "botsort+ring": ("botsort", {"camera_motion": "flow-ring"}),
    "bytetrack, thresholds 0.35": ("bytetrack", {"track_activation_threshold": 0.35, "high_confidence_threshold": 0.35}),
    "bytetrack, thresholds 0.15": ("bytetrack", {"track_activation_threshold": 0.15, "high_confidence_threshold": 0.15}),
    "bytetrack, buffer 60": ("bytetrack", {"lost_track_buffer_frames": 60}),
    "bytetrack, iou 0.3": ("bytetrack", {"minimum_iou": 0.3}),
    "botsort+cmc, iou 0.1": ("botsort", {"camera_motion": "features", "first_iou": 0.1}),
}
"""Name -> (create_tracker name, options). "cmc" = roboflow trackers' sparse-optical-flow global affine; "flow" =
a global similarity fitted to our dense flow outside the boxes; "ring" = our dense flow's background ring per
track."""
DEFAULT_VARIANTS = ("bytetrack", "bytetrack+cmc", "bytetrack+flow", "botsort", "botsort+cmc", "botsort+flow")
"""The trackers compared unless ``--variants`` says otherwise (the threshold and ring variants were tried once)."""


Makers = dict[str, Callable[[float], Tracker]]
"""Name -> a function making that tracker for a video at the given frames per second."""


def run_trackers(frames: Iterator[np.ndarray], detections: Callable[[int, np.ndarray], Detections],
                 makers: Makers, fps: float, total: int, label: str,
                 spent_s: dict[str, list[float]] | None = None) -> dict[str, dict[int, Detections]]:
    """Every tracker over the same frames. ``frames``: BGR images at the working size; ``detections(i, image)``:
    frame i's detections in working pixels. Returns name -> tracks per 0-based frame; each frame's seconds in
    ``see`` + ``update`` (its camera-motion estimate included, the shared dense flow not) are appended to
    ``spent_s[name]`` when given."""
    trackers = {name: make(fps) for name, make in makers.items()}
    out: dict[str, dict[int, Detections]] = {name: {} for name in makers}
    flow_backend = DenseFlow()
    previous: np.ndarray | None = None
    for index, image in enumerate(tqdm(frames, total=total, desc=label, leave=False, unit="frame")):
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        flow = flow_backend.compute(previous, gray) if previous is not None else None
        found = detections(index, image)
        for name, tracker in trackers.items():
            start = time.perf_counter()
            tracker.see(image, flow)  # type: ignore[attr-defined]
            tracks = tracker.update(found)
            if spent_s is not None:
                spent_s.setdefault(name, []).append(time.perf_counter() - start)
            if len(tracks):
                out[name][index] = tracks
        previous = gray
    return out


def video_frames(path: Path, limit: int) -> Iterator[np.ndarray]:
    """A video file's first ``limit`` frames at the working size (BGR uint8)."""
    with VideoFileSource(path) as source:
        for count, frame in enumerate(source):
            if count >= limit:
                return
            yield resize_to_working(frame.image_bgr, WORKING_SIZE_PX)


def shake_offsets(frame_count: int, shake_px: float, seed: int) -> np.ndarray:
    """Per-frame image offsets float [F, 2] (px at the working size) of an added camera shake: an AR(1) walk
    ``o[t] = 0.8 o[t-1] + N(0, shake_px)`` per axis, so frame-to-frame jumps are about ``shake_px`` and do not
    repeat (a rough road or a pothole, which a constant-velocity Kalman filter cannot learn). Zero for 0."""
    rng = np.random.default_rng(seed)
    offsets = np.zeros((frame_count, 2))
    for t in range(1, frame_count):
        offsets[t] = 0.8 * offsets[t - 1] + rng.normal(0.0, shake_px, 2)
    return offsets


def shifted(detections: Detections, offset_px: np.ndarray) -> Detections:
    """Boxes moved by ``offset_px`` [2] and clipped to the working frame; boxes left under 2 px wide or tall are
    dropped (out of view)."""
    moved = Detections(detections.xyxy_px + np.tile(offset_px, 2).astype(np.float32), detections.confidence,
                       detections.track_id).clipped(*WORKING_SIZE_PX)
    size = moved.xyxy_px[:, 2:] - moved.xyxy_px[:, :2]
    return moved[np.flatnonzero((size >= 2).all(axis=1))]


def simulated(folder: Path, makers: Makers, shake_px: float = 0.0,
              spent_s: dict[str, list[float]] | None = None) -> dict[str, IdentityScore]:
    """Score every tracker on one simulated recording (working pixels throughout), with ``shake_px`` of added
    camera shake (:func:`shake_offsets`, applied to the image and every box alike)."""
    recording = Recording.open(folder)
    scale = (WORKING_SIZE_PX[0] / recording.scene.width_px, WORKING_SIZE_PX[1] / recording.scene.height_px)
    offsets = shake_offsets(recording.frame_count, shake_px, seed=sum(map(ord, folder.name)))
    boxes = {f: shifted(d.scaled(*scale), offsets[f]) for f, d in (recording.detections or {}).items()}
    untracked = {f: Detections(d.xyxy_px, d.confidence) for f, d in boxes.items()}
    truth = {f: shifted(d.scaled(*scale), offsets[f]) for f, d in
             read_mot_detections(folder / "truth_boxes.txt", recording.frame_count, Counter()).items()}
    truth = {f: d for f, d in truth.items() if len(d)}

    def shaken(index: int, image: np.ndarray) -> np.ndarray:
        if not shake_px:
            return image
        move = np.array([[1.0, 0.0, offsets[index, 0]], [0.0, 1.0, offsets[index, 1]]])
        return cv2.warpAffine(image, move, WORKING_SIZE_PX, borderMode=cv2.BORDER_REPLICATE)

    frames = (shaken(i, resize_to_working(f.image_bgr, WORKING_SIZE_PX)) for i, f in enumerate(recording.frames()))
    runs = run_trackers(frames, lambda i, _: untracked.get(i, Detections.empty()), makers, recording.scene.fps,
                        recording.frame_count, folder.name, spent_s)
    return {name: score_identities(tracks, truth, recording.frame_count, recording.scene.fps)
            for name, tracks in runs.items()}


def real(clip: Path, makers: Makers) -> dict[str, dict[str, float]]:
    """Proxy figures of every tracker on one real clip through the default detector."""
    with VideoFileSource(clip) as source:
        total, fps = min(source.frame_count, MAX_REAL_FRAMES), source.fps
    detector = create_detector(DEFAULT_DETECTOR)
    in_view: list[int] = []

    def detect(_: int, image: np.ndarray) -> Detections:
        found = detector.detect(Frame(0, 0, image))
        in_view.append(int((found.confidence >= PEOPLE_CONFIDENCE).sum()))
        return found

    runs = run_trackers(video_frames(clip, total), detect, makers, fps, total, clip.name)
    out: dict[str, dict[str, float]] = {}
    for name, tracks in runs.items():
        summary = summarise_tracks(tracks)
        out[name] = {"frames": total, "most_in_view": max(in_view, default=0), "detected_boxes": sum(in_view),
                     "mean_in_view": float(np.mean(in_view)) if in_view else 0.0, "tracks": summary.tracks,
                     "median_length_frames": summary.median_length_frames, "relinked": summary.relinked,
                     "tracked_boxes": sum(len(t) for t in tracks.values()),
                     "tracked_share": round(sum(len(t) for t in tracks.values()) / max(sum(in_view), 1), 3)}
    return out


class CostOnly:
    """Runs ``detector`` on every frame it is asked about (its cost is paid) but returns the recording's true boxes,
    so exactly the scene's people go through the tracker, shoulders and superpixels."""

    def __init__(self, detector: PersonDetector, truth: dict[int, Detections]) -> None:
        self.detector, self.truth = detector, truth

    def detect(self, frame: Frame) -> Detections:
        self.detector.detect(frame)
        found = self.truth.get(frame.index, Detections.empty())
        return Detections(found.xyxy_px, found.confidence)


def front_end_fps(folder: Path, rates: list[str], repeats: int, tracker: str,
                  tracker_options: dict[str, object]) -> dict[str, dict[str, float]]:
    """The whole live front end's frames per second on one recording: the default detector (its cost, with the
    recording's true boxes as its output), ``tracker``, BlazePose and superpixels, for each ``n:m`` of ``rates``
    (detect every n-th frame, each person's pose every m-th), the median over ``repeats`` runs after
    :data:`WARM_UP_FRAMES` frames. Frames are decoded into memory first, so decoding is not counted."""
    recording = Recording.open(folder)
    with recording.frames() as source:
        frames = list(source)
    truth = recording.detections or {}
    people = float(np.mean([len(truth.get(i, ())) for i in range(len(frames))]))
    detector = CostOnly(create_detector(DEFAULT_DETECTOR), truth)
    out: dict[str, dict[str, float]] = {}
    for rate in tqdm(rates, desc="live front end", unit="rate"):
        detect_every, pose_every = (int(v) for v in rate.split(":"))
        runs = []
        for _ in range(repeats):
            front_end = FrontEnd(detector, create_tracker(tracker, frame_rate=recording.scene.fps, **tracker_options),
                                 create_shoulder_estimator("blazepose"),
                                 FrontEndOptions(detect_every=detect_every, pose_every=pose_every))
            with front_end:
                for frame in frames[:WARM_UP_FRAMES]:
                    front_end.process(frame)
                start = time.perf_counter()
                for frame in frames[WARM_UP_FRAMES:]:
                    front_end.process(frame)
                runs.append((len(frames) - WARM_UP_FRAMES) / (time.perf_counter() - start))
        out[rate] = {"people_in_view": round(people, 2), "median_fps": round(float(np.median(runs)), 1),
                     "runs_fps": [round(r, 1) for r in runs]}
    return out


def pooled(scores: list[IdentityScore]) -> dict[str, float]:
    """Figures pooled over scenes (switches per minute over the total duration; ids per person averaged by people)."""
    minutes = sum(s.duration_s for s in scores) / 60
    people = sum(s.people for s in scores)
    covered_people = [s.ids_per_person for s in scores if s.ids_per_person > 0]
    return {
        "scenes": len(scores), "minutes": round(minutes, 2), "people": people,
        "switches_per_minute": round(sum(s.identity_switches for s in scores) / minutes, 2) if minutes else 0.0,
        "identity_switches": sum(s.identity_switches for s in scores),
        "ids_per_person": round(float(np.mean(covered_people)), 3) if covered_people else 0.0,
        "interruptions_per_person": round(sum(s.interruptions for s in scores) / people, 3) if people else 0.0,
        "long_interruptions_per_person": round(sum(s.long_interruptions for s in scores) / people, 3) if people else 0.0,
        "coverage": round(sum(s.covered_boxes for s in scores) / max(sum(s.truth_boxes for s in scores), 1), 3),
        "precision": round(sum(s.covered_boxes for s in scores) / max(sum(s.track_boxes for s in scores), 1), 3),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--street", type=Path, default=STREET, help="street-world dataset folder (simulated)")
    parser.add_argument("--split", nargs="+", default=["test"], help="scene name prefixes to use: train, val, test")
    parser.add_argument("--scenes", type=int, default=4, help="at most this many simulated scenes of each split")
    parser.add_argument("--shake", type=float, nargs="+", default=[0.0, 4.0],
                        help="added camera shake, px per frame at 691x389 (0: the scenes as recorded)")
    parser.add_argument("--real", type=Path, default=REAL, help="folder searched for real clips (read in place)")
    parser.add_argument("--no-real", action="store_true", help="skip the real clips")
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(DEFAULT_VARIANTS), metavar="NAME",
                        help="trackers to compare, of: " + "; ".join(VARIANTS))
    parser.add_argument("--json", type=Path, help="also write every figure here")
    parser.add_argument("--front-end-fps", type=Path, metavar="RECORDING",
                        help="instead: the live front end's frames per second on this recording (run it under "
                             "taskset -c 0 for one core), with the first of --variants as its tracker")
    parser.add_argument("--rates", nargs="+", default=["1:1", "2:3", "3:3", "3:6"],
                        help="with --front-end-fps: detect-every:pose-every pairs")
    parser.add_argument("--repeats", type=int, default=3, help="with --front-end-fps: runs per rate (median)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    makers: Makers = {}
    for name in args.variants:
        kind, options = VARIANTS[name]
        makers[name] = lambda fps, kind=kind, options=options: create_tracker(kind, frame_rate=fps, **options)
    report: dict[str, object] = {}
    if args.front_end_fps:
        kind, options = VARIANTS[args.variants[0]]
        live = front_end_fps(args.front_end_fps, args.rates, args.repeats, kind, options)
        print(f"\nLive front end, {args.front_end_fps.name}, tracker {args.variants[0]}, {DEFAULT_DETECTOR} "
              "(cost; true boxes as its output), BlazePose, superpixels")
        print("| detect every : pose every | people in view | median fps | runs |")
        print("|---|---|---|---|")
        for rate, row in live.items():
            print(f"| {rate} | {row['people_in_view']} | {row['median_fps']} | {row['runs_fps']} |")
        if args.json:
            args.json.write_text(json.dumps({"front_end_fps": live}, indent=1))
        return 0
    scenes = [scene for split in args.split for scene in sorted(
        p for p in args.street.glob(f"{split}_*") if (p / "truth_boxes.txt").is_file())[:args.scenes]]
    for shake in args.shake if scenes else []:
        per_scene: dict[str, list[IdentityScore]] = {name: [] for name in makers}
        spent_s: dict[str, list[float]] = {}
        for folder in tqdm(scenes, desc=f"simulated street scenes, shake {shake:g} px", unit="scene"):
            for name, score in simulated(folder, makers, shake, spent_s).items():
                per_scene[name].append(score)
        table = {name: {**pooled(scores), "median_ms_per_frame": round(1e3 * float(np.median(spent_s[name])), 2)}
                 for name, scores in per_scene.items()}
        report[f"simulated, shake {shake:g} px"] = table
        print(f"\nSIMULATED street world, {len(scenes)} {'+'.join(args.split)} scenes (moving dashcam, recorded "
              "detector boxes), "
              f"added shake {shake:g} px/frame")
        print("| tracker | ID switches / min | ids per person | interruptions per person: > 15 frames / any "
              "| coverage | precision | ms/frame |")
        print("|---|---|---|---|---|---|---|")
        for name, row in table.items():
            print(f"| {name} | {row['switches_per_minute']:.2f} | {row['ids_per_person']:.2f} | "
                  f"{row['long_interruptions_per_person']:.2f} / {row['interruptions_per_person']:.2f} | "
                  f"{row['coverage']:.3f} | {row['precision']:.3f} | {row['median_ms_per_frame']:.2f} |", flush=True)
    clips = [] if args.no_real else sorted(p for p in args.real.rglob("*") if p.suffix.lower() in {".mp4", ".gif"})
    if clips:
        by_clip = {clip.name: real(clip, makers) for clip in tqdm(clips, desc="real clips", unit="clip")}
        report["real"] = by_clip
        print("\nReal clips (still cameras), MoveNet boxes; no identity truth: proxies only")
        print("| tracker | " + " | ".join(by_clip) + " |")
        print("|---|" + "---|" * len(by_clip))
        for name in makers:
            cells = [f"{c[name]['tracks']} / {c[name]['most_in_view']} / {c[name]['relinked']} / "
                     f"{c[name]['median_length_frames']:.0f} / {c[name]['tracked_share']:.2f}" for c in by_clip.values()]
            print(f"| {name} | " + " | ".join(cells) + " |")
        print("(cells: track ids / most people MoveNet finds in one frame / re-linked fragments / median track length, "
              "frames / tracked boxes per MoveNet box ≥ 0.25)")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
