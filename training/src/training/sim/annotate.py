"""What a real detector, tracker and pose model would report for a simulated scene.

From the boxes and shoulders the renderer drew, this makes tracked detections with the faults of
real ones: box jitter (temporally correlated, as a detector's is), misses (more for small,
truncated and occluded people, and in runs), false positives that live a few frames, and track
identities that break when someone is lost for a while (leaving the frame) and swap when two
people overlap; shoulders get noise and drop out when occluded. It also records which person each
detection row really is, from which truth.json's carrier ids follow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from vehicle_sdk.perception.types import Detections

LOST_AFTER_FRAMES = 45
"""A person missed this many frames in a row comes back under a new track id."""


@dataclass(frozen=True)
class DetectorFaults:
    """Rates and sizes of the simulated detector's and tracker's faults (per person and frame unless
    stated): misses, runs of misses (per second), box jitter as a fraction of the box size, false
    positives per frame, the chance that two tracks swap ids when a big overlap ends, and shoulder
    noise (fraction of box height) and dropout."""

    miss_rate: float = 0.015
    miss_run_rate_hz: float = 0.02
    jitter_x: float = 0.03
    jitter_y: float = 0.02
    false_positive_rate: float = 0.04
    swap_probability: float = 0.15
    shoulder_noise: float = 0.02
    shoulder_dropout: float = 0.05


@dataclass(frozen=True)
class Annotations:
    """Per-frame tracked detections and the truth behind them.

    Attributes:
        detections: Detections (xyxy px, confidence, track id, shoulders) per 0-based frame.
        person_of_row: per frame, int [N] person index of each detection row (-1 false positive).
    """

    detections: dict[int, Detections]
    person_of_row: dict[int, np.ndarray]

    def track_spans(self, person: int) -> list[dict[str, int]]:
        """The track ids ``person`` was reported under: [{"id", "first_frame", "last_frame"}, ...]."""
        spans: list[dict[str, int]] = []
        for frame in sorted(self.detections):
            rows = np.flatnonzero(self.person_of_row[frame] == person)
            if not len(rows):
                continue
            track = int(self.detections[frame].track_id[rows[0]])
            if spans and spans[-1]["id"] == track:
                spans[-1]["last_frame"] = frame
            else:
                spans.append({"id": track, "first_frame": frame, "last_frame": frame})
        return spans

    def majority_track(self, person: int) -> int | None:
        """The track id that covers most of ``person``'s detected frames (None if never detected)."""
        frames: dict[int, int] = {}
        for span in self.track_spans(person):
            frames[span["id"]] = frames.get(span["id"], 0) + span["last_frame"] - span["first_frame"] + 1
        return max(frames, key=lambda track: frames[track]) if frames else None


def _clip(boxes: np.ndarray, width: int, height: int) -> np.ndarray:
    out = boxes.copy()
    out[..., [0, 2]] = np.clip(out[..., [0, 2]], 0, width)
    out[..., [1, 3]] = np.clip(out[..., [1, 3]], 0, height)
    return out


def _area(boxes: np.ndarray) -> np.ndarray:
    return np.clip(boxes[..., 2] - boxes[..., 0], 0, None) * np.clip(boxes[..., 3] - boxes[..., 1], 0, None)


def _intersection(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    x0, y0 = np.maximum(a[..., 0], b[..., 0]), np.maximum(a[..., 1], b[..., 1])
    x1, y1 = np.minimum(a[..., 2], b[..., 2]), np.minimum(a[..., 3], b[..., 3])
    return np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)


def _ar1(rng: np.random.Generator, count: int, rho: float, shape: tuple[int, ...]) -> np.ndarray:
    out = np.empty((count,) + shape)
    value = rng.standard_normal(shape)
    innovation = np.sqrt(1.0 - rho * rho)
    for index in range(count):
        value = rho * value + innovation * rng.standard_normal(shape)
        out[index] = value
    return out


def annotate(
    rng: np.random.Generator,
    boxes_xyxy_px: np.ndarray,
    depth_m: np.ndarray,
    shoulders_px: np.ndarray,
    width_px: int,
    height_px: int,
    fps: float,
    faults: DetectorFaults | None = None,
) -> Annotations:
    """Tracked detections for F frames of P people.

    Args:
        rng: randomness of every fault.
        boxes_xyxy_px: float [F, P, 4] full-body boxes as drawn (unclipped; NaN when not drawn).
        depth_m: float [F, P] pelvis depth, for who is in front.
        shoulders_px: float [F, P, 2, 2] projected left and right shoulders.
        width_px, height_px: frame size.
        fps: frame rate.
        faults: fault rates (defaults when None).
    """
    faults = faults or DetectorFaults()
    frames, people = depth_m.shape
    drawn = np.isfinite(boxes_xyxy_px).all(axis=-1)
    full = np.where(drawn[..., None], boxes_xyxy_px, 0.0)
    clipped = _clip(full, width_px, height_px)
    full_area = np.maximum(_area(full), 1e-6)
    visible_area = _area(clipped)
    truncation = np.where(drawn, visible_area / full_area, 0.0)
    box_height = clipped[..., 3] - clipped[..., 1]
    occlusion = np.zeros((frames, people))
    overlap = np.zeros((frames, people, people), bool)
    for p in range(people):
        for q in range(people):
            if p == q:
                continue
            inter = _intersection(clipped[:, p], clipped[:, q])
            nearer = (depth_m[:, q] < depth_m[:, p]) & drawn[:, q] & drawn[:, p]
            occlusion[:, p] = np.maximum(occlusion[:, p], np.where(nearer, inter / np.maximum(visible_area[:, p], 1e-6), 0))
            overlap[:, p, q] = drawn[:, p] & drawn[:, q] & (inter > 0.5 * np.minimum(visible_area[:, p], visible_area[:, q]))
    p_detect = np.full((frames, people), 1.0 - faults.miss_rate)
    p_detect *= np.clip((box_height - 12.0) / 30.0, 0.0, 1.0) * 0.6 + 0.4 * (box_height >= 25)
    p_detect *= np.where(occlusion > 0.7, 0.15, np.where(occlusion > 0.4, 0.65, 1.0))
    p_detect *= np.where(truncation < 0.35, 0.0, np.where(truncation < 0.6, 0.7, 1.0))
    detected = drawn & (rng.random((frames, people)) < p_detect) & (box_height >= 8)
    for p in range(people):
        for start in np.flatnonzero(rng.random(frames) < faults.miss_run_rate_hz / fps):
            detected[start : start + int(rng.integers(2, 9)), p] = False
    jitter = _ar1(rng, frames, 0.8, (people, 4))
    size = np.stack([clipped[..., 2] - clipped[..., 0], box_height], axis=-1)
    scale = np.concatenate([size[..., :1] * faults.jitter_x, size[..., 1:] * faults.jitter_y] * 2, axis=-1)
    scale = scale[..., [0, 1, 0, 1]]
    noisy = _clip(clipped + jitter * scale, width_px, height_px)
    confidence = np.clip(0.55 + 0.4 * truncation * (1 - occlusion) + rng.normal(0, 0.05, (frames, people)), 0.3, 0.99)
    shoulder_noise = _ar1(rng, frames, 0.6, (people, 2, 2)) * (faults.shoulder_noise * box_height)[..., None, None]
    track_ids = _track_ids(rng, detected, overlap, faults.swap_probability)
    next_id = int(track_ids.max(initial=0)) + 1
    detections: dict[int, Detections] = {}
    person_of_row: dict[int, np.ndarray] = {}
    false_positives: list[tuple[int, int, np.ndarray]] = []
    for frame in range(frames):
        for _ in range(rng.poisson(faults.false_positive_rate)):
            height = rng.uniform(25.0, height_px * 0.5)
            x = rng.uniform(0, width_px - height * 0.4)
            y = rng.uniform(height_px * 0.35, height_px - height)
            false_positives.append((frame + int(rng.integers(1, 9)), next_id, np.array([x, y, x + 0.4 * height, y + height])))
            next_id += 1
        false_positives = [fp for fp in false_positives if fp[0] > frame]
        rows = np.flatnonzero(detected[frame])
        xyxy = [noisy[frame, p] for p in rows] + [fp[2] + rng.normal(0, 1.5, 4) for fp in false_positives]
        if not xyxy:
            continue
        ids = [int(track_ids[frame, p]) for p in rows] + [fp[1] for fp in false_positives]
        conf = [float(confidence[frame, p]) for p in rows] + [float(rng.uniform(0.3, 0.6)) for _ in false_positives]
        shoulders = np.zeros((len(xyxy), 2, 3))
        for row, p in enumerate(rows):
            points = shoulders_px[frame, p] + shoulder_noise[frame, p]
            for side in range(2):
                x, y = points[side]
                occluded = occlusion[frame, p] > 0.3 and rng.random() < 0.7
                outside = not (0 <= x < width_px and 0 <= y < height_px)
                if occluded or outside or rng.random() < faults.shoulder_dropout:
                    continue
                shoulders[row, side] = (x, y, rng.uniform(0.5, 0.95))
        for row in range(len(rows), len(xyxy)):
            box = xyxy[row]
            for side in range(2):
                if rng.random() < 0.5:
                    shoulders[row, side] = (rng.uniform(box[0], box[2]), rng.uniform(box[1], box[3]), rng.uniform(0.05, 0.3))
        found = Detections(np.array(xyxy), np.array(conf), np.array(ids), shoulders).clipped(width_px, height_px)
        kept = np.array([p for p in rows] + [-1] * len(false_positives))
        keep_rows = _rows_kept(np.array(xyxy), width_px, height_px)
        detections[frame] = found
        person_of_row[frame] = kept[keep_rows]
    return Annotations(detections, person_of_row)


def _rows_kept(xyxy: np.ndarray, width: int, height: int) -> np.ndarray:
    """Rows :meth:`Detections.clipped` keeps (boxes with area inside the frame)."""
    clipped = _clip(xyxy, width, height)
    return (clipped[:, 2] > clipped[:, 0]) & (clipped[:, 3] > clipped[:, 1])


def _track_ids(rng: np.random.Generator, detected: np.ndarray, overlap: np.ndarray, swap_probability: float) -> np.ndarray:
    """int [F, P] track id of each person per frame (meaningful where detected)."""
    frames, people = detected.shape
    ids = np.zeros((frames, people), np.int64)
    current = np.arange(1, people + 1)
    next_id = people + 1
    last_seen = np.full(people, -(10**9))
    was_overlapping = np.zeros((people, people), bool)
    for frame in range(frames):
        for p in range(people):
            if detected[frame, p]:
                if frame - last_seen[p] > LOST_AFTER_FRAMES and last_seen[p] > -(10**9):
                    current[p] = next_id
                    next_id += 1
                last_seen[p] = frame
        now = overlap[frame]
        ended = was_overlapping & ~now
        for p, q in zip(*np.nonzero(np.triu(ended))):
            if detected[frame, p] and detected[frame, q] and rng.random() < swap_probability:
                current[p], current[q] = current[q], current[p]
        was_overlapping = now
        ids[frame] = current
    return ids
