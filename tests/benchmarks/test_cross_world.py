"""benchmarks/cross_world.py: a union of worlds is one data set whose split names every scene as WORLD/scene."""

from __future__ import annotations

import json

from training.dataset import recording_folders, scene_split

from .scripts import benchmark

cross_world = benchmark("cross_world")


def _world(root: Path, splits: dict[str, list[str]]) -> Path:
    for names in splits.values():
        for name in names:
            (root / name).mkdir(parents=True)
            (root / name / "scene.json").write_text("{}")
    (root / "splits.json").write_text(json.dumps(splits))
    return root


def test_a_union_of_worlds_keeps_each_worlds_split(tmp_path: Path) -> None:
    studio = _world(tmp_path / "studio", {"train": ["train_0"], "val": ["val_0"], "test": ["test_0"]})
    street = _world(tmp_path / "street", {"train": ["train_0", "train_1"], "val": [], "test": ["test_0"]})
    union = cross_world.union_root(tmp_path / "union", {"studio": studio, "street": street})
    assert scene_split(union) == {"train": ["studio/train_0", "street/train_0", "street/train_1"],
                                  "val": ["studio/val_0"], "test": ["studio/test_0", "street/test_0"]}
    assert "street/train_1" in recording_folders(union)
    assert cross_world.union_root(tmp_path / "alone", {"studio": studio}) == studio
