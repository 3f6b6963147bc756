"""Dense optical flow between consecutive grey frames (docs/contracts.md, "Per-window features": OpenCV DIS).

The flow field answers "where did the pixel at (x, y) of the previous frame go": ``flow[y, x] = (dx, dy)``
in pixels per frame, so ``prev[y, x] ≈ gray[y + dy, x + dx]``. Every backend takes and returns the same
arrays, so the temporal superpixels and the simulator's baselines never see which one ran.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import cv2
import numpy as np

WORKING_SIZE_PX: tuple[int, int] = (691, 389)
"""(width, height) the vehicle SDK works at by default: the paper's frames scaled to 691 px wide."""

DisPreset = Literal["ultrafast", "fast", "medium"]

DIS_PRESETS = ("ultrafast", "fast", "medium")
"""The DIS presets :class:`DisFlowOptions` takes, fastest first."""
_DIS_CODES: dict[str, int] = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}


class FlowError(ValueError):
    """The two frames cannot be compared (shape, dtype or channel mismatch)."""


@runtime_checkable
class FlowBackend(Protocol):
    """Anything that turns two grey frames into a dense flow field."""

    def compute(self, prev_gray: np.ndarray, gray: np.ndarray, people_xyxy_px: np.ndarray | None = None) -> np.ndarray:
        """Flow from ``prev_gray`` to ``gray``.

        Args:
            prev_gray: uint8 [H, W], the earlier frame.
            gray: uint8 [H, W], the later frame, same shape.
            people_xyxy_px: float [P, 4] or None, where people were in ``prev_gray`` (a backend may spend more
                on them; it may also ignore them).

        Returns:
            float32 [H, W, 2]: (dx, dy) in pixels per frame at each pixel of ``prev_gray``.
        """
        ...


@dataclass(frozen=True)
class DisFlowOptions:
    """Settings of :class:`DenseFlow`.

    ``preset`` trades speed for accuracy (measured on a 691x389 frame, one thread: ultrafast 3–5 ms and
    0.34 px endpoint error, fast 7.7 ms and 0.26 px, medium ~40 ms and 0.17 px; see shared notes/vision.md).
    """

    preset: DisPreset = "ultrafast"
    use_spatial_propagation: bool = True
    scale: float = 1.0
    """Compute the flow on both frames enlarged by this factor and return it at their own size, in their pixels:
    DIS's patches are 8 px, so a far person 30–60 px tall gets more of them (docs/perception.md, "Working size and
    flow preset"). Costs about the enlarged area."""
    scale_people_below_px: float | None = None
    """With ``scale`` > 1: enlarge only a crop around each person shorter than this (px; the boxes passed to
    :meth:`DenseFlow.compute`), the rest of the frame at its own size. None: the whole frame."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and 1.0 <= self.scale <= 4.0):
            raise ValueError(f"the flow's scale must be within 1 to 4, not {self.scale!r}")
        if self.scale_people_below_px is not None and not self.scale_people_below_px > 0:
            raise ValueError(f"scale_people_below_px must be positive or None, not {self.scale_people_below_px!r}")


CROP_MARGIN = 0.5
"""A person's crop reaches this fraction of the box's size beyond it on each side (DIS needs context)."""
PASTE_MARGIN = 0.25
"""Of that crop's flow, only the box grown by this fraction on each side replaces the frame's (away from the crop's
edges, where DIS has least to go on)."""

def as_gray(frame: np.ndarray) -> np.ndarray:
    """uint8 [H, W] grey image from a uint8 [H, W] grey or [H, W, 3] BGR frame."""
    if frame.dtype != np.uint8:
        raise FlowError(f"frames must be uint8, got {frame.dtype}")
    if frame.ndim == 2:
        return frame
    if frame.ndim == 3 and frame.shape[2] == 3:
        return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    raise FlowError(f"expected [H, W] or [H, W, 3], got shape {frame.shape}")


class DenseFlow:
    """OpenCV DIS optical flow (Kroeger et al. 2016), the SDK's default :class:`FlowBackend`.

    Holds one ``cv2.DISOpticalFlow`` instance; each :meth:`compute` call is independent of the last
    (no warm start), so the result depends only on the two frames given.
    """

    def __init__(self, options: DisFlowOptions | None = None) -> None:
        self.options = options or DisFlowOptions()
        if self.options.preset not in _DIS_CODES:
            raise ValueError(f"unknown DIS preset {self.options.preset!r}; choose from {', '.join(DIS_PRESETS)}")
        self._dis = cv2.DISOpticalFlow_create(_DIS_CODES[self.options.preset])
        self._dis.setUseSpatialPropagation(self.options.use_spatial_propagation)

    def compute(self, prev_gray: np.ndarray, gray: np.ndarray, people_xyxy_px: np.ndarray | None = None) -> np.ndarray:
        """Flow from ``prev_gray`` to ``gray``: float32 [H, W, 2], (dx, dy) pixels per frame.

        Both inputs are uint8 [H, W] (a [H, W, 3] BGR frame is converted to grey). Frames smaller than
        DIS's patch size (8 px) give a zero field rather than an OpenCV assertion. ``people_xyxy_px`` [P, 4] (where
        people were in ``prev_gray``) are read only with ``scale_people_below_px`` set: each box shorter than that
        gets its crop's flow at ``scale``.
        """
        prev_gray, gray = as_gray(prev_gray), as_gray(gray)
        if prev_gray.shape != gray.shape:
            raise FlowError(f"frame shapes differ: {prev_gray.shape} vs {gray.shape}")
        height, width = gray.shape
        if height < 8 or width < 8:
            return np.zeros((height, width, 2), np.float32)
        scale, below = self.options.scale, self.options.scale_people_below_px
        if scale == 1.0 or below is None:
            return self._enlarged(prev_gray, gray, scale)
        flow = self._enlarged(prev_gray, gray, 1.0)
        if people_xyxy_px is None:
            return flow
        for x0, y0, x1, y1 in np.asarray(people_xyxy_px, np.float64).reshape(-1, 4):
            box_w, box_h = x1 - x0, y1 - y0
            if not (np.isfinite([x0, y0, x1, y1]).all() and 0 < box_h < below and box_w > 0):
                continue
            crop = _grown(x0, y0, x1, y1, CROP_MARGIN, width, height)
            paste = _grown(x0, y0, x1, y1, PASTE_MARGIN, width, height)
            cx0, cy0, cx1, cy1 = crop
            if cx1 - cx0 < 8 or cy1 - cy0 < 8:
                continue
            part = self._enlarged(prev_gray[cy0:cy1, cx0:cx1], gray[cy0:cy1, cx0:cx1], scale)
            px0, py0, px1, py1 = paste
            flow[py0:py1, px0:px1] = part[py0 - cy0 : py1 - cy0, px0 - cx0 : px1 - cx0]
        return flow

    def _enlarged(self, prev_gray: np.ndarray, gray: np.ndarray, scale: float) -> np.ndarray:
        """DIS on both images enlarged by ``scale``, returned at their size in their pixels."""
        height, width = gray.shape
        if scale == 1.0:
            flow = self._dis.calc(np.ascontiguousarray(prev_gray), np.ascontiguousarray(gray), None)
            return flow.astype(np.float32, copy=False)
        enlarged = (int(round(width * scale)), int(round(height * scale)))
        flow = self._dis.calc(cv2.resize(prev_gray, enlarged, interpolation=cv2.INTER_LINEAR),
                              cv2.resize(gray, enlarged, interpolation=cv2.INTER_LINEAR), None)
        flow = cv2.resize(flow, (width, height), interpolation=cv2.INTER_AREA)
        flow[..., 0] *= width / enlarged[0]
        flow[..., 1] *= height / enlarged[1]
        return flow.astype(np.float32, copy=False)


def _grown(x0: float, y0: float, x1: float, y1: float, margin: float, width: int, height: int) -> tuple[int, int, int, int]:
    """The box grown by ``margin`` of its own size on each side, in whole pixels within a ``width`` x ``height``
    frame (x0, y0, x1, y1; the end exclusive)."""
    grow_x, grow_y = margin * (x1 - x0), margin * (y1 - y0)
    return (max(0, int(np.floor(x0 - grow_x))), max(0, int(np.floor(y0 - grow_y))),
            min(width, int(np.ceil(x1 + grow_x))), min(height, int(np.ceil(y1 + grow_y))))


def resize_to_working(frame: np.ndarray, size_px: tuple[int, int] = WORKING_SIZE_PX) -> np.ndarray:
    """``frame`` resized to ``size_px`` = (width, height) with area interpolation (no-op when already there)."""
    width, height = size_px
    if frame.shape[1] == width and frame.shape[0] == height:
        return frame
    return cv2.resize(frame, (width, height), interpolation=cv2.INTER_AREA)


def mean_flow_per_label(flow: np.ndarray, labels: np.ndarray, n_labels: int) -> np.ndarray:
    """Mean (dx, dy) of ``flow`` over each label.

    Args:
        flow: float32 [H, W, 2] pixels per frame.
        labels: int [H, W], values in [0, n_labels) or negative for "no label" (ignored).
        n_labels: number of labels.

    Returns:
        float32 [n_labels, 2]; a label with no pixels gets (0, 0).
    """
    valid = labels >= 0
    flat = labels[valid].ravel()
    counts = np.bincount(flat, minlength=n_labels)[:n_labels]
    sums_x = np.bincount(flat, weights=flow[..., 0][valid].ravel(), minlength=n_labels)[:n_labels]
    sums_y = np.bincount(flat, weights=flow[..., 1][valid].ravel(), minlength=n_labels)[:n_labels]
    safe = np.maximum(counts, 1)
    return np.stack([sums_x / safe, sums_y / safe], axis=1).astype(np.float32)
