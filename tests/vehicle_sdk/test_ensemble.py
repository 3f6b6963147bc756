import json

import numpy as np
import pytest

from vehicle_sdk.encoders import IN_VIEW_DISTANCE, Encoders, ModelCardError, ModelsMissingError, write_card
from vehicle_sdk.engine import CALIBRATION_FORMAT, EngineOptions
from vehicle_sdk.ensemble import (ENSEMBLE_FORMAT, MEAN_OF_MEMBERS, EncoderEnsemble, combine_distances, load_models,
                                  read_models_card)
from vehicle_sdk.features import TrackWindow

from .conftest import _tiny_encoders, make_card


def _member(folder, seed, distance=None):
    folder.mkdir(parents=True)
    card = make_card(_tiny_encoders(folder, seed=seed))
    if distance is not None:
        card["matching"]["distance"] = distance
    write_card(card, folder)
    return card


@pytest.fixture
def ensemble_folder(tmp_path):
    """models/ with two tiny members (different weights, the second under the in-view rule) and their card."""
    folder = tmp_path / "models"
    cards = {"a": _member(folder / "a", seed=0), "b": _member(folder / "b", seed=1, distance=IN_VIEW_DISTANCE)}
    card = {
        "format": ENSEMBLE_FORMAT,
        "created_utc": "2026-12-16T00:00:00+00:00",
        "members": ["a", "b"],
        "combination": MEAN_OF_MEMBERS,
        "window": cards["a"]["window"],
        "files": {"sha256": {f"{m}/{n}": d for m, c in cards.items() for n, d in c["files"]["sha256"].items()}},
        "default_precision": "int8",
        "training": {"simulated": True, "data": "none: a test fixture", "commit": "test"},
        "accuracy": {"fp32": {}, "int8": {}},
    }
    (folder / "model_card.json").write_text(json.dumps(card))
    return folder


def _tracks(rng):
    out = []
    for track_id, superpixels in ((3, 2), (5, 4), (9, 0)):
        box = rng.uniform(20, 100, size=(150, 2)).astype(np.float32)
        box[:40] = 0.0  # out of view for a while: the in-view member scores fewer steps
        out.append(TrackWindow(0, track_id, rng.normal(size=(superpixels, 150, 2)).astype(np.float32), box,
                               rng.normal(size=(150, 4)).astype(np.float32), np.ones(150, bool), np.arange(superpixels)))
    return out


def test_an_ensemble_scores_each_track_by_the_mean_of_its_members(ensemble_folder):
    ensemble = load_models(ensemble_folder)
    assert isinstance(ensemble, EncoderEnsemble) and ensemble.precision == "int8"
    rng = np.random.default_rng(4)
    imu = rng.normal(size=(450, 6)).astype(np.float32)
    tracks = _tracks(rng)
    alone = [Encoders.load(ensemble_folder / m).distances(imu, tracks) for m in ("a", "b")]
    assert alone[0] != pytest.approx(alone[1])
    combined = ensemble.distances(imu, tracks)
    assert sorted(combined) == [3, 5]  # a track without superpixels is no candidate, as for one set
    for track_id, distance in combined.items():
        assert distance == pytest.approx((alone[0][track_id] + alone[1][track_id]) / 2)
    assert "ensemble of 2 encoder sets (a, b)" in ensemble.describe()
    assert load_models(ensemble_folder, precision="fp32").precision == "fp32"


def test_one_exported_set_still_loads_as_it_did(tiny_models):
    assert isinstance(load_models(tiny_models), Encoders)
    assert read_models_card(tiny_models)["format"] != ENSEMBLE_FORMAT


def test_the_engine_takes_the_window_and_calibration_of_the_ensemble_card(ensemble_folder):
    card = read_models_card(ensemble_folder)
    (ensemble_folder / "matching.json").write_text(json.dumps({
        "format": CALIBRATION_FORMAT, "model_files_sha256": card["files"]["sha256"],
        "evidence": {"match_probability": 0.77}}))
    options = EngineOptions.for_models(load_models(ensemble_folder))
    assert options.window.frames == card["window"]["frames"] and options.calibrated
    assert options.evidence.match_probability == 0.77


def _edit(folder, change):
    card = json.loads((folder / "model_card.json").read_text())
    change(card)
    (folder / "model_card.json").write_text(json.dumps(card))


@pytest.mark.parametrize("change", [
    lambda c: c.pop("members"),
    lambda c: c.update(combination="median of the members"),
    lambda c: c.update(members=[]),
    lambda c: c["window"].update(frames=100),
    lambda c: c["files"]["sha256"].update({"a/imu_encoder.int8.onnx": "0" * 64}),
    lambda c: c.update(default_precision="fp16"),
])
def test_bad_ensemble_cards_are_refused(ensemble_folder, change):
    _edit(ensemble_folder, change)
    with pytest.raises(ModelCardError):
        load_models(ensemble_folder)


def test_a_missing_member_is_a_typed_error(ensemble_folder):
    _edit(ensemble_folder, lambda c: c.update(members=["a", "gone"]))
    with pytest.raises(ModelsMissingError):
        load_models(ensemble_folder)


def test_combining_needs_at_least_one_member():
    np.testing.assert_allclose(combine_distances([np.array([1.0, 3.0]), np.array([3.0, 1.0])]), [2.0, 2.0])
    with pytest.raises(ValueError):
        combine_distances([])
