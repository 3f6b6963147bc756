"""benchmarks/gravity_cue.py: the cue along a known vertical finds the person who bounces with the phone."""

from __future__ import annotations

import numpy as np
from vehicle_sdk.features import TrackWindow

from .scripts import benchmark

gravity_cue = benchmark("gravity_cue")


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
