"""benchmarks/exported_cross_world.py: the committed models folder is scored on the window it was trained on."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from training.config import WindowConfig
from vehicle_sdk.encoders import read_card

_BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, _BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, module)
    spec.loader.exec_module(module)
    return sys.modules[name]


if "cross_world" not in sys.modules:  # it imports cross_world from beside itself, as when run as a script
    _load("cross_world")
exported_cross_world = _load("exported_cross_world")

MODELS = Path(__file__).resolve().parents[2] / "models"


def test_an_ensemble_is_scored_on_its_members_window():
    window = exported_cross_world.window_config(MODELS)
    assert window == WindowConfig.from_card(read_card(MODELS / "run-n"))
    assert window.frames == 150 and window.imu_samples == 450
