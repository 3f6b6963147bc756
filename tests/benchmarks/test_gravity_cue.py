"""benchmarks/gravity_cue.py: the cue along a known vertical finds the person who bounces with the phone."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
from vehicle_sdk.features import TrackWindow

_BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, _BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, module)
    spec.loader.exec_module(module)
    return sys.modules[name]


for _name in ("cross_world", "vehicle_cross_world"):  # imported from beside it, as when run as a script
    if _name not in sys.modules:
        _load(_name)
gravity_cue = _load("gravity_cue")


def test_the_carrier_bounces_with_the_phone_along_its_gravity():
    t_imu, t_vis = np.arange(450) / 90.0, np.arange(150) / 30.0
    down = 2.0 * np.sin(2 * np.pi * 1.9 * t_imu)

    def track(track_id, hz):
        v = np.zeros((3, 150, 2), np.float32)
        v[:, :, 1] = -3.0 * np.cos(2 * np.pi * hz * t_vis)
        return TrackWindow(0, track_id, v, np.full((150, 2), 90.0, np.float32), np.zeros((150, 4), np.float32),
                           np.ones(150, bool), np.arange(3))

    distances = gravity_cue.gravity_physics_distances(down, [track(1, 1.4), track(2, 1.9)], 30.0)
    assert min(distances, key=distances.get) == 2
    assert gravity_cue.gravity_physics_distances(down, [], 30.0) == {}
