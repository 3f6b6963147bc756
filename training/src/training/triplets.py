"""Training batches: (target IMU, one superpixel of the target, one superpixel of another person).

Negatives come from other people in the same window, as in the paper; with ``hard`` mining the
other person whose current embedding is nearest to the target's IMU is taken instead of a random
one. Samples with fewer than two candidates, or with insufficient motion, give no triplet.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import torch

from training.augment import AugmentConfig, add_imu_noise, clock_shift_samples, drop_frames, fragment_track
from training.config import WindowConfig
from training.normalisation import Normalisation
from training.windows import WindowSet


@dataclass(frozen=True)
class TripletBatch:
    """Normalised encoder inputs for B triplets.

    ``imu`` [B, 3 T, 6]; ``positive`` and ``negative`` each a tuple (flow [B, T, 2],
    shoulders [B, T, 4], box_size [B, T, 2]).
    """

    imu: torch.Tensor
    positive: tuple[torch.Tensor, torch.Tensor, torch.Tensor]
    negative: tuple[torch.Tensor, torch.Tensor, torch.Tensor]


def trainable_samples(windows: WindowSet) -> np.ndarray:
    """Sample rows that can form a triplet: enough motion and at least two candidates, [Q']."""
    return np.flatnonzero(~windows.sample_low_motion & (windows.candidate_count() >= 2))


class TripletSampler:
    """Draws shuffled, augmented triplet batches from a :class:`WindowSet`.

    Args:
        windows: the training windows.
        normalisation: input divisors.
        augment: perturbation strengths (``AugmentConfig.off()`` for none).
        window_config: the settings the windows were cut with (for the IMU rate inside a window).
        seed: seed of the sampler's generator.
        nearest_negative: optional callable mapping sample rows [B] to the track row of the hardest
            negative for each; random negatives when None.
        hard_fraction: with ``nearest_negative``, the chance that a sample gets its hardest negative
            rather than a random one.
    """

    def __init__(
        self,
        windows: WindowSet,
        normalisation: Normalisation,
        augment: AugmentConfig,
        window_config: WindowConfig,
        seed: int,
        nearest_negative: Callable[[np.ndarray], np.ndarray] | None = None,
        hard_fraction: float = 1.0,
    ) -> None:
        self.windows = windows
        self.augment = augment
        self.rng = np.random.default_rng(seed)
        self.samples = trainable_samples(windows)
        self.nearest_negative = nearest_negative
        self.hard_fraction = hard_fraction
        self.normalisation = normalisation
        self._imu_rate = window_config.imu_samples / window_config.duration_s

    def __len__(self) -> int:
        return len(self.samples)

    def steps(self, batch_size: int) -> int:
        """Batches per epoch for this ``batch_size``."""
        return -(-len(self.samples) // batch_size)

    def epoch(self, batch_size: int) -> Iterator[TripletBatch]:
        """One pass over every trainable sample in a fresh random order."""
        order = self.rng.permutation(self.samples)
        for start in range(0, len(order), batch_size):
            yield self.batch(order[start : start + batch_size])

    def batch(self, samples: np.ndarray) -> TripletBatch:
        """The triplets of the given sample rows [B]."""
        negatives = self.nearest_negative(samples) if self.nearest_negative is not None else None
        hard = (self.rng.random(len(samples)) < self.hard_fraction if negatives is not None
                else np.zeros(len(samples), dtype=bool))
        imu, pos, neg = [], [], []
        for i, sample in enumerate(samples):
            imu.append(self.draw_imu(sample))
            target = int(self.windows.sample_target_track[sample])
            if negatives is not None and hard[i]:
                other = int(negatives[i])
            else:
                others = self.windows.candidate_tracks(sample)
                other = int(self.rng.choice(others[others != target]))
            pos.append(self.draw_superpixel(target))
            neg.append(self.draw_superpixel(other))
        return TripletBatch(
            imu=torch.from_numpy(np.stack(imu)),
            positive=stack_inputs(pos),
            negative=stack_inputs(neg),
        )

    def draw_imu(self, sample: int) -> np.ndarray:
        """One sample's IMU window, clock-shifted and noised as ``augment`` says, normalised: [3 T, 6]."""
        shift = clock_shift_samples(self.rng, self.augment, self._imu_rate, self.windows.margin_samples)
        imu = self.windows.imu_window(sample, shift)
        if self.augment.acceleration_noise_mps2 or self.augment.rotation_noise_radps:
            imu = add_imu_noise(self.rng, imu, self.augment)
        return self.normalisation.imu_input(imu)

    def draw_superpixel(self, track: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One random superpixel of a track with its shoulders and box, augmented, normalised.

        Returns flow [T, 2], shoulders [T, 4], box_size [T, 2].
        """
        row = int(self.rng.choice(self.windows.superpixel_rows(track)))
        flow = self.windows.flow_px[row]
        shoulders = self.windows.shoulders_px[track]
        box = self.windows.box_size_px[track]
        flow, shoulders, box = drop_frames(self.rng, flow, shoulders, box, self.augment.dropped_frame_probability)
        flow, shoulders, box = fragment_track(self.rng, flow, shoulders, box, self.augment)
        return self.normalisation.visual_input(flow, shoulders, box)


def stack_inputs(parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Stack per-row (flow, shoulders, box_size) triples into batch tensors [B, T, ·]."""
    flow, shoulders, box = zip(*parts)
    return (
        torch.from_numpy(np.stack(flow)),
        torch.from_numpy(np.stack(shoulders)),
        torch.from_numpy(np.stack(box)),
    )
