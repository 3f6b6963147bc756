"""Baseline 6 of the paper, "2D optical flow": the IMU regressed to a superpixel's image flow.

The paper's mapping is "the same conv-1D and LSTM-IMU network" as the method, trained by supervised
regression with the 2D optical flow as ground truth; at test time the predicted flow is matched to
each candidate's flow. Here: :class:`~training.models.ImuEncoder` plus a linear head to (dx, dy)
per frame, mean squared error against one random superpixel of the carrier (pixel flow over its RMS, as the paper,
the same augmentation as the method); a candidate's distance is the RMS gap between the predicted
flow and the mean of the candidate's superpixel flows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from tqdm import tqdm
from vehicle_sdk.encoders import sums_by_owner
from vehicle_sdk.normalisation import PIXEL_RULE

from training.augment import AugmentConfig
from training.config import EncoderConfig, TrainConfig, WindowConfig
from training.models import ImuEncoder, embedding_distance
from training.normalisation import Normalisation
from training.triplets import TripletSampler
from training.windows import WindowSet


class ImuToFlow(nn.Module):
    """[B, 3 T, 6] normalised IMU -> [B, T, 2] normalised flow."""

    def __init__(self, encoder: EncoderConfig, samples_per_step: int) -> None:
        super().__init__()
        self.encoder = ImuEncoder(encoder, samples_per_step)
        self.head = nn.Linear(encoder.hidden_size, 2)

    def forward(self, imu: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(imu))


@dataclass
class FlowRegressionBaseline:
    """A trained regressor and the normalisation it was trained with."""

    model: ImuToFlow
    normalisation: Normalisation

    def distances(self, windows: WindowSet) -> list[np.ndarray]:
        """Per sample, the RMS gap between predicted flow and each candidate's mean flow, [N]."""
        m, length = windows.margin_samples, 3 * windows.frames
        imu = self.normalisation.imu_input(windows.imu[:, m : m + length])
        owner = windows.superpixel_track
        flow, _, _ = self.normalisation.visual_input(windows.flow_px, windows.shoulders_px[owner], windows.box_size_px[owner])
        sums = np.zeros((windows.shoulders_px.shape[0], windows.frames, 2))
        present, grouped = sums_by_owner(flow, owner)
        sums[present] = grouped
        track_flow = torch.from_numpy((sums / np.maximum(windows.track_superpixels[:, 1], 1)[:, None, None]).astype(np.float32))
        with torch.no_grad():
            predicted = torch.cat([self.model.eval()(torch.from_numpy(imu[i : i + 256].astype(np.float32)))
                                   for i in range(0, len(imu), 256)]) if len(imu) else torch.zeros(0, windows.frames, 2)
        return [
            embedding_distance(predicted[q][None], track_flow[windows.candidate_tracks(q)]).numpy()
            for q in range(windows.sample_count)
        ]


def train_flow_regression(
    train_windows: WindowSet,
    window: WindowConfig,
    encoder: EncoderConfig = EncoderConfig(),
    config: TrainConfig = TrainConfig(),
    augment: AugmentConfig = AugmentConfig(),
    progress: bool = True,
) -> FlowRegressionBaseline:
    """Fit :class:`ImuToFlow` on the training windows (Adam, ``config.epochs`` passes)."""
    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    normalisation = Normalisation.fit(train_windows, PIXEL_RULE)
    model = ImuToFlow(encoder, window.imu_samples_per_frame)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    sampler = TripletSampler(train_windows, normalisation, augment, window, config.seed + 1)
    for epoch in tqdm(range(config.epochs), desc="baseline 6 (IMU to flow)", disable=not progress, leave=False):
        model.train()
        for batch in sampler.epoch(config.batch_size):
            loss = torch.mean((model(batch.imu) - batch.positive[0]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return FlowRegressionBaseline(model.eval(), normalisation)
