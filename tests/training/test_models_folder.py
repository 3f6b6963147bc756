"""The committed models/: card complete, files as the card says, fp32 and int8 agree on fixed inputs."""

import hashlib
from pathlib import Path

import numpy as np
import pytest

from vehicle_sdk import encoders as runtime

from training.embedding import OnnxEncoders

MODELS = Path(__file__).resolve().parents[2] / "models"

pytestmark = pytest.mark.skipif(not (MODELS / runtime.CARD_NAME).is_file(), reason="nothing exported to models/ yet")


@pytest.fixture(scope="module")
def card():
    return runtime.read_card(MODELS)


def test_files_match_the_card(card):
    for name, digest in card["files"]["sha256"].items():
        assert hashlib.sha256((MODELS / name).read_bytes()).hexdigest() == digest, name


def test_int8_agrees_with_fp32_on_fixed_inputs(card):
    frames = card["window"]["frames"]
    rng = np.random.default_rng(7)
    imu = rng.normal(size=(2, card["window"]["imu_samples"], 6)).astype(np.float32)
    visual = [rng.normal(size=(5, frames, c)).astype(np.float32) for c in (2, 4, 2)]
    files = card["files"]
    fp32 = OnnxEncoders(MODELS / files["imu_encoder"]["fp32"], MODELS / files["visual_encoder"]["fp32"])
    int8 = OnnxEncoders(MODELS / files["imu_encoder"]["int8"], MODELS / files["visual_encoder"]["int8"])
    for a, b in ((fp32.imu(imu), int8.imu(imu)), (fp32.visual(*visual), int8.visual(*visual))):
        assert a.shape == (len(a), frames, card["encoder"]["hidden_size"])
        # Measured on the committed models: IMU encoder 6.5 %, visual 1.0 % of the embedding norm; what must
        # hold exactly is the accuracy (next test), so this only catches a broken quantisation.
        assert np.linalg.norm(a - b) / np.linalg.norm(a) < 0.10


def test_card_records_int8_within_one_point_of_fp32(card):
    fp32, int8 = card["accuracy"]["fp32"], card["accuracy"]["int8"]
    assert card["training"]["simulated"] is True and card["accuracy"]["simulated"] is True
    assert abs(fp32["pooled"] - int8["pooled"]) <= 0.01
