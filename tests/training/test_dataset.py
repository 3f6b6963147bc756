import json

import numpy as np
import pytest
from vehicle_sdk.features import FeatureOptions, write_feature_cache

from training.config import WindowConfig
from training import dataset
from training.dataset import DatasetError, load_split, scene_split


def _simulator_layout(root, write_recording):
    names = {"train": ["train/scene_00000", "train/scene_00001"], "validation": ["validation/scene_00000"], "test": ["test/scene_00000"]}
    for index, scene in enumerate(sum(names.values(), [])):
        folder, log = write_recording(root / scene, frames=200, phase=index)
        write_feature_cache(folder / "features.npz", log, FeatureOptions())
    (root / "manifest.json").write_text(json.dumps({"simulated": True, "splits": names}))
    return names


def test_simulator_manifest_fixes_the_split_and_caches_sit_in_the_folders(tmp_path, write_recording):
    names = _simulator_layout(tmp_path / "sim", write_recording)
    split = scene_split(tmp_path / "sim")
    assert split == {"train": names["train"], "val": names["validation"], "test": names["test"]}
    windows, counts = load_split(tmp_path / "sim", split["train"], None, tmp_path / "cache", WindowConfig(), progress=False)
    assert set(windows.window_scene) == set(names["train"])
    assert counts.windows == 2 * 3 and counts.pairs["sample"] == 2 * counts.windows
    again, again_counts = load_split(tmp_path / "sim", split["train"], None, tmp_path / "cache", WindowConfig(), progress=False)
    np.testing.assert_array_equal(again.imu, windows.imu)
    assert again_counts.to_json() == counts.to_json()
    assert len(list((tmp_path / "cache").glob("windows-*.npz"))) == 1


def test_a_window_set_cached_by_other_window_code_is_built_again(tmp_path, write_recording, monkeypatch):
    names = _simulator_layout(tmp_path / "sim", write_recording)
    load_split(tmp_path / "sim", names["train"], None, tmp_path / "cache", WindowConfig(), progress=False)
    monkeypatch.setattr(dataset, "window_code_digest", lambda: "other code")
    load_split(tmp_path / "sim", names["train"], None, tmp_path / "cache", WindowConfig(), progress=False)
    assert len(list((tmp_path / "cache").glob("windows-*.npz"))) == 2


def test_a_missing_feature_cache_says_how_to_make_it(tmp_path, write_recording):
    write_recording(tmp_path / "sim" / "scene-a", frames=200)
    with pytest.raises(DatasetError, match="python -m vehicle_sdk features"):
        load_split(tmp_path / "sim", ["scene-a"], None, tmp_path / "cache", progress=False)


def test_without_a_named_split_scenes_are_shuffled_apart(tmp_path, write_recording):
    for index in range(10):
        (tmp_path / f"scene-{index}").mkdir()
        (tmp_path / f"scene-{index}" / "scene.json").write_text("{}")
    split = scene_split(tmp_path)
    assert sorted(sum(split.values(), [])) == sorted(f"scene-{i}" for i in range(10))
    assert (len(split["train"]), len(split["val"]), len(split["test"])) == (7, 1, 2)
    assert scene_split(tmp_path) == split


def test_a_scene_the_front_end_cannot_read_is_reported_and_counted(tmp_path, write_recording):
    from training.dataset import compute_features

    write_recording(tmp_path / "sim" / "broken", frames=200)  # no frames.csv, no video
    folder, log = write_recording(tmp_path / "sim" / "good", frames=200)
    write_feature_cache(folder / "features.npz", log, FeatureOptions())
    failures = compute_features(tmp_path / "sim", ["broken", "good"], None, progress=False)
    assert list(failures) == ["broken"] and failures["broken"]
    windows, counts = load_split(tmp_path / "sim", ["broken", "good"], None, tmp_path / "cache", progress=False, allow_missing=True)
    assert counts.pairs["scenes_without_features"] == 1
    assert set(windows.window_scene) == {"good"}


def test_a_cache_made_by_another_front_end_is_stale(tmp_path, write_recording):
    from training.dataset import cache_fits

    folder, log = write_recording(tmp_path / "sim" / "scene", frames=200)
    path = folder / "features.npz"
    asked = {"tracker": "bytetrack", "camera_motion": "subtract-background", "detector": "auto"}
    assert not cache_fits(path, asked)  # none yet
    write_feature_cache(path, log, FeatureOptions())
    assert cache_fits(path, asked)  # says nothing of how it was made: taken as it is
    stages = {"detector": "recorded", "tracker": "bytetrack", "shoulders": "keep", "camera_motion": "none"}
    write_feature_cache(path, log, FeatureOptions(), meta={"stages": stages})
    assert not cache_fits(path, asked)
    assert cache_fits(path, {**asked, "camera_motion": "none"})
    assert cache_fits(path, {"tracker": "auto", "camera_motion": "none", "detector": "recorded"})
    assert not cache_fits(path, {**asked, "camera_motion": "none", "detector": "movenet"})
    path.write_bytes(b"not a cache")
    assert not cache_fits(path, {**asked, "camera_motion": "none"})
