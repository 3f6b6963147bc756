import numpy as np
import pytest

from vehicle_sdk.perception.trackers import (
    ByteTracker,
    CameraMotionCompensation,
    RecordedTracks,
    SeesFrames,
    Tracker,
    create_tracker,
    needs_tracker,
)
from vehicle_sdk.perception.types import Detections


def _two_walkers(frame: int) -> Detections:
    return Detections(
        [[10 + 2 * frame, 50, 40 + 2 * frame, 130], [300 - 3 * frame, 60, 330 - 3 * frame, 150]],
        [0.9, 0.8],
    ).with_shoulders(np.full((2, 2, 3), frame, np.float32))


def test_bytetrack_keeps_two_walkers_apart_with_stable_ids_and_carries_shoulders() -> None:
    tracker = create_tracker("bytetrack")
    assert isinstance(tracker, Tracker)
    ids_by_x = {}
    for frame in range(20):
        tracks = tracker.update(_two_walkers(frame))
        if frame >= 2:
            assert len(tracks) == 2
            for row in range(2):
                left = tracks.xyxy_px[row, 0] < 150
                ids_by_x.setdefault(left, set()).add(int(tracks.track_id[row]))
                assert tracks.shoulders_px[row, 0, 0] == frame
    assert all(len(ids) == 1 for ids in ids_by_x.values()) and len(ids_by_x) == 2


def test_bytetrack_survives_empty_frames_and_reset_restarts_ids() -> None:
    tracker = ByteTracker()
    for frame in range(5):
        tracker.update(_two_walkers(frame))
    assert len(tracker.update(Detections.empty())) == 0
    tracker.reset()
    tracker.update(_two_walkers(0))
    assert sorted(tracker.update(_two_walkers(1)).track_id.tolist()) == [0, 1]


def test_recorded_tracks_pass_through_and_untracked_rows_call_for_a_tracker() -> None:
    found = Detections([[0, 0, 1, 1], [2, 2, 3, 3]], [1, 1], [5, -1])
    assert RecordedTracks().update(found).track_id.tolist() == [5]
    assert needs_tracker({0: found}) and not needs_tracker({0: found[:1]})
    with pytest.raises(ValueError):
        create_tracker("sort-of")


def _shaken(frame: int) -> float:
    """A person standing still while the camera jumps 30 px to the left at frame 10 (box x, px)."""
    return 100.0 - (30.0 if frame >= 10 else 0.0)


def _track_through_a_jump(name: str, camera_motion: str) -> set[int]:
    tracker = create_tracker(name, camera_motion=camera_motion)
    assert isinstance(tracker, SeesFrames)
    texture = np.random.default_rng(3).integers(0, 255, (240, 320, 3), np.uint8)
    texture = np.repeat(np.repeat(texture[::4, ::4], 4, axis=0), 4, axis=1)
    ids: set[int] = set()
    for frame in range(16):
        image = np.roll(texture, -30 if frame >= 10 else 0, axis=1)
        flow = None if frame == 0 else np.full((240, 320, 2), [-30.0 if frame == 10 else 0.0, 0.0], np.float32)
        tracker.see(image, flow)
        x = _shaken(frame)
        tracks = tracker.update(Detections([[x, 100, x + 20, 160]], [0.9]))
        ids.update(tracks.track_id.tolist())
    return ids


@pytest.mark.parametrize("name", ["bytetrack", "botsort"])
def test_a_camera_jump_wider_than_the_box_splits_the_track_unless_the_motion_is_compensated(name: str) -> None:
    assert len(_track_through_a_jump(name, "none")) == 2
    for camera_motion in ("features", "flow", "flow-ring"):
        assert len(_track_through_a_jump(name, camera_motion)) == 1, camera_motion


def test_botsort_keeps_two_walkers_apart_and_unknown_camera_motion_is_refused() -> None:
    tracker = create_tracker("botsort")
    ids = [sorted(tracker.update(_two_walkers(frame)).track_id.tolist()) for frame in range(10)]
    assert ids[-1] == ids[2] and len(ids[-1]) == 2
    with pytest.raises(ValueError):
        CameraMotionCompensation("gyro")
