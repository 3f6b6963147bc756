import cv2
import numpy as np

from vehicle_sdk.matching import Decision
from vehicle_sdk.perception.types import Detections
from vehicle_sdk.results_file import WindowResult
from vehicle_sdk.visualize import (
    DECISION_COLOURS_BGR,
    AnnotatedVideoWriter,
    draw_caption,
    draw_overlay,
    draw_timeline,
    latest_result_at,
    write_png,
)


def _result(end: int, decision=Decision.MATCH, track=2) -> WindowResult:
    return WindowResult("phone_0", end - 149, end, decision, track, (0, 0, 1, 1), 0.9, {1: 1.3, 2: 0.4})


def test_a_frame_shows_the_latest_window_that_had_ended() -> None:
    results = [_result(149), _result(169), _result(189)]
    assert latest_result_at(results, 100) is None
    assert latest_result_at(results, 169).window_end_frame == 169
    assert latest_result_at(results, 180).window_end_frame == 169


def test_the_chosen_track_is_drawn_in_its_decision_colour_and_the_others_grey() -> None:
    image = np.zeros((120, 200, 3), np.uint8)
    people = Detections.from_xywh(np.float32([[10, 30, 40, 80], [120, 30, 40, 80]]), np.float32([1, 1]), np.int64([1, 2]))
    drawn = draw_overlay(image, people, _result(149))
    assert tuple(drawn[70, 120]) == DECISION_COLOURS_BGR[Decision.MATCH]
    assert tuple(drawn[70, 10]) == (170, 170, 170)
    assert not image.any(), "the input frame is left untouched"


def test_video_and_timeline_are_written_and_readable(tmp_path) -> None:
    with AnnotatedVideoWriter(tmp_path / "out.mp4", 30.0, (64, 48)) as writer:
        for value in range(5):
            writer.write(np.full((48, 64, 3), value * 40, np.uint8))
    capture = cv2.VideoCapture(str(tmp_path / "out.mp4"))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 5
    timeline = draw_timeline({"phone_0": [_result(149), _result(169, Decision.UNCERTAIN, 1)]}, 300, carriers={"phone_0": 2})
    write_png(tmp_path / "timeline.png", timeline)
    assert cv2.imread(str(tmp_path / "timeline.png")).shape == timeline.shape


def test_a_caption_is_written_along_the_bottom_of_a_copy() -> None:
    image = np.zeros((60, 300, 3), np.uint8)
    captioned = draw_caption(image, "the rider is track #3")
    assert captioned[35:, :150].max() > 200 and not captioned[:30].any()
    assert not image.any()
