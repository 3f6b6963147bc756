"""``python -m training.sim``: simulated recordings of people with phones, in the recording folder format (docs/contracts.md).

    python -m training.sim scene --seed 7 --people 5 --seconds 30 --out /work/cache/sim/one
    python -m training.sim scene --seed 7 --people 4 --seconds 15 --standing --out /work/cache/sim/standing
    python -m training.sim dataset --out /work/cache/sim/set --workers 2
    python -m training.sim sheet /work/cache/sim/one --out sheet.png
    python -m training.sim realism
    python -m training.sim baselines --recordings /work/cache/sim/set --features /work/cache/sim/features

Everything is simulated and labelled so (truth.json "simulation", manifest.json "simulated").
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from training.sim.gestures import RIDER_ANSWERS

DEFAULT_REAL_IMU = Path(__file__).resolve().parents[4] / ".." / "shared" / "data" / "real_imu"


def _scene(args: argparse.Namespace) -> int:
    from training.sim.dataset import simulate_world_scene

    if args.standing:
        from training.sim.scene import SceneOptions, simulate_scene

        if args.world != "studio":
            print("scene: --standing is a studio-world scene", file=sys.stderr)
            return 2
        summary = simulate_scene(SceneOptions(seed=args.seed, people=args.people, seconds=args.seconds, standing=True,
                                              rider_answer=args.rider_answer), args.out)
    else:
        summary = simulate_world_scene(args.world, args.seed, args.seconds, args.out, args.people)
    print(
        json.dumps(
            {
                "out": str(summary.folder),
                "people": summary.people,
                "devices": summary.devices,
                "frames": summary.frames,
                "timings_s": {k: round(v, 3) for k, v in summary.timings_s.items()},
            }
        )
    )
    return 0


def _dataset(args: argparse.Namespace) -> int:
    from training.sim.dataset import DatasetOptions, make_dataset

    options = DatasetOptions(
        seed=args.seed, train=args.train, validation=args.val, test=args.test, seconds=args.seconds, workers=args.workers,
        world=args.world,
    )
    manifest = make_dataset(options, args.out, progress=not args.quiet)
    print(json.dumps({"out": str(args.out), "scenes": len(manifest["scenes"]), "wall_s": manifest["wall_s"]}))
    return 0


def _sheet(args: argparse.Namespace) -> int:
    from training.sim.contact_sheet import contact_sheet

    print(contact_sheet(args.folder, args.out, tiles=args.tiles))
    return 0


def _realism(args: argparse.Namespace) -> int:
    from training.sim.realism import realism_table

    print(realism_table(args.real_imu, range(args.walkers), args.png))
    return 0


def _baselines(args: argparse.Namespace) -> int:
    from training.sim.difficulty import baseline_table

    text, _ = baseline_table(args.recordings, args.features, args.cache, args.png, progress=not args.quiet)
    print(text)
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m training.sim", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    scene = commands.add_parser("scene", help="simulate one scene into a recording folder")
    scene.add_argument("--seed", type=int, required=True, help="everything random follows from it")
    scene.add_argument("--people", type=int, default=None, help="number of people (default: 2-8 from the seed)")
    scene.add_argument("--seconds", type=float, default=30.0, help="scene length (default 30)")
    scene.add_argument("--out", type=Path, required=True, help="recording folder to write")
    scene.add_argument("--standing", action="store_true",
                       help="everyone stands; the vehicle asks the rider for a gesture (requests.jsonl), the rider "
                            "answers or not, bystanders may wave or answer another vehicle")
    scene.add_argument("--rider-answer", choices=sorted(RIDER_ANSWERS), default=None,
                       help="with --standing: how the rider answers (default: drawn from the seed)")
    scene.add_argument("--world", choices=["studio", "street"], default="studio",
                       help="studio: static camera, paved square; street: a vehicle driving up, street clutter, "
                            "id-less detections (default studio)")
    scene.set_defaults(run=_scene)

    dataset = commands.add_parser("dataset", help="simulate train / val / test scenes with splits.json and a manifest")
    dataset.add_argument("--out", type=Path, required=True, help="folder for the scenes (outside the repository)")
    dataset.add_argument("--seed", type=int, default=0, help="data set seed (default 0)")
    dataset.add_argument("--train", type=int, default=200, help="training scenes (default 200)")
    dataset.add_argument("--val", type=int, default=20, help="validation scenes (default 20)")
    dataset.add_argument("--test", type=int, default=40, help="test scenes (default 40)")
    dataset.add_argument("--seconds", type=float, default=30.0, help="length of each scene (default 30)")
    dataset.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    dataset.add_argument("--world", choices=["studio", "street"], default="studio", help="which world (default studio)")
    dataset.add_argument("--quiet", action="store_true", help="no progress bar")
    dataset.set_defaults(run=_dataset)

    sheet = commands.add_parser("sheet", help="contact sheet PNG of a recording folder")
    sheet.add_argument("folder", type=Path, help="recording folder")
    sheet.add_argument("--out", type=Path, required=True, help="PNG to write")
    sheet.add_argument("--tiles", type=int, default=8, help="frames on the sheet (default 8)")
    sheet.set_defaults(run=_sheet)

    realism = commands.add_parser("realism", help="simulated vs real phone motion statistics (table, optional PNG)")
    realism.add_argument("--real-imu", type=Path, default=DEFAULT_REAL_IMU, help="the shared real_imu folder")
    realism.add_argument("--walkers", type=int, default=12, help="simulated walkers per placement (default 12)")
    realism.add_argument("--png", type=Path, default=None, help="also draw the table as a PNG")
    realism.set_defaults(run=_realism)

    baselines = commands.add_parser("baselines", help="baselines 1-4 on the test split, accuracy per N")
    baselines.add_argument("--recordings", type=Path, required=True, help="data set folder (splits.json)")
    baselines.add_argument("--features", type=Path, required=True, help="vehicle_sdk feature caches, <scene>.npz")
    baselines.add_argument("--cache", type=Path, default=Path("/work/cache/sim/windows"), help="window cache folder")
    baselines.add_argument("--png", type=Path, default=None, help="also draw the table as a PNG")
    baselines.add_argument("--quiet", action="store_true", help="no progress bars")
    baselines.set_defaults(run=_baselines)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    return int(args.run(args))


if __name__ == "__main__":
    sys.exit(main())
