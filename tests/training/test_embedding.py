import numpy as np
import pytest

from vehicle_sdk.encoders import ALL_STEPS_DISTANCE, IN_VIEW_DISTANCE

from training.embedding import WindowEmbeddings, candidate_distances
from training.windows import WindowSet


def test_under_the_in_view_rule_a_carrier_who_left_the_view_is_scored_on_what_was_seen(make_window, tiny):
    windows = WindowSet.from_windows([make_window(np.random.default_rng(0), 2)], tiny)
    frames = windows.frames
    carrier, other = windows.candidate_tracks(0)
    windows.box_size_px[carrier, frames // 2 :] = 0.0  # out of view for the second half: the feature contract's zeros
    track = np.zeros((2, frames, 3), np.float32)
    track[carrier, : frames // 2, 0] = 0.1  # close while seen; whatever the encoder made of the zeros after
    track[carrier, frames // 2 :, 0] = 3.0
    track[other, :, 0] = 1.5
    embeddings = WindowEmbeddings(imu=np.zeros((1, frames, 3), np.float32), track=track)
    all_steps = candidate_distances(windows, embeddings, ALL_STEPS_DISTANCE)[0]
    in_view = candidate_distances(windows, embeddings, IN_VIEW_DISTANCE)[0]
    assert all_steps[0] > all_steps[1]
    assert in_view[0] == pytest.approx(0.1, rel=1e-4) and in_view[1] == pytest.approx(1.5, rel=1e-4)
    with pytest.raises(ValueError, match="distance rule"):
        candidate_distances(windows, embeddings, "cosine")
