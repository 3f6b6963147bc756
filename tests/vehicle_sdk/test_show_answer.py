import numpy as np
import pytest

from vehicle_sdk.features import PerceptionLogBuilder
from vehicle_sdk.gesture import RhythmFit
from vehicle_sdk.show_answer import answer_of, visual_envelope

FPS = 30.0
START_S = 1.0
BEATS_S = np.array([0.0, 0.9, 2.2, 3.3])
LAG_S = 1.2


def _arm_speed(t_s: np.ndarray, peaks_s) -> np.ndarray:
    """px/frame of a raised arm's superpixel: a pulse around each peak."""
    return sum(6.0 * np.exp(-0.5 * ((t_s - p) / 0.15) ** 2) for p in peaks_s)


def _log(motions: dict[int, np.ndarray], seconds: float = 12.0):
    """Tracks standing still (box 100 px tall), five superpixels each, one of them moving as ``motions`` says."""
    builder = PerceptionLogBuilder((640, 360))
    frames = int(seconds * FPS)
    for frame in range(frames):
        ids = np.array(sorted(motions))
        boxes = np.array([[100 * i, 100, 100 * i + 40, 200] for i in range(len(ids))], np.float32)
        sp_track = np.repeat(ids, 5)
        flows = np.zeros((len(sp_track), 2), np.float32)
        for row, track in enumerate(ids):
            flows[5 * row, 1] = -motions[track][frame]
        builder.add_frame(int(frame * 1e9 / FPS), ids, boxes, np.zeros((len(ids), 2, 3)), sp_track,
                          np.tile(np.arange(5), len(ids)), flows)
    return builder.build()


T_S = np.arange(int(12.0 * FPS)) / FPS
RIDER = _arm_speed(T_S, START_S + LAG_S + BEATS_S)
WAVER = 6.0 * (0.5 - 0.5 * np.cos(2 * np.pi * 1.5 * T_S)) * ((T_S > 2.0) & (T_S < 7.0))
OTHER_REQUEST = _arm_speed(T_S, 4.5 + np.array([0.0, 1.4, 2.1]))
STILL = np.zeros_like(T_S)
PHONE = RhythmFit(0.82, LAG_S)


def test_the_envelope_is_limb_motion_over_box_height_and_zero_where_the_track_has_no_superpixels():
    log = _log({1: RIDER, 2: STILL})
    envelope = visual_envelope(log, 1)
    peak = int(round((START_S + LAG_S) * FPS))
    assert envelope[peak] == pytest.approx(6.0 * 0.6 / 100, rel=0.05)  # 90th percentile of one mover among five
    assert visual_envelope(log, 2).max() == 0.0 and visual_envelope(log, 99).max() == 0.0


def test_the_person_who_answered_is_named_among_a_waver_another_answerer_and_a_still_person():
    log = _log({1: WAVER, 2: RIDER, 3: OTHER_REQUEST, 4: STILL})
    answer = answer_of(PHONE, log, int(START_S * 1e9), BEATS_S)
    assert answer.track_id == 2, {t: round(f.score, 2) for t, f in answer.people.items()}
    assert abs(answer.people[2].lag_s - LAG_S) < 0.1


def test_nobody_is_named_with_the_rider_out_of_view_two_answerers_or_a_phone_that_did_not_follow():
    log = _log({1: WAVER, 2: RIDER, 3: OTHER_REQUEST, 4: STILL})
    assert answer_of(PHONE, log, int(START_S * 1e9), BEATS_S, track_ids=[1, 3, 4]).track_id is None
    assert answer_of(RhythmFit(0.4, LAG_S), log, int(START_S * 1e9), BEATS_S).track_id is None
    twins = _log({1: RIDER, 2: RIDER.copy()})
    assert answer_of(PHONE, twins, int(START_S * 1e9), BEATS_S).track_id is None
    # The right rhythm at another reaction time than the phone's is not the rider's answer.
    late = _log({1: _arm_speed(T_S, START_S + LAG_S + 1.5 + BEATS_S)})
    assert answer_of(PHONE, late, int(START_S * 1e9), BEATS_S).track_id is None
