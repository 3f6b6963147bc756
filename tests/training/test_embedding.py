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


def test_torch_embeds_each_track_as_the_mean_over_its_superpixel_rows(synthetic_windows):
    """The torch path runs the shoulder and box branches once per track; the embedding is the per-row one's."""
    from dataclasses import dataclass

    from training.config import EncoderConfig
    from training.embedding import TorchEncoders, embed_superpixels, embed_windows
    from training.models import ImuEncoder, VisualEncoder
    from training.normalisation import Normalisation

    windows = synthetic_windows(12, seed=2)
    normalisation = Normalisation.fit(windows)
    config = EncoderConfig(hidden_size=8, imu_conv_channels=4)
    torch_encoders = TorchEncoders(ImuEncoder(config), VisualEncoder(config))

    @dataclass
    class RowByRow:
        """The same encoders seen only through the two-function protocol (as the ONNX back-end is)."""

        inner: TorchEncoders

        def imu(self, imu):
            return self.inner.imu(imu)

        def visual(self, flow, shoulders, box_size):
            return self.inner.visual(flow, shoulders, box_size)

    fast = embed_windows(torch_encoders, windows, normalisation, chunk=7)
    rows = embed_windows(RowByRow(torch_encoders), windows, normalisation, chunk=7)
    assert fast.track.shape == rows.track.shape == (windows.shoulders_px.shape[0], windows.frames, 8)
    np.testing.assert_allclose(fast.track, rows.track, atol=1e-5)
    np.testing.assert_array_equal(fast.imu, rows.imu)
    superpixels = embed_superpixels(torch_encoders, windows, normalisation)
    expected = np.stack([superpixels[windows.superpixel_track == track].mean(axis=0)
                         for track in range(windows.shoulders_px.shape[0])])
    np.testing.assert_allclose(rows.track, expected, atol=1e-5)
