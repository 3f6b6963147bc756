import json

from training.dataset import scene_split

from training.sim.dataset import DatasetOptions, make_dataset, scene_seed


def test_dataset_is_split_by_scene_with_manifest_and_deterministic(tmp_path) -> None:
    options = DatasetOptions(seed=3, train=2, validation=1, test=1, seconds=1.0)
    manifest = make_dataset(options, tmp_path / "a", progress=False)
    assert manifest["simulated"] is True
    splits = json.loads((tmp_path / "a" / "splits.json").read_text())
    assert splits == {"train": ["train_00000", "train_00001"], "val": ["val_00000"], "test": ["test_00000"]}
    assert scene_split(tmp_path / "a") == splits
    again = make_dataset(DatasetOptions(seed=3, train=2, validation=1, test=1, seconds=1.0, workers=2), tmp_path / "b",
                         progress=False)
    for scene in manifest["scenes"]:
        name = scene["folder"]
        assert (tmp_path / "a" / name / "detections.txt").read_bytes() == (tmp_path / "b" / name / "detections.txt").read_bytes()
    assert [s["seed"] for s in again["scenes"]] == [s["seed"] for s in manifest["scenes"]]
    assert len({scene_seed(3, split, 0) for split in ("train", "val", "test")}) == 3
