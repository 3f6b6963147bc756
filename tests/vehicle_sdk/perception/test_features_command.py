import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from vehicle_sdk.__main__ import main
from vehicle_sdk.features import read_feature_cache
from vehicle_sdk.perception.recording import Scene, write_frames_csv, write_keypoints, write_mot_detections, write_scene
from vehicle_sdk.perception.sources import VideoFileSource
from vehicle_sdk.perception.types import Detections

from .conftest import moving_block_frames

T0_NS = 1_760_000_000_000_000_000


def _write_recording(folder: Path, frames: list[np.ndarray]) -> None:
    height, width = frames[0].shape[:2]
    write_scene(folder, Scene(30.0, width, height))
    write_frames_csv(folder / "frames.csv", T0_NS + np.arange(len(frames)) * 33_333_333)
    (folder / "frames").mkdir()
    for i, image in enumerate(frames):
        cv2.imwrite(str(folder / "frames" / f"{i:06d}.png"), image)


def test_a_recording_with_detections_and_keypoints_uses_them(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    frames, boxes = moving_block_frames(14, velocity_px=(2, 0))
    folder = tmp_path / "scene_a"
    _write_recording(folder, frames)
    tracked = {}
    for i, box in enumerate(boxes):
        cx = (box[0] + box[2]) / 2
        tracked[i] = Detections(box[None], [1.0], [42]).with_shoulders([[[cx + 12, box[1] + 25, 0.9], [cx - 12, box[1] + 25, 0.9]]])
    write_mot_detections(folder / "detections.txt", tracked)
    write_keypoints(folder / "keypoints.csv", tracked)
    assert main(["features", str(folder), "--window", "10", "--stride", "2", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["detector"] == "recorded" and summary["tracker"] == "recorded" and summary["shoulders"] == "keep"
    cache = read_feature_cache(folder / "features.npz")
    assert [w.start_frame for w in cache.windows] == [0, 2, 4]
    window = cache.windows[0]
    assert window.track_id == 42 and window.v.shape[1:] == (10, 2) and len(window.v) >= 8
    np.testing.assert_allclose(window.b, np.tile([150, 60], (10, 1)), rtol=1e-4)  # working size = frame size
    np.testing.assert_allclose(window.k[:, [0, 2]], np.tile([12, -12], (10, 1)), atol=1e-3)
    assert cache.meta["source_size_px"] == [691, 389] and cache.log.frame_utc_ns[0] == T0_NS



def test_the_working_size_sets_the_pixels_of_every_feature(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    frames, boxes = moving_block_frames(8, velocity_px=(2, 0))
    folder = tmp_path / "scene_w"
    _write_recording(folder, frames)
    write_mot_detections(folder / "detections.txt", {i: Detections(b[None], [1.0], [7]) for i, b in enumerate(boxes)})
    assert main(["features", str(folder), "--window", "5", "--quiet", "--shoulders", "keep",
                 "--working-size", "1382x778"]) == 0
    cache = read_feature_cache(folder / "features.npz")
    assert cache.log.size_px == (1382, 778) and cache.meta["source_size_px"] == [691, 389]
    assert cache.meta["stages"]["working_size"] == "1382x778"
    np.testing.assert_allclose(cache.windows[0].b, np.tile([300, 120], (5, 1)), rtol=1e-3)  # boxes twice as large
    capsys.readouterr()
    for bad in ("1280", "12x720", "wide"):
        with pytest.raises(SystemExit):
            main(["features", str(folder), "--working-size", bad, "--quiet"])
        assert "--working-size" in capsys.readouterr().err

def test_untracked_recorded_detections_go_through_bytetrack(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    frames, boxes = moving_block_frames(8)
    folder = tmp_path / "scene_b"
    _write_recording(folder, frames)
    write_mot_detections(folder / "detections.txt", {i: Detections(b[None], [0.9]) for i, b in enumerate(boxes)})
    out = tmp_path / "caches"
    out.mkdir()
    assert main(["features", str(folder), "--out", str(out), "--window", "5", "--quiet", "--shoulders", "keep"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["tracker"] == "bytetrack" and summary["out"] == str(out / "scene_b.npz")
    assert set(read_feature_cache(out / "scene_b.npz").log.track_id.tolist()) == {0}


@pytest.mark.slow
@pytest.mark.parametrize(("arguments", "tracker"), [(["--tracker", "botsort"], "botsort+features"),
                                                   (["--tracker-camera-motion", "flow"], "bytetrack+flow")])
def test_botsort_or_a_compensating_bytetrack_relinks_recorded_ids(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                                   arguments: list[str], tracker: str) -> None:
    frames, boxes = moving_block_frames(8)
    folder = tmp_path / "scene_c"
    _write_recording(folder, frames)
    write_mot_detections(folder / "detections.txt", {i: Detections(b[None], [0.9], [42]) for i, b in enumerate(boxes)})
    extra = arguments if "--tracker" in arguments else ["--tracker", "bytetrack", *arguments]
    assert main(["features", str(folder), "--window", "5", "--quiet", "--shoulders", "keep", *extra]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["tracker"] == tracker
    assert set(read_feature_cache(folder / "features.npz").log.track_id.tolist()) == {0}


def test_a_real_recording_without_detections_runs_the_sdks_own_models(tmp_path: Path, real_clip: Path) -> None:
    with VideoFileSource(real_clip) as source:
        frames = [f.image_bgr for f in source]
    folder = tmp_path / "walkers"
    _write_recording(folder, frames)
    assert main(["features", str(folder), "--window", "20", "--stride", "5", "--quiet"]) == 0
    cache = read_feature_cache(folder / "features.npz")
    assert cache.meta["stages"] == {"detector": "movenet", "tracker": "bytetrack", "shoulders": "blazepose",
                                   "camera_motion": "none", "working_size": "691x389", "flow_preset": "ultrafast",
                                   "flow_scale": "1"}
    assert len(cache.windows) >= 2
    assert any((w.k != 0).any() and len(w.v) > 0 for w in cache.windows)


def test_a_video_file_needs_out_and_bad_sources_fail_cleanly(tmp_path: Path, real_clip: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["features", str(real_clip), "--quiet"]) == 2
    assert main(["features", str(tmp_path / "missing"), "--quiet"]) == 2
    (tmp_path / "empty").mkdir()
    assert main(["features", str(tmp_path / "empty"), "--quiet"]) == 2
    assert "features:" in capsys.readouterr().err
    assert main(["features", str(real_clip), "--out", str(tmp_path / "c.npz"), "--max-frames", "6", "--window", "4",
                 "--quiet", "--detect-every", "3"]) == 0
    assert read_feature_cache(tmp_path / "c.npz").log.frame_count == 6
