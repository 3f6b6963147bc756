"""Three ways to turn the encoders' outputs into a track's distance that were tried and not adopted.

    .venv/bin/python benchmarks/distance_variants.py --recordings /work/cache/training/sim-abcd \\
        --checkpoint /work/cache/training/run-f/best.pt

On the validation and test splits, with the checkpoint's torch encoders (no retraining):

1. pooling a track's superpixels: the mean of their embeddings, then the distance (what the vehicle does),
   against the mean, median, root-mean-square or minimum of the per-superpixel distances;
2. searching the clock: the IMU window taken up to k samples (at 90 Hz) earlier or later, and each candidate's
   smallest distance over the shifts, against no search;
3. weighting the steps of the window: the card's two rules (the root of the mean squared gap over every step,
   or over the frames the candidate is in view, the rest being zero padding), only the steps from the 30th on
   (the LSTMs have seen a second), the mean with the worst 10 % of steps left out (an identity swap spoils a
   stretch of steps), and a vote (the candidate nearest at the most steps).

Rows 1 and 2 and the step weightings of 3 other than the card's rules average over every step, as the
models they were tried on (run-f, run-i) were trained to. Accuracy is the nearest-candidate rule (docs/contracts.md), mean over N = 2..5 and pooled over N ≥ 2. SIMULATED.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from training.commands import DataPaths, load_splits
from training.embedding import (DISTANCE_RULES_BY_NAME, TorchEncoders, candidate_distances, embed_imu,
                                embed_superpixels, embed_windows)
from training.evaluation import score
from training.train import Checkpoint
from vehicle_sdk.encoders import embedding_distance

POOLING: dict[str, Callable[[np.ndarray], float]] = {
    "mean of distances": lambda d: float(d.mean()),
    "median of distances": lambda d: float(np.median(d)),
    "rms of distances": lambda d: float(np.sqrt((d**2).mean())),
    "minimum distance": lambda d: float(d.min()),
}
SHIFT_STEPS = (3, 6, 9)
LATE_FROM_STEP = 30
TRIMMED_SHARE = 0.1


def _vote(gaps: np.ndarray) -> np.ndarray:
    """Minus the steps at which each candidate is nearest; ties broken by the mean gap."""
    wins = np.bincount(np.argmin(gaps, axis=0), minlength=gaps.shape[0])
    return -wins + 1e-6 * gaps.mean(axis=1)


STEP_RULES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    f"steps from {LATE_FROM_STEP} on": lambda gaps: gaps[:, LATE_FROM_STEP:].mean(axis=1),
    f"worst {TRIMMED_SHARE:.0%} of steps left out": lambda gaps: np.sort(gaps, axis=1)[
        :, : int(round(gaps.shape[1] * (1 - TRIMMED_SHARE)))].mean(axis=1),
    "vote over steps": _vote,
}
"""Per candidate from its squared gaps [N, T]: a score, lower is nearer, [N]."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--recordings", type=Path, required=True, help="dataset folder (splits.json or manifest.json)")
    parser.add_argument("--checkpoint", type=Path, required=True, help="best.pt of a training run")
    parser.add_argument("--cache", type=Path, default=Path("/work/cache/training"), help="window cache folder")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    checkpoint = Checkpoint.load(args.checkpoint)
    cutoff_hz = float(checkpoint.extra["cutoff_hz"])
    data = load_splits(DataPaths(args.recordings, None, args.cache), checkpoint.window, cutoff_hz, ("val", "test"))
    encoders = TorchEncoders(checkpoint.imu_encoder, checkpoint.visual_encoder)
    print("| split | distance | mean N=2..5 | pooled N ≥ 2 |\n|---|---|---|---|")
    for split in ("val", "test"):
        windows = data[split][0]
        embeddings = embed_windows(encoders, windows, checkpoint.normalisation)
        superpixels = embed_superpixels(encoders, windows, checkpoint.normalisation)
        rows: dict[str, list[np.ndarray]] = {
            f"mean embedding, then distance, {name}" + (" (the checkpoint's rule)" if rule == checkpoint.distance_rule else ""):
            candidate_distances(windows, embeddings, rule) for name, rule in DISTANCE_RULES_BY_NAME.items()}
        for name, pool in POOLING.items():
            rows[name] = [np.array([pool(embedding_distance(embeddings.imu[q], superpixels[windows.superpixel_track == t]))
                                    for t in windows.candidate_tracks(q)]) for q in range(windows.sample_count)]
        shifted = {0: embeddings.imu}
        for step in SHIFT_STEPS:
            if step > windows.margin_samples:
                break
            for shift in (-step, step):
                shifted[shift] = embed_imu(encoders, windows, checkpoint.normalisation, shift)
            rows[f"clock search ±{step} samples ({step / 0.09:.0f} ms)"] = [
                np.min([embedding_distance(shifted[s][q], embeddings.track[windows.candidate_tracks(q)])
                        for s in range(-step, step + 1, 3)], axis=0) for q in range(windows.sample_count)]
        rows.update({name: [] for name in STEP_RULES})
        for q in range(windows.sample_count):
            tracks = windows.candidate_tracks(q)
            gaps = ((embeddings.imu[q][None] - embeddings.track[tracks]) ** 2).sum(axis=-1)
            for name, rule in STEP_RULES.items():
                rows[name].append(rule(gaps))
        for name, distances in rows.items():
            table = score(windows, distances)
            print(f"| {split} | {name} | {table.mean_2_to_5():.3f} | {table.pooled():.3f} |")


if __name__ == "__main__":
    main()
