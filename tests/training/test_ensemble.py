"""Joining exported sets: files copied, checksums and accuracy in the card, what the vehicle then loads."""

import json
import shutil

import pytest

from vehicle_sdk.encoders import Encoders
from vehicle_sdk.ensemble import ENSEMBLE_FORMAT, EncoderEnsemble, combine_distances, load_models, read_models_card

from training.ensemble import build_ensemble, exported_distances, member_distances
from training.evaluation import score
from training.export import export

TRAINING = {"data": "synthetic unit-test windows", "simulated": True, "commit": "test"}


@pytest.fixture(scope="module")
def members(trained, tmp_path_factory):
    """The same checkpoint exported twice, under two folder names, and the test windows."""
    result, test_windows = trained
    root = tmp_path_factory.mktemp("exports")
    folders = [root / "first", root / "second"]
    for folder in folders:
        export(result.checkpoint, folder, test_windows, TRAINING)
    (folders[0] / "matching.json").write_text("{}")
    return folders, test_windows


def test_members_are_copied_and_the_card_names_every_file(members, tmp_path):
    folders, windows = members
    card = build_ensemble(folders, tmp_path / "models", windows, "the unit-test windows")
    assert read_models_card(tmp_path / "models") == card
    assert card["format"] == ENSEMBLE_FORMAT and card["members"] == ["first", "second"]
    assert len(card["files"]["sha256"]) == 8 and all(k.split("/")[0] in card["members"] for k in card["files"]["sha256"])
    assert not (tmp_path / "models" / "first" / "matching.json").exists()  # its distances are not the ensemble's
    assert card["training"]["simulated"] is True and card["accuracy"]["simulated"] is True


def test_the_card_records_the_combination_and_each_member(members, tmp_path):
    folders, windows = members
    card = build_ensemble(folders, tmp_path / "models", windows, "the unit-test windows")
    first = json.loads((folders[0] / "model_card.json").read_text())
    alone = member_distances(folders[0], first, windows, "int8")
    assert card["accuracy"]["members"]["first"]["int8"] == score(windows, alone).to_json()
    combined = [combine_distances([d, d]) for d in alone]
    assert card["accuracy"]["int8"] == score(windows, combined).to_json()
    assert abs(card["accuracy"]["int8"]["pooled"] - card["accuracy"]["fp32"]["pooled"]) <= 0.01


def test_a_models_folder_scores_as_the_vehicle_forms_its_distances(members, tmp_path):
    folders, windows = members
    build_ensemble(folders, tmp_path / "models", windows, "the unit-test windows")
    alone = member_distances(folders[0], json.loads((folders[0] / "model_card.json").read_text()), windows, "fp32")
    for one, joined, single in zip(alone, exported_distances(tmp_path / "models", windows, "fp32"),
                                   exported_distances(folders[0], windows, "fp32")):
        assert joined == pytest.approx(one) and single == pytest.approx(one)


def test_the_vehicle_loads_what_was_built(members, tmp_path):
    folders, windows = members
    build_ensemble(folders, tmp_path / "models", windows, "the unit-test windows")
    assert isinstance(load_models(tmp_path / "models"), EncoderEnsemble)
    assert isinstance(load_models(tmp_path / "models" / "first"), Encoders)


def test_members_already_in_place_are_not_copied_again(members, tmp_path):
    folders, windows = members
    destination = tmp_path / "models"
    for folder in folders:
        shutil.copytree(folder, destination / folder.name)
    build_ensemble([destination / f.name for f in folders], destination, windows, "the unit-test windows")
    assert read_models_card(destination)["members"] == ["first", "second"]


def test_one_member_same_names_or_other_windows_are_refused(members, tmp_path):
    folders, windows = members
    with pytest.raises(ValueError):
        build_ensemble(folders[:1], tmp_path / "one", windows, "x")
    with pytest.raises(ValueError):
        build_ensemble([folders[0], folders[0]], tmp_path / "twice", windows, "x")
    other = tmp_path / "other" / "second"
    shutil.copytree(folders[1], other)
    card = json.loads((other / "model_card.json").read_text())
    card["window"]["stride_frames"] += 1
    (other / "model_card.json").write_text(json.dumps(card))
    with pytest.raises(ValueError):
        build_ensemble([folders[0], other], tmp_path / "mixed", windows, "x")
