"""The window: one definition of its length, stride, rates and what a window must hold to be matched.

:class:`WindowSpec` is what the model card's ``window`` section says (:meth:`WindowSpec.from_card`,
:meth:`WindowSpec.to_card`). The vehicle (live and offline) and training read it from there, and every
default elsewhere (``vehicle_sdk.features.FeatureOptions``, ``vehicle_sdk.engine.EngineOptions``,
training's ``WindowConfig``, the command lines) is this class's, so a window is written down once.
The paper's values are the defaults.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared_proto.imu.motion import LOW_MOTION_STD_MPS2


@dataclass(frozen=True)
class WindowSpec:
    """One window's settings.

    Attributes:
        frames: T, video frames per window (150 = 5 s at 30 fps in the paper).
        stride_frames: frames between window starts.
        fps: video frame rate, frames per second.
        imu_rate_hz: rate of the phone's filtered IMU series, Hz.
        imu_samples_per_frame: IMU samples per video frame inside a window (T' = 3 T).
        low_motion_std_mps2: below this std of |a| (m/s²) a window is insufficient motion
            (``shared_proto.imu.motion``, one rule for phone and vehicle).
        min_track_frames: sightings a track needs in a window to be a candidate; keeps a detector's
            few-frame false tracks out of N.
        min_imu_coverage: share of measured (not filled) IMU samples a window needs to be matched or
            trained on; below it the window says nothing about the phone.
    """

    frames: int = 150
    stride_frames: int = 20
    fps: float = 30.0
    imu_rate_hz: float = 100.0
    imu_samples_per_frame: int = 3
    low_motion_std_mps2: float = LOW_MOTION_STD_MPS2
    min_track_frames: int = 30
    min_imu_coverage: float = 0.9

    @property
    def imu_samples(self) -> int:
        """IMU samples per window, T' = 3 T (450 for 150 frames)."""
        return self.frames * self.imu_samples_per_frame

    @property
    def duration_s(self) -> float:
        """Window duration in seconds."""
        return self.frames / self.fps

    @classmethod
    def from_card(cls, card: dict) -> WindowSpec:
        """The spec of a model card (its ``window`` section); ``min_imu_coverage`` defaults where a card predates it.

        Raises:
            ValueError: when the section's IMU samples are not a whole number per frame.
        """
        window = card["window"]
        frames, imu_samples = int(window["frames"]), int(window["imu_samples"])
        if frames <= 0 or imu_samples % frames:
            raise ValueError(f"window.imu_samples {imu_samples} is not a whole number of samples per frame of {frames}")
        return cls(
            frames=frames,
            stride_frames=int(window["stride_frames"]),
            fps=float(window["fps"]),
            imu_rate_hz=float(window["imu_rate_hz"]),
            imu_samples_per_frame=imu_samples // frames,
            low_motion_std_mps2=float(window["low_motion_std_mps2"]),
            min_track_frames=int(window["min_track_frames"]),
            min_imu_coverage=float(window.get("min_imu_coverage", cls.min_imu_coverage)),
        )

    def to_card(self) -> dict[str, object]:
        """The card's ``window`` section (what :meth:`from_card` reads back)."""
        return {
            "frames": self.frames,
            "stride_frames": self.stride_frames,
            "fps": self.fps,
            "imu_rate_hz": self.imu_rate_hz,
            "imu_samples": self.imu_samples,
            "low_motion_std_mps2": self.low_motion_std_mps2,
            "min_track_frames": self.min_track_frames,
            "min_imu_coverage": self.min_imu_coverage,
        }

    def starts(self, frame_count: int) -> range:
        """Start frames 0, stride, 2·stride, ... of every whole window in ``frame_count`` frames."""
        return range(0, max(frame_count - self.frames + 1, 0), self.stride_frames)
