import numpy as np
import pytest

from vehicle_sdk.perception.detectors.recorded import RecordedDetector
from vehicle_sdk.perception.pipeline import FrontEnd, FrontEndOptions, shift_by_flow
from vehicle_sdk.perception.shoulders import KeepShoulders
from vehicle_sdk.perception.trackers import ByteTracker, RecordedTracks
from vehicle_sdk.perception.types import Detections, Frame

from .conftest import moving_block_frames


def _recorded(boxes, with_shoulders=True, track_id=7) -> dict[int, Detections]:
    out = {}
    for i, box in enumerate(boxes):
        found = Detections(box[None], [0.9], [track_id])
        if with_shoulders:
            cx = (box[0] + box[2]) / 2
            found = found.with_shoulders([[[cx + 10, box[1] + 20, 0.9], [cx - 10, box[1] + 20, 0.9]]])
        out[i] = found
    return out


def test_recorded_detections_and_shoulders_flow_into_the_log_at_the_working_size() -> None:
    frames, boxes = moving_block_frames(6, size_px=(960, 540), start_xy=(300, 150), velocity_px=(4, 0))
    front_end = FrontEnd(RecordedDetector(_recorded(boxes)), RecordedTracks(), KeepShoulders())
    with front_end:
        results = [front_end.process(Frame(i, 1_000 * i, image)) for i, image in enumerate(frames)]
    scale = 691 / 960
    assert results[0].image_bgr.shape == (389, 691, 3)
    np.testing.assert_allclose(results[2].tracks.xyxy_px[0], boxes[2] * [scale, 389 / 540, scale, 389 / 540], rtol=1e-5)
    assert {"resize", "detect", "track", "shoulders", "flow", "superpixels"} <= set(results[1].stage_ms)
    log = front_end.log()
    assert log.frame_count == 6 and log.size_px == (691, 389)
    assert log.track_id.tolist() == [7] * 6 and log.frame_utc_ns.tolist() == [0, 1000, 2000, 3000, 4000, 5000]
    assert (log.superpixel_frame >= 1).all() and len(log.superpixel_frame) > 5 * 10


def test_detection_every_third_frame_is_bridged_by_the_flow() -> None:
    frames, boxes = moving_block_frames(10, velocity_px=(3, 0))
    detector = RecordedDetector(_recorded(boxes, with_shoulders=False))
    front_end = FrontEnd(detector, ByteTracker(), KeepShoulders(), FrontEndOptions(detect_every=3))
    results = [front_end.process(Frame(i, i, image)) for i, image in enumerate(frames)]
    for i in (4, 5, 7, 8):  # frames without detection
        assert "detect" not in results[i].stage_ms
        (box,) = results[i].tracks.xyxy_px
        assert abs(box[0] - boxes[i][0]) < 2.5  # followed the block (3 px/frame) by its flow
    assert len({int(r.tracks.track_id[0]) for r in results[2:]}) == 1


class _CountingShoulders(KeepShoulders):
    def __init__(self) -> None:
        self.calls: list[list[int]] = []

    def estimate(self, frame: Frame, tracks: Detections) -> Detections:
        self.calls.append(tracks.track_id.tolist())
        return tracks


def test_pose_every_other_frame_carries_shoulder_offsets_between_turns() -> None:
    frames, boxes = moving_block_frames(4, velocity_px=(5, 0))
    per_frame = _recorded(boxes, track_id=8)  # (id + frame) even: the pose model runs on frames 0 and 2
    for i in (1, 3):
        per_frame[i] = per_frame[i].with_shoulders(np.zeros((1, 2, 3)))
    front_end = FrontEnd(RecordedDetector(per_frame), RecordedTracks(), KeepShoulders(), FrontEndOptions(pose_every=2))
    results = [front_end.process(Frame(i, i, image)) for i, image in enumerate(frames)]
    offset = results[1].tracks.shoulders_px[0, 0, :2] - results[1].tracks.centre_px[0]
    np.testing.assert_allclose(offset, results[0].tracks.shoulders_px[0, 0, :2] - results[0].tracks.centre_px[0], atol=1e-4)
    assert "shoulders" not in results[1].stage_ms


def test_tracks_take_turns_with_the_pose_model() -> None:
    frames, boxes = moving_block_frames(4)
    per_frame = {i: Detections.concatenate([Detections(b[None], [1], [t]) for t in (0, 1, 2)]) for i, b in enumerate(boxes)}
    shoulders = _CountingShoulders()
    front_end = FrontEnd(RecordedDetector(per_frame), RecordedTracks(), shoulders, FrontEndOptions(pose_every=3))
    for i, image in enumerate(frames):
        front_end.process(Frame(i, i, image))
    assert shoulders.calls == [[0], [2], [1], [0]]


def test_shift_by_flow_moves_boxes_and_found_shoulders_only() -> None:
    flow = np.zeros((50, 80, 2), np.float32)
    flow[10:30, 10:30] = (2, -1)
    tracks = Detections([[10, 10, 30, 30]], [1], [1]).with_shoulders([[[15, 12, 0.9], [0, 0, 0]]])
    moved = shift_by_flow(tracks, flow)
    np.testing.assert_allclose(moved.xyxy_px, [[12, 9, 32, 29]])
    np.testing.assert_allclose(moved.shoulders_px[0], [[17, 11, 0.9], [0, 0, 0]])


def test_rates_below_one_are_refused() -> None:
    with pytest.raises(ValueError):
        FrontEnd(RecordedDetector({}), RecordedTracks(), KeepShoulders(), FrontEndOptions(detect_every=0))


class _SeeingTracker(RecordedTracks):
    def __init__(self) -> None:
        self.seen: list[tuple[tuple[int, ...], bool]] = []

    def see(self, image_bgr: np.ndarray, flow: np.ndarray | None) -> None:
        self.seen.append((image_bgr.shape, flow is not None))


def test_a_tracker_that_sees_frames_gets_the_working_image_and_the_flow_before_each_update() -> None:
    frames, boxes = moving_block_frames(4, size_px=(960, 540), start_xy=(300, 150), velocity_px=(4, 0))
    tracker = _SeeingTracker()
    with FrontEnd(RecordedDetector(_recorded(boxes)), tracker, KeepShoulders()) as front_end:
        for i, image in enumerate(frames):
            front_end.process(Frame(i, i, image))
    assert tracker.seen == [((389, 691, 3), False)] + [((389, 691, 3), True)] * 3


class _PeopleSpy:
    """A flow backend that records the boxes it is given with each pair of frames."""

    def __init__(self) -> None:
        self.calls: list[np.ndarray] = []

    def compute(self, prev_gray: np.ndarray, gray: np.ndarray) -> np.ndarray:
        raise AssertionError("a backend that sees people is asked around them")

    def compute_around_people(self, prev_gray: np.ndarray, gray: np.ndarray, people_xyxy_px: np.ndarray) -> np.ndarray:
        self.calls.append(np.array(people_xyxy_px, copy=True))
        return np.zeros((*gray.shape, 2), np.float32)


class _PlainFlow:
    def compute(self, prev_gray: np.ndarray, gray: np.ndarray) -> np.ndarray:
        return np.zeros((*gray.shape, 2), np.float32)


@pytest.mark.parametrize("detect_every", [1, 3])
def test_a_flow_that_sees_people_gets_the_previous_frames_boxes_in_working_pixels(detect_every: int) -> None:
    frames, boxes = moving_block_frames(7, size_px=(960, 540), start_xy=(300, 150), velocity_px=(4, 0))
    spy = _PeopleSpy()
    front_end = FrontEnd(RecordedDetector(_recorded(boxes, track_id=-1)), ByteTracker(), KeepShoulders(),
                         FrontEndOptions(detect_every=detect_every), flow=spy)
    with front_end:
        for i, image in enumerate(frames):
            front_end.process(Frame(i, 1_000 * i, image))
    scale = np.array([691 / 960, 389 / 540, 691 / 960, 389 / 540])
    assert len(spy.calls) == 6  # every frame but the first
    for frame, given in enumerate(spy.calls):
        if frame % detect_every == 0:  # the previous frame was a detector frame: its boxes as detected
            np.testing.assert_allclose(given[0], boxes[frame] * scale, rtol=1e-5)
        else:  # bridged frames carry the last detections by the (zero) flow
            np.testing.assert_allclose(given[0], boxes[frame - frame % detect_every] * scale, rtol=1e-5)


def test_a_plain_flow_backend_still_works() -> None:
    frames, boxes = moving_block_frames(4)
    front_end = FrontEnd(RecordedDetector(_recorded(boxes)), RecordedTracks(), KeepShoulders(), flow=_PlainFlow())
    with front_end:
        results = [front_end.process(Frame(i, 1_000 * i, image)) for i, image in enumerate(frames)]
    assert len(results) == 4 and "flow" in results[1].stage_ms
