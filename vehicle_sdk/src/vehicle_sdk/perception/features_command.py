"""``python -m vehicle_sdk features RECORDING_DIR``: run the front end over a recording, write its feature cache.

Uses what the folder has: ``detections.txt`` replaces the detector (and its ids the tracker, unless some
rows are untracked), ``keypoints.csv`` replaces the pose model. A plain video file works too (frames are
then stamped from 0 at the file's own rate).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from vehicle_sdk.features import FeatureOptions, write_feature_cache
from vehicle_sdk.perception.config import DETECTORS, SHOULDERS, TRACKERS, FrontEndConfig, create_front_end
from vehicle_sdk.perception.detectors import DEFAULT_DETECTOR
from vehicle_sdk.perception.flow import DIS_PRESETS, WORKING_SIZE_PX
from vehicle_sdk.perception.pipeline import CAMERA_MOTION, STAGES, FrontEnd
from vehicle_sdk.perception.recording import Recording, RecordingError
from vehicle_sdk.perception.sources import FrameSource, FrameSourceError, VideoFileSource
from vehicle_sdk.perception.trackers import CAMERA_MOTION as TRACKER_CAMERA_MOTION


def add_front_end_arguments(parser: argparse.ArgumentParser) -> None:
    """The front-end choices (detector, shoulders, rates) that :func:`build_front_end` reads."""
    parser.add_argument("--detector", choices=DETECTORS, default="auto",
                        help=f"auto: the folder's detections.txt when it has one, else {DEFAULT_DETECTOR}")
    parser.add_argument("--yolo-model", type=Path, help="YOLO-family ONNX file for --detector yolo")
    parser.add_argument("--shoulders", choices=SHOULDERS, default="auto",
                        help="auto: keypoints.csv (or a pose-head detector's) when there, else BlazePose")
    parser.add_argument("--tracker", choices=TRACKERS, default="auto",
                        help="auto: the folder's track ids when every recorded row has one, else ByteTrack; "
                             "bytetrack or botsort (with camera-motion compensation): always link detections with "
                             "that tracker (recorded ids ignored)")
    parser.add_argument("--tracker-camera-motion", choices=("auto", *TRACKER_CAMERA_MOTION), default="auto",
                        help="how the tracker follows the camera's motion: features (roboflow trackers' CMC), flow "
                             "(fitted to the dense flow), flow-ring or none; auto: features for botsort, none for "
                             "bytetrack")
    parser.add_argument("--camera-motion", choices=CAMERA_MOTION, default="none",
                        help="subtract-background: take the flow of the background around each person out of "
                             "theirs (a camera on a moving vehicle)")
    parser.add_argument("--detect-every", type=int, default=1, help="run the detector on every n-th frame")
    parser.add_argument("--pose-every", type=int, default=1, help="run the pose model on every n-th frame")
    parser.add_argument("--working-size", dest="size_px", type=working_size,
                        default="{}x{}".format(*WORKING_SIZE_PX), metavar="WxH",
                        help="size every stage works at, features in its pixels (default %(default)s, the paper's; "
                             "larger keeps more of far people for the flow, at about the cost of its area)")
    parser.add_argument("--flow-preset", choices=DIS_PRESETS, default="ultrafast",
                        help="OpenCV DIS preset of the dense flow: finer is slower (default %(default)s)")
    parser.add_argument("--flow-scale", type=float, default=1.0,
                        help="compute the flow on frames enlarged by this factor, 1 to 4 (default %(default)s)")
    parser.add_argument("--flow-scale-below", dest="flow_scale_below_px", type=float, default=None, metavar="PX",
                        help="with --flow-scale: enlarge only crops around people shorter than PX working pixels "
                             "(default: the whole frame)")


def working_size(text: str) -> tuple[int, int]:
    """``"WxH"`` as (width, height) in px; argparse's type for ``--working-size``."""
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 1280x720, not {text!r}") from None
    if width < 16 or height < 16:
        raise argparse.ArgumentTypeError(f"a working size needs at least 16 px each way, not {text!r}")
    return width, height


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "features",
        help="run detection, tracking, shoulders, flow and temporal superpixels over a recording; write features",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("source", type=Path, help="recording folder (docs/contracts.md layout) or a video file")
    parser.add_argument("--out", type=Path, default=None,
                        help="cache file (.npz), or an existing folder to write <source name>.npz into "
                             "(default: RECORDING_DIR/features.npz)")
    add_front_end_arguments(parser)
    defaults = FeatureOptions()
    parser.add_argument("--window", type=int, default=defaults.window_frames, help="window length T in frames")
    parser.add_argument("--stride", type=int, default=defaults.stride_frames, help="frames between window starts")
    parser.add_argument("--max-gap", type=int, default=defaults.max_gap_frames,
                        help="longest occlusion gap interpolated, frames")
    parser.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def _output_path(source: Path, out: Path | None) -> Path:
    if out is None:
        if not source.is_dir():
            raise ValueError("--out is required when the source is a video file")
        return source / "features.npz"
    if out.is_dir():
        return out / f"{source.stem if source.is_file() else source.name}.npz"
    return out


def build_front_end(
    args: argparse.Namespace, recording: Recording | None, fps: float
) -> tuple[FrontEnd, dict[str, str]]:
    """The stages the command's options and the folder call for, and their names (for the cache's meta): the
    adapter from argparse to :class:`~vehicle_sdk.perception.config.FrontEndConfig`."""
    return create_front_end(FrontEndConfig.from_args(args), recording, fps)


def run(args: argparse.Namespace) -> int:
    try:
        recording = Recording.open(args.source) if args.source.is_dir() else None
        source: FrameSource = recording.frames() if recording else VideoFileSource(args.source)
        fps = recording.scene.fps if recording else source.fps  # type: ignore[attr-defined]
        total = recording.frame_count if recording else source.frame_count  # type: ignore[attr-defined]
        out = _output_path(args.source, args.out)
        front_end, stages = build_front_end(args, recording, fps)
    except (RecordingError, FrameSourceError, FileNotFoundError, ValueError) as error:
        print(f"features: {error}", file=sys.stderr)
        return 2
    if args.max_frames is not None:
        total = min(total, args.max_frames)
    timings: dict[str, list[float]] = {stage: [] for stage in STAGES}
    people: list[int] = []
    try:
        with source, front_end:
            for frame in tqdm(source, total=total or None, unit="frame", desc="features", disable=args.quiet):
                if args.max_frames is not None and frame.index >= args.max_frames:
                    break
                result = front_end.process(frame)
                people.append(len(result.tracks))
                for stage, ms in result.stage_ms.items():
                    timings[stage].append(ms)
    except KeyboardInterrupt:
        print("features: interrupted, nothing written", file=sys.stderr)
        return 130
    log = front_end.log()
    options = FeatureOptions(window_frames=args.window, stride_frames=args.stride, max_gap_frames=args.max_gap)
    meta = {
        "source": str(args.source.resolve()),
        "fps": fps,
        "stages": stages,
        "detect_every": args.detect_every,
        "pose_every": args.pose_every,
        "median_stage_ms": {s: float(np.median(v)) for s, v in timings.items() if v},
        "mean_people_per_frame": float(np.mean(people)) if people else 0.0,
        "rejected_rows": dict(recording.rejected_rows) if recording else {},
    }
    if recording:
        meta["source_size_px"] = [recording.scene.width_px, recording.scene.height_px]
    cache = write_feature_cache(out, log, options, meta)
    summary = {"out": str(out), "frames": log.frame_count, "windows": len({w.start_frame for w in cache.windows}),
               "track_windows": len(cache.windows), **stages}
    print(json.dumps(summary))
    return 0
