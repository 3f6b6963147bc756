"""The perception front end's data types: one frame, and one set of person boxes with everything known about them.

:class:`Detections` follows supervision's ``Detections``: parallel numpy arrays, one row per person, with
converters at the edges (MOTChallenge rows, keypoint rows) and nowhere else. A detector fills boxes and
confidences, a tracker fills ``track_id``, the pose stage fills ``shoulders_px``; the type stays the same.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

UNTRACKED = -1
"""``track_id`` of a detection that no tracker has linked (MOTChallenge id -1)."""


@dataclass(frozen=True)
class Frame:
    """One camera frame.

    Attributes:
        index: 0-based frame number within its source.
        utc_ns: capture time, int64 nanoseconds since the Unix epoch.
        image_bgr: uint8 [H, W, 3], OpenCV channel order.
    """

    index: int
    utc_ns: int
    image_bgr: np.ndarray

    @property
    def size_px(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return int(self.image_bgr.shape[1]), int(self.image_bgr.shape[0])


def _empty_shoulders(count: int) -> np.ndarray:
    return np.zeros((count, 2, 3), np.float32)


@dataclass(frozen=True)
class Detections:
    """People seen in one frame, as parallel arrays of N rows.

    Attributes:
        xyxy_px: float32 [N, 4], (x_min, y_min, x_max, y_max) in pixels of the frame they came from.
        confidence: float32 [N] in [0, 1].
        track_id: int64 [N]; :data:`UNTRACKED` (-1) until a tracker links the row.
        shoulders_px: float32 [N, 2, 3]: rows (left, right) shoulder, columns (x_px, y_px, confidence);
            a shoulder not found is (0, 0, 0), as in keypoints.csv.
    """

    xyxy_px: np.ndarray
    confidence: np.ndarray
    track_id: np.ndarray = field(default=None)  # type: ignore[assignment]
    shoulders_px: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        xyxy = np.asarray(self.xyxy_px, np.float32).reshape(-1, 4)
        count = len(xyxy)
        confidence = np.asarray(self.confidence, np.float32).reshape(-1)
        track_id = (
            np.full(count, UNTRACKED, np.int64) if self.track_id is None else np.asarray(self.track_id, np.int64).reshape(-1)
        )
        shoulders = _empty_shoulders(count) if self.shoulders_px is None else np.asarray(self.shoulders_px, np.float32)
        if confidence.shape != (count,) or track_id.shape != (count,) or shoulders.shape != (count, 2, 3):
            raise ValueError(
                f"Detections arrays disagree: xyxy {xyxy.shape}, confidence {confidence.shape}, "
                f"track_id {track_id.shape}, shoulders {shoulders.shape}"
            )
        object.__setattr__(self, "xyxy_px", xyxy)
        object.__setattr__(self, "confidence", confidence)
        object.__setattr__(self, "track_id", track_id)
        object.__setattr__(self, "shoulders_px", shoulders)

    @classmethod
    def empty(cls) -> Detections:
        """No one seen."""
        return cls(np.zeros((0, 4), np.float32), np.zeros(0, np.float32))

    @classmethod
    def from_xywh(
        cls, xywh_px: np.ndarray, confidence: np.ndarray, track_id: np.ndarray | None = None
    ) -> Detections:
        """From (x, y, w, h) boxes in pixels (top-left corner and size), as in MOTChallenge files."""
        xywh = np.asarray(xywh_px, np.float32).reshape(-1, 4)
        xyxy = np.concatenate([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]], axis=1)
        return cls(xyxy, confidence, track_id)

    def __len__(self) -> int:
        return len(self.xyxy_px)

    def __getitem__(self, index: np.ndarray | slice | list[int]) -> Detections:
        """The rows picked by a boolean mask, an index array or a slice."""
        return Detections(
            self.xyxy_px[index], self.confidence[index], self.track_id[index], self.shoulders_px[index]
        )

    @property
    def xywh_px(self) -> np.ndarray:
        """float32 [N, 4], (x, y, w, h) in pixels."""
        return np.concatenate([self.xyxy_px[:, :2], self.xyxy_px[:, 2:] - self.xyxy_px[:, :2]], axis=1)

    @property
    def centre_px(self) -> np.ndarray:
        """float32 [N, 2], box centres (x, y) in pixels."""
        return (self.xyxy_px[:, :2] + self.xyxy_px[:, 2:]) / 2

    def with_track_ids(self, track_id: np.ndarray) -> Detections:
        """The same rows, linked to tracks."""
        return replace(self, track_id=np.asarray(track_id, np.int64))

    def with_shoulders(self, shoulders_px: np.ndarray) -> Detections:
        """The same rows, with shoulders [N, 2, 3] filled in."""
        return replace(self, shoulders_px=np.asarray(shoulders_px, np.float32))

    def scaled(self, scale_x: float, scale_y: float) -> Detections:
        """Boxes and shoulders mapped to another resolution (shoulder confidences and absent shoulders kept)."""
        xyxy = self.xyxy_px * np.float32([scale_x, scale_y, scale_x, scale_y])
        shoulders = self.shoulders_px.copy()
        shoulders[..., 0] *= scale_x
        shoulders[..., 1] *= scale_y
        return Detections(xyxy, self.confidence, self.track_id, shoulders)

    def clipped(self, width_px: int, height_px: int) -> Detections:
        """Boxes clipped to the frame; rows left with no area are dropped."""
        xyxy = self.xyxy_px.copy()
        xyxy[:, [0, 2]] = xyxy[:, [0, 2]].clip(0, width_px)
        xyxy[:, [1, 3]] = xyxy[:, [1, 3]].clip(0, height_px)
        keep = (xyxy[:, 2] > xyxy[:, 0]) & (xyxy[:, 3] > xyxy[:, 1])
        return Detections(xyxy, self.confidence, self.track_id, self.shoulders_px)[keep]

    @staticmethod
    def concatenate(parts: list[Detections]) -> Detections:
        """All rows of ``parts`` in order."""
        if not parts:
            return Detections.empty()
        return Detections(
            np.concatenate([p.xyxy_px for p in parts]),
            np.concatenate([p.confidence for p in parts]),
            np.concatenate([p.track_id for p in parts]),
            np.concatenate([p.shoulders_px for p in parts]),
        )
