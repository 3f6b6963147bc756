"""Pictures of what the matcher decided: annotated frames and a decision timeline, drawn with OpenCV.

The annotated frames follow the paper's Figure 5: every tracked person boxed with their track id
and their embedding distance to the phone, the chosen rider highlighted. A frame shows the
decision of the latest window that had ended by then, since a decision exists only after its window.
"""

from __future__ import annotations

import bisect
from pathlib import Path
from types import TracebackType
from typing import Mapping, Sequence

import cv2
import numpy as np

from vehicle_sdk.matching.decisions import Decision
from vehicle_sdk.perception.types import Detections
from vehicle_sdk.results_file import WindowResult

# BGR colours by decision; grey for people who are not the chosen candidate.
DECISION_COLOURS_BGR: dict[Decision, tuple[int, int, int]] = {
    Decision.MATCH: (60, 200, 60),
    Decision.UNCERTAIN: (0, 190, 255),
    Decision.INSUFFICIENT_MOTION: (200, 120, 40),
    Decision.NOT_VISIBLE: (120, 120, 220),
}
OTHER_BGR = (170, 170, 170)


class VisualizationError(RuntimeError):
    """An output picture or video could not be written."""


def latest_result_at(results: Sequence[WindowResult], frame: int) -> WindowResult | None:
    """The result of the last window of one device that ended at or before ``frame``.

    ``results`` must be sorted by ``window_end_frame``.
    """
    ends = [result.window_end_frame for result in results]
    index = bisect.bisect_right(ends, frame) - 1
    return results[index] if index >= 0 else None


def draw_overlay(image_bgr: np.ndarray, detections: Detections, result: WindowResult | None) -> np.ndarray:
    """A copy of ``image_bgr`` (uint8 [H, W, 3]) with boxes, track ids, distances and the decision.

    Args:
        detections: the tracked people in this frame (pixels of this image).
        result: the decision in force at this frame for one device, or ``None`` before the first.
    """
    canvas = image_bgr.copy()
    chosen = result.track_id if result is not None else None
    distances = result.distances if result is not None else {}
    for (x0, y0, x1, y1), track in zip(detections.xyxy_px.astype(int), detections.track_id):
        is_chosen = chosen is not None and int(track) == chosen
        colour = DECISION_COLOURS_BGR[result.decision] if is_chosen and result is not None else OTHER_BGR
        cv2.rectangle(canvas, (x0, y0), (x1, y1), colour, 3 if is_chosen else 1)
        label = f"#{int(track)}"
        if int(track) in distances:
            label += f" d={distances[int(track)]:.2f}"
        _label(canvas, label, (x0, max(y0 - 4, 12)), colour)
    if result is not None:
        banner = f"{result.device}: {result.decision.value}"
        if result.track_id is not None:
            banner += f" #{result.track_id} p={result.confidence:.2f}"
        banner += f"  (window {result.window_start_frame}-{result.window_end_frame})"
        _label(canvas, banner, (8, 22), DECISION_COLOURS_BGR[result.decision], scale=0.6)
    return canvas


def draw_caption(image_bgr: np.ndarray, text: str) -> np.ndarray:
    """A copy of ``image_bgr`` with one line of white text on black along its bottom edge."""
    canvas = image_bgr.copy()
    _label(canvas, text, (8, canvas.shape[0] - 10), (255, 255, 255), scale=0.5)
    return canvas


def _label(canvas: np.ndarray, text: str, origin: tuple[int, int], colour: tuple[int, int, int], scale: float = 0.45) -> None:
    (width, height), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x, y = origin
    cv2.rectangle(canvas, (x - 2, y - height - 3), (x + width + 2, y + 3), (0, 0, 0), -1)
    cv2.putText(canvas, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


class AnnotatedVideoWriter:
    """MP4 (mp4v) writer of annotated frames; use as a context manager."""

    def __init__(self, path: Path, fps: float, size_px: tuple[int, int]) -> None:
        """``size_px`` is (width, height) of every frame that will be written."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size_px)
        if not self._writer.isOpened():
            raise VisualizationError(f"OpenCV cannot write {self.path}")
        self.size_px = size_px
        self.frames_written = 0

    def write(self, image_bgr: np.ndarray) -> None:
        if (image_bgr.shape[1], image_bgr.shape[0]) != self.size_px:
            image_bgr = cv2.resize(image_bgr, self.size_px)
        self._writer.write(image_bgr)
        self.frames_written += 1

    def close(self) -> None:
        self._writer.release()

    def __enter__(self) -> "AnnotatedVideoWriter":
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None) -> None:
        self.close()


def draw_timeline(
    results_by_device: Mapping[str, Sequence[WindowResult]],
    frame_count: int,
    *,
    carriers: Mapping[str, int] | None = None,
    width_px: int = 1000,
) -> np.ndarray:
    """A decision timeline, one row per device: uint8 [H, W, 3] BGR.

    Each window is a bar at its end frame coloured by decision, its height the confidence; with
    ``carriers`` (device → true track id) a black tick under the bar marks a wrong nearest candidate.
    """
    row_px, left_px, top_px = 70, 150, 30
    height_px = top_px + row_px * max(len(results_by_device), 1) + 40
    canvas = np.full((height_px, width_px, 3), 255, np.uint8)
    span = width_px - left_px - 20

    def x_of(frame: int) -> int:
        return left_px + int(span * frame / max(frame_count - 1, 1))

    for row, (device, results) in enumerate(sorted(results_by_device.items())):
        base = top_px + row_px * (row + 1) - 15
        cv2.putText(canvas, device, (8, base - 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.line(canvas, (left_px, base), (left_px + span, base), (200, 200, 200), 1)
        for result in results:
            x = x_of(result.window_end_frame)
            bar = int((row_px - 25) * max(result.confidence, 0.05))
            cv2.rectangle(canvas, (x - 3, base - bar), (x + 3, base), DECISION_COLOURS_BGR[result.decision], -1)
            truth = None if carriers is None else carriers.get(device)
            if truth is not None and truth in result.distances and result.track_id != truth:
                cv2.line(canvas, (x - 3, base + 4), (x + 3, base + 4), (0, 0, 0), 2)
    legend_y = height_px - 12
    x = left_px
    for decision, colour in DECISION_COLOURS_BGR.items():
        cv2.rectangle(canvas, (x, legend_y - 10), (x + 12, legend_y), colour, -1)
        cv2.putText(canvas, decision.value, (x + 16, legend_y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        x += 30 + 9 * len(decision.value)
    cv2.putText(canvas, "bar height = confidence; x = window end frame", (left_px, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (90, 90, 90), 1, cv2.LINE_AA)
    return canvas


def write_png(path: Path, image_bgr: np.ndarray) -> None:
    """Write ``image_bgr`` as PNG, creating the folder; :class:`VisualizationError` on failure."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image_bgr):
        raise VisualizationError(f"OpenCV cannot write {path}")
