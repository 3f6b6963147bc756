"""Time per simulated scene: wall seconds per simulated second, by stage, median over scenes.

    .venv/bin/python benchmarks/sim_scene.py --scenes 6 --seconds 30 --out /work/cache/sim/bench

Scenes are drawn exactly as the data set draws them (people 2-8 from the seed). Results go to
BENCHMARKS.md ("Simulator") by hand, with the machine and date.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
from pathlib import Path

import numpy as np

from training.sim.dataset import scene_seed
from training.sim.scene import SceneOptions, simulate_scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--out", type=Path, default=Path("/work/cache/sim/bench"))
    args = parser.parse_args()
    rows = []
    for index in range(args.scenes):
        folder = args.out / f"scene_{index:02d}"
        summary = simulate_scene(SceneOptions(seed=scene_seed(99, "bench", index), seconds=args.seconds), folder)
        total = sum(summary.timings_s.values())
        rows.append({"people": summary.people, "total_s": total, **summary.timings_s,
                     "video_mb": (folder / "video.mp4").stat().st_size / 1e6})
        print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in rows[-1].items()}))
        shutil.rmtree(folder)
    per_second = [r["total_s"] / args.seconds for r in rows]
    print(json.dumps({
        "machine": f"{platform.node()} {platform.processor() or platform.machine()}",
        "scenes": args.scenes,
        "seconds_per_scene": args.seconds,
        "median_wall_s_per_scene": round(float(np.median([r["total_s"] for r in rows])), 2),
        "median_wall_s_per_simulated_s": round(float(np.median(per_second)), 3),
        "max_wall_s_per_simulated_s": round(float(np.max(per_second)), 3),
        "median_stage_s": {k: round(float(np.median([r[k] for r in rows])), 2) for k in ("motion", "imu", "render", "annotate")},
        "median_people": float(np.median([r["people"] for r in rows])),
        "median_video_mb": round(float(np.median([r["video_mb"] for r in rows])), 2),
    }))


if __name__ == "__main__":
    main()
