import json
import shutil
import subprocess
import sys

import pytest

from vehicle_sdk.__main__ import main
from vehicle_sdk.engine import read_calibration
from vehicle_sdk.results_file import read_results

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A simulated 6.5 s recording of two people with phones (training.sim)."""
    out = tmp_path_factory.mktemp("locate") / "scene"
    subprocess.run([sys.executable, "-m", "training.sim", "scene", "--seed", "5", "--people", "2", "--seconds", "6.5",
                    "--out", str(out)], check=True, capture_output=True)
    return out


def _check_lines(results, devices, windows):
    assert {r.device for r in results} == devices
    assert [r.window_start_frame for r in results] == sorted(20 * w for w in range(windows) for _ in devices)
    for result in results:
        assert result.window_end_frame == result.window_start_frame + 149
        if result.track_id is not None and result.box_px is not None:
            assert len(result.box_px) == 4


def test_locate_with_recorded_detections_then_evaluate_and_calibrate(scene, tiny_models, capsys):
    out = scene / "results.jsonl"
    assert main(["locate", str(scene), "--models", str(tiny_models), "--out", str(out), "--quiet"]) == 0
    devices = {p.stem for p in (scene / "imu").glob("*.csv")}
    frames = sum(1 for _ in open(scene / "frames.csv")) - 1
    results = read_results(out)
    _check_lines(results, devices, (frames - 150) // 20 + 1)
    assert any(r.distances for r in results)
    capsys.readouterr()
    assert main(["evaluate", str(scene), "--json", "--fit-calibration", str(tiny_models)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["folders"] == 1 and "coverage" in summary and "false_match_rate_when_absent" in summary
    assert read_calibration(tiny_models) is not None


def test_a_calibration_on_fused_results_makes_locate_fuse_by_default(scene, tiny_models, tmp_path, capsys):
    models = tmp_path / "fusing-models"
    shutil.copytree(tiny_models, models)
    out = scene / "fused.jsonl"
    assert main(["locate", str(scene), "--models", str(models), "--out", str(out), "--quiet", "--fusion", "physics"]) == 0
    fused = read_results(out)
    assert any(r.learned_distances for r in fused)
    assert all(set(r.learned_distances) == set(r.physics_distances) == set(r.distances) for r in fused if r.learned_distances)
    capsys.readouterr()
    assert main(["evaluate", str(scene), "--results", out.name, "--json", "--fit-calibration", str(models)]) == 0
    calibration = read_calibration(models)
    assert calibration.fusion is not None and calibration.fusion.prior_distances > 0
    assert json.loads(capsys.readouterr().out)["calibration"]["fusion"]["learned_spread"] > 0
    again = tmp_path / "again.jsonl"
    assert main(["locate", str(scene), "--models", str(models), "--out", str(again), "--quiet"]) == 0
    assert any(r.learned_distances for r in read_results(again))
    alone = tmp_path / "alone.jsonl"
    capsys.readouterr()
    # Evidence fitted on fused distances is never applied to the encoders' own: without the fusion, uncalibrated.
    with pytest.warns(UserWarning, match="uncalibrated"):
        assert main(["locate", str(scene), "--models", str(models), "--out", str(alone), "--quiet",
                     "--fusion", "none"]) == 0
    assert "uncalibrated" in capsys.readouterr().err
    assert not any(r.learned_distances for r in read_results(alone))
    # One calibration is never fitted on fused and unfused lines together.
    other = tmp_path / "other-scene"
    shutil.copytree(scene, other)
    (other / out.name).write_text(alone.read_text())
    assert main(["evaluate", str(scene), str(other), "--results", out.name, "--fit-calibration", str(models)]) == 2
    assert "fused and some are not" in capsys.readouterr().err


def test_locate_without_detections_runs_the_sdks_own_front_end(scene, tiny_models, tmp_path):
    bare = tmp_path / "bare"
    shutil.copytree(scene, bare, ignore=shutil.ignore_patterns("detections.txt", "keypoints.csv", "results.jsonl"))
    assert main(["locate", str(bare), "--models", str(tiny_models), "--quiet"]) == 0
    results = read_results(bare / "results.jsonl")
    assert {r.device for r in results} == {p.stem for p in (bare / "imu").glob("*.csv")}


def test_locate_says_plainly_when_there_are_no_models(scene, tmp_path, capsys):
    assert main(["locate", str(scene), "--models", str(tmp_path / "empty"), "--quiet"]) == 2
    assert "model_card.json" in capsys.readouterr().err


def test_an_unreadable_phone_file_costs_only_its_own_windows(scene, tiny_models, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(scene, copy, ignore=shutil.ignore_patterns("results.jsonl"))
    (copy / "imu" / "broken.csv").write_text("not,a,recording\n1,2,3\n")
    assert main(["locate", str(copy), "--models", str(tiny_models), "--quiet"]) == 0
    results = read_results(copy / "results.jsonl")
    broken = [r for r in results if r.device == "broken"]
    assert broken and all(r.decision.value == "uncertain" and not r.distances for r in broken)
    assert any(r.distances for r in results if r.device != "broken")


def test_an_engine_reused_across_recordings_starts_each_from_no_evidence(scene, tiny_models):
    from vehicle_sdk.encoders import Encoders
    from vehicle_sdk.engine import EngineOptions, MatchEngine
    from vehicle_sdk.features import read_feature_cache
    from vehicle_sdk.locate import locate
    from vehicle_sdk.perception.recording import Recording

    recording = Recording.open(scene)
    encoders = Encoders.load(tiny_models)
    engine = MatchEngine(encoders, EngineOptions.from_card(encoders.card))
    assert main(["features", str(scene), "--quiet"]) == 0
    log = read_feature_cache(scene / "features.npz").log
    first = locate(recording, log, engine)
    assert locate(recording, log, engine) == first


def test_locate_replays_the_recorded_show_request_and_matches_the_person_who_answered(tmp_path, tiny_models):
    """A standing scene whose rider answers the vehicle's request: the first window that ends once the answer
    time is over is a match for the rider (the tiny encoders alone never match here); without requests.jsonl it
    is not."""
    from shared_proto.imu.pipeline import process_csv

    from vehicle_sdk.show_answer import answer_end_utc_ns
    from vehicle_sdk.show_requests_file import read_show_requests

    scene = tmp_path / "standing"
    subprocess.run([sys.executable, "-m", "training.sim", "scene", "--seed", "7", "--people", "3", "--seconds", "14",
                    "--standing", "--rider-answer", "answers", "--out", str(scene)], check=True, capture_output=True)
    (request,) = read_show_requests(scene)
    carrier = json.loads((scene / "truth.json").read_text())["carriers"][request.device]
    frames_utc_ns = [int(line.split(",")[1]) for line in (scene / "frames.csv").read_text().splitlines()[1:]]
    end_utc_ns = answer_end_utc_ns(request.start_utc_ns, [b / 1000 for b in request.beats_ms])
    assert process_csv(scene / "imu" / f"{request.device}.csv").end_utc_ns >= end_utc_ns
    first_after = min(s for s in range(0, len(frames_utc_ns) - 149, 20) if frames_utc_ns[s + 149] >= end_utc_ns)

    def rider_lines():
        assert main(["locate", str(scene), "--models", str(tiny_models), "--out", str(tmp_path / "r.jsonl"),
                     "--quiet"]) == 0
        return {r.window_start_frame: r for r in read_results(tmp_path / "r.jsonl") if r.device == request.device}

    answered = rider_lines()
    assert answered[first_after].decision.value == "match" and answered[first_after].track_id == carrier
    assert all(r.decision.value != "match" for start, r in answered.items() if start != first_after)
    (scene / "requests.jsonl").unlink()
    assert rider_lines()[first_after].decision.value != "match"
