"""The training loop: triplet batches, validation every epoch, best checkpoint, training curve.

The checkpoint (``best.pt``) holds both encoders' weights with every setting needed to rebuild
and export them; ``history.json`` and ``training_curve.png`` sit beside it.
"""

from __future__ import annotations

import copy
import itertools
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from vehicle_sdk.encoders import ALL_STEPS_DISTANCE, in_view_steps
from vehicle_sdk.evaluation import AccuracyTable

from training.augment import AugmentConfig
from training.budget import BudgetPlan, check_budget, plan_epochs
from training.config import EncoderConfig, TrainConfig, WindowConfig
from training.embedding import DISTANCE_RULES_BY_NAME, TorchEncoders, candidate_distances, embed_windows
from training.evaluation import score
from training.losses import LossTerms, triplet_with_positive_l2, window_triplet_with_positive_l2
from training.models import ImuEncoder, VisualEncoder
from training.normalisation import RULES_BY_NAME, Normalisation
from training.triplets import TripletBatch, TripletSampler
from training.window_batches import WindowBatch, WindowBatchSampler
from training.windows import WindowSet

CHECKPOINT_NAME = "best.pt"
# A budgeted run times this many steps after a few untimed ones (first calls into oneDNN are slow).
PROBE_WARM_UP_STEPS = 3
PROBE_STEPS = 12


@dataclass
class EpochRecord:
    """One epoch's means: training loss parts and validation accuracy."""

    epoch: int
    loss: float
    triplet: float
    positive: float
    active_fraction: float
    val_pooled: float | None
    val_mean_2_to_5: float | None
    seconds: float


@dataclass
class TrainResult:
    """Where the run wrote its files and how it went."""

    checkpoint: Path
    best_epoch: int
    best_val: AccuracyTable
    history: list[EpochRecord] = field(default_factory=list)
    seconds: float = 0.0
    plan: BudgetPlan | None = None
    stopped_for_budget: bool = False


@dataclass
class Checkpoint:
    """Encoders plus everything needed to rebuild, evaluate and export them."""

    imu_encoder: ImuEncoder
    visual_encoder: VisualEncoder
    window: WindowConfig
    encoder: EncoderConfig
    train: TrainConfig
    normalisation: Normalisation
    extra: dict[str, object]

    def save(self, path: Path) -> None:
        torch.save(
            {
                "imu_encoder": self.imu_encoder.state_dict(),
                "visual_encoder": self.visual_encoder.state_dict(),
                "window": asdict(self.window),
                "encoder": asdict(self.encoder),
                "train": asdict(self.train),
                "normalisation": self.normalisation.to_json(),
                "extra": self.extra,
            },
            path,
        )

    @classmethod
    def load(cls, path: Path) -> Checkpoint:
        data = torch.load(path, map_location="cpu", weights_only=True)
        window = WindowConfig(**data["window"])
        encoder = EncoderConfig(**{"imu_magnitudes": False, **data["encoder"]})  # older IMU encoders saw 6 channels
        imu_encoder = ImuEncoder(encoder, window.imu_samples_per_frame)
        imu_encoder.load_state_dict(data["imu_encoder"])
        visual_encoder = VisualEncoder(encoder)
        visual_encoder.load_state_dict(data["visual_encoder"])
        return cls(
            imu_encoder=imu_encoder.eval(),
            visual_encoder=visual_encoder.eval(),
            window=window,
            encoder=encoder,
            train=TrainConfig(**{"normalisation": "pixels", **data["train"]}),  # older checkpoints were in pixels
            normalisation=Normalisation.from_json(data["normalisation"]),
            extra=data["extra"],
        )

    @property
    def distance_rule(self) -> str:
        """The distance rule the encoders were trained with (one of :data:`vehicle_sdk.encoders.DISTANCE_RULES`)."""
        return DISTANCE_RULES_BY_NAME[self.train.distance]


def evaluate_torch(
    imu_encoder: ImuEncoder, visual_encoder: VisualEncoder, windows: WindowSet, normalisation: Normalisation,
    distance_rule: str = ALL_STEPS_DISTANCE,
) -> AccuracyTable:
    """Accuracy table of the torch encoders on a window set, distances under ``distance_rule``."""
    return score(windows, torch_distances(imu_encoder, visual_encoder, windows, normalisation, distance_rule))


def torch_distances(
    imu_encoder: ImuEncoder, visual_encoder: VisualEncoder, windows: WindowSet, normalisation: Normalisation,
    distance_rule: str = ALL_STEPS_DISTANCE,
) -> list[np.ndarray]:
    """Distances [N_q] per sample of ``windows`` from the torch encoders, under ``distance_rule``."""
    embeddings = embed_windows(TorchEncoders(imu_encoder, visual_encoder), windows, normalisation)
    return candidate_distances(windows, embeddings, distance_rule)


def _hard_negative_picker(
    imu_encoder: ImuEncoder, visual_encoder: VisualEncoder, windows: WindowSet, normalisation: Normalisation,
    distance_rule: str,
) -> Callable[[np.ndarray], np.ndarray]:
    """Nearest non-target candidate per sample, from embeddings frozen at the start of the epoch."""
    distances = torch_distances(imu_encoder, visual_encoder, windows, normalisation, distance_rule)
    nearest = np.full(windows.sample_count, -1, dtype=np.int64)
    for q, d in enumerate(distances):
        candidates = windows.candidate_tracks(q)
        others = candidates != windows.sample_target_track[q]
        if others.any():
            nearest[q] = candidates[others][int(np.argmin(d[others]))]
    imu_encoder.train()
    visual_encoder.train()
    return lambda samples: nearest[samples]


def train(
    train_windows: WindowSet,
    val_windows: WindowSet,
    out_dir: Path,
    window: WindowConfig = WindowConfig(),
    encoder: EncoderConfig = EncoderConfig(),
    config: TrainConfig = TrainConfig(),
    augment: AugmentConfig = AugmentConfig(),
    extra: dict[str, object] | None = None,
    progress: bool = True,
) -> TrainResult:
    """Train both encoders; keep the epoch with the best validation accuracy.

    The validation figure is the pooled accuracy over samples with two or more candidates (the
    mean over N columns is too noisy on a small validation split). Writes ``best.pt``,
    ``history.json`` and ``training_curve.png`` into ``out_dir``. With ``config.budget_s`` the
    epoch count is planned from measured step and validation times (:func:`plan_budget`), and
    should the machine slow down later, the run stops after the epoch that would otherwise overrun.

    Raises:
        ValueError: when the training windows hold no sample that can form a triplet, or when
            ``config`` asks for hard negatives with window negatives or names unknown negatives, an
            unknown normalisation or an unknown distance, or gives a budget that is not a positive
            number of seconds.
    """
    check_budget(config.budget_s)
    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    if config.normalisation not in RULES_BY_NAME:
        raise ValueError(f"normalisation must be one of {sorted(RULES_BY_NAME)}, not {config.normalisation!r}")
    if config.distance not in DISTANCE_RULES_BY_NAME:
        raise ValueError(f"distance must be one of {sorted(DISTANCE_RULES_BY_NAME)}, not {config.distance!r}")
    distance_rule = DISTANCE_RULES_BY_NAME[config.distance]
    normalisation = Normalisation.fit(train_windows, RULES_BY_NAME[config.normalisation])
    imu_encoder = ImuEncoder(encoder, window.imu_samples_per_frame)
    visual_encoder = VisualEncoder(encoder)
    parameters = list(imu_encoder.parameters()) + list(visual_encoder.parameters())
    optimiser = torch.optim.Adam(parameters, lr=config.learning_rate)
    sampler = make_sampler(train_windows, normalisation, augment, window, config)
    if len(sampler) == 0:
        raise ValueError("no training sample has enough motion and two or more candidates")
    steps_per_epoch = sampler.steps(config.batch_size)
    started = time.monotonic()
    plan = None
    if config.budget_s is not None:
        plan = plan_budget(imu_encoder, visual_encoder, train_windows, val_windows, normalisation, augment, window,
                           config, config.budget_s)
        config = replace(config, epochs=plan.epochs)
        if progress:
            tqdm.write(f"budget {config.budget_s / 60:.1f} min: {plan.step_s * 1000:.0f} ms a step, "
                       f"{plan.validation_s:.0f} s a validation -> {plan.epochs} epochs of {steps_per_epoch} steps "
                       f"(about {plan.planned_s / 60:.1f} min)")
    scheduler = torch.optim.lr_scheduler.OneCycleLR(
        optimiser, max_lr=config.learning_rate, total_steps=config.epochs * steps_per_epoch
    )
    checkpoint_path = out_dir / CHECKPOINT_NAME
    history: list[EpochRecord] = []
    best_epoch, best_value, best_table = -1, -1.0, AccuracyTable()
    stopped_for_budget = False
    for epoch in range(config.epochs):
        epoch_started = time.monotonic()
        imu_encoder.train()
        visual_encoder.train()
        if isinstance(sampler, TripletSampler) and config.hard_negatives and epoch + 1 >= config.hard_negatives_from_epoch:
            sampler.nearest_negative = _hard_negative_picker(imu_encoder, visual_encoder, train_windows, normalisation,
                                                              distance_rule)
        sums = np.zeros(4)
        batches = 0
        bar = tqdm(sampler.epoch(config.batch_size), total=steps_per_epoch, desc=f"epoch {epoch + 1}/{config.epochs}",
                   disable=not progress, leave=False)
        for batch in bar:
            terms = batch_loss(batch, imu_encoder, visual_encoder, config)
            optimiser.zero_grad()
            terms.total.backward()
            torch.nn.utils.clip_grad_norm_(parameters, 5.0)
            optimiser.step()
            scheduler.step()
            sums += [terms.total.item(), terms.triplet.item(), terms.positive.item(), terms.active_fraction.item()]
            batches += 1
            bar.set_postfix(loss=f"{sums[0] / batches:.3f}")
        table = evaluate_torch(imu_encoder, visual_encoder, val_windows, normalisation, distance_rule)
        means = sums / max(batches, 1)
        record = EpochRecord(epoch + 1, *map(float, means), table.pooled(), table.mean_2_to_5(), time.monotonic() - epoch_started)
        history.append(record)
        value = table.pooled() if table.pooled() is not None else -float(means[0])
        if value > best_value:
            best_epoch, best_value, best_table = epoch + 1, value, table
            Checkpoint(imu_encoder, visual_encoder, window, encoder, config, normalisation,
                       {**(extra or {}), "epoch": epoch + 1, "val": table.to_json()}).save(checkpoint_path)
        if progress:
            tqdm.write(f"epoch {epoch + 1}: loss {means[0]:.4f} (triplet {means[1]:.4f}, active {means[3]:.2f}), "
                       f"val pooled {_fmt(table.pooled())}, mean N=2..5 {_fmt(table.mean_2_to_5())}")
        if (config.budget_s is not None and epoch + 1 < config.epochs
                and time.monotonic() - started + record.seconds > config.budget_s):
            stopped_for_budget = True
            if progress:
                tqdm.write(f"budget: stopping after epoch {epoch + 1} of {config.epochs}, another would overrun")
            break
    seconds = time.monotonic() - started
    (out_dir / "history.json").write_text(json.dumps([asdict(r) for r in history], indent=1) + "\n")
    plot_curve(history, out_dir / "training_curve.png")
    return TrainResult(checkpoint_path, best_epoch, best_table, history, seconds, plan, stopped_for_budget)


def plan_budget(
    imu_encoder: ImuEncoder, visual_encoder: VisualEncoder, train_windows: WindowSet, val_windows: WindowSet,
    normalisation: Normalisation, augment: AugmentConfig, window: WindowConfig, config: TrainConfig, budget_s: float,
) -> BudgetPlan:
    """Time training steps and one validation pass, and plan the epochs that fit in ``budget_s``.

    The steps run on copies of the encoders with their own optimiser and their own sampler, so the
    run that follows starts from the same weights and draws the same batches as one asked for with
    ``--epochs`` directly. The validation pass is timed on the untrained encoders.
    """
    started = time.monotonic()
    imu, visual = copy.deepcopy(imu_encoder).train(), copy.deepcopy(visual_encoder).train()
    parameters = list(imu.parameters()) + list(visual.parameters())
    optimiser = torch.optim.Adam(parameters, lr=config.learning_rate / 25)
    sampler = make_sampler(train_windows, normalisation, augment, window, config)
    step_seconds = []
    last = time.monotonic()
    for batch in itertools.islice(_endless(sampler, config.batch_size), PROBE_WARM_UP_STEPS + PROBE_STEPS):
        terms = batch_loss(batch, imu, visual, config)
        optimiser.zero_grad()
        terms.total.backward()
        torch.nn.utils.clip_grad_norm_(parameters, 5.0)
        optimiser.step()
        now = time.monotonic()
        step_seconds.append(now - last)
        last = now
    validation_started = time.monotonic()
    evaluate_torch(imu_encoder, visual_encoder, val_windows, normalisation, DISTANCE_RULES_BY_NAME[config.distance])
    validation_s = time.monotonic() - validation_started
    step_s = float(np.median(step_seconds[PROBE_WARM_UP_STEPS:]))
    steps_per_epoch = sampler.steps(config.batch_size)
    probe_s = time.monotonic() - started
    epochs = plan_epochs(budget_s, probe_s, step_s, steps_per_epoch, validation_s, config.epochs)
    return BudgetPlan(budget_s, probe_s, step_s, validation_s, steps_per_epoch, epochs)


def _endless(sampler: TripletSampler | WindowBatchSampler, batch_size: int) -> Iterator[TripletBatch | WindowBatch]:
    """The sampler's batches, epoch after epoch."""
    for _ in itertools.count():
        yield from sampler.epoch(batch_size)


def make_sampler(windows: WindowSet, normalisation: Normalisation, augment: AugmentConfig, window: WindowConfig,
                 config: TrainConfig) -> TripletSampler | WindowBatchSampler:
    """The batch sampler ``config`` asks for: whole windows (``negatives="window"``) or one negative per sample.

    Raises:
        ValueError: hard negatives with window negatives, or unknown negatives.
    """
    if config.negatives == "window":
        if config.hard_negatives:
            raise ValueError("hard negatives are for one negative per sample; window negatives already see them all")
        return WindowBatchSampler(TripletSampler(windows, normalisation, augment, window, config.seed))
    if config.negatives != "one":
        raise ValueError(f"negatives must be 'one' or 'window', not {config.negatives!r}")
    return TripletSampler(windows, normalisation, augment, window, config.seed, hard_fraction=config.hard_negative_fraction)


def batch_loss(batch: TripletBatch | WindowBatch, imu_encoder: ImuEncoder, visual_encoder: VisualEncoder,
               config: TrainConfig) -> LossTerms:
    """The training loss of one batch (forward through both encoders), its terms apart."""
    def in_view(box_size: torch.Tensor) -> torch.Tensor | None:
        """The in-view rule's steps of normalised box sizes [B, T, 2] (zero where out of view), or None.

        Normalising divides by a positive divisor, so the runtime's test on pixel boxes gives the same steps.
        """
        return torch.from_numpy(in_view_steps(box_size.numpy())) if config.distance == "in-view" else None

    if isinstance(batch, WindowBatch):
        return window_triplet_with_positive_l2(
            imu_encoder(batch.imu), visual_encoder(*batch.candidates), batch.pair_sample, batch.pair_candidate,
            batch.target_candidate, config.margin_kappa, config.positive_weight, config.softmin_temperature,
            in_view(batch.candidates[2]))
    return triplet_with_positive_l2(imu_encoder(batch.imu), visual_encoder(*batch.positive),
                                    visual_encoder(*batch.negative), config.margin_kappa, config.positive_weight,
                                    in_view(batch.positive[2]), in_view(batch.negative[2]))


def _fmt(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}"


def plot_curve(history: list[EpochRecord], path: Path) -> None:
    """Training loss and validation accuracy per epoch, one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [r.epoch for r in history]
    figure, loss_axis = plt.subplots(figsize=(7, 4), dpi=100)
    loss_axis.plot(epochs, [r.loss for r in history], color="tab:blue", label="training loss")
    loss_axis.plot(epochs, [r.triplet for r in history], color="tab:blue", linestyle="--", label="triplet term")
    loss_axis.set_xlabel("epoch")
    loss_axis.set_ylabel("loss")
    accuracy_axis = loss_axis.twinx()
    accuracy_axis.plot(epochs, [np.nan if r.val_pooled is None else r.val_pooled for r in history],
                       color="tab:orange", marker="o", label="validation accuracy (N≥2 pooled)")
    accuracy_axis.set_ylabel("accuracy")
    accuracy_axis.set_ylim(0, 1)
    lines = loss_axis.get_legend_handles_labels()
    more = accuracy_axis.get_legend_handles_labels()
    loss_axis.legend(lines[0] + more[0], lines[1] + more[1], loc="center right", fontsize=8)
    loss_axis.set_title("Rendezvous encoders: training on simulated scenes")
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
