"""Frozen settings for windows, encoders and training (the paper's values as defaults).

Every value that the runtime must reproduce (window, rates, alpha, beta, kappa, sizes) is written
into the model card by :mod:`training.export` (the card's schema is the vehicle SDK's,
:mod:`vehicle_sdk.encoders`), so the vehicle SDK never hard-codes them.
"""

from __future__ import annotations

from dataclasses import dataclass

from vehicle_sdk.window import WindowSpec


@dataclass(frozen=True)
class WindowConfig(WindowSpec):
    """How recordings are cut into windows: the vehicle's :class:`~vehicle_sdk.window.WindowSpec` (what the
    model card's ``window`` says, every default there) plus what only training needs.

    Attributes:
        clock_margin_s: extra IMU kept on either side of a window, seconds, so that clock-offset
            augmentation can shift the IMU against the video without inventing samples.
    """

    clock_margin_s: float = 0.1

    @property
    def margin_samples(self) -> int:
        """IMU samples kept on each side of the window for clock-offset augmentation."""
        return int(round(self.clock_margin_s * self.imu_samples / self.duration_s))


@dataclass(frozen=True)
class EncoderConfig:
    """Sizes and branch weights of the two encoders.

    Attributes:
        hidden_size: LSTM hidden width H; the embedding is the hidden state at every step, [T, H].
        imu_conv_channels: output channels of the IMU Conv1D (kernel = stride = 3 maps 450 to 150 steps).
        alpha: weight of the shoulder-keypoint branch f_Pose (0.5 in the paper).
        beta: weight of the box-size branch f_Box (0.2 in the paper).
        imu_magnitudes: the IMU Conv1D also sees |a| and |ω| of its normalised input (8 channels, not
            the paper's 6). How the phone sits in the hand or pocket is unknown, and the magnitudes are
            the part of the motion that does not depend on it; a Conv1D + ReLU can only approximate them.
            Off by default: at full size it lost 1.4-1.7 validation points and won 1.6-1.9 on held-out
            seeds, over two training seeds (docs/training.md).
    """

    hidden_size: int = 64
    imu_conv_channels: int = 32
    alpha: float = 0.5
    beta: float = 0.2
    imu_magnitudes: bool = False


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings.

    Attributes:
        margin_kappa: triplet margin κ, in embedding distance units.
        positive_weight: weight of the positive-pair L2 term beside the triplet term.
        epochs: passes over the training samples.
        batch_size: samples (target + one positive TSP + one negative TSP) per step.
        learning_rate: Adam learning rate.
        seed: seed for sampling, augmentation and initialisation.
        threads: torch CPU threads (the machine is shared: keep this at 1 or 2).
        hard_negatives: pick, of the other people in the window, the one whose mean embedding is
            nearest (instead of a random one); off by default as in the paper.
        hard_negatives_from_epoch: with ``hard_negatives``, the first epoch (1-based) that mines them;
            the epochs before are a warm-up with random negatives.
        hard_negative_fraction: with ``hard_negatives``, the share of samples given the hardest
            negative; the others keep a random one.
        negatives: ``"one"``, one other person of the window per sample (the paper), or
            ``"window"``, every other person of the window at once through a soft minimum
            (:func:`training.losses.window_triplet_with_positive_l2`).
        softmin_temperature: with ``negatives="window"``, the soft minimum's temperature τ, in
            embedding distance units.
        normalisation: ``"body-height"``, flow and shoulder offsets divided by the box height of their
            frame before the divisors, or ``"pixels"`` (the first models); see
            :mod:`vehicle_sdk.normalisation`.
        distance: ``"in-view"``, the distance's mean over the steps where the candidate's box height
            is above zero, so that the steps before a track starts or after it ends count neither for
            nor against it (the committed models, run-n), or ``"all-steps"``, over every step of the
            window (the paper); :func:`training.models.embedding_distance`; the card names the rule
            for the runtime.
        budget_s: a wall-clock budget for the training loop, seconds, or None. With one, the run times
            a few steps and one validation pass first and plans the most epochs (at most ``epochs``)
            that fit (:mod:`training.budget`); the checkpoint records the epochs planned.
    """

    margin_kappa: float = 1.0
    positive_weight: float = 0.1
    epochs: int = 40
    batch_size: int = 64
    learning_rate: float = 2e-3
    seed: int = 0
    threads: int = 2
    hard_negatives: bool = False
    hard_negatives_from_epoch: int = 2
    hard_negative_fraction: float = 1.0
    negatives: str = "one"
    softmin_temperature: float = 0.5
    normalisation: str = "body-height"
    distance: str = "in-view"
    budget_s: float | None = None
