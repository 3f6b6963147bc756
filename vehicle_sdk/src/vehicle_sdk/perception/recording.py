"""The visual half of a recording folder (docs/contracts.md, "Recording folder"): read it, and write it.

Reads ``scene.json``, ``frames.csv``, the frames (``video.mp4`` or ``frames/*.png``), and the optional
``detections.txt`` (MOTChallenge, 1-based frames) and ``keypoints.csv`` (0-based frames). Everything comes out
0-based and as :class:`~vehicle_sdk.perception.types.Detections`. Malformed rows are skipped and counted in
:attr:`Recording.rejected_rows`, never fatal, so one bad line loses nothing around it. The writers are the
same formats' other direction, for the simulator and for the SDK's own caches.
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vehicle_sdk.perception.sources import FrameSource, ImageSequenceSource, StampedVideoSource
from vehicle_sdk.perception.types import Detections

FORMAT = "rendezvous-recording/1"


class RecordingError(ValueError):
    """The folder is not a readable recording (missing or malformed scene.json or frames.csv, no frames)."""


@dataclass(frozen=True)
class Scene:
    """``scene.json``: frame rate and the recorded frame size in pixels."""

    fps: float
    width_px: int
    height_px: int


def read_scene(path: Path) -> Scene:
    """A recording's scene.json (format, fps, size).

    Raises:
        RecordingError: when it is unreadable, of another format, or not positive.
    """
    try:
        scene = json.loads(path.read_text())
        if scene.get("format") != FORMAT:
            raise RecordingError(f"{path}: format is {scene.get('format')!r}, expected {FORMAT!r}")
        fps, width, height = float(scene["fps"]), int(scene["width"]), int(scene["height"])
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        if isinstance(error, RecordingError):
            raise
        raise RecordingError(f"{path}: unreadable scene.json ({error})") from error
    if not (fps > 0 and width > 0 and height > 0):
        raise RecordingError(f"{path}: fps, width and height must be positive")
    return Scene(fps, width, height)


def _finite(values: list[float]) -> bool:
    return all(math.isfinite(v) for v in values)


def _read_frames_csv(path: Path, rejected: Counter) -> np.ndarray:
    """int64 [F] UTC ns of frames 0..F-1; rows out of order, repeated or malformed are rejected."""
    if not path.is_file():
        raise RecordingError(f"{path} is missing")
    stamps: dict[int, int] = {}
    with path.open(newline="") as handle:
        for row in csv.DictReader(handle):
            try:
                frame, utc_ns = int(row["frame"]), int(row["utc_ns"])
            except (KeyError, TypeError, ValueError):
                rejected["frames.csv"] += 1
                continue
            if frame < 0 or frame in stamps:
                rejected["frames.csv"] += 1
                continue
            stamps[frame] = utc_ns
    count = 0
    while count in stamps:
        count += 1
    if len(stamps) > count:
        rejected["frames.csv"] += len(stamps) - count
    utc_ns = np.array([stamps[i] for i in range(count)], np.int64)
    backwards = np.flatnonzero(np.diff(utc_ns) <= 0)
    if len(backwards):
        # Time going backwards: keep the frames before the first step back, reject the rest (frames are
        # addressed by index, so nothing after a hole or a step back can be placed).
        rejected["frames.csv"] += count - (backwards[0] + 1)
        utc_ns = utc_ns[: backwards[0] + 1]
    if not len(utc_ns):
        raise RecordingError(f"{path}: no usable frame stamps")
    return utc_ns


def read_mot_detections(path: Path, frame_count: int, rejected: Counter) -> dict[int, Detections]:
    """MOTChallenge rows ``frame,id,x,y,w,h,conf,...`` (1-based frames) as Detections per 0-based frame."""
    rows: dict[int, list[tuple[int, list[float], float]]] = {}
    with path.open(newline="") as handle:
        for line in csv.reader(handle):
            if not line or not "".join(line).strip():
                continue
            try:
                frame = int(float(line[0])) - 1
                track = int(float(line[1]))
                box = [float(v) for v in line[2:6]]
                conf = float(line[6]) if len(line) > 6 else 1.0
            except (IndexError, ValueError):
                rejected["detections.txt"] += 1
                continue
            if not (0 <= frame < frame_count) or len(box) != 4 or not _finite(box + [conf]) or box[2] <= 0 or box[3] <= 0:
                rejected["detections.txt"] += 1
                continue
            rows.setdefault(frame, []).append((track, box, conf))
    out: dict[int, Detections] = {}
    for frame, items in rows.items():
        ids = np.array([t for t, _, _ in items], np.int64)
        boxes = np.array([b for _, b, _ in items], np.float32)
        conf = np.clip(np.array([c for _, _, c in items], np.float32), 0, 1)
        out[frame] = Detections.from_xywh(boxes, conf, ids)
    return out


def read_keypoints(path: Path, frame_count: int, rejected: Counter) -> dict[tuple[int, int, int], np.ndarray]:
    """keypoints.csv rows as float32 [2, 3] (left, right; x_px, y_px, conf) keyed by (0-based frame, id, ordinal).

    The ordinal counts the rows of one (frame, id) in file order: 0 for a tracked row, 0, 1, 2 … for the untracked
    rows (id -1) of a frame, which pair with that frame's untracked detections in the order detections.txt lists them.
    """
    columns = ("ls_x", "ls_y", "ls_conf", "rs_x", "rs_y", "rs_conf")
    out: dict[tuple[int, int, int], np.ndarray] = {}
    seen: Counter = Counter()
    with path.open(newline="") as handle:
        for row in csv.DictReader(handle):
            try:
                frame, track = int(row["frame"]), int(row["id"])
                values = [float(row[c]) for c in columns]
            except (KeyError, TypeError, ValueError):
                rejected["keypoints.csv"] += 1
                continue
            if not (0 <= frame < frame_count) or not _finite(values):
                rejected["keypoints.csv"] += 1
                continue
            out[(frame, track, seen[(frame, track)])] = np.array(values, np.float32).reshape(2, 3)
            seen[(frame, track)] += 1
    return out


@dataclass
class Recording:
    """An opened recording folder (visual side).

    Attributes:
        path: the folder.
        scene: its scene.json.
        frame_utc_ns: int64 [F], UTC ns of frames 0..F-1 (from frames.csv).
        detections: Detections per 0-based frame from detections.txt, or None when the folder has none
            (frames with no row are absent from the dict).
        rejected_rows: counts of skipped malformed rows, by file name.
    """

    path: Path
    scene: Scene
    frame_utc_ns: np.ndarray
    detections: dict[int, Detections] | None
    rejected_rows: Counter = field(default_factory=Counter)

    @classmethod
    def open(cls, path: str | Path) -> Recording:
        """Read the folder's scene, stamps, and (when present) detections joined with keypoints."""
        folder = Path(path)
        if not folder.is_dir():
            raise RecordingError(f"no recording folder at {folder}")
        rejected: Counter = Counter()
        scene = read_scene(folder / "scene.json")
        utc_ns = _read_frames_csv(folder / "frames.csv", rejected)
        if not (folder / "video.mp4").is_file() and not sorted((folder / "frames").glob("*.png")):
            raise RecordingError(f"{folder} has neither video.mp4 nor frames/*.png")
        detections = None
        if (folder / "detections.txt").is_file():
            detections = read_mot_detections(folder / "detections.txt", len(utc_ns), rejected)
            if (folder / "keypoints.csv").is_file():
                keypoints = read_keypoints(folder / "keypoints.csv", len(utc_ns), rejected)
                detections = {f: _attach(f, d, keypoints) for f, d in detections.items()}
        return cls(folder, scene, utc_ns, detections, rejected)

    @property
    def frame_count(self) -> int:
        return len(self.frame_utc_ns)

    @property
    def has_keypoints(self) -> bool:
        return (self.path / "keypoints.csv").is_file() and self.detections is not None

    def frames(self) -> FrameSource:
        """The folder's frames, stamped from frames.csv (video.mp4 preferred over frames/*.png)."""
        video = self.path / "video.mp4"
        if video.is_file():
            return StampedVideoSource(video, self.frame_utc_ns)
        paths = sorted((self.path / "frames").glob("*.png"))[: self.frame_count]
        return ImageSequenceSource(paths, self.frame_utc_ns[: len(paths)])


def _attach(frame: int, detections: Detections, keypoints: dict[tuple[int, int, int], np.ndarray]) -> Detections:
    shoulders = np.zeros((len(detections), 2, 3), np.float32)
    ordinal: Counter = Counter()
    for row, track in enumerate(detections.track_id):
        found = keypoints.get((frame, int(track), ordinal[int(track)]))
        ordinal[int(track)] += 1
        if found is not None:
            shoulders[row] = found
    return detections.with_shoulders(shoulders)


def write_scene(folder: Path, scene: Scene) -> None:
    """scene.json for ``scene``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.json").write_text(
        json.dumps({"format": FORMAT, "fps": scene.fps, "width": scene.width_px, "height": scene.height_px}) + "\n"
    )


def write_frames_csv(path: Path, frame_utc_ns: np.ndarray) -> None:
    """frames.csv: ``frame,utc_ns`` for frames 0..F-1."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["frame", "utc_ns"])
        writer.writerows((i, int(t)) for i, t in enumerate(np.asarray(frame_utc_ns, np.int64)))


def write_mot_detections(path: Path, detections: dict[int, Detections]) -> None:
    """detections.txt in MOTChallenge form (1-based frames) from Detections per 0-based frame."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        for frame in sorted(detections):
            found = detections[frame]
            for (x, y, w, h), conf, track in zip(found.xywh_px, found.confidence, found.track_id):
                writer.writerow([frame + 1, int(track), f"{x:.2f}", f"{y:.2f}", f"{w:.2f}", f"{h:.2f}", f"{conf:.4f}", -1, -1, -1])


def write_keypoints(path: Path, detections: dict[int, Detections]) -> None:
    """keypoints.csv (0-based frames) from the shoulders of tracked Detections."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["frame", "id", "ls_x", "ls_y", "ls_conf", "rs_x", "rs_y", "rs_conf"])
        for frame in sorted(detections):
            found = detections[frame]
            for track, shoulders in zip(found.track_id, found.shoulders_px):
                writer.writerow([frame, int(track), *(f"{v:.2f}" for v in shoulders.reshape(-1))])
