"""fp32 vs int8 encoder latency for one window of 5 people, same run, onnxruntime CPU, one thread.

One window = the IMU encoder on [1, 450, 6] plus the visual encoder on every superpixel of 5
people ([5 K, 150, 2], [5 K, 150, 4], [5 K, 150, 2]). Uses the models in ``models/`` (or
``--models``); for an ensemble folder each member is timed and the window costs the sum of its
members (they run one after the other). With ``--untrained`` it exports freshly initialised encoders
of the default size to a temporary folder instead (latency does not depend on the weights).

    .venv/bin/python benchmarks/training_encoder_latency.py [--models models] [--superpixels 8] [--repeats 200]

This times the whole visual graph on every row, as the vehicle ran it until 2026-12-22; the vehicle now runs its
body part once per person (``vehicle_sdk.encoder_graphs``). ``benchmarks/engine_latency.py`` times what the engine
does per window and phone, by part, on real window inputs.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np


def _member_folders(folder: Path) -> list[Path]:
    """The exported sets a models folder holds: itself (also when it has no card, as ``--untrained``), or an
    ensemble card's members."""
    from vehicle_sdk.encoders import CARD_NAME
    from vehicle_sdk.ensemble import ENSEMBLE_FORMAT, read_models_card

    if not (folder / CARD_NAME).is_file():
        return [folder]
    card = read_models_card(folder)
    return [folder / m for m in card["members"]] if card["format"] == ENSEMBLE_FORMAT else [folder]


def _untrained_models(folder: Path) -> Path:
    import torch

    from training.config import EncoderConfig, TrainConfig, WindowConfig
    from training.export import export_onnx
    from training.models import ImuEncoder, VisualEncoder
    from training.normalisation import Normalisation
    from training.train import Checkpoint

    torch.set_num_threads(1)
    window, encoder = WindowConfig(), EncoderConfig()
    unit = Normalisation((1.0,) * 6, (1.0,) * 2, (1.0,) * 4, (1.0,) * 2)
    checkpoint = Checkpoint(ImuEncoder(encoder), VisualEncoder(encoder), window, encoder, TrainConfig(), unit, {})
    export_onnx(checkpoint, folder)
    return folder


def _time(run, repeats: int) -> float:
    for _ in range(10):
        run()
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        samples.append(time.perf_counter() - started)
    return statistics.median(samples) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", type=Path, default=Path("models"))
    parser.add_argument("--untrained", action="store_true", help="time freshly initialised encoders instead")
    parser.add_argument("--people", type=int, default=5)
    parser.add_argument("--superpixels", type=int, default=8, help="superpixels per person")
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()

    from vehicle_sdk.encoders import OnnxEncoders

    from training.export import IMU_FP32, IMU_INT8, VISUAL_FP32, VISUAL_INT8

    with tempfile.TemporaryDirectory() as scratch:
        folder = _untrained_models(Path(scratch)) if args.untrained else args.models
        rng = np.random.default_rng(0)
        rows = args.people * args.superpixels
        imu = rng.normal(size=(1, 450, 6)).astype(np.float32)
        flow = rng.normal(size=(rows, 150, 2)).astype(np.float32)
        shoulders = rng.normal(size=(rows, 150, 4)).astype(np.float32)
        box = rng.normal(size=(rows, 150, 2)).astype(np.float32)
        results: dict[str, dict] = {}
        for member in _member_folders(folder):
            for precision, (imu_name, visual_name) in {"fp32": (IMU_FP32, VISUAL_FP32), "int8": (IMU_INT8, VISUAL_INT8)}.items():
                encoders = OnnxEncoders(member / imu_name, member / visual_name, threads=1)
                timing = {
                    "imu_ms": _time(lambda: encoders.imu(imu), args.repeats),
                    "visual_ms": _time(lambda: encoders.visual(flow, shoulders, box), args.repeats),
                    "bytes": (member / imu_name).stat().st_size + (member / visual_name).stat().st_size,
                }
                timing["window_ms"] = timing["imu_ms"] + timing["visual_ms"]
                results.setdefault("members", {}).setdefault(member.name, {})[precision] = timing
                total = results.setdefault(precision, {"window_ms": 0.0, "bytes": 0})
                total["window_ms"] += timing["window_ms"]
                total["bytes"] += timing["bytes"]
    results["int8_over_fp32_window"] = results["int8"]["window_ms"] / results["fp32"]["window_ms"]
    print(json.dumps({
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {platform.processor() or ''} ({__import__('os').cpu_count()} cores), onnxruntime CPU, 1 thread",
        "models": "untrained, default size" if args.untrained else str(args.models),
        "people": args.people, "superpixels_per_person": args.superpixels, "repeats": args.repeats,
        "median": results,
    }, indent=1))


if __name__ == "__main__":
    main()
