"""The fusion weight, fitted on labelled windows of the worlds a model trained on."""

import numpy as np

from training.fusion import fit_weight


def test_the_weight_is_fitted_on_labelled_windows(synthetic_windows):
    windows = synthetic_windows(20, seed=3)
    is_target = [windows.candidate_tracks(q) == windows.sample_target_track[q] for q in range(windows.sample_count)]
    # Ours always puts the carrier farthest, the cue always nearest: only a weight above 1 lets the cue decide.
    ours = [np.where(hit, 1.0, 0.0) for hit in is_target]
    cue = [np.where(hit, 0.0, 1.0) for hit in is_target]
    assert fit_weight([(windows, ours, cue)], grid=(0.0, 0.5, 4.0)) == 4.0
    # Both right: every weight ties and the smallest wins.
    assert fit_weight([(windows, cue, cue)], grid=(0.0, 0.5, 4.0)) == 0.0
