from pathlib import Path

import cv2
import numpy as np
import pytest

from vehicle_sdk.perception.sources import CameraSource, FrameSource, FrameSourceError, VideoFileSource

REAL_VIDEO = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "real_video" / "intel_sample_videos"


def _video(path: Path, frames: int = 5, fps: float = 10.0) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (32, 24))
    for i in range(frames):
        writer.write(np.full((24, 32, 3), 30 * i, np.uint8))
    writer.release()
    return path


def test_video_file_frames_are_stamped_from_the_start_time_and_rate(tmp_path: Path) -> None:
    with VideoFileSource(_video(tmp_path / "a.mp4"), start_utc_ns=1_000) as source:
        assert isinstance(source, FrameSource)
        frames = list(source)
    assert len(frames) == 5
    assert [f.utc_ns for f in frames] == [1_000 + i * 100_000_000 for i in range(5)]


def test_missing_files_and_devices_raise_typed_errors(tmp_path: Path) -> None:
    with pytest.raises(FrameSourceError):
        VideoFileSource(tmp_path / "none.mp4")
    with pytest.raises(FrameSourceError):
        CameraSource(str(tmp_path / "no-such-camera.mp4"))


@pytest.mark.skipif(not REAL_VIDEO.is_dir(), reason="needs ../shared/data/real_video")
def test_real_gif_clip_is_read_with_its_own_rate() -> None:
    with VideoFileSource(REAL_VIDEO / "people-detection.gif") as source:
        frames = list(source)
    assert len(frames) == 23 and frames[0].size_px == (480, 270)
    assert frames[1].utc_ns == 80_000_000


def test_a_camera_url_streams_frames_stamped_with_the_host_clock(tmp_path: Path) -> None:
    """OpenCV opens a stream URL like a file: the camera path reads it, stamping each grab with UTC now."""
    import time

    before = time.time_ns()
    with CameraSource(str(_video(tmp_path / "stream.mp4")), max_consecutive_failures=2) as source:
        frames = list(source)
    assert [f.index for f in frames] == list(range(5))
    stamps = [f.utc_ns for f in frames]
    assert before <= stamps[0] and stamps == sorted(stamps) and stamps[-1] <= time.time_ns()
    assert source.dropped_frames == 2  # the end of the stream: two failed reads in a row
