"""The committed models/: an ensemble card whose files are as it says, each member's int8 agreeing with its fp32."""

import hashlib
from pathlib import Path

import numpy as np
import pytest

from vehicle_sdk import encoders as runtime
from vehicle_sdk.ensemble import ENSEMBLE_FORMAT, EncoderEnsemble, load_models, read_models_card

from training.embedding import OnnxEncoders

MODELS = Path(__file__).resolve().parents[2] / "models"

pytestmark = pytest.mark.skipif(not (MODELS / runtime.CARD_NAME).is_file(), reason="nothing exported to models/ yet")


@pytest.fixture(scope="module")
def card():
    return read_models_card(MODELS)


def _members(card):
    return card["members"] if card["format"] == ENSEMBLE_FORMAT else [""]


def test_files_match_the_card(card):
    for name, digest in card["files"]["sha256"].items():
        assert hashlib.sha256((MODELS / name).read_bytes()).hexdigest() == digest, name


@pytest.mark.parametrize("member", [0, 1])
def test_int8_agrees_with_fp32_on_fixed_inputs(card, member):
    members = _members(card)
    if member >= len(members):
        pytest.skip("models/ holds one exported set")
    folder = MODELS / members[member]
    member_card = runtime.read_card(folder)
    frames = member_card["window"]["frames"]
    rng = np.random.default_rng(7)
    imu = rng.normal(size=(2, member_card["window"]["imu_samples"], 6)).astype(np.float32)
    visual = [rng.normal(size=(5, frames, c)).astype(np.float32) for c in (2, 4, 2)]
    files = member_card["files"]
    fp32 = OnnxEncoders(folder / files["imu_encoder"]["fp32"], folder / files["visual_encoder"]["fp32"])
    int8 = OnnxEncoders(folder / files["imu_encoder"]["int8"], folder / files["visual_encoder"]["int8"])
    for a, b in ((fp32.imu(imu), int8.imu(imu)), (fp32.visual(*visual), int8.visual(*visual))):
        assert a.shape == (len(a), frames, member_card["encoder"]["hidden_size"])
        # Measured on the committed members: IMU encoder 6.5 %, visual 1.0 % of the embedding norm; what must
        # hold exactly is the accuracy (next test), so this only catches a broken quantisation.
        assert np.linalg.norm(a - b) / np.linalg.norm(a) < 0.10


def test_card_records_int8_within_one_point_of_fp32(card):
    assert card["training"]["simulated"] is True and card["accuracy"]["simulated"] is True
    tables = [card["accuracy"]] + list(card["accuracy"].get("members", {}).values())
    for table in tables:
        assert abs(table["fp32"]["pooled"] - table["int8"]["pooled"]) <= 0.01


def test_the_vehicle_loads_the_default_folder(card):
    loaded = load_models(MODELS)
    assert isinstance(loaded, EncoderEnsemble) == (card["format"] == ENSEMBLE_FORMAT)
