"""benchmarks/exported_cross_world.py: the committed models folder is scored on the window it was trained on."""

from __future__ import annotations

from pathlib import Path

from training.config import WindowConfig
from vehicle_sdk.encoders import read_card

from .scripts import benchmark

exported_cross_world = benchmark("exported_cross_world")

MODELS = Path(__file__).resolve().parents[2] / "models"


def test_an_ensemble_is_scored_on_its_members_window():
    window = exported_cross_world.window_config(MODELS)
    assert window == WindowConfig.from_card(read_card(MODELS / "run-n"))
    assert window.frames == 150 and window.imu_samples == 450
