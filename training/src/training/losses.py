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
    positive_in_view: torch.Tensor | None = None,
    negative_in_view: torch.Tensor | None = None,
) -> LossTerms:
    """mean(max(d(imu, pos) − d(imu, neg) + κ, 0)) + w · mean(d(imu, pos)).

    Args:
        imu: IMU embeddings of the targets, [B, T, H].
        positive: visual embeddings of one superpixel of each target, [B, T, H].
        negative: visual embeddings of one superpixel of another person in the same window, [B, T, H].
        margin_kappa: the margin κ (embedding distance units, see :func:`embedding_distance`).
        positive_weight: weight w of the positive-pair L2 term.
        positive_in_view, negative_in_view: bool [B, T], the in-view distance rule's steps of each side
            (:func:`embedding_distance`); None for every step.
    """
    return _hinge_with_positive(embedding_distance(imu, positive, positive_in_view),
                                embedding_distance(imu, negative, negative_in_view), margin_kappa, positive_weight)


def window_triplet_with_positive_l2(
    imu: torch.Tensor,
    candidates: torch.Tensor,
    pair_sample: torch.Tensor,
    pair_candidate: torch.Tensor,
    target_candidate: torch.Tensor,
    margin_kappa: float,
    positive_weight: float,
    softmin_temperature: float,
    candidates_in_view: torch.Tensor | None = None,
) -> LossTerms:
    """The triplet loss against every other person in the window at once.

    For sample b with negatives j: max(d(imu_b, pos_b) − softmin_τ_j d(imu_b, neg_j) + κ, 0), where
    softmin_τ(x) = −τ log mean_j exp(−x_j / τ) lies between the nearest negative (τ → 0: the one
    that decides the argmin at test time) and the mean over negatives (τ → ∞: the paper's loss with
    a random negative, in expectation); plus w · mean(d(imu, pos)).

    Args:
        imu: IMU embeddings of the targets, [B, T, H].
        candidates: visual embeddings of one superpixel of every person in the batch's windows, [C, T, H].
        pair_sample: sample index (into ``imu``) of every (sample, negative) pair, [P].
        pair_candidate: candidate index (into ``candidates``) of every pair: another person of that
            sample's window, [P]. Every sample has at least one pair.
        target_candidate: candidate index of each sample's target, [B].
        margin_kappa: the margin κ (embedding distance units).
        positive_weight: weight w of the positive-pair L2 term.
        softmin_temperature: τ, in embedding distance units (> 0).
        candidates_in_view: bool [C, T], the in-view distance rule's steps of each candidate
            (:func:`embedding_distance`); None for every step.
    """
    def in_view(rows: torch.Tensor) -> torch.Tensor | None:
        return None if candidates_in_view is None else candidates_in_view[rows]

    d_pos = embedding_distance(imu, candidates[target_candidate], in_view(target_candidate))
    d_neg = embedding_distance(imu[pair_sample], candidates[pair_candidate], in_view(pair_candidate))
    samples = imu.shape[0]
    nearest = torch.full((samples,), float("inf"), dtype=d_neg.dtype).scatter_reduce(
        0, pair_sample, d_neg.detach(), reduce="amin")
    weights = torch.exp(-(d_neg - nearest[pair_sample]) / softmin_temperature)
    sums = torch.zeros(samples, dtype=d_neg.dtype).index_add(0, pair_sample, weights)
    counts = torch.zeros(samples, dtype=d_neg.dtype).index_add(0, pair_sample, torch.ones_like(weights))
    softmin = nearest - softmin_temperature * torch.log(sums / counts)
    return _hinge_with_positive(d_pos, softmin, margin_kappa, positive_weight)


def _hinge_with_positive(d_pos: torch.Tensor, d_neg: torch.Tensor, margin_kappa: float,
                         positive_weight: float) -> LossTerms:
    """mean(max(d_pos − d_neg + κ, 0)) + w · mean(d_pos), over per-sample distances [B]."""
    hinge = torch.relu(d_pos - d_neg + margin_kappa)
    triplet = hinge.mean()
    positive_term = d_pos.mean()
    return LossTerms(
        total=triplet + positive_weight * positive_term,
        triplet=triplet,
        positive=positive_term,
        active_fraction=(hinge > 0).float().mean(),
    )
