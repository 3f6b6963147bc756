import json

import numpy as np
import pytest
from shared_proto.imu.pipeline import process_csv
from vehicle_sdk.gesture import MAX_LAG_S, rhythm_fit
from vehicle_sdk.show_requests_file import read_show_requests

from training.sim.gestures import GestureAnswer, ShowRequestPlan, bystander_answer, plan_request, rider_answer
from training.sim.scene import SceneOptions, simulate_scene


def test_each_beat_is_one_raise_peaking_at_its_time_and_a_wave_stays_in_its_span():
    answer = GestureAnswer("answers", beats_s=(1.0, 2.5), raise_s=0.8, amplitude=0.9)
    t_s = np.array([0.0, 0.6, 1.0, 1.4, 2.5, 4.0])
    assert answer.raise_weight(t_s) == pytest.approx([0.0, 0.0, 0.9, 0.0, 0.9, 0.0], abs=1e-9)
    wave = GestureAnswer("waves", amplitude=1.0, wave_hz=2.0, wave_span_s=(1.0, 3.0))
    weight = wave.raise_weight(np.linspace(0.0, 4.0, 401))
    assert weight[:100].max() == 0.0 and weight[301:].max() == 0.0 and weight[100:300].max() == pytest.approx(1.0)


def test_riders_answer_after_a_reaction_partly_late_or_not_at_all():
    rng = np.random.default_rng(0)
    request = ShowRequestPlan(2.0, (0.0, 0.9, 2.2))
    for _ in range(20):
        answered = rider_answer(rng, request, "answers")
        lag_s = answered.beats_s[0] - request.start_s
        assert len(answered.beats_s) == 3 and 0.5 - 0.3 < lag_s < 3.0 + 0.3
        assert len(rider_answer(rng, request, "partly").beats_s) == 2
        assert rider_answer(rng, request, "late").beats_s[0] - request.start_s > MAX_LAG_S
    assert rider_answer(rng, request, "none").beats_s == ()
    other = bystander_answer(rng, 20.0, "answers_another")
    assert other.kind == "answers_another" and 3 <= len(other.beats_s) <= 4
    with pytest.raises(ValueError):
        plan_request(rng, 6.0)


@pytest.fixture(scope="module")
def standing_scenes(tmp_path_factory):
    """Two short standing scenes: the rider answers in one and not in the other."""
    out = {}
    for kind in ("answers", "none"):
        folder = tmp_path_factory.mktemp(f"standing_{kind}")
        simulate_scene(SceneOptions(seed=7, people=3, seconds=14.0, standing=True, rider_answer=kind), folder)
        out[kind] = folder
    return out


def _fit(folder, device, request):
    series = process_csv(folder / "imu" / f"{device}.csv")
    start_s = (request.start_utc_ns - int(series.utc_ns()[0])) / 1e9
    return rhythm_fit(series.acceleration_mps2, 1e9 / series.period_ns, np.array(request.beats_ms) / 1000.0, start_s)


def test_a_standing_scene_records_the_request_and_the_riders_phone_follows_it_only_when_they_answer(standing_scenes):
    for kind, folder in standing_scenes.items():
        truth = json.loads((folder / "truth.json").read_text())
        (request,) = read_show_requests(folder)
        assert all(person["behaviour"] == "stand" and "gesture" in person for person in truth["people"])
        rider = next(p for p in truth["people"] if p["device"] == request.device)
        assert rider["gesture"]["kind"] == kind and rider["placements"] == [{"start_s": 0.0, "placement": "front"}]
        fit = _fit(folder, request.device, request)
        if kind == "answers":
            start_s = (request.start_utc_ns - truth["simulation"]["start_utc_ns"]) / 1e9
            assert fit.matches and fit.lag_s == pytest.approx(rider["gesture"]["beats_s"][0] - start_s, abs=0.3)
        else:
            assert not fit.matches


def test_the_answering_riders_right_hand_rises_to_the_head_on_each_beat_and_the_phone_with_it():
    from training.sim.camera import random_camera
    from training.sim.cast import cast_standing
    from training.sim.skeleton import J

    rng = np.random.default_rng(4)
    t_s = np.arange(0, 12.0, 1 / 300.0)
    request = ShowRequestPlan(2.0, (0.0, 1.1, 2.0))
    cast, rider = cast_standing(rng, random_camera(rng, (640, 360)), t_s, 3, request, rider_kind="answers")
    person = cast[rider]
    joints = person.pose.joints_m
    before = 300  # 1 s: before the request, the phone is held in front of the chest
    assert joints[before, J["r_hand"], 2] < joints[before, J["r_shoulder"], 2]
    for peak_s in person.gesture.beats_s:
        peak = int(round(peak_s * 300))
        # Raised 60-100 % of the way to above the head: at least a third of a metre, past the shoulder.
        assert joints[peak, J["r_hand"], 2] - joints[before, J["r_hand"], 2] > 0.3
        assert joints[peak, J["r_hand"], 2] > joints[peak, J["r_shoulder"], 2]
        assert np.linalg.norm(person.phone.position_m[peak] - joints[peak, J["r_hand"]]) < 0.01
