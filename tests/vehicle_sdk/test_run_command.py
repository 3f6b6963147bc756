"""The live command against a real phone process over Zenoh gives the offline command's distances."""

import json
import subprocess
import sys

import pytest
from shared_proto.booking import BookingKey

from vehicle_sdk.__main__ import main
from vehicle_sdk.results_file import read_results

pytestmark = pytest.mark.slow

BOOKING_KEY = BookingKey.generate("booking-1").public_text
# A simulated two-person scene in which the committed models say "match" early (found by trying seeds).
FINAL_MATCH_SEED = 11


def test_live_run_with_a_replayed_phone_matches_locate(tmp_path, tiny_models, simulate_scene, vehicle_keygen,
                                                      loopback_endpoint, booked_rider):
    """The ride is booked after the vehicle started: it appears in the rides file, the vehicle follows it, the
    phone (waiting for the vehicle's presence on the ride) streams, and the live distances equal locate's."""
    scene = simulate_scene(tmp_path / "scene", seed=4, seconds=7)
    device = sorted(p.stem for p in (scene / "imu").glob("*.csv"))[0]
    keys = tmp_path / "vehicle.keys"
    vehicle_key = vehicle_keygen(keys, "live-test")
    booking_key, rider = booked_rider("ride-live", "live-test")
    endpoint = loopback_endpoint
    live_results = tmp_path / "live.jsonl"
    rides = tmp_path / "rides.txt"
    rides.write_text("# no ride booked yet\n")
    vehicle = subprocess.Popen(
        [sys.executable, "-m", "vehicle_sdk", "run", "--keys", str(keys), "--booking-key", booking_key,
         "--rides-file", str(rides), "--rides-poll-s", "0.2", "--listen", endpoint,
         "--recording", str(scene), "--align-to", device, "--models", str(tiny_models),
         "--results-out", str(live_results), "--annotated-out", str(tmp_path / "live.mp4"), "--ask", "--ask-after-s", "0", "--ask-min-height-px", "0",
         "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in vehicle.stdout:
        if '"listening"' in line:
            break
    booked = tmp_path / "rides.txt.new"
    booked.write_text("ride-live\nnot a ride id\n")
    booked.replace(rides)
    phone = subprocess.run(
        [sys.executable, "-m", "phone_sdk", "replay", str(scene / "imu" / f"{device}.csv"), "--ride", "ride-live",
         "--vehicle-key", vehicle_key, *rider, "--connect", endpoint, "--wait-for-vehicle", "20", "--linger", "2",
         "--no-progress"], capture_output=True, text=True, timeout=90)
    out, err = vehicle.communicate(timeout=60)
    assert vehicle.returncode == 0, err
    assert phone.returncode == 0, phone.stderr
    events = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    decisions = [e for e in events if e["event"] == "decision"]
    assert decisions and all(e["published"] and isinstance(e["crossing"], bool) and isinstance(e["still_phone"], bool)
                             for e in decisions)
    # --ask, at once: the first window with people in view and no match asks the phone for a gesture, and no
    # other within the 10 s between two requests; the replayed phone does not answer.
    asked = [e["asked"] for e in decisions if e["asked"] is not None]
    assert len(asked) == 1 and asked[0]["because"] in ("no_match", "still_phone"), [e["decision"] for e in decisions]
    assert set(asked[0]) == {"sequence", "beats_ms", "start_utc_ns", "because"} and 3 <= len(asked[0]["beats_ms"]) <= 4
    assert all(e["answer"] is None or not e["answer"]["phone_followed"] for e in decisions)
    assert events[-1]["event"] == "done" and events[-1]["decisions"] == len(decisions)
    assert [e for e in events if e["event"] == "rides"] == [
        {"event": "rides", "followed": ["ride-live"], "unfollowed": [], "now": ["ride-live"],
         "invalid_lines": ["not a ride id"]}]

    assert main(["locate", str(scene), "--models", str(tiny_models), "--out", str(tmp_path / "offline.jsonl"),
                 "--quiet"]) == 0
    offline = {r.window_start_frame: r for r in read_results(tmp_path / "offline.jsonl") if r.device == device}
    live = read_results(live_results)
    assert [r.window_start_frame for r in live] == sorted(offline)
    compared = boxes = 0
    for result in live:
        expected = offline[result.window_start_frame]
        if not expected.distances:
            continue  # the offline phone file starts after this window; live, the replay may cover it
        compared += 1
        assert result.distances.keys() == expected.distances.keys()
        # Live, the phone's clock offset is estimated (within about a millisecond on a loaded machine), so its IMU
        # window may be resampled a fraction of a sample away from the recorded one: distances agree to 0.2 %.
        for track, distance in expected.distances.items():
            assert result.distances[track] == pytest.approx(distance, rel=2e-3, abs=1e-3)
        if result.track_id == expected.track_id and expected.box_px is not None:
            # Boxes are in the source's pixels live as offline (the recording's, not the front end's working size).
            boxes += 1
            assert result.box_px == pytest.approx(expected.box_px, abs=0.01)
    assert compared >= 1 and boxes >= 1


def test_run_needs_a_ride_or_a_rides_file(tmp_path, capsys) -> None:
    assert main(["run", "--keys", str(tmp_path / "vehicle.keys"), "--booking-key", BOOKING_KEY,
                 "--video", str(tmp_path / "v.mp4")]) == 2
    assert "--ride or --rides-file" in capsys.readouterr().err


def test_live_run_from_a_camera_stream_ends_cleanly_when_the_stream_does(tmp_path, tiny_models, simulate_scene,
                                                                         vehicle_keygen, loopback_endpoint):
    """``--camera`` with a stream URL (here a file, which OpenCV opens the same way): frames stamped by the
    host clock go through the front end; no phone holds a grant, so no decision, and the end of the stream
    ends the run with its summary."""
    scene = simulate_scene(tmp_path / "scene", seed=5)
    keys = tmp_path / "vehicle.keys"
    vehicle_keygen(keys, "camera-test")
    vehicle = subprocess.run(
        [sys.executable, "-m", "vehicle_sdk", "run", "--keys", str(keys), "--booking-key", BOOKING_KEY,
         "--ride", "ride-camera", "--listen", loopback_endpoint,
         "--camera", str(scene / "video.mp4"), "--models", str(tiny_models), "--quiet"],
        capture_output=True, text=True, timeout=120)
    assert vehicle.returncode == 0, vehicle.stderr
    events = [json.loads(line) for line in vehicle.stdout.splitlines() if line.startswith("{")]
    assert events[-1]["event"] == "done" and events[-1]["decisions"] == 0


def _one_error_line(result: subprocess.CompletedProcess) -> str:
    """The single stderr line of a ``run`` that refused to start (exit status 2, no traceback)."""
    assert result.returncode == 2, result.stderr
    [line] = result.stderr.splitlines()
    assert line.startswith("run: error: "), line
    return line


def test_run_with_a_bad_key_file_exits_2_in_one_line(tmp_path, vehicle_keygen) -> None:
    keys = tmp_path / "vehicle.keys"
    vehicle_keygen(keys, "vehicle-7")
    truncated = tmp_path / "truncated.keys"
    truncated.write_text(keys.read_text()[:60])
    truncated.chmod(0o600)
    keys.chmod(0o640)
    for path, reason in ((keys, f" has mode 0640, open to group or others; make it private with: chmod 600 {keys}"),
                         (truncated, ": not JSON, or cut short (")):
        result = subprocess.run([sys.executable, "-m", "vehicle_sdk", "run", "--keys", str(path), "--booking-key",
                                 BOOKING_KEY, "--ride", "r1", "--video", str(tmp_path / "v.mp4")],
                                capture_output=True, text=True, timeout=120)
        assert _one_error_line(result).startswith(f"run: error: key file {path}{reason}")


def test_run_with_a_bad_rides_file_exits_2_in_one_line(tmp_path, vehicle_keygen) -> None:
    keys = tmp_path / "vehicle.keys"
    vehicle_keygen(keys, "vehicle-7")
    not_text = tmp_path / "rides.bin"
    not_text.write_bytes(b"\xff\xfe ride-1\n")
    for rides, reason in ((tmp_path / "missing.txt", "No such file or directory"), (tmp_path, "Is a directory"),
                          (not_text, "not UTF-8 text")):
        result = subprocess.run([sys.executable, "-m", "vehicle_sdk", "run", "--keys", str(keys), "--booking-key",
                                 BOOKING_KEY, "--rides-file", str(rides), "--video", str(tmp_path / "v.mp4")],
                                capture_output=True, text=True, timeout=120)
        assert _one_error_line(result) == f"run: error: cannot read rides file {rides}: {reason}"


def test_the_first_match_ends_the_riders_data_on_the_vehicle(tmp_path, simulate_scene, vehicle_keygen,
                                                             loopback_endpoint, booked_rider):
    """``run`` marks a grant's first ``match`` final: ``--retain-after-match-s`` later the receiver deletes the
    rider's IMU (docs/receiver.md, "Retention"), the vehicle says so, and no decision about that phone follows."""
    scene = simulate_scene(tmp_path / "scene", seed=FINAL_MATCH_SEED, people=2, seconds=14)
    device = sorted(p.stem for p in (scene / "imu").glob("*.csv"))[0]
    keys = tmp_path / "vehicle.keys"
    vehicle_key = vehicle_keygen(keys, "final-test")
    booking_key, rider = booked_rider("ride-final", "final-test")
    vehicle = subprocess.Popen(
        [sys.executable, "-m", "vehicle_sdk", "run", "--keys", str(keys), "--booking-key", booking_key,
         "--ride", "ride-final", "--listen", loopback_endpoint, "--recording", str(scene), "--align-to", device,
         "--retain-after-match-s", "1", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    phone = subprocess.run(
        [sys.executable, "-m", "phone_sdk", "replay", str(scene / "imu" / f"{device}.csv"), "--ride", "ride-final",
         "--vehicle-key", vehicle_key, *rider, "--connect", loopback_endpoint, "--wait-for-vehicle", "30",
         "--linger", "2", "--no-progress"], capture_output=True, text=True, timeout=120)
    out, err = vehicle.communicate(timeout=90)
    assert vehicle.returncode == 0 and phone.returncode == 0, err + phone.stderr
    events = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    kinds = [(e["event"], e.get("decision"), e.get("reason")) for e in events]
    first_match = kinds.index(("decision", "match", None))
    deleted = kinds.index(("deleted", None, "rendezvous_complete"))
    assert first_match < deleted
    assert all(e["event"] != "decision" for e in events[deleted:])
