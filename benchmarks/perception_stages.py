"""Per-stage cost of the perception front end at 691x389 (or ``--working-size``, ``--flow-preset``, ``--flow-scale``) with
1, 3, 5 and 8 people, on one core.

    .venv/bin/python -m training.sim scene --seed 11 --people N --seconds 6 --out /work/cache/perception-bench/pN
    .venv/bin/python benchmarks/perception_stages.py /work/cache/perception-bench/p1 .../p3 .../p5 .../p8

Scenes come from the project's simulator, because the real clips hold at most four people. For each scene:

1. stage medians (ms/frame) with the scene's true boxes fed to ByteTrack, so that exactly N people go
   through shoulders and superpixels; the detector is timed on the same frames on its own;
2. the whole front end with the detector every n-th frame (the tracker bridging by flow between) and each
   person's pose every m-th frame (``--rates n:m ...``), as mean ms/frame (throughput, the detector's cost
   charged on detection frames) and recall of
   the tracked boxes against the true boxes (IoU ≥ 0.5); and the detector's own recall on the simulated people.

``--detector`` picks the detector timed (default: the vehicle SDK's default, MoveNet MultiPose).

The process is pinned to one CPU and every library to one thread.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(variable, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from vehicle_sdk.perception.detectors import DEFAULT_DETECTOR, create_detector  # noqa: E402
from vehicle_sdk.perception.detectors.recorded import RecordedDetector  # noqa: E402
from vehicle_sdk.perception.draw import draw_front_end  # noqa: E402
from vehicle_sdk.perception.features_command import working_size  # noqa: E402
from vehicle_sdk.perception.config import FrontEndConfig  # noqa: E402
from vehicle_sdk.perception.flow import DIS_PRESETS, WORKING_SIZE_PX, DenseFlow  # noqa: E402
from vehicle_sdk.perception.pipeline import STAGES, FrontEnd, FrontEndOptions  # noqa: E402
from vehicle_sdk.perception.recording import Recording  # noqa: E402
from vehicle_sdk.perception.shoulders import create_shoulder_estimator  # noqa: E402
from vehicle_sdk.perception.trackers import create_tracker  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from perception_real import lifetimes, matches  # noqa: E402

WARM_UP_FRAMES = 5


def window_survival(results: list, window_frames: int) -> float | None:
    """Mean over tracks of the fraction of a track's superpixel identities at its first reported frame that
    are still reported ``window_frames - 1`` frames later (None when no track lives that long)."""
    first: dict[int, int] = {}
    for result in results:
        for track in result.superpixels.track_id:
            first.setdefault(int(track), result.frame_index)

    def ids(result, track: int) -> set[int]:
        mine = result.superpixels.track_id == track
        return set(result.superpixels.superpixel_id[mine].tolist())

    fractions = []
    for track, start in first.items():
        end = start + window_frames - 1
        if end < len(results) and ids(results[start], track):
            fractions.append(len(ids(results[start], track) & ids(results[end], track)) / len(ids(results[start], track)))
    return round(float(np.mean(fractions)), 3) if fractions else None


def front_end(detector, fps: float, detect_every: int, pose_every: int, args: argparse.Namespace) -> FrontEnd:
    return FrontEnd(detector, create_tracker("bytetrack", frame_rate=fps), create_shoulder_estimator("blazepose"),
                    FrontEndOptions(size_px=args.working_size, detect_every=detect_every, pose_every=pose_every),
                    flow=DenseFlow(FrontEndConfig(flow_preset=args.flow_preset, flow_scale=args.flow_scale,
                                                  flow_scale_below_px=args.flow_scale_below).flow_options()))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", type=Path, nargs="+", help="simulated recording folders")
    parser.add_argument("--rates", nargs="+", default=["1:1", "2:2", "3:3", "3:6"],
                        help="DETECT_EVERY:POSE_EVERY pairs for the whole-front-end runs")
    parser.add_argument("--figure", type=Path, help="PNG of the busiest frame of the last scene (stage run)")
    parser.add_argument("--detector", choices=("movenet", "ssdlite"), default=DEFAULT_DETECTOR,
                        help=f"the detector timed and charged (default {DEFAULT_DETECTOR}, the SDK's)")
    parser.add_argument("--working-size", type=working_size, default="{}x{}".format(*WORKING_SIZE_PX), metavar="WxH",
                        help="the front end's working size (default %(default)s)")
    parser.add_argument("--flow-preset", choices=DIS_PRESETS, default="ultrafast", help="DIS preset (default %(default)s)")
    parser.add_argument("--flow-scale", type=float, default=1.0, help="the flow's enlargement (default %(default)s)")
    parser.add_argument("--flow-scale-below", type=float, default=None, metavar="PX",
                        help="enlarge only around people shorter than PX (default: the whole frame)")
    args = parser.parse_args()
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)
    detector = create_detector(args.detector)
    for folder in args.recordings:
        recording = Recording.open(folder)
        with recording.frames() as source:
            frames = list(source)
        truth = {i: recording.detections.get(i) for i in range(len(frames))} if recording.detections else {}
        people = int(round(np.mean([len(d) for d in truth.values() if d is not None])))
        # 1. Stage costs with exactly the true people.
        recorded = RecordedDetector({i: d for i, d in truth.items() if d is not None})
        stage_ms: dict[str, list[float]] = {s: [] for s in STAGES}
        results = []
        with front_end(recorded, recording.scene.fps, 1, 1, args) as pipeline:
            for frame in frames:
                result = pipeline.process(frame)
                results.append(result)
                if frame.index >= WARM_UP_FRAMES:
                    for stage, ms in result.stage_ms.items():
                        stage_ms[stage].append(ms)
        if args.figure and folder == args.recordings[-1]:
            busiest = max(results[WARM_UP_FRAMES:], key=lambda r: len(r.tracks))
            cv2.imwrite(str(args.figure), draw_front_end(busiest))
        spans = lifetimes(results)
        survival = window_survival(results, 150)
        detect_ms = []
        for frame in frames:
            start = cv2.getTickCount()
            detector.detect(frame)
            detect_ms.append((cv2.getTickCount() - start) / cv2.getTickFrequency() * 1e3)
        stage_ms["detect"] = detect_ms[WARM_UP_FRAMES:]
        medians = {s: round(float(np.median(v)), 2) for s, v in stage_ms.items() if v}
        medians["superpixels_per_person"] = round(medians["superpixels"] / max(people, 1), 2)
        medians["shoulders_per_person"] = round(medians["shoulders"] / max(people, 1), 2)
        # 2. The whole front end at the given detection and pose rates. The scene's true boxes
        # stand in for the detector on its frames (the simulated people are less alike real ones than a detector
        # needs, see below), and the detector's measured median is charged on those frames, so the cost is that of
        # the real detector while recall measures only what the flow bridging loses.
        sx, sy = args.working_size[0] / recording.scene.width_px, args.working_size[1] / recording.scene.height_px
        whole = {}
        for rate in args.rates:
            every, pose_every = (int(v) for v in rate.split(":"))
            totals, found, reference = [], 0, 0
            with front_end(recorded, recording.scene.fps, every, pose_every, args) as pipeline:
                for frame in frames:
                    result = pipeline.process(frame)
                    detected = frame.index % every == 0
                    if frame.index >= WARM_UP_FRAMES:
                        totals.append(sum(result.stage_ms.values()) + (medians["detect"] if detected else 0.0))
                    true = truth.get(frame.index)
                    if true is not None:
                        found += matches(result.tracks.xyxy_px, true.scaled(sx, sy).xyxy_px)
                        reference += len(true)
            # The machine is shared: the mean of measured totals carries other people's load, so the
            # composition of this run's stage medians at these rates is reported beside it.
            composed = (medians["resize"] + medians["flow"] + medians["track"] + medians["superpixels"]
                        + medians["detect"] / every + medians["shoulders"] / pose_every)
            whole[f"detect_every_{every}_pose_every_{pose_every}"] = {
                "composed_ms_per_frame": round(composed, 1), "composed_fps": round(1e3 / composed, 1),
                "measured_mean_ms_per_frame": round(float(np.mean(totals)), 1),
                "tracked_recall_vs_truth": round(found / max(reference, 1), 3)}
        found_alone = sum(matches(detector.detect(f).xyxy_px, truth[f.index].xyxy_px) for f in frames if truth.get(f.index) is not None)
        whole[f"{args.detector}_recall_on_simulated_people"] = round(found_alone / max(sum(len(d) for d in truth.values() if d is not None), 1), 3)
        superpixels = {"identities": int(len(spans)), "median_lifetime_frames": float(np.median(spans)),
                       "alive_after_150_frames": survival}
        print(json.dumps({"scene": folder.name, "detector": args.detector, "working_size": "{}x{}".format(*args.working_size), "flow_preset": args.flow_preset, "flow_scale": args.flow_scale, "flow_scale_below": args.flow_scale_below, "people": people, "frames": len(frames), "stage_median_ms": medians,
                          "superpixels": superpixels, "front_end": whole}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
