"""Dense optical flow between consecutive grey frames (docs/contracts.md, "Per-window features": OpenCV DIS).

The flow field answers "where did the pixel at (x, y) of the previous frame go": ``flow[y, x] = (dx, dy)``
in pixels per frame, so ``prev[y, x] ≈ gray[y + dy, x + dx]``. Every backend takes and returns the same
arrays, so the temporal superpixels and the simulator's baselines never see which one ran.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import cv2
import numpy as np

WORKING_SIZE_PX: tuple[int, int] = (691, 389)
"""(width, height) the vehicle SDK works at by default: the paper's frames scaled to 691 px wide."""

DisPreset = Literal["ultrafast", "fast", "medium"]

_DIS_CODES: dict[str, int] = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}
DIS_PRESETS = tuple(_DIS_CODES)
"""The DIS presets :class:`DisFlowOptions` takes, fastest first."""


class FlowError(ValueError):
    """The two frames cannot be compared (shape, dtype or channel mismatch)."""


@runtime_checkable
class FlowBackend(Protocol):
    """Anything that turns two grey frames into a dense flow field."""

    def compute(self, prev_gray: np.ndarray, gray: np.ndarray) -> np.ndarray:
        """Flow from ``prev_gray`` to ``gray``.

        Args:
            prev_gray: uint8 [H, W], the earlier frame.
            gray: uint8 [H, W], the later frame, same shape.

        Returns:
            float32 [H, W, 2]: (dx, dy) in pixels per frame at each pixel of ``prev_gray``.
        """
        ...


@runtime_checkable
class SeesPeople(Protocol):
    """A flow backend that spends more on where people are; the front end gives it the previous frame's boxes."""

    def compute_around_people(self, prev_gray: np.ndarray, gray: np.ndarray, people_xyxy_px: np.ndarray) -> np.ndarray:
        """As :meth:`FlowBackend.compute`; ``people_xyxy_px`` float [P, 4] are where people were in ``prev_gray``
        (the frame's own pixels)."""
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
    :meth:`DenseFlow.compute_around_people`), the rest of the frame at its own size. None: the whole frame."""

    def __post_init__(self) -> None:
        if self.preset not in DIS_PRESETS:
            raise ValueError(f"unknown DIS preset (--flow-preset) {self.preset!r}; "
                             f"choose from {', '.join(DIS_PRESETS)}")
        if not (math.isfinite(self.scale) and 1.0 <= self.scale <= 4.0):
            raise ValueError(f"the flow's scale (--flow-scale) must be within 1 to 4, not {self.scale!r}")
        if self.scale_people_below_px is not None and not (self.scale_people_below_px > 0 and self.scale > 1.0):
            raise ValueError("enlarging only around people (--flow-scale-below) needs a positive height and a flow "
                             f"scale above 1, not {self.scale_people_below_px!r} at scale {self.scale!r}")


MIN_SIDE_PX = 12
"""DIS asserts on images whose sides are both 8–11 px (its patch is 8): anything under this on a side gets no flow
of its own (a zero field, or the frame's flow for a person's crop)."""
CROP_MARGIN = 0.5
"""A person's crop reaches this fraction of the box's size beyond it on each side (DIS needs context)."""
CROP_STEP_PX = 16
"""Crops' sides are whole multiples of this (so a few DIS instances serve every crop)."""
CROP_INSTANCES = 64
"""DIS instances kept for crop sizes, the most recently used."""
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
        self._dis = self._create()
        # DIS keeps buffers for the image size it last saw: a full frame after a crop re-allocated them (about 70 ms a
        # frame here, against 5 ms for the flow itself), and crops of ever new sizes cost 1-2 ms each against
        # 0.2 ms. So crops are cut to sizes in steps of CROP_STEP_PX, each size with its own instance.
        self._crop_dis: OrderedDict[tuple[int, int], cv2.DISOpticalFlow] = OrderedDict()

    def _create(self) -> cv2.DISOpticalFlow:
        dis = cv2.DISOpticalFlow_create(_DIS_CODES[self.options.preset])
        dis.setUseSpatialPropagation(self.options.use_spatial_propagation)
        return dis

    def compute(self, prev_gray: np.ndarray, gray: np.ndarray) -> np.ndarray:
        """Flow from ``prev_gray`` to ``gray``: float32 [H, W, 2], (dx, dy) pixels per frame.

        Both inputs are uint8 [H, W] (a [H, W, 3] BGR frame is converted to grey). Frames under
        :data:`MIN_SIDE_PX` on a side give a zero field rather than an OpenCV assertion. With ``scale`` > 1 the
        whole frame is enlarged, unless ``scale_people_below_px`` is set: then only
        :meth:`compute_around_people` enlarges anything.
        """
        return self.compute_around_people(prev_gray, gray, np.zeros((0, 4)))

    def compute_around_people(self, prev_gray: np.ndarray, gray: np.ndarray, people_xyxy_px: np.ndarray) -> np.ndarray:
        """:meth:`compute`; with ``scale_people_below_px`` set, each box of ``people_xyxy_px`` [P, 4] (where people
        were in ``prev_gray``) shorter than that then gets its crop's flow at ``scale`` (the crop grown by
        :data:`CROP_MARGIN`, pasted within :data:`PASTE_MARGIN`). Boxes that are not finite or empty, and crops
        under :data:`MIN_SIDE_PX` on a side, keep the frame's flow."""
        prev_gray, gray = as_gray(prev_gray), as_gray(gray)
        if prev_gray.shape != gray.shape:
            raise FlowError(f"frame shapes differ: {prev_gray.shape} vs {gray.shape}")
        height, width = gray.shape
        if min(height, width) < MIN_SIDE_PX:
            return np.zeros((height, width, 2), np.float32)
        below = self.options.scale_people_below_px
        flow = self._enlarged(self._dis, prev_gray, gray, self.options.scale if below is None else 1.0)
        if below is None:
            return flow
        for x0, y0, x1, y1 in np.asarray(people_xyxy_px, np.float64).reshape(-1, 4):
            if not (np.isfinite([x0, y0, x1, y1]).all() and 0 < y1 - y0 < below and x1 > x0):
                continue
            cx0, cy0, cx1, cy1 = _stepped(_grown(x0, y0, x1, y1, CROP_MARGIN, width, height), width, height)
            if min(cx1 - cx0, cy1 - cy0) < MIN_SIDE_PX:
                continue
            part = self._enlarged(self._crop_instance(cx1 - cx0, cy1 - cy0), prev_gray[cy0:cy1, cx0:cx1],
                                  gray[cy0:cy1, cx0:cx1], self.options.scale)
            px0, py0, px1, py1 = _grown(x0, y0, x1, y1, PASTE_MARGIN, width, height)
            flow[py0:py1, px0:px1] = part[py0 - cy0 : py1 - cy0, px0 - cx0 : px1 - cx0]
        return flow

    def _crop_instance(self, width: int, height: int) -> cv2.DISOpticalFlow:
        """The DIS instance for crops of this size (the :data:`CROP_INSTANCES` most recently used are kept)."""
        key = (width, height)
        if key in self._crop_dis:
            self._crop_dis.move_to_end(key)
        else:
            self._crop_dis[key] = self._create()
            if len(self._crop_dis) > CROP_INSTANCES:
                self._crop_dis.popitem(last=False)
        return self._crop_dis[key]

    @staticmethod
    def _enlarged(dis: cv2.DISOpticalFlow, prev_gray: np.ndarray, gray: np.ndarray, scale: float) -> np.ndarray:
        """``dis`` on both images enlarged by ``scale``, returned at their size in their pixels."""
        height, width = gray.shape
        if scale == 1.0:
            flow = dis.calc(np.ascontiguousarray(prev_gray), np.ascontiguousarray(gray), None)
            return flow.astype(np.float32, copy=False)
        enlarged = (int(round(width * scale)), int(round(height * scale)))
        flow = dis.calc(cv2.resize(prev_gray, enlarged, interpolation=cv2.INTER_LINEAR),
                              cv2.resize(gray, enlarged, interpolation=cv2.INTER_LINEAR), None)
        flow = cv2.resize(flow, (width, height), interpolation=cv2.INTER_AREA)
        flow[..., 0] *= width / enlarged[0]
        flow[..., 1] *= height / enlarged[1]
        return flow.astype(np.float32, copy=False)


def _stepped(box: tuple[int, int, int, int], width: int, height: int) -> tuple[int, int, int, int]:
    """``box`` (x0, y0, x1, y1, end exclusive) grown to sides that are whole multiples of :data:`CROP_STEP_PX`,
    moved back inside the ``width`` x ``height`` frame where it can be (else cut at its edge)."""
    x0, y0, x1, y1 = box
    out = []
    for start, end, limit in ((x0, x1, width), (y0, y1, height)):
        side = min(limit, -(-(end - start) // CROP_STEP_PX) * CROP_STEP_PX)
        start = max(0, min(start, limit - side))
        out.append((start, start + side))
    (x0, x1), (y0, y1) = out
    return x0, y0, x1, y1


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
