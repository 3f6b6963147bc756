import json

import cv2
import numpy as np
from shared_proto.imu.pipeline import process_csv
from shared_proto.imu.recording import read_recording_csv
from vehicle_sdk.perception.recording import Recording

from training.sim.scene import SceneOptions, SceneSummary, simulate_scene


def test_folder_is_a_recording_the_vehicle_sdk_reads(tiny_scene: SceneSummary) -> None:
    recording = Recording.open(tiny_scene.folder)
    assert recording.frame_count == 90
    assert (recording.scene.width_px, recording.scene.height_px) == (690, 388)
    assert not recording.rejected_rows
    assert np.all(np.diff(recording.frame_utc_ns) > 0)
    assert recording.detections is not None and recording.has_keypoints
    frames = list(recording.frames())
    assert len(frames) == 90
    assert frames[0].image_bgr.shape == (388, 690, 3)
    moving = np.mean([cv2.absdiff(a.image_bgr, b.image_bgr).mean() for a, b in zip(frames[:-1:10], frames[1::10])])
    assert moving > 0.5


def test_every_phone_log_goes_through_the_phone_sdk(tiny_scene: SceneSummary) -> None:
    assert tiny_scene.devices == ["phone0", "phone1", "phone2"]
    for device in tiny_scene.devices:
        raw = read_recording_csv(tiny_scene.folder / "imu" / f"{device}.csv")
        assert raw.malformed_rows == 0 and raw.gravity_g is not None and raw.attitude_wxyz is not None
        series = process_csv(tiny_scene.folder / "imu" / f"{device}.csv")
        assert len(series.gap) > 200
        assert np.isfinite(series.acceleration_mps2).all()


def test_truth_names_carriers_by_their_detection_ids(tiny_scene: SceneSummary) -> None:
    truth = json.loads((tiny_scene.folder / "truth.json").read_text())
    recording = Recording.open(tiny_scene.folder)
    seen_ids = {int(i) for d in recording.detections.values() for i in d.track_id}
    assert truth["simulation"]["simulated"] is True
    assert set(truth["carriers"]) <= set(tiny_scene.devices)
    for device, track in truth["carriers"].items():
        assert track in seen_ids
        assert any(span["id"] == track for span in truth["carrier_tracks"][device])
    assert [p["device"] for p in truth["people"]] == tiny_scene.devices


def test_same_seed_same_folder(tmp_path, tiny_scene: SceneSummary) -> None:
    again = simulate_scene(SceneOptions(seed=5, people=3, seconds=3.0, phone_probability=1.0), tmp_path / "again")
    for name in ["detections.txt", "keypoints.csv", "frames.csv", "imu/phone0.csv", "truth.json"]:
        assert (again.folder / name).read_bytes() == (tiny_scene.folder / name).read_bytes(), name
