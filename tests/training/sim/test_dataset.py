import json

import pytest
from training.dataset import scene_split

from training.sim.dataset import DatasetOptions, make_dataset, scene_seed

OPTIONS = DatasetOptions(seed=3, train=2, validation=1, test=1, seconds=1.0)


def test_dataset_is_split_by_scene_with_a_manifest(tmp_path) -> None:
    manifest = make_dataset(OPTIONS, tmp_path, progress=False)
    assert manifest["simulated"] is True and len(manifest["scenes"]) == 4
    splits = json.loads((tmp_path / "splits.json").read_text())
    assert splits == {"train": ["train_00000", "train_00001"], "val": ["val_00000"], "test": ["test_00000"]}
    assert scene_split(tmp_path) == splits
    assert all(scene["timings_s"]["render"] > 0 for scene in manifest["scenes"])
    assert len({scene_seed(3, split, 0) for split in ("train", "val", "test")}) == 3


@pytest.mark.slow
def test_worker_count_does_not_change_the_scenes(tmp_path) -> None:
    one = make_dataset(OPTIONS, tmp_path / "one", progress=False)
    two = make_dataset(DatasetOptions(**{**OPTIONS.__dict__, "workers": 2}), tmp_path / "two", progress=False)
    assert [s["seed"] for s in one["scenes"]] == [s["seed"] for s in two["scenes"]]
    for scene in one["scenes"]:
        name = scene["folder"]
        for file in ("detections.txt", "imu/phone0.csv", "truth.json"):
            if (tmp_path / "one" / name / file).is_file():
                assert (tmp_path / "one" / name / file).read_bytes() == (tmp_path / "two" / name / file).read_bytes()


def test_a_rerun_keeps_finished_scenes_and_makes_the_missing_ones(tmp_path) -> None:
    make_dataset(OPTIONS, tmp_path, progress=False)
    kept = (tmp_path / "train_00000" / "video.mp4").stat().st_mtime_ns
    (tmp_path / "val_00000" / "truth.json").unlink()
    manifest = make_dataset(OPTIONS, tmp_path, progress=False)
    resumed = {s["folder"]: s.get("resumed", False) for s in manifest["scenes"]}
    assert resumed == {"train_00000": True, "train_00001": True, "val_00000": False, "test_00000": True}
    assert (tmp_path / "train_00000" / "video.mp4").stat().st_mtime_ns == kept
    assert (tmp_path / "val_00000" / "truth.json").is_file()


def test_a_street_world_scene_names_its_identity_boxes(tmp_path) -> None:
    manifest = make_dataset(DatasetOptions(seed=4, train=1, validation=0, test=0, seconds=1.0, world="street"), tmp_path,
                            progress=False)
    assert manifest["world"] == "street"
    truth = json.loads((tmp_path / "train_00000" / "truth.json").read_text())
    assert truth["identity_boxes"] == "truth_boxes.txt" and truth["simulation"]["world"] == "street"
    assert all(int(row.split(",")[1]) == -1 for row in (tmp_path / "train_00000" / "detections.txt").read_text().split())
