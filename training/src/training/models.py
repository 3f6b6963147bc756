"""The paper's two encoders (Sun, Weng and Kitani, IROS 2020, section III-C).

Both map a window to the LSTM hidden state at every step, [B, T, H]: the paper uses "the hidden
state from the LSTM at each timestep as the final output embedding". The IMU branch's Conv1D has
kernel = stride = 3, so the 3 T IMU samples become T steps, aligned with the T video frames.
Embeddings are compared with :func:`embedding_distance`.
"""

from __future__ import annotations

import torch
from torch import nn

from training.config import EncoderConfig


class ImuEncoder(nn.Module):
    """f_IMU: Conv1D (to the visual step count and width) then LSTM.

    Input ``imu`` [B, 3 T, 6], the normalised (a_x, a_y, a_z, ω_x, ω_y, ω_z) window;
    output [B, T, H]. With ``config.imu_magnitudes`` the Conv1D sees [B, 3 T, 8]: the six channels
    and the Euclidean norms of the normalised acceleration and rotation-rate triples, computed here
    (so inside the exported graph: the model input stays the six channels).
    """

    def __init__(self, config: EncoderConfig = EncoderConfig(), samples_per_step: int = 3) -> None:
        super().__init__()
        self.magnitudes = config.imu_magnitudes
        channels = 8 if self.magnitudes else 6
        self.conv = nn.Conv1d(channels, config.imu_conv_channels, kernel_size=samples_per_step, stride=samples_per_step)
        self.lstm = nn.LSTM(config.imu_conv_channels, config.hidden_size, batch_first=True)

    def forward(self, imu: torch.Tensor) -> torch.Tensor:
        if self.magnitudes:
            imu = torch.cat([imu, imu[..., :3].norm(dim=-1, keepdim=True), imu[..., 3:].norm(dim=-1, keepdim=True)], dim=-1)
        steps = torch.relu(self.conv(imu.transpose(1, 2))).transpose(1, 2)
        hidden, _ = self.lstm(steps)
        return hidden


class VisualEncoder(nn.Module):
    """H_VIS = f_OF(v) + α f_Pose(k) + β f_Box(b), three LSTMs with separate weights.

    Inputs, one row per temporal superpixel (its person's ``k`` and ``b`` repeated), all normalised:
    ``flow`` [B, T, 2] mean flow of one superpixel, ``shoulders`` [B, T, 4] shoulders relative to
    the box centre, ``box_size`` [B, T, 2] box height and width. Output [B, T, H].
    """

    def __init__(self, config: EncoderConfig = EncoderConfig()) -> None:
        super().__init__()
        self.alpha = config.alpha
        self.beta = config.beta
        self.flow_lstm = nn.LSTM(2, config.hidden_size, batch_first=True)
        self.pose_lstm = nn.LSTM(4, config.hidden_size, batch_first=True)
        self.box_lstm = nn.LSTM(2, config.hidden_size, batch_first=True)

    def forward(self, flow: torch.Tensor, shoulders: torch.Tensor, box_size: torch.Tensor) -> torch.Tensor:
        return self.flow_part(flow) + self.body_part(shoulders, box_size)

    def flow_part(self, flow: torch.Tensor) -> torch.Tensor:
        """f_OF(v) of superpixel rows [B, T, 2] -> [B, T, H]."""
        of, _ = self.flow_lstm(flow)
        return of

    def body_part(self, shoulders: torch.Tensor, box_size: torch.Tensor) -> torch.Tensor:
        """α f_Pose(k) + β f_Box(b), the same for every superpixel of a person: [B, T, 4], [B, T, 2] -> [B, T, H]."""
        pose, _ = self.pose_lstm(shoulders)
        box, _ = self.box_lstm(box_size)
        return self.alpha * pose + self.beta * box


def embedding_distance(a: torch.Tensor, b: torch.Tensor, in_view: torch.Tensor | None = None) -> torch.Tensor:
    """Distance between embeddings [..., T, H]: the root mean over steps of the squared L2 gap.

    The model card's distance rule, differentiable for the loss; the vehicle (and evaluation) use
    its numpy twin :func:`vehicle_sdk.encoders.embedding_distance`, and a test holds them equal.
    The mean over steps (rather than a sum) keeps the margin κ meaningful across window lengths.
    With ``in_view`` (bool [..., T], the visual side's box height above zero) the mean runs over
    those steps only (every step where there is none), so steps where a candidate is out of view
    neither count for nor against it. Returns [...].
    """
    squares = ((a - b) ** 2).sum(dim=-1)
    if in_view is None:
        return torch.sqrt(squares.mean(dim=-1) + 1e-12)
    steps = in_view | ~in_view.any(dim=-1, keepdim=True)
    weights = steps.to(squares.dtype)
    return torch.sqrt((squares * weights).sum(dim=-1) / weights.sum(dim=-1) + 1e-12)
