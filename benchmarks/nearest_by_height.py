"""Where the encoders go wrong: nearest-candidate accuracy by the carrier's box height, and the confusers' height.

    .venv/bin/python benchmarks/nearest_by_height.py --dataset /work/cache/training/sim-abc

Reads each test scene's ``results.jsonl`` (``python -m vehicle_sdk locate SCENE --features SCENE/features.npz
--out SCENE/results.jsonl``) and its ``features.npz``. A window counts when the carrier is among two or more
candidates and the phone moved. Height is the median box height of a track over the window, px. SIMULATED.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from vehicle_sdk.evaluate_command import Truth
from vehicle_sdk.features import PerceptionLog, read_feature_cache
from vehicle_sdk.matching import Decision
from vehicle_sdk.results import read_results

HEIGHT_BINS_PX = (0, 40, 60, 90, 140, np.inf)


def median_height_px(log: PerceptionLog, track: int, first_frame: int, last_frame: int) -> float:
    rows = (log.track_id == track) & (log.track_frame >= first_frame) & (log.track_frame <= last_frame)
    heights = log.track_xyxy_px[rows, 3] - log.track_xyxy_px[rows, 1]
    return float(np.median(heights)) if rows.any() else float("nan")


def windows_of(scene: Path, results_name: str) -> list[tuple[float, float, bool]]:
    """(carrier height, nearest candidate's height, nearest is the carrier) per counted window."""
    truth, log = Truth.read(scene), read_feature_cache(scene / "features.npz").log
    out = []
    for result in read_results(scene / results_name):
        carrier = truth.carrier_in(result)
        if (carrier not in result.distances or len(result.distances) < 2
                or result.decision is Decision.INSUFFICIENT_MOTION):
            continue
        nearest = min(result.distances, key=result.distances.__getitem__)
        span = (result.window_start_frame, result.window_end_frame)
        out.append((median_height_px(log, carrier, *span), median_height_px(log, nearest, *span), nearest == carrier))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, required=True, help="dataset with test_* (or a_test_*) scene folders")
    parser.add_argument("--results", default="results.jsonl", help="results file name inside each scene")
    args = parser.parse_args()
    scenes = sorted(p for p in args.dataset.glob("*test_*") if (p / args.results).is_file())
    table = np.array([row for scene in scenes for row in windows_of(scene, args.results)], dtype=float)
    print(f"{len(scenes)} test scenes, {len(table)} windows, nearest candidate right in {table[:, 2].mean():.3f} (SIMULATED)")
    print("| carrier height, px | windows | nearest is the carrier |\n|---|---|---|")
    for low, high in zip(HEIGHT_BINS_PX[:-1], HEIGHT_BINS_PX[1:]):
        members = (table[:, 0] >= low) & (table[:, 0] < high)
        label = f"{low:g}–{high:g}" if np.isfinite(high) else f"≥ {low:g}"
        print(f"| {label} | {int(members.sum())} | {table[members, 2].mean():.3f} |")
    wrong = table[table[:, 2] == 0]
    print(f"wrong windows: {len(wrong)}; median height carrier {np.median(wrong[:, 0]):.0f} px, confuser "
          f"{np.median(wrong[:, 1]):.0f} px; confuser the taller in {(wrong[:, 1] > wrong[:, 0]).mean():.2f} of them")


if __name__ == "__main__":
    main()
