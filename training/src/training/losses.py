"""The paper's objective: triplet loss with margin κ plus the positive-pair L2 term (section III-C)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from training.models import embedding_distance


@dataclass(frozen=True)
class LossTerms:
    """One batch's loss and its parts (scalars), kept apart for the training log."""

    total: torch.Tensor
    triplet: torch.Tensor
    positive: torch.Tensor
    active_fraction: torch.Tensor


def triplet_with_positive_l2(
    imu: torch.Tensor,
    positive: torch.Tensor,
    negative: torch.Tensor,
    margin_kappa: float,
    positive_weight: float,
) -> LossTerms:
    """mean(max(d(imu, pos) − d(imu, neg) + κ, 0)) + w · mean(d(imu, pos)).

    Args:
        imu: IMU embeddings of the targets, [B, T, H].
        positive: visual embeddings of one superpixel of each target, [B, T, H].
        negative: visual embeddings of one superpixel of another person in the same window, [B, T, H].
        margin_kappa: the margin κ (embedding distance units, see :func:`embedding_distance`).
        positive_weight: weight w of the positive-pair L2 term.
    """
    d_pos = embedding_distance(imu, positive)
    d_neg = embedding_distance(imu, negative)
    hinge = torch.relu(d_pos - d_neg + margin_kappa)
    triplet = hinge.mean()
    positive_term = d_pos.mean()
    return LossTerms(
        total=triplet + positive_weight * positive_term,
        triplet=triplet,
        positive=positive_term,
        active_fraction=(hinge > 0).float().mean(),
    )
