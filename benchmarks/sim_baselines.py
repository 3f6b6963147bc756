"""Difficulty of the simulator: the paper's baselines 1-4 on a simulated test split, accuracy per N.

    .venv/bin/python benchmarks/sim_baselines.py --scenes 40 --out /work/cache/sim/difficulty \
        --png docs/simulator_baselines.png

1. simulates ``--scenes`` test scenes of ``--seconds`` (``python -m training.sim dataset``, no train or
   validation scenes, ``--workers`` processes);
2. runs the vehicle SDK's front end on each (``python -m vehicle_sdk features``: the recorded detections
   and keypoints, DIS flow, temporal superpixels) into ``OUT_features/<scene>.npz``; a scene whose front
   end fails is reported and left out;
3. cuts windows with the training side and scores random guessing and baselines 1-4
   (``python -m training.sim baselines``).
Existing scenes and caches are reused, so a rerun only scores.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from training.sim.dataset import DatasetOptions, make_dataset
from training.sim.difficulty import baseline_table


def _features(scene: Path, out: Path) -> tuple[str, bool, str]:
    target = out / f"{scene.name}.npz"
    if target.is_file():
        return scene.name, True, ""
    done = subprocess.run([sys.executable, "-m", "vehicle_sdk", "features", str(scene), "--out", str(target), "--quiet"],
                          capture_output=True, text=True)
    return scene.name, done.returncode == 0, done.stderr.strip().splitlines()[-1] if done.returncode else ""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=40)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("/work/cache/sim/difficulty"))
    parser.add_argument("--png", type=Path, default=None)
    args = parser.parse_args()
    started = time.perf_counter()
    if not (args.out / "splits.json").is_file():
        make_dataset(DatasetOptions(seed=args.seed, train=0, validation=0, test=args.scenes, seconds=args.seconds,
                                    workers=args.workers), args.out)
    simulated_s = time.perf_counter() - started
    features = args.out.with_name(args.out.name + "_features")
    features.mkdir(parents=True, exist_ok=True)
    scenes = sorted(p for p in args.out.iterdir() if (p / "scene.json").is_file())
    with ThreadPoolExecutor(args.workers) as pool:
        for name, ok, error in pool.map(lambda s: _features(s, features), scenes):
            if not ok:
                print(f"front end failed on {name}: {error}", file=sys.stderr)
    featured_s = time.perf_counter() - started - simulated_s
    text, _ = baseline_table(args.out, features, args.out.with_name(args.out.name + "_windows"), args.png)
    print(text)
    print(f"wall: simulate {simulated_s:.0f} s, front end {featured_s:.0f} s, "
          f"score {time.perf_counter() - started - simulated_s - featured_s:.0f} s")


if __name__ == "__main__":
    main()
