"""Engine cost per window and phone, by part, fp32 against int8 in the same run; and int8 variants' accuracy.

On real window inputs of a simulated scene (its ``features.npz``, ``imu/*.csv`` and ``truth.json``): every window
with at least ``--candidates`` tracks with superpixels, the first ``--candidates`` of them, and the phones of the
scene whose IMU covers it. For every encoder set of ``--models`` (an ensemble: each member, summed) and every
precision, one thread (onnxruntime ``intra_op_num_threads=1``):

- ``imu``: the IMU encoder on one phone's window; ``imu_batch``: on all ``--phones`` phones' windows in one call
  (timed for the record; the engine embeds each phone alone, ``Encoders.distances_by_phone`` says why);
- ``visual``: every candidate's superpixel rows in one call, the whole graph on every row (``before``), or its flow
  part on the rows and its body part once per candidate (``after``, ``vehicle_sdk.encoder_graphs``);
  ``flow_part`` / ``body_part`` the two calls of ``after`` alone;
- ``distance``: one phone against every candidate; ``evidence``: the engine's decision on those distances
  (motion std, sequential evidence, results line);
- ``physics_cue``: the physics cue the engine fuses (``vehicle_sdk.matching.physics``): every candidate's bounce once
  per window (``track_bounces``), then one phone's correlation with each (``track_physics_distances``), and per
  phone with ``--phones`` phones sharing the window.

Per window and phone: ``before`` = imu + visual(whole) + distance + evidence, one phone at a time (the engine
until now); ``after`` = visual(split) / phones + imu + distance + evidence, the window's tracks embedded
once for all its phones (``MatchEngine.decide_window``); ``after, one phone`` the same with one phone. Medians
over windows × repeats, every configuration timed in turn inside each repeat, so ratios come from one run.

``--variants`` adds int8 files quantised now from each set's fp32 files (``training.export.quantise``:
``dynamic-per-channel``, ``static-qdq`` calibrated on ``--calibration``'s windows); ``--accuracy`` scenes score
every variant against fp32 on the same windows: nearest-candidate agreement, distance error, and the share of
windows (carrier among ≥ 2 candidates) whose nearest candidate is the carrier.

    .venv/bin/python -m training.sim scene --seed 3 --seconds 10 --out /tmp/q/scene
    .venv/bin/python -m vehicle_sdk features /tmp/q/scene
    .venv/bin/python benchmarks/engine_latency.py --scene /tmp/q/scene --models models \\
        --variants dynamic-per-channel static-qdq --calibration /tmp/q/scene --accuracy /tmp/q/eval1[1-6]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np


@dataclass
class Window:
    step: object
    tracks: list
    imu: dict  # device → [450, 6]
    carriers: dict  # device → track id


def scene_windows(folder: Path, spec, candidates: int | None) -> list[Window]:
    """The windows of a scene folder with their tracks (the first ``candidates``, or all when None, of those with
    superpixels; windows with fewer are skipped) and every phone's IMU window that covers them."""
    from shared_proto.imu.pipeline import process_csv

    from vehicle_sdk.features import FeatureOptions, read_feature_cache, window_steps
    from vehicle_sdk.imu_window import imu_window_of_series, series_covers

    log = read_feature_cache(folder / "features.npz").log
    series = {p.stem: process_csv(p) for p in sorted((folder / "imu").glob("*.csv"))}
    truth = json.loads((folder / "truth.json").read_text()) if (folder / "truth.json").is_file() else {}
    out = []
    for step in window_steps(log, FeatureOptions.for_window(spec)):
        usable = sorted((t for t in step.tracks if len(t.v)), key=lambda t: t.track_id)
        if candidates is not None:
            if len(usable) < candidates:
                continue
            usable = usable[:candidates]
        imu = {}
        for device, phone in series.items():
            if series_covers(phone, step.t0_utc_ns, step.t1_utc_ns):
                window = imu_window_of_series(phone, step.t0_utc_ns, step.t1_utc_ns, spec.imu_samples)
                if window.coverage >= spec.min_imu_coverage:
                    imu[device] = window.samples
        if imu and usable:
            out.append(Window(step, usable, imu, truth.get("carriers", {})))
    return out


def member_sets(folder: Path) -> list[tuple[Path, dict]]:
    from vehicle_sdk.encoders import read_card
    from vehicle_sdk.ensemble import ENSEMBLE_FORMAT, read_models_card

    card = read_models_card(folder)
    members = [folder / m for m in card["members"]] if card["format"] == ENSEMBLE_FORMAT else [folder]
    return [(m, read_card(m)) for m in members]


def open_set(member: Path, card: dict, precision: str, imu_path: Path, visual_path: Path, split: bool):
    from vehicle_sdk.encoders import Encoders, OnnxEncoders

    return Encoders(card, OnnxEncoders(imu_path, visual_path, threads=1, split_visual=split), precision, member)


def make_variants(members, methods, calibration: list[Window], scratch: Path) -> dict[str, list[tuple[Path, Path]]]:
    """Each int8 variant's (imu, visual) files per member, quantised from that member's fp32 files."""
    from vehicle_sdk.encoders import InputScales

    from training.export import quantise

    out: dict[str, list[tuple[Path, Path]]] = {}
    for method in methods:
        paths = []
        for index, (member, card) in enumerate(members):
            scales = InputScales.from_card(card)
            imu_feeds = [{"imu": (np.stack(list(w.imu.values())) / scales.imu).astype(np.float32)} for w in calibration]
            visual_feeds = []
            for w in calibration:
                owner = np.repeat(np.arange(len(w.tracks)), [len(t.v) for t in w.tracks])
                flow, shoulders, box = scales.visual(np.concatenate([t.v for t in w.tracks]),
                                                     np.stack([t.k for t in w.tracks])[owner],
                                                     np.stack([t.b for t in w.tracks])[owner])
                visual_feeds.append({"flow": flow, "shoulders": shoulders, "box_size": box})
            files = card["files"]
            target = scratch / f"{method}-{index}"
            target.mkdir(parents=True)
            imu = quantise(member / files["imu_encoder"]["fp32"], target / "imu.onnx", method, imu_feeds)
            visual = quantise(member / files["visual_encoder"]["fp32"], target / "visual.onnx", method, visual_feeds)
            paths.append((imu, visual))
        out[f"int8 {method}"] = paths
    return out


def _clock(run) -> float:
    began = time.perf_counter()
    run()
    return (time.perf_counter() - began) * 1e3


def time_parts(sets, window: Window, phones: int) -> dict[str, float]:
    """One window's parts for one configuration (its member sets), ms, summed over members."""
    from vehicle_sdk.encoders import embedding_distance, in_view_steps

    imu_one = next(iter(window.imu.values()))
    batch = np.stack([list(window.imu.values())[i % len(window.imu)] for i in range(phones)])
    parts = {"imu": 0.0, "imu_batch": 0.0, "visual": 0.0, "distance": 0.0, "flow_part": 0.0, "body_part": 0.0}
    for encoders in sets:
        parts["imu"] += _clock(lambda: encoders.embed_imu(imu_one))
        parts["imu_batch"] += _clock(lambda: encoders.embed_imu(batch))
        visual = []
        parts["visual"] += _clock(lambda: visual.append(encoders.embed_tracks(window.tracks)))
        imu_embedding = encoders.embed_imu(imu_one)
        in_view = in_view_steps(np.stack([t.b for t in window.tracks])) if encoders.in_view_distance else None
        parts["distance"] += _clock(lambda: embedding_distance(imu_embedding, visual[0], in_view))
        if encoders.sessions.split:
            sessions, scales = encoders.sessions, encoders.scales
            owner = np.repeat(np.arange(len(window.tracks)), [len(t.v) for t in window.tracks])
            flow, _, _ = scales.visual(np.concatenate([t.v for t in window.tracks]),
                                       np.stack([t.k for t in window.tracks])[owner],
                                       np.stack([t.b for t in window.tracks])[owner])
            _, shoulders, box = scales.visual(np.zeros((len(window.tracks), *flow.shape[1:]), np.float32),
                                              np.stack([t.k for t in window.tracks]), np.stack([t.b for t in window.tracks]))
            parts["flow_part"] += _clock(lambda: sessions._flow.run(None, {"flow": flow}))
            parts["body_part"] += _clock(lambda: sessions._body.run(None, {"shoulders": shoulders, "box_size": box}))
    return parts


def evidence_ms(engine, window: Window, distances: dict[int, float]) -> float:
    from vehicle_sdk.imu_window import ImuWindow

    device, samples = next(iter(window.imu.items()))
    imu = ImuWindow(np.arange(len(samples), dtype=np.int64), samples, np.zeros(len(samples), bool))
    return _clock(lambda: engine.decide("bench", window.step.start_frame, window.tracks, imu, {}, {}, distances))


def physics_ms(window: Window, fps: float) -> tuple[float, float]:
    """(every candidate's bounce, one phone's distances to them), ms."""
    from vehicle_sdk.matching.physics import track_bounces, track_physics_distances

    samples = next(iter(window.imu.values()))
    bounces: list[dict] = []
    made = _clock(lambda: bounces.append(track_bounces(window.tracks, fps)))
    return made, _clock(lambda: track_physics_distances(samples, bounces[0], fps))


def combined_distances(sets, window: Window) -> dict[str, dict[int, float]]:
    from vehicle_sdk.ensemble import combine_distances

    per_member = [s.distances_by_phone(window.imu, window.tracks) for s in sets]
    out = {}
    for device in window.imu:
        ids = list(per_member[0][device])
        values = combine_distances([[m[device][i] for i in ids] for m in per_member])
        out[device] = dict(zip(ids, (float(v) for v in values)))
    return out


def accuracy(configs: dict[str, list], scenes: list[list[Window]]) -> dict[str, dict]:
    """Each configuration against fp32 (split) on the same windows and phones."""
    reference = configs["fp32"]
    out = {}
    rows = {name: [] for name in configs}
    for windows in scenes:
        for window in windows:
            ref = combined_distances(reference, window)
            for name, sets in configs.items():
                got = ref if sets is reference else combined_distances(sets, window)
                for device, distances in got.items():
                    expected = ref[device]
                    ids = list(expected)
                    carrier = window.carriers.get(device)
                    rows[name].append((
                        min(distances, key=distances.get) == min(expected, key=expected.get),
                        max(abs(distances[i] - expected[i]) / expected[i] for i in ids),
                        (min(distances, key=distances.get) == carrier) if carrier in distances and len(ids) >= 2 else None,
                    ))
    for name, values in rows.items():
        scored = [hit for _, _, hit in values if hit is not None]
        errors = [e for _, e, _ in values]
        out[name] = {"phone_windows": len(values), "nearest_agrees_with_fp32": float(np.mean([a for a, _, _ in values])),
                     "distance_rel_error_median": float(np.median(errors)), "distance_rel_error_max": float(np.max(errors)),
                     "carrier_nearest": float(np.mean(scored)) if scored else None, "carrier_windows": len(scored)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", type=Path, required=True, help="scene folder with features.npz, imu/, truth.json")
    parser.add_argument("--models", type=Path, default=Path("models"))
    parser.add_argument("--candidates", type=int, default=5)
    parser.add_argument("--phones", type=int, default=5, help="phones sharing a window in the `after` row")
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--variants", nargs="*", default=[], choices=["dynamic-per-channel", "static-qdq"])
    parser.add_argument("--calibration", type=Path, help="scene whose windows calibrate static quantisation")
    parser.add_argument("--accuracy", type=Path, nargs="*", default=[], help="scenes scored against fp32")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    from vehicle_sdk.engine import EngineOptions, MatchEngine

    members = member_sets(args.models)
    spec = __import__("vehicle_sdk.window", fromlist=["WindowSpec"]).WindowSpec.from_card(members[0][1])
    windows = scene_windows(args.scene, spec, args.candidates)
    if not windows:
        raise SystemExit(f"no window of {args.scene} has {args.candidates} candidates")
    with tempfile.TemporaryDirectory() as scratch:
        files = {precision: [(m / c["files"]["imu_encoder"][precision], m / c["files"]["visual_encoder"][precision])
                             for m, c in members] for precision in ("fp32", "int8")}
        if args.variants:
            calibration = scene_windows(args.calibration or args.scene, spec, None)
            files.update(make_variants(members, args.variants, calibration, Path(scratch)))
        configs = {}
        for name, paths in files.items():
            for split in (False, True):
                configs[(name, split)] = [open_set(m, c, name, imu, visual, split)
                                          for (m, c), (imu, visual) in zip(members, paths)]
        engine = MatchEngine(None, EngineOptions.from_card(members[0][1]))
        engine.encoders = configs[("fp32", True)][0]  # the decision's cost does not depend on the encoders
        samples: dict[tuple, list[dict]] = {key: [] for key in configs}
        evidence, physics = [], []
        for _ in range(args.repeats):
            for window in windows:
                for key, sets in configs.items():
                    samples[key].append(time_parts(sets, window, args.phones))
                distances = {t.track_id: 1.0 + 0.1 * i for i, t in enumerate(window.tracks)}
                evidence.append(evidence_ms(engine, window, distances))
                physics.append(physics_ms(window, spec.fps))
        evidence_median = statistics.median(evidence)
        physics_cue = {"track_bounces": statistics.median(b for b, _ in physics),
                       "one_phone": statistics.median(p for _, p in physics),
                       "per_phone": statistics.median(b / args.phones + p for b, p in physics)}
        table = {}
        for (name, split), rows in samples.items():
            median = {part: statistics.median(r[part] for r in rows) for part in rows[0]}
            row = table.setdefault(name, {"evidence": evidence_median})
            if split:
                row.update({f"after_{k}": v for k, v in median.items()})
                row["after_per_phone_ms"] = statistics.median(
                    r["visual"] / args.phones + r["imu"] + r["distance"] for r in rows) + evidence_median
                row["after_one_phone_ms"] = statistics.median(
                    r["imu"] + r["visual"] + r["distance"] for r in rows) + evidence_median
            else:
                row.update({f"before_{k}": v for k, v in median.items() if k not in ("flow_part", "body_part")})
                row["before_per_phone_ms"] = statistics.median(
                    r["imu"] + r["visual"] + r["distance"] for r in rows) + evidence_median
        fp32 = table["fp32"]
        ratios = {name: {key: row[key] / fp32[key] for key in ("before_per_phone_ms", "after_one_phone_ms",
                                                                 "after_per_phone_ms", "after_visual", "after_imu")}
                  for name, row in table.items() if name != "fp32"}
        rows_per_window = statistics.median(sum(len(t.v) for t in w.tracks) for w in windows)
        scores = None
        if args.accuracy:
            split_configs = {name: configs[(name, True)] for name in files}
            scores = accuracy(split_configs, [scene_windows(s, spec, None) for s in args.accuracy])
    report = {
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {platform.processor() or ''} ({__import__('os').cpu_count()} cores), "
                   "onnxruntime CPU, 1 thread",
        "models": str(args.models), "members": [m.name for m, _ in members], "scene": str(args.scene),
        "windows": len(windows), "candidates": args.candidates, "phones": args.phones, "repeats": args.repeats,
        "superpixel_rows_per_window_median": rows_per_window,
        "median_ms": table, "over_fp32": ratios, "accuracy_against_fp32": scores, "physics_cue_median_ms": physics_cue,
    }
    text = json.dumps(report, indent=1)
    if args.json:
        args.json.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
