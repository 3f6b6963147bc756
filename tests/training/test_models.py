from dataclasses import replace

import torch

from training.config import EncoderConfig
from training.models import ImuEncoder, VisualEncoder, embedding_distance

SMALL = EncoderConfig(hidden_size=8, imu_conv_channels=4)


def test_imu_encoder_maps_three_samples_per_frame_to_one_step():
    out = ImuEncoder(SMALL)(torch.randn(3, 90, 6))
    assert out.shape == (3, 30, 8)


def test_imu_encoder_sees_the_magnitudes_of_acceleration_and_rotation_rate():
    torch.manual_seed(1)
    encoder = ImuEncoder(replace(SMALL, imu_magnitudes=True))
    assert encoder.conv.in_channels == 8
    with torch.no_grad():
        encoder.conv.weight[:, :6] = 0.0  # only |a| and |ω| reach the LSTM
    imu = torch.randn(2, 90, 6)
    rotation = torch.linalg.qr(torch.randn(3, 3)).Q  # orthogonal: the phone turned in the hand, every norm kept
    turned = torch.cat([imu[..., :3] @ rotation.T, imu[..., 3:] @ rotation.T], dim=-1)
    with torch.no_grad():
        torch.testing.assert_close(encoder(turned), encoder(imu))
        assert not torch.allclose(encoder(2 * imu), encoder(imu))


def test_the_papers_imu_encoder_takes_the_six_channels_only():
    paper = ImuEncoder(SMALL)
    assert paper.conv.in_channels == 6 and paper(torch.randn(2, 90, 6)).shape == (2, 30, 8)


def test_visual_encoder_sums_branches_with_alpha_and_beta():
    torch.manual_seed(0)
    encoder = VisualEncoder(EncoderConfig(hidden_size=8, alpha=0.5, beta=0.0))
    flow, shoulders, box = torch.randn(2, 30, 2), torch.randn(2, 30, 4), torch.randn(2, 30, 2)
    out = encoder(flow, shoulders, box)
    assert out.shape == (2, 30, 8)
    torch.testing.assert_close(out, encoder(flow, shoulders, torch.randn(2, 30, 2)))
    of, _ = encoder.flow_lstm(flow)
    pose, _ = encoder.pose_lstm(shoulders)
    torch.testing.assert_close(out, of + 0.5 * pose)


def test_branches_have_separate_weights():
    encoder = VisualEncoder(SMALL)
    assert encoder.flow_lstm.weight_ih_l0 is not encoder.box_lstm.weight_ih_l0
    assert encoder.pose_lstm.weight_ih_l0.shape[1] == 4


def test_distance_is_rms_over_steps():
    a = torch.zeros(1, 4, 3)
    b = torch.zeros(1, 4, 3)
    b[0, :, 0] = 2.0
    torch.testing.assert_close(embedding_distance(a, b), torch.tensor([2.0]))
    b[0, 2:, 0] = 0.0
    torch.testing.assert_close(embedding_distance(a, b), torch.tensor([2.0**0.5]))


def test_the_in_view_distance_leaves_out_the_steps_out_of_view():
    a = torch.zeros(2, 4, 3)
    b = torch.zeros(2, 4, 3)
    b[:, :2, 0] = 1.0
    b[:, 2:, 0] = 5.0
    in_view = torch.tensor([[True, True, False, False], [False, False, False, False]])
    # The first candidate is scored on its two in-view steps; one never in view falls back to every step.
    torch.testing.assert_close(embedding_distance(a, b, in_view), torch.tensor([1.0, 13.0**0.5]))


def test_the_loss_distance_is_the_vehicle_runtime_distance():
    import numpy as np
    from vehicle_sdk.encoders import embedding_distance as runtime_distance

    rng = np.random.default_rng(0)
    imu, visual = rng.normal(size=(30, 8)).astype(np.float32), rng.normal(size=(4, 30, 8)).astype(np.float32)
    in_view = rng.random((4, 30)) > 0.3
    in_view[3] = False
    for steps in (None, in_view):
        torch_steps = None if steps is None else torch.from_numpy(steps)
        np.testing.assert_allclose(
            embedding_distance(torch.from_numpy(imu)[None], torch.from_numpy(visual), torch_steps).numpy(),
            runtime_distance(imu, visual, steps), rtol=1e-5,
        )
