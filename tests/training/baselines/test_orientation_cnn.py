"""Baseline 5 (small CNN from scratch on crop pairs): crops from a real folder of PNG frames."""

import numpy as np
import torch
from vehicle_sdk.features import FeatureOptions, write_feature_cache

from training.baselines.orientation_cnn import (
    CROP_HEIGHT_PX,
    CROP_WIDTH_PX,
    PairNet,
    load_scene_crops,
    train_orientation,
)
from training.windows import WindowSet

FRAMES = 40


def test_crops_follow_the_boxes_and_are_cached(tmp_path, write_recording):
    folder, log = write_recording(tmp_path / "scene", frames=FRAMES, video_scale=1.0)
    cache = write_feature_cache(tmp_path / "scene.npz", log, FeatureOptions(window_frames=30, stride_frames=10))
    crops = load_scene_crops(folder, tmp_path / "scene.npz", tmp_path / "crops")
    assert crops.crops.shape == (len(cache.log.track_frame), CROP_HEIGHT_PX, CROP_WIDTH_PX)
    assert crops.crops.mean() > 150  # the crop is the bright box, not the background
    assert (tmp_path / "crops" / "scene.crops.npz").is_file()
    assert crops.pair(1, 0).shape == (2, CROP_HEIGHT_PX, CROP_WIDTH_PX)
    assert crops.pair(1, FRAMES - 1) is None


def test_pair_net_regresses_rotation_rate():
    assert PairNet()(torch.zeros(4, 2, CROP_HEIGHT_PX, CROP_WIDTH_PX)).shape == (4, 3)


def test_distances_rank_every_candidate(tmp_path, write_recording, tiny):
    from training.segments import recording_windows

    folder, log = write_recording(tmp_path / "scene", frames=FRAMES, video_scale=0.5)
    write_feature_cache(tmp_path / "scene.npz", log, FeatureOptions(window_frames=30, stride_frames=10))
    windows_list, _ = recording_windows(folder, log, tiny)
    windows = WindowSet.from_windows(windows_list, tiny)
    crops = {"scene": load_scene_crops(folder, tmp_path / "scene.npz", tmp_path / "crops")}
    baseline = train_orientation(windows, crops, pairs=64, epochs=1, progress=False)
    distances = baseline.distances(windows)
    assert [len(d) for d in distances] == [2] * windows.sample_count
    assert all(np.all((d >= 0) & (d <= 2)) for d in distances)
