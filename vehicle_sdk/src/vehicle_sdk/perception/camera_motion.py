"""The camera's own motion around each person, so a moving dashcam's flow can be taken out of theirs.

A vehicle that drives, brakes or shakes makes the whole image flow. Near a person, the background's flow is what
the camera's motion alone does at that place and depth-ish (the ground and kerb beside them); a person's own
motion is their flow less that. For each track this takes the median flow over a ring around its box — the box
widened by half its width on each side and by a fifth of its height below and above — leaving out every person's
box, and falls back on the median flow outside all boxes when the ring has too few pixels (a person at the frame's
edge or in a crowd). A static camera gives medians near zero, so subtracting them changes little there.

For the tracker, :func:`global_motion` fits one similarity transform (rotation, uniform scale, translation) to the
same flow outside every box: the frame-to-frame camera motion that moves every predicted track.
"""

from __future__ import annotations

import cv2
import numpy as np

MIN_RING_PIXELS = 64
"""Fewer sampled ring pixels than this and the frame's median outside all boxes is used instead."""

SAMPLE_STEP_PX = 2
"""Every n-th pixel in each direction is sampled (the medians barely move, the cost drops fourfold)."""


def background_flow(flow: np.ndarray, xyxy_px: np.ndarray) -> np.ndarray:
    """Median background flow [N, 2] (px/frame) around each of N boxes ``xyxy_px`` [N, 4] in ``flow`` [H, W, 2]."""
    step = SAMPLE_STEP_PX
    sampled = flow[::step, ::step]
    occupied = np.zeros(sampled.shape[:2], bool)
    boxes = np.asarray(xyxy_px, np.float64).reshape(-1, 4)
    for x0, y0, x1, y1 in boxes:
        occupied[max(int(y0) // step, 0):int(np.ceil(y1 / step)), max(int(x0) // step, 0):int(np.ceil(x1 / step))] = True
    free = sampled[~occupied]
    frame_median = np.median(free, axis=0) if len(free) >= MIN_RING_PIXELS else np.zeros(2, np.float32)
    out = np.empty((len(boxes), 2), np.float32)
    for row, (x0, y0, x1, y1) in enumerate(boxes):
        w, h = x1 - x0, y1 - y0
        rx0, rx1 = max(int((x0 - 0.5 * w) // step), 0), min(int(np.ceil((x1 + 0.5 * w) / step)), sampled.shape[1])
        ry0, ry1 = max(int((y0 - 0.2 * h) // step), 0), min(int(np.ceil((y1 + 0.2 * h) / step)), sampled.shape[0])
        ring = sampled[ry0:ry1, rx0:rx1][~occupied[ry0:ry1, rx0:rx1]]
        out[row] = np.median(ring, axis=0) if len(ring) >= MIN_RING_PIXELS else frame_median
    return out


GLOBAL_STEP_PX = 8
"""Grid spacing of the flow samples :func:`global_motion` fits to (about 4,000 points at 691x389)."""

MIN_GLOBAL_POINTS = 50
"""Fewer usable samples than this (a frame full of people, or without texture) and :func:`global_motion` returns
the identity."""

MIN_GRADIENT = 40.0
"""Sobel gradient magnitude (3x3, grey levels) a sample needs: dense flow in flat areas (sky, a smooth road close
to the camera) is unreliable, and a coherent wrong flow there once won the fit with 20 px of bogus motion."""

MIN_INLIER_SHARE = 0.3
"""A fit that explains less of the samples than this (within 1 px) is no camera motion: the identity instead."""


def global_motion(flow: np.ndarray, xyxy_px: np.ndarray, previous_gray: np.ndarray | None = None,
                  step: int = GLOBAL_STEP_PX) -> np.ndarray:
    """The camera's motion between two frames as a 2x3 similarity transform (float64; previous-frame px to this
    frame's px), fitted with RANSAC (1 px) to ``flow`` [H, W, 2] (px/frame, from the previous frame to this one)
    sampled every ``step`` px outside the boxes ``xyxy_px`` [N, 4] and, when ``previous_gray`` (uint8 [H, W]) is
    given, only where it has texture (:data:`MIN_GRADIENT`). The identity when too little is usable or the fit
    explains too little (:data:`MIN_INLIER_SHARE`)."""
    height, width = flow.shape[:2]
    ys, xs = np.mgrid[step // 2:height:step, step // 2:width:step]
    usable = np.ones(xs.shape, bool)
    for x0, y0, x1, y1 in np.asarray(xyxy_px, np.float64).reshape(-1, 4):
        usable &= ~((xs >= x0) & (xs < x1) & (ys >= y0) & (ys < y1))
    if previous_gray is not None:
        gradient = np.hypot(cv2.Sobel(previous_gray, cv2.CV_32F, 1, 0, ksize=3),
                            cv2.Sobel(previous_gray, cv2.CV_32F, 0, 1, ksize=3))
        usable &= gradient[ys, xs] > MIN_GRADIENT
    identity = np.eye(2, 3)
    if usable.sum() < MIN_GLOBAL_POINTS:
        return identity
    source = np.stack([xs[usable], ys[usable]], axis=1).astype(np.float32)
    target = source + flow[ys[usable], xs[usable]].astype(np.float32)
    fitted, inliers = cv2.estimateAffinePartial2D(source, target, method=cv2.RANSAC, ransacReprojThreshold=1.0)
    if fitted is None or inliers.mean() < MIN_INLIER_SHARE:
        return identity
    return fitted.astype(np.float64)


def compensate(superpixel_track_id: np.ndarray, superpixel_flow_px: np.ndarray, track_id: np.ndarray,
               track_background_px: np.ndarray) -> np.ndarray:
    """Superpixel flows [M, 2] less the background flow of their track (``track_background_px`` [N, 2] per ``track_id`` [N])."""
    if not len(superpixel_flow_px):
        return superpixel_flow_px
    index = {int(t): row for row, t in enumerate(track_id)}
    rows = np.array([index.get(int(t), -1) for t in superpixel_track_id])
    background = np.where(rows[:, None] >= 0, track_background_px[np.maximum(rows, 0)], 0.0)
    return (superpixel_flow_px - background).astype(np.float32)
