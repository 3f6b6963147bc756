"""What a real person detector and pose model report on a street frame: boxes without ids.

Per person: a two-state (Gilbert–Elliott) detection process whose miss rates grow as the person gets small, hidden
or cut off by the frame edge; boxes a little too large, with jitter that is partly white and partly slow; people who
overlap are sometimes reported as one merged box for as long as they overlap; street furniture (poles, bins, signs,
parts of cars) fires false positives that stay put in the world for a few frames to a second, so they move with the
background when the vehicle drives. Nothing here has an id: the vehicle's own tracker must link the rows. Shoulders
get noise, drop out when hidden, and now and then come out left-right swapped, as pose models do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from vehicle_sdk.perception.types import UNTRACKED, Detections


@dataclass(frozen=True)
class StreetDetections:
    """Rows per 0-based frame, and which person each row really is (-1 false positive, -2 a merged box)."""

    detections: dict[int, Detections]
    person_of_row: dict[int, np.ndarray]


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[2], b[2]), min(a[3], b[3])
    inter = max(0.0, x1 - x0) * max(0.0, y1 - y0)
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def detect_street(
    rng: np.random.Generator,
    boxes_xyxy_px: np.ndarray,
    visible: np.ndarray,
    shoulders_px: np.ndarray,
    clutter: list[tuple[np.ndarray, list[str]]],
    width_px: int,
    height_px: int,
    fps: float,
) -> StreetDetections:
    """Detections for F frames of P people.

    Args:
        boxes_xyxy_px: float [F, P, 4] drawn boxes (unclipped; NaN when not drawn).
        visible: float [F, P] share of each person's pixels not hidden by anything nearer.
        shoulders_px: float [F, P, 2, 2] projected (left, right) shoulders.
        clutter: per frame, (boxes [K, 4] of street objects in view, their kinds).
        width_px, height_px, fps: the video's.
    """
    frames, people = visible.shape
    scale = float(height_px) / 720.0
    half_height_px = float(rng.uniform(18.0, 34.0)) * scale
    bad = np.zeros(people, bool)
    slow = np.zeros((people, 4))
    enlarge = float(rng.uniform(0.0, 0.08))
    merges: dict[tuple[int, int], bool] = {}
    live_false: list[list[object]] = []
    detections: dict[int, Detections] = {}
    person_of_row: dict[int, np.ndarray] = {}
    for frame in range(frames):
        rows: list[np.ndarray] = []
        owners: list[int] = []
        confidences: list[float] = []
        shoulder_rows: list[np.ndarray] = []
        boxes = boxes_xyxy_px[frame]
        drawn = np.isfinite(boxes).all(axis=1)
        clipped = boxes.copy()
        clipped[:, [0, 2]] = np.clip(clipped[:, [0, 2]], 0, width_px)
        clipped[:, [1, 3]] = np.clip(clipped[:, [1, 3]], 0, height_px)
        height = np.where(drawn, clipped[:, 3] - clipped[:, 1], 0.0)
        full_area = np.where(drawn, (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1]), 1.0)
        inside = np.where(drawn, (clipped[:, 2] - clipped[:, 0]) * height / np.maximum(full_area, 1e-6), 0.0)
        seen = visible[frame] * inside
        p_good = 1.0 / (1.0 + np.exp(-(height - half_height_px) / (6.0 * scale))) * np.clip((seen - 0.15) / 0.5, 0.0, 1.0)
        bad = np.where(bad, rng.random(people) > 0.25, rng.random(people) < 0.02 + 0.1 * (1.0 - p_good))
        detected = drawn & ~bad & (rng.random(people) < 0.3 + 0.69 * p_good)
        slow = 0.9 * slow + 0.44 * rng.standard_normal((people, 4))
        merged_into: dict[int, int] = {}
        order = [int(p) for p in np.flatnonzero(detected)]
        for i, p in enumerate(order):
            for q in order[i + 1:]:
                if _iou(clipped[p], clipped[q]) > 0.35:
                    key = (p, q)
                    if key not in merges:
                        merges[key] = bool(rng.random() < 0.4)
                    if merges[key]:
                        merged_into[q] = p
                else:
                    merges.pop((p, q), None)
        for p in order:
            if p in merged_into:
                continue
            box = clipped[p].copy()
            owner = p
            partners = [q for q, into in merged_into.items() if into == p]
            if partners:
                owner = -2
                group = clipped[[p, *partners]]
                box = np.array([group[:, 0].min(), group[:, 1].min(), group[:, 2].max(), group[:, 3].max()])
            w, h = box[2] - box[0], box[3] - box[1]
            noise = (0.025 * rng.standard_normal(4) + 0.015 * slow[p]) * np.array([w, h, w, h])
            box = box + noise + enlarge * np.array([-w, -h, w, h]) / 2.0
            rows.append(box)
            owners.append(owner)
            confidences.append(float(np.clip(0.35 + 0.6 * seen[p] + rng.normal(0.0, 0.08), 0.2, 0.99)))
            shoulder = np.zeros((2, 3))
            if owner >= 0:
                points = shoulders_px[frame, p] + rng.normal(0.0, 0.025 * h, (2, 2))
                if rng.random() < 0.05:
                    points = points[::-1]
                for side in range(2):
                    x, y = points[side]
                    if visible[frame, p] > 0.6 and rng.random() > 0.06 and 0 <= x < width_px and 0 <= y < height_px:
                        shoulder[side] = (x, y, rng.uniform(0.4, 0.95))
            shoulder_rows.append(shoulder)
        objects, kinds = clutter[frame]
        for index, kind in enumerate(kinds):
            rate = {"pole": 0.01, "sign": 0.008, "bin": 0.006, "tree": 0.006, "car": 0.004, "bench": 0.003}.get(kind, 0.002)
            if rng.random() < rate and np.isfinite(objects[index]).all():
                live_false.append([index, frame + int(rng.integers(2, int(fps))), rng.uniform(0.5, 1.0, 2)])
        still_live = []
        for entry in live_false:
            index, until, shape = entry
            if frame >= until or index >= len(kinds) or not np.isfinite(objects[index]).all():
                continue
            still_live.append(entry)
            obj = objects[index]
            h = (obj[3] - obj[1]) * shape[0]
            cx = (obj[0] + obj[2]) / 2.0
            box = np.array([cx - 0.2 * h * shape[1], obj[3] - h, cx + 0.2 * h * shape[1], obj[3]]) + rng.normal(0, 1.5 * scale, 4)
            rows.append(box)
            owners.append(-1)
            confidences.append(float(rng.uniform(0.25, 0.6)))
            shoulder_rows.append(np.zeros((2, 3)))
        live_false = still_live
        if not rows:
            continue
        xyxy = np.array(rows)
        found = Detections(xyxy, np.array(confidences), np.full(len(rows), UNTRACKED), np.array(shoulder_rows))
        clipped_rows = found.clipped(width_px, height_px)
        kept = (np.clip(xyxy[:, 2], 0, width_px) > np.clip(xyxy[:, 0], 0, width_px)) & (
            np.clip(xyxy[:, 3], 0, height_px) > np.clip(xyxy[:, 1], 0, height_px))
        detections[frame] = clipped_rows
        person_of_row[frame] = np.array(owners)[kept]
    return StreetDetections(detections, person_of_row)
