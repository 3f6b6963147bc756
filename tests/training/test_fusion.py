"""Our distances fused with the physics cue: no absolute distance counts, a clear lead counts more than a slight one."""

import numpy as np
import pytest

from training.fusion import centred, fit_weight, fuse, pooled_spread


def test_rows_are_centred_within_their_sample_and_scaled_over_the_set():
    rows = centred([np.array([1.0, 3.0]), np.array([5.0, 5.0, 8.0])])
    assert [row.mean() for row in rows] == pytest.approx([0.0, 0.0])
    assert pooled_spread([np.array([-1.0, 1.0]), np.array([2.0, -2.0])]) == pytest.approx(np.sqrt(2.5))
    assert pooled_spread([np.zeros(3), np.zeros(1)]) == 1.0


def test_a_shift_of_any_sample_or_a_stretch_of_all_of_ours_changes_nothing():
    ours = [np.array([0.9, 0.2, 0.5]), np.array([0.3, 0.1])]
    cue = [np.array([0.1, 0.6, 0.4]), np.array([0.8, 0.2])]
    moved = [5.0 + 40.0 * ours[0], -3.0 + 40.0 * ours[1]]
    for a, b in zip(fuse(ours, cue), fuse(moved, cue)):
        assert np.allclose(a, b)


def test_the_firmer_lead_decides_also_between_two():
    ours = [np.array([0.48, 0.52]), np.array([0.1, 0.9])]
    cue = [np.array([0.9, 0.1]), np.array([0.6, 0.4])]
    fused = fuse(ours, cue)
    assert np.argmin(fused[0]) == 1  # ours barely leans to 0, the cue firmly to 1
    assert np.argmin(fused[1]) == 0  # ours firmly to 0, the cue mildly to 1
    assert [int(np.argmin(row)) for row in fuse(ours, cue, physics_weight=0.0)] == [0, 0]


def test_mismatched_rows_are_refused():
    with pytest.raises(ValueError, match="rows"):
        fuse([np.zeros(2)], [])
    with pytest.raises(ValueError, match="sample 0"):
        fuse([np.zeros(2)], [np.zeros(3)])


def test_the_weight_is_fitted_on_labelled_windows(synthetic_windows):
    windows = synthetic_windows(20, seed=3)
    is_target = [windows.candidate_tracks(q) == windows.sample_target_track[q] for q in range(windows.sample_count)]
    # Ours always puts the carrier farthest, the cue always nearest: only a weight above 1 lets the cue decide.
    ours = [np.where(hit, 1.0, 0.0) for hit in is_target]
    cue = [np.where(hit, 0.0, 1.0) for hit in is_target]
    assert fit_weight([(windows, ours, cue)], grid=(0.0, 0.5, 4.0)) == 4.0
    # Both right: every weight ties and the smallest wins.
    assert fit_weight([(windows, cue, cue)], grid=(0.0, 0.5, 4.0)) == 0.0
