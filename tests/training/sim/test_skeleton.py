import numpy as np

from training.sim.paths import Stage, plan_person, root_motion
from training.sim.skeleton import J, articulate, random_body

FINE = np.arange(20 * 300 + 1) / 300.0


def _walker(seed: int = 0):
    rng = np.random.default_rng(seed)
    stage = Stage(tan_half_fov=np.tan(np.radians(35.0)))
    root = root_motion(rng, plan_person(rng, stage, 20.0, "walk", 1.3), FINE, 1.9, 1.3)
    zeros = np.zeros_like(FINE)
    return root, articulate(random_body(rng), root, zeros, zeros)


def test_pelvis_bobs_at_the_step_frequency() -> None:
    _, pose = _walker()
    height = pose.joints_m[:, J["pelvis"], 2]
    centred = height - height.mean()
    spectrum = np.abs(np.fft.rfft(centred * np.hanning(len(centred))))
    freqs = np.fft.rfftfreq(len(centred), 1 / 300.0)
    band = (freqs > 0.5) & (freqs < 5)
    assert abs(freqs[band][np.argmax(spectrum[band])] - 1.9) < 0.25


def test_arms_move_differently_from_the_torso() -> None:
    root, pose = _walker(1)
    pelvis = pose.joints_m[:, J["pelvis"]]
    hand = pose.joints_m[:, J["r_hand"]] - pelvis
    neck = pose.joints_m[:, J["neck"]] - pelvis
    assert hand.std(axis=0).max() > 3 * neck.std(axis=0).max()
    left, right = pose.joints_m[:, J["l_hand"]] - pelvis, pose.joints_m[:, J["r_hand"]] - pelvis
    forward = np.stack([np.cos(root.heading_rad), np.sin(root.heading_rad)], -1)
    swing_l, swing_r = (left[:, :2] * forward).sum(-1), (right[:, :2] * forward).sum(-1)
    assert np.corrcoef(swing_l, swing_r)[0, 1] < -0.5


def test_bones_keep_their_length() -> None:
    _, pose = _walker(2)
    thigh = np.linalg.norm(pose.joints_m[:, J["l_hip"]] - pose.joints_m[:, J["l_knee"]], axis=1)
    assert np.ptp(thigh) < 1e-9
