"""Training batches of whole windows: every target of a window against every other person in it.

Where :class:`~training.triplets.TripletSampler` draws one negative per sample, this sampler keeps
the window together: each person in view gets one random superpixel, embedded once, and every phone
carrier of the window is a target against all the others (the loss is
:func:`~training.losses.window_triplet_with_positive_l2`). Embedding each person once serves all the
window's targets, so an epoch costs about what the one-negative epoch costs (the simulated training
set has 2.5 targets and 4.2 people per window).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch

from training.triplets import TripletSampler, stack_inputs


@dataclass(frozen=True)
class WindowBatch:
    """Normalised encoder inputs of the targets and people of several windows.

    ``imu`` [B, 3 T, 6] per target; ``candidates`` (flow [C, T, 2], shoulders [C, T, 4],
    box_size [C, T, 2]), one superpixel per person; ``target_candidate`` [B] indexes each target's
    own person in ``candidates``; ``pair_sample`` and ``pair_candidate`` [P] list every (target,
    other person of its window) pair.
    """

    imu: torch.Tensor
    candidates: tuple[torch.Tensor, torch.Tensor, torch.Tensor]
    target_candidate: torch.Tensor
    pair_sample: torch.Tensor
    pair_candidate: torch.Tensor


class WindowBatchSampler:
    """Draws shuffled, augmented batches of whole windows through a :class:`TripletSampler`.

    Only that sampler's trainable samples (enough motion, two or more candidates) are targets; the
    windows are those holding at least one. Each target's IMU and each person's superpixel are drawn
    (and augmented) by ``draw``, from its generator.

    Args:
        draw: the one-negative sampler over the training windows, for its samples and draws.
    """

    def __init__(self, draw: TripletSampler) -> None:
        windows = draw.windows
        self.windows = windows
        self._draw = draw
        self.rng = draw.rng
        samples = draw.samples
        self.window_ids = np.unique(windows.sample_window[samples])
        order = np.argsort(windows.sample_window[samples], kind="stable")
        by_window = samples[order]
        starts = np.searchsorted(windows.sample_window[by_window], self.window_ids)
        self._targets = np.split(by_window, starts[1:])

    def __len__(self) -> int:
        """Trainable samples (targets) per epoch."""
        return len(self._draw.samples)

    def windows_per_batch(self, batch_size: int) -> int:
        """Windows per batch so that a batch holds about ``batch_size`` targets (at least 1)."""
        return max(1, round(batch_size * len(self.window_ids) / max(len(self), 1)))

    def steps(self, batch_size: int) -> int:
        """Batches per epoch for this ``batch_size``."""
        per_batch = self.windows_per_batch(batch_size)
        return -(-len(self.window_ids) // per_batch)

    def epoch(self, batch_size: int) -> Iterator[WindowBatch]:
        """One pass over every window with a target, in a fresh random order."""
        per_batch = self.windows_per_batch(batch_size)
        order = self.rng.permutation(len(self.window_ids))
        for start in range(0, len(order), per_batch):
            yield self.batch(order[start : start + per_batch])

    def batch(self, window_indices: np.ndarray) -> WindowBatch:
        """The batch of the given windows (indices into ``window_ids``)."""
        imu, people, target_candidate, pair_sample, pair_candidate = [], [], [], [], []
        for index in window_indices:
            targets = self._targets[int(index)]
            tracks = self.windows.candidate_tracks(int(targets[0]))
            first = len(people)
            people.extend(self._draw.draw_superpixel(int(track)) for track in tracks)
            for sample in targets:
                b = len(imu)
                imu.append(self._draw.draw_imu(int(sample)))
                own = int(np.flatnonzero(tracks == self.windows.sample_target_track[sample])[0])
                target_candidate.append(first + own)
                others = [first + k for k in range(len(tracks)) if k != own]
                pair_sample.extend([b] * len(others))
                pair_candidate.extend(others)
        return WindowBatch(
            imu=torch.from_numpy(np.stack(imu)),
            candidates=stack_inputs(people),
            target_candidate=torch.tensor(target_candidate, dtype=torch.int64),
            pair_sample=torch.tensor(pair_sample, dtype=torch.int64),
            pair_candidate=torch.tensor(pair_candidate, dtype=torch.int64),
        )
