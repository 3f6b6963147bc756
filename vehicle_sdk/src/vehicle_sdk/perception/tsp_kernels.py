"""Compiled inner loops of the temporal superpixels (numba): assignment, connectivity, hole filling.

NumPy versions of these loops ran 7–11 ms per person-frame here (shared notes/vision.md); the budget is
3 ms, so they are compiled. Arrays are small (one person's crop, a few thousand pixels, K ≈ 16 labels), so
the loops are written plainly over pixels. Labels are slot indices into the caller's superpixel arrays;
-1 means "no label yet".
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def assign(
    lab: np.ndarray,
    centroid_xy: np.ndarray,
    centroid_lab: np.ndarray,
    alive: np.ndarray,
    spacing_px: float,
    compactness: float,
    labels: np.ndarray,
) -> None:
    """SLIC assignment in place: each pixel gets the live superpixel minimising colour² + (m·d/S)².

    Only superpixels whose centroid lies within 2S (in x and y) of the pixel compete, as in SLIC.

    Args:
        lab: float32 [H, W, 3] CIELAB (OpenCV 8-bit scale).
        centroid_xy: float32 [K, 2] (x, y) crop px.
        centroid_lab: float32 [K, 3].
        alive: bool [K].
        spacing_px: S, the grid spacing in crop px.
        compactness: m, weight of space against colour.
        labels: int32 [H, W], overwritten (pixels with no candidate keep their label).
    """
    height, width = labels.shape
    count = centroid_xy.shape[0]
    reach = 2.0 * spacing_px
    space_weight = (compactness / spacing_px) ** 2
    for y in range(height):
        for x in range(width):
            best = labels[y, x]
            best_distance = 1e30
            for k in range(count):
                if not alive[k]:
                    continue
                dx = x - centroid_xy[k, 0]
                dy = y - centroid_xy[k, 1]
                if abs(dx) > reach or abs(dy) > reach:
                    continue
                dl = lab[y, x, 0] - centroid_lab[k, 0]
                da = lab[y, x, 1] - centroid_lab[k, 1]
                db = lab[y, x, 2] - centroid_lab[k, 2]
                distance = dl * dl + da * da + db * db + space_weight * (dx * dx + dy * dy)
                if distance < best_distance:
                    best_distance = distance
                    best = k
            labels[y, x] = best


@numba.njit(cache=True, nogil=True)
def keep_largest_components(labels: np.ndarray, count: int) -> None:
    """In place: every label keeps only its largest 4-connected piece; other pieces become -1."""
    height, width = labels.shape
    component = np.full((height, width), -1, np.int32)
    stack_y = np.empty(height * width, np.int32)
    stack_x = np.empty(height * width, np.int32)
    best_size = np.zeros(count, np.int32)
    best_component = np.full(count, -1, np.int32)
    next_component = 0
    for start_y in range(height):
        for start_x in range(width):
            label = labels[start_y, start_x]
            if label < 0 or component[start_y, start_x] >= 0:
                continue
            top = 0
            stack_y[0] = start_y
            stack_x[0] = start_x
            component[start_y, start_x] = next_component
            size = 0
            while top >= 0:
                y = stack_y[top]
                x = stack_x[top]
                top -= 1
                size += 1
                for step in range(4):
                    ny = y + (1 if step == 0 else -1 if step == 1 else 0)
                    nx = x + (1 if step == 2 else -1 if step == 3 else 0)
                    if 0 <= ny < height and 0 <= nx < width and component[ny, nx] < 0 and labels[ny, nx] == label:
                        component[ny, nx] = next_component
                        top += 1
                        stack_y[top] = ny
                        stack_x[top] = nx
            if size > best_size[label]:
                best_size[label] = size
                best_component[label] = next_component
            next_component += 1
    for y in range(height):
        for x in range(width):
            label = labels[y, x]
            if label >= 0 and component[y, x] != best_component[label]:
                labels[y, x] = -1


@numba.njit(cache=True, nogil=True)
def fill_holes(labels: np.ndarray) -> None:
    """In place: unlabelled pixels take a labelled 4-neighbour's label, sweeping until none is left
    (or none can be reached: an all-unlabelled crop stays so)."""
    height, width = labels.shape
    changed = True
    while changed:
        changed = False
        for y in range(height):
            for x in range(width):
                if labels[y, x] >= 0:
                    continue
                if x > 0 and labels[y, x - 1] >= 0:
                    labels[y, x] = labels[y, x - 1]
                elif y > 0 and labels[y - 1, x] >= 0:
                    labels[y, x] = labels[y - 1, x]
                elif x + 1 < width and labels[y, x + 1] >= 0:
                    labels[y, x] = labels[y, x + 1]
                elif y + 1 < height and labels[y + 1, x] >= 0:
                    labels[y, x] = labels[y + 1, x]
                else:
                    continue
                changed = True


@numba.njit(cache=True, nogil=True)
def splat(labels: np.ndarray, target_x: np.ndarray, target_y: np.ndarray, out: np.ndarray) -> None:
    """Forward-splat ``labels`` [H, W] to the nearest pixel of ``out`` [H, W] at (target_x, target_y)
    (float32 [H, W] crop px); targets outside the crop are dropped (the superpixel slides out there)."""
    height, width = labels.shape
    for y in range(height):
        for x in range(width):
            if labels[y, x] < 0:
                continue
            tx = int(np.floor(target_x[y, x] + 0.5))
            ty = int(np.floor(target_y[y, x] + 0.5))
            if 0 <= tx < width and 0 <= ty < height:
                out[ty, tx] = labels[y, x]
