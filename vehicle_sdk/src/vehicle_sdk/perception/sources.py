"""Frame sources: a camera device, a video file, a recording folder. Every frame carries its UTC time in ns.

All three are iterables of :class:`~vehicle_sdk.perception.types.Frame` with ``close()`` and ``with``
support, so the pipeline never knows where frames come from.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

from vehicle_sdk.perception.types import Frame


class FrameSourceError(RuntimeError):
    """A frame source could not be opened."""


@runtime_checkable
class FrameSource(Protocol):
    """Frames in capture order, each stamped with UTC ns."""

    def __iter__(self) -> Iterator[Frame]: ...

    def close(self) -> None: ...


class _Closing:
    """``with`` support shared by the sources: ``close()`` on exit."""

    def close(self) -> None:  # pragma: no cover - every subclass overrides it
        raise NotImplementedError

    def __enter__(self):  # noqa: ANN204 - returns the subclass
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None) -> None:
        self.close()


def _open_capture(target: str | int) -> cv2.VideoCapture:
    capture = cv2.VideoCapture(target)
    if not capture.isOpened():
        raise FrameSourceError(f"OpenCV cannot open {target!r}")
    return capture


class VideoFileSource(_Closing):
    """Frames of any OpenCV-readable video file (MP4, GIF, ...).

    A plain video file has no wall-clock times, so frame i is stamped ``start_utc_ns + i * 1e9 / fps``;
    ``fps`` defaults to the file's own rate (30 when the file does not say).
    """

    def __init__(self, path: str | Path, start_utc_ns: int = 0, fps: float | None = None) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise FrameSourceError(f"no video file at {self.path}")
        self._capture = _open_capture(str(self.path))
        file_fps = self._capture.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps or (file_fps if file_fps and file_fps > 0 else 30.0))
        self.start_utc_ns = int(start_utc_ns)

    @property
    def frame_count(self) -> int:
        """Frames the container claims to hold (may be 0 or approximate for some formats)."""
        return int(self._capture.get(cv2.CAP_PROP_FRAME_COUNT))

    def __iter__(self) -> Iterator[Frame]:
        index = 0
        while True:
            ok, image = self._capture.read()
            if not ok:
                return
            yield Frame(index, self.start_utc_ns + round(index * 1e9 / self.fps), image)
            index += 1

    def close(self) -> None:
        self._capture.release()


class CameraSource(_Closing):
    """Live frames from a camera device (``/dev/videoN`` index or a GStreamer/URL string).

    Each frame is stamped with the host's UTC clock right after the grab. A failed read is counted in
    ``dropped_frames``; ``max_consecutive_failures`` of them in a row end the stream (camera gone).
    """

    def __init__(
        self,
        device: int | str = 0,
        size_px: tuple[int, int] | None = None,
        max_consecutive_failures: int = 30,
    ) -> None:
        self._capture = _open_capture(device)
        if size_px is not None:
            self._capture.set(cv2.CAP_PROP_FRAME_WIDTH, size_px[0])
            self._capture.set(cv2.CAP_PROP_FRAME_HEIGHT, size_px[1])
        self.max_consecutive_failures = max_consecutive_failures
        self.dropped_frames = 0

    def __iter__(self) -> Iterator[Frame]:
        index = 0
        failures = 0
        while failures < self.max_consecutive_failures:
            grabbed = self._capture.grab()
            utc_ns = time.time_ns()
            ok, image = self._capture.retrieve() if grabbed else (False, None)
            if not ok:
                failures += 1
                self.dropped_frames += 1
                continue
            failures = 0
            yield Frame(index, utc_ns, image)
            index += 1

    def close(self) -> None:
        self._capture.release()


class ImageSequenceSource(_Closing):
    """Frames from image files in a given order, stamped with given UTC times (recording folders' frames/)."""

    def __init__(self, paths: list[Path], utc_ns: np.ndarray) -> None:
        self.paths = paths
        self.utc_ns = np.asarray(utc_ns, np.int64)

    def __iter__(self) -> Iterator[Frame]:
        for index, (path, utc_ns) in enumerate(zip(self.paths, self.utc_ns)):
            image = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if image is None:
                raise FrameSourceError(f"cannot read image {path}")
            yield Frame(index, int(utc_ns), image)

    def close(self) -> None:
        """Nothing is held open between frames."""


class StampedVideoSource(_Closing):
    """A video file whose frame i is stamped ``utc_ns[i]`` (recording folders' video.mp4 + frames.csv).

    Stops at whichever ends first, the video or the stamps; ``unstamped_frames`` counts video frames
    beyond the last stamp.
    """

    def __init__(self, path: Path, utc_ns: np.ndarray) -> None:
        self._video = VideoFileSource(path)
        self.utc_ns = np.asarray(utc_ns, np.int64)
        self.unstamped_frames = 0

    def __iter__(self) -> Iterator[Frame]:
        for frame in self._video:
            if frame.index >= len(self.utc_ns):
                self.unstamped_frames += 1
                continue
            yield Frame(frame.index, int(self.utc_ns[frame.index]), frame.image_bgr)

    def close(self) -> None:
        self._video.close()
