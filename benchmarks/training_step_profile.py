"""Where one training step's time goes: drawing the batch, forward, backward, optimiser (median ms per step).

Draws batches of a recording set's training windows with the recipe of the committed encoders (window
negatives, τ = 0.5, box heights, the in-view distance; ``training.train.make_sampler`` and
``training.train.batch_loss``, the training loop's own parts), runs ``--warmup`` steps, then times
``--steps`` more, each part apart. Also times the four LSTMs alone on a batch of the mean size, forward
and backward, to show how much of the step they are. Run it with nothing else on the machine: torch
threads beside other CPU work slow down far past their share.

    .venv/bin/python benchmarks/training_step_profile.py --recordings /work/cache/training/sim-a [--threads 2]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from collections.abc import Sequence
from pathlib import Path


def _ms(samples: list[float]) -> float:
    return round(1000 * statistics.median(samples), 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--recordings", type=Path, required=True, help="recording set with a train split and features")
    parser.add_argument("--cache", type=Path, default=Path("/work/cache/training"), help="window cache folder")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=25)
    parser.add_argument("--warmup", type=int, default=5)
    args = parser.parse_args()

    import torch

    from training.augment import AugmentConfig
    from training.commands import DataPaths, load_splits
    from training.config import EncoderConfig, TrainConfig, WindowConfig
    from training.models import ImuEncoder, VisualEncoder
    from training.normalisation import RULES_BY_NAME, Normalisation
    from training.train import batch_loss, make_sampler

    torch.set_num_threads(args.threads)
    window = WindowConfig()
    windows, _ = load_splits(DataPaths(args.recordings, None, args.cache), window, which=("train",),
                             progress=False)["train"]
    config = TrainConfig(negatives="window", softmin_temperature=0.5, distance="in-view", threads=args.threads)
    encoder = EncoderConfig()
    normalisation = Normalisation.fit(windows, RULES_BY_NAME[config.normalisation])
    imu_encoder, visual_encoder = ImuEncoder(encoder, window.imu_samples_per_frame), VisualEncoder(encoder)
    parameters = list(imu_encoder.parameters()) + list(visual_encoder.parameters())
    optimiser = torch.optim.Adam(parameters, lr=config.learning_rate)
    batches = make_sampler(windows, normalisation, AugmentConfig(), window, config).epoch(config.batch_size)
    parts: dict[str, list[float]] = {"draw": [], "forward": [], "backward": [], "optimiser": []}
    rows: list[tuple[int, int]] = []
    for step in range(args.warmup + args.steps):
        started = time.perf_counter()
        batch = next(batches)
        drawn = time.perf_counter()
        terms = batch_loss(batch, imu_encoder, visual_encoder, config)
        forward = time.perf_counter()
        optimiser.zero_grad()
        terms.total.backward()
        backward = time.perf_counter()
        torch.nn.utils.clip_grad_norm_(parameters, 5.0)
        optimiser.step()
        done = time.perf_counter()
        if step >= args.warmup:
            for name, seconds in zip(parts, (drawn - started, forward - drawn, backward - forward, done - backward)):
                parts[name].append(seconds)
            rows.append((batch.imu.shape[0], batch.candidates[0].shape[0]))
    targets = round(statistics.mean(r[0] for r in rows))
    people = round(statistics.mean(r[1] for r in rows))

    def lstm_ms(modules: Sequence[torch.nn.Module], inputs: list[torch.Tensor]) -> float:
        times = []
        for _ in range(args.warmup + args.steps):
            started = time.perf_counter()
            sum(m(x)[0] for m, x in zip(modules, inputs)).sum().backward()
            times.append(time.perf_counter() - started)
        return _ms(times[args.warmup:])

    frames = window.frames
    visual = [visual_encoder.flow_lstm, visual_encoder.pose_lstm, visual_encoder.box_lstm]
    visual_inputs = [torch.randn(people, frames, m.input_size) for m in visual]
    imu_inputs = [torch.randn(targets, frames, imu_encoder.lstm.input_size)]
    print(json.dumps({
        "machine": platform.processor() or platform.machine(),
        "threads": args.threads,
        "steps": args.steps,
        "mean_targets_per_batch": targets,
        "mean_people_per_batch": people,
        "median_ms": {name: _ms(samples) for name, samples in parts.items()},
        "median_ms_step": _ms([sum(p) for p in zip(*parts.values())]),
        "lstm_forward_backward_ms": {"visual_three": lstm_ms(visual, visual_inputs),
                                     "imu": lstm_ms([imu_encoder.lstm], imu_inputs)},
    }, indent=1))


if __name__ == "__main__":
    main()
