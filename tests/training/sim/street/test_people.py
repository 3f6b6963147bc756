"""The street world's gait: the pelvis bounce follows from the legs, at the step frequency, with real sizes."""

import numpy as np
import pytest

from training.sim.skeleton import J
from training.sim.street.people import Arms, Street, articulate_street, follow_route, plan_route, random_build

FINE_HZ = 300.0


def _walker(seed: int, behaviour: str = "sidewalk", seconds: float = 20.0):
    rng = np.random.default_rng(seed)
    build = random_build(rng)
    t_s = np.arange(int(seconds * FINE_HZ)) / FINE_HZ
    street = Street((-4.0, 4.0), (-8.0, 8.0))
    start, route, heading = plan_route(rng, street, behaviour, seconds, 1.3)
    track = follow_route(rng, start, route, seconds, t_s, build, heading)
    idle = np.zeros_like(t_s)
    return build, track, articulate_street(rng, build, track, Arms(idle, idle), 0.5)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_walking_pelvis_bounces_a_few_centimetres_at_the_step_frequency(seed: int) -> None:
    build, track, pose = _walker(seed)
    walking = track.speed_mps > 1.0
    assert walking.mean() > 0.3
    run = np.flatnonzero(walking)[:1200]
    height = pose.joints_m[run, J["pelvis"], 2]
    assert 0.015 < np.ptp(height) < 0.07
    spectrum = np.abs(np.fft.rfft(height - height.mean()))
    freqs = np.fft.rfftfreq(len(height), 1 / FINE_HZ)
    cadence = 2.0 * np.median(np.gradient(track.stride_cycles[run])) * FINE_HZ
    assert abs(freqs[np.argmax(spectrum)] - cadence) < 0.25


def test_bones_keep_their_length_and_feet_stay_near_the_ground() -> None:
    _, _, pose = _walker(3)
    for a, b in (("r_hip", "r_knee"), ("r_knee", "r_ankle"), ("l_shoulder", "l_elbow")):
        length = np.linalg.norm(pose.joints_m[:, J[a]] - pose.joints_m[:, J[b]], axis=-1)
        assert length.std() < 1e-6
    lowest = np.minimum(pose.joints_m[:, J["l_ankle"], 2], pose.joints_m[:, J["r_ankle"], 2])
    assert np.all(lowest > -0.05) and np.all(lowest < 0.2)


def test_a_kerb_waiter_stays_put() -> None:
    _, track, pose = _walker(4, "kerb_wait")
    assert np.linalg.norm(track.xy_m[-1] - track.xy_m[0]) < 0.5
    assert np.ptp(pose.joints_m[:, J["pelvis"], 1]) < 0.3
