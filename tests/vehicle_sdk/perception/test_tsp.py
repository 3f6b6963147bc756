import numpy as np

from vehicle_sdk.perception.flow import DenseFlow
from vehicle_sdk.perception.tsp import TemporalSuperpixels, TspOptions
from vehicle_sdk.perception.types import Detections

from .conftest import moving_block_frames


def _true_flow(shape: tuple[int, int], box: np.ndarray, velocity: tuple[float, float]) -> np.ndarray:
    """The exact flow of moving_block_frames: ``velocity`` on the block's previous box, zero elsewhere."""
    flow = np.zeros((*shape, 2), np.float32)
    x0, y0, x1, y1 = box.astype(int)
    flow[y0:y1, x0:x1] = velocity
    return flow


def _run(frames, boxes, options=None, track_id=3, velocity=(3.0, 1.0), dis=False):
    tsp = TemporalSuperpixels(options)
    outputs, previous = [], None
    for index, (image, box) in enumerate(zip(frames, boxes)):
        gray = image.mean(axis=2).astype(np.uint8)
        if index == 0:
            flow = None
        elif dis:
            flow = DenseFlow().compute(previous, gray)
        else:
            flow = _true_flow(gray.shape, boxes[index - 1], velocity)
        tracks = Detections(box[None], [0.9], [track_id])
        outputs.append(tsp.update(index, image, tracks, flow))
        previous = gray
    return outputs


def test_superpixels_report_the_block_motion_and_keep_their_identities() -> None:
    frames, boxes = moving_block_frames(30, velocity_px=(3, 1))
    outputs = _run(frames, boxes)
    assert len(outputs[0].track_id) == 0  # no motion to report at a track's first frame
    first_ids = set(outputs[1].superpixel_id.tolist())
    assert 12 <= len(first_ids) <= 24
    for out in outputs[1:]:
        assert (out.track_id == 3).all()
        np.testing.assert_allclose(np.median(out.flow_px, axis=0), [3, 1], atol=0.05)
    surviving = first_ids & set(outputs[-1].superpixel_id.tolist())
    assert len(surviving) >= 0.75 * len(first_ids)
    labels = outputs[-1].labels[3]
    assert labels.shape == (80, 40) and (labels >= 0).all()


def test_every_superpixel_is_one_connected_piece() -> None:
    import cv2

    frames, boxes = moving_block_frames(8)
    labels = _run(frames, boxes)[-1].labels[3]
    for identity in np.unique(labels):
        pieces, _ = cv2.connectedComponents((labels == identity).astype(np.uint8), connectivity=4)
        assert pieces == 2  # background + one piece


def test_a_growing_box_gives_births_and_identities_stay_unique() -> None:
    frames, _ = moving_block_frames(20, velocity_px=(0, 0))
    # The box doubles in width: each superpixel spreads over twice the pixels and some must split.
    boxes = [np.array([200, 120, 260 + 4 * i, 270], np.float32) for i in range(20)]
    outputs = _run(frames, boxes, TspOptions(split_area_fraction=1.6))
    ids = outputs[-1].superpixel_id
    assert len(set(ids.tolist())) == len(ids)
    assert ids.max() >= 16  # new identities were born


def test_a_track_unseen_too_long_restarts_and_other_tracks_are_separate() -> None:
    frames, boxes = moving_block_frames(3)
    tsp = TemporalSuperpixels(TspOptions(max_unseen_frames=2))
    tsp.update(0, frames[0], Detections(boxes[0][None], [1], [1]), None)
    later = tsp.update(10, frames[1], Detections(np.stack([boxes[1], boxes[1] + 5]), [1, 1], [1, 2]), None)
    assert set(later.labels) == {1, 2} and len(later.track_id) == 0


def test_with_dis_flow_identities_also_survive_on_a_moving_block() -> None:
    frames, boxes = moving_block_frames(30, velocity_px=(3, 1))
    outputs = _run(frames, boxes, dis=True)
    first_ids = set(outputs[1].superpixel_id.tolist())
    assert len(first_ids & set(outputs[-1].superpixel_id.tolist())) >= 0.75 * len(first_ids)
    assert 1.5 < np.median(np.concatenate([o.flow_px[:, 0] for o in outputs[1:]])) < 3.5


def test_superpixels_squeezed_out_of_a_shrinking_box_die_and_are_reidentified_when_it_grows_back() -> None:
    frames, _ = moving_block_frames(1, velocity_px=(0, 0))
    widths = [60] * 3 + [50, 40, 30, 30, 30, 30, 40, 50] + [60] * 4
    tsp = TemporalSuperpixels(TspOptions(split_area_fraction=1.25))
    seen = []
    for index, width in enumerate(widths):
        box = np.float32([[200, 120, 200 + width, 270]])
        still = np.zeros((389, 691, 2), np.float32) if index else None
        seen.append(set(np.unique(tsp.update(index, frames[0], Detections(box, [1], [1]), still).labels[1]).tolist()))
    died = seen[0] - seen[7]
    assert len(died) >= 4
    assert len(died & seen[-1]) >= 2  # came back under their old identities
    assert len(seen[-1]) >= 16


def test_a_track_whose_box_jumps_away_after_a_missed_frame_is_reseeded_with_new_identities() -> None:
    """Seen on simulated scenes: an id swap between tiny boxes moves a track across the frame, so no
    superpixel of the old grid lands on the new one; the track must go on, not crash."""
    frames, boxes = moving_block_frames(4, velocity_px=(0, 0))
    tsp = TemporalSuperpixels()
    tsp.update(0, frames[0], Detections(np.float32([[10, 10, 20, 34]]), [0.9], [5]), None)
    jumped = Detections(np.float32([[150, 60, 162, 88]]), [0.9], [5])
    out = tsp.update(2, frames[2], jumped, None)
    labels = out.labels[5]
    assert (labels >= 0).all()
    assert labels.min() >= 1, "identities are fresh, not reused from the lost grid"
    after = tsp.update(3, frames[3], jumped, np.zeros((*frames[3].shape[:2], 2), np.float32))
    assert (after.track_id == 5).all() and len(after.track_id) > 0
