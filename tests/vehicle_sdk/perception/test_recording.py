from pathlib import Path

import cv2
import numpy as np
import pytest

from vehicle_sdk.perception.recording import (
    Recording,
    RecordingError,
    Scene,
    write_frames_csv,
    write_keypoints,
    write_mot_detections,
    write_scene,
)
from vehicle_sdk.perception.types import Detections

T0_NS = 1_700_000_000_000_000_000


def _folder(tmp_path: Path, frames: int = 4, as_png: bool = True) -> Path:
    folder = tmp_path / "scene"
    write_scene(folder, Scene(30.0, 64, 48))
    write_frames_csv(folder / "frames.csv", T0_NS + np.arange(frames) * 33_333_333)
    images = [np.full((48, 64, 3), 40 * i, np.uint8) for i in range(frames)]
    if as_png:
        (folder / "frames").mkdir()
        for i, image in enumerate(images):
            cv2.imwrite(str(folder / "frames" / f"{i:06d}.png"), image)
    else:
        writer = cv2.VideoWriter(str(folder / "video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 30, (64, 48))
        for image in images:
            writer.write(image)
        writer.release()
    return folder


def test_frames_come_stamped_from_frames_csv_from_pngs_and_from_video(tmp_path: Path) -> None:
    for as_png in (True, False):
        recording = Recording.open(_folder(tmp_path / str(as_png), as_png=as_png))
        assert recording.scene == Scene(30.0, 64, 48) and recording.detections is None
        with recording.frames() as source:
            frames = list(source)
        assert [f.index for f in frames] == [0, 1, 2, 3]
        assert frames[2].utc_ns == T0_NS + 2 * 33_333_333
        assert frames[0].image_bgr.shape == (48, 64, 3)


def test_detections_and_keypoints_round_trip_with_frame_bases_converted(tmp_path: Path) -> None:
    folder = _folder(tmp_path)
    tracked = {
        0: Detections.from_xywh([[1, 2, 10, 20]], [0.9], [7]).with_shoulders([[[3, 4, 0.8], [9, 4, 0.7]]]),
        2: Detections.from_xywh([[5, 2, 10, 20], [30, 2, 8, 16]], [0.8, 0.6], [7, 8]),
    }
    write_mot_detections(folder / "detections.txt", tracked)
    write_keypoints(folder / "keypoints.csv", tracked)
    assert (folder / "detections.txt").read_text().startswith("1,7,")
    recording = Recording.open(folder)
    assert sorted(recording.detections) == [0, 2] and recording.has_keypoints
    np.testing.assert_allclose(recording.detections[0].xywh_px, [[1, 2, 10, 20]])
    np.testing.assert_allclose(recording.detections[0].shoulders_px, [[[3, 4, 0.8], [9, 4, 0.7]]])
    assert recording.detections[2].track_id.tolist() == [7, 8]
    assert not recording.rejected_rows


def test_untracked_rows_keep_their_own_shoulders_in_file_order(tmp_path: Path) -> None:
    folder = _folder(tmp_path)
    untracked = {
        1: Detections.from_xywh([[1, 2, 10, 20], [30, 2, 8, 16], [50, 5, 5, 9]], [0.9, 0.6, 0.5], [-1, -1, -1])
        .with_shoulders([[[3, 4, 0.8], [9, 4, 0.7]], [[31, 5, 0.6], [36, 5, 0.6]], [[0, 0, 0], [0, 0, 0]]]),
    }
    write_mot_detections(folder / "detections.txt", untracked)
    write_keypoints(folder / "keypoints.csv", untracked)
    found = Recording.open(folder).detections[1]
    assert found.track_id.tolist() == [-1, -1, -1]
    np.testing.assert_allclose(found.shoulders_px[:, 0, 0], [3, 31, 0])


def test_malformed_rows_are_counted_and_the_rest_kept(tmp_path: Path) -> None:
    folder = _folder(tmp_path)
    (folder / "detections.txt").write_text(
        "1,1,0,0,10,10,1,-1,-1,-1\n"
        "garbage\n"
        "2,1,nan,0,10,10,1,-1,-1,-1\n"
        "99,1,0,0,10,10,1,-1,-1,-1\n"
        "3,1,0,0,-4,10,1,-1,-1,-1\n"
        "4,-1,1,1,10,10,0.5,-1,-1,-1\n"
    )
    recording = Recording.open(folder)
    assert sorted(recording.detections) == [0, 3]
    assert recording.detections[3].track_id.tolist() == [-1]
    assert recording.rejected_rows["detections.txt"] == 4


def test_time_going_backwards_in_frames_csv_truncates_and_counts(tmp_path: Path) -> None:
    folder = _folder(tmp_path)
    (folder / "frames.csv").write_text(f"frame,utc_ns\n0,{T0_NS}\n1,{T0_NS + 10}\n2,{T0_NS + 5}\n3,{T0_NS + 20}\nx,y\n")
    recording = Recording.open(folder)
    assert recording.frame_count == 2 and recording.rejected_rows["frames.csv"] == 3


@pytest.mark.parametrize("breakage", ["no_scene", "bad_format", "no_frames", "no_stamps"])
def test_unreadable_folders_raise_recording_error(tmp_path: Path, breakage: str) -> None:
    folder = _folder(tmp_path)
    if breakage == "no_scene":
        (folder / "scene.json").unlink()
    elif breakage == "bad_format":
        (folder / "scene.json").write_text('{"format": "other", "fps": 30, "width": 1, "height": 1}')
    elif breakage == "no_frames":
        for png in (folder / "frames").glob("*.png"):
            png.unlink()
    else:
        (folder / "frames.csv").write_text("frame,utc_ns\n")
    with pytest.raises(RecordingError):
        Recording.open(folder)
