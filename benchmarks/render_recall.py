"""What a real detector sees in the renders: recall by true box height on real clips, studio and street renders.

    nice -n 15 .venv/bin/python benchmarks/render_recall.py --yolo-model /tmp/yoloexp/yolo11n-pose-640.onnx \\
        [--frames 150] [--scenes 6] [--json OUT.json] [--png docs/simulator_detector_recall.png]

Issue #25 item 2 asks whether the simulator's people are found at about the rate real people of the same
pixel height are. Detectors: MoveNet MultiPose 256 (the default, ``create_detector("movenet")``, its floor
0.1) and the opt-in YOLO11n-pose reference (an ONNX of your own, boxes of confidence ≥ 0.5). A true box counts
as found when a detection matches it one-to-one (greedy by IoU) at IoU ≥ 0.5. Sources and their truth:

- real: every clip in ../shared/data/real_video/intel_sample_videos; no labels, so the truth is YOLO's own
  boxes (≥ 0.5), and YOLO's recall there is 1 by construction (MoveNet is measured against it);
- studio: ``--studio`` folders ``test_*`` (first ``--scenes``); no true-box file, so the proxy truth is the
  rows of detections.txt whose id is one of a person's tracks in truth.json (the drawn boxes with the
  simulated detector's jitter, 3 % of the width and 2 % of the height, and its ~2 % misses; its false
  positives carry fresh ids and are left out);
- street: ``--street`` folders ``test_*``; truth_boxes.txt (every person's drawn box with ≥ 10 % visible).

Every ``k``-th frame is read, ``k`` chosen so that about ``--frames`` frames of each clip or scene are used.
Heights are binned in pixels of the source video (``--bins``) and, because the detectors resize the whole
frame (MoveNet: longer side to 256 px), also in pixels of MoveNet's input. Precision per source is matched
detections over all detections. One thread everywhere (onnxruntime intra-op 1, OpenCV 1, OMP 1).
Prints a JSON line per clip or scene, then markdown tables; ``--json`` keeps the whole report, ``--png``
draws the curves.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from vehicle_sdk.boxes import pairwise_iou  # noqa: E402
from vehicle_sdk.perception.detectors import PersonDetector, create_detector  # noqa: E402
from vehicle_sdk.perception.recording import read_mot_detections  # noqa: E402
from vehicle_sdk.perception.types import Detections, Frame  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CLIPS = ROOT.parent / "shared" / "data" / "real_video" / "intel_sample_videos"
STUDIO = Path("/work/cache/worlds/studio")
STREET = Path("/work/cache/worlds/street")
SOURCE_BINS = (40.0, 80.0, 160.0, 320.0)
INPUT_BINS = (10.0, 20.0, 40.0, 80.0)  # the same boxes in pixels of MoveNet's 256-px input
MOVENET_INPUT = 256
YOLO_FLOOR = 0.5
DETECTORS = ("movenet", "yolo")


def match(found: np.ndarray, truth: np.ndarray, threshold: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Greedy one-to-one matching by falling IoU, pairs at IoU ≥ ``threshold``: (truth matched bool [T],
    found matched bool [F])."""
    truth_hit, found_hit = np.zeros(len(truth), bool), np.zeros(len(found), bool)
    if not len(found) or not len(truth):
        return truth_hit, found_hit
    overlap = pairwise_iou(found, truth)
    while overlap.size and overlap.max() >= threshold:
        i, j = np.unravel_index(np.argmax(overlap), overlap.shape)
        found_hit[i], truth_hit[j] = True, True
        overlap[i, :] = 0
        overlap[:, j] = 0
    return truth_hit, found_hit


def bin_labels(edges: tuple[float, ...]) -> list[str]:
    """``<a``, ``a–b`` …, ``≥z`` for the bin edges."""
    def fmt(v: float) -> str:
        return f"{v:g}"
    return [f"<{fmt(edges[0])}"] + [f"{fmt(a)}–{fmt(b)}" for a, b in zip(edges, edges[1:])] + [f"≥{fmt(edges[-1])}"]


def binned_recall(heights: np.ndarray, hit: np.ndarray, edges: tuple[float, ...]) -> list[dict]:
    """Per height bin: ``{"bin", "truth", "found", "recall"}`` (recall None for an empty bin)."""
    index = np.searchsorted(np.asarray(edges), np.asarray(heights, float), side="right")
    out = []
    for k, label in enumerate(bin_labels(edges)):
        inside = index == k
        n, found = int(inside.sum()), int(np.asarray(hit)[inside].sum())
        out.append({"bin": label, "truth": n, "found": found, "recall": round(found / n, 3) if n else None})
    return out


@dataclass
class Tally:
    """Every true box of one source (height in source px, in MoveNet-input px, found by each detector) and
    every detection's matched flag per detector."""

    heights: list[float] = field(default_factory=list)
    input_heights: list[float] = field(default_factory=list)
    hit: dict[str, list[bool]] = field(default_factory=lambda: {d: [] for d in DETECTORS})
    found: dict[str, list[bool]] = field(default_factory=lambda: {d: [] for d in DETECTORS})
    frames: int = 0
    units: list[dict] = field(default_factory=list)

    def add(self, truth: np.ndarray, found: dict[str, np.ndarray], frame_wh: tuple[int, int]) -> None:
        scale = MOVENET_INPUT / max(frame_wh)
        height = truth[:, 3] - truth[:, 1] if len(truth) else np.zeros(0)
        self.heights += height.tolist()
        self.input_heights += (height * scale).tolist()
        for name, boxes in found.items():
            truth_hit, found_hit = match(boxes, truth)
            self.hit[name] += truth_hit.tolist()
            self.found[name] += found_hit.tolist()
        self.frames += 1

    def summary(self) -> dict:
        heights, input_heights = np.array(self.heights), np.array(self.input_heights)
        out: dict = {"frames": self.frames, "truth_boxes": len(heights),
                     "median_height_px": round(float(np.median(heights)), 1) if len(heights) else None, "units": self.units}
        for name in DETECTORS:
            hit, found = np.array(self.hit[name], bool), np.array(self.found[name], bool)
            out[name] = {
                "recall": round(float(hit.mean()), 3) if len(hit) else None,
                "precision": round(float(found.mean()), 3) if len(found) else None,
                "detections": int(len(found)),
                "by_source_px": binned_recall(heights, hit, SOURCE_BINS),
                "by_input_px": binned_recall(input_heights, hit, INPUT_BINS),
            }
        return out


def sampled_frames(path: Path, wanted: int) -> tuple[list[Frame], int]:
    """Every k-th frame of a video or GIF (k = ceil(frames / wanted)) and k; frames that are skipped are only
    grabbed, not decoded."""
    capture = cv2.VideoCapture(str(path))
    total = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    if total <= 0:  # some GIF readers report no count: read them whole
        total = sum(1 for _ in iter(lambda: capture.grab(), False))
        capture.release()
        capture = cv2.VideoCapture(str(path))
    step = max(1, -(-total // max(wanted, 1)))
    frames, index = [], 0
    while capture.grab():
        if index % step == 0:
            ok, image = capture.retrieve()
            if ok:
                frames.append(Frame(index, 0, image))
        index += 1
    capture.release()
    return frames, step


def person_ids(truth_json: Path) -> set[int]:
    """Every track id that truth.json gives one of its people (the studio detector's false positives have
    other ids)."""
    people = json.loads(truth_json.read_text())["people"]
    return {int(t["id"]) for p in people for t in p["tracks"]}


def detect_all(detectors: dict[str, PersonDetector], frame: Frame) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    found, ms = {}, {}
    for name, detector in detectors.items():
        start = time.perf_counter()
        found[name] = detector.detect(frame)
        ms[name] = (time.perf_counter() - start) * 1e3
    found["yolo"] = found["yolo"][found["yolo"].confidence >= YOLO_FLOOR]
    return {n: d.xyxy_px for n, d in found.items()}, ms


def run_real(detectors: dict[str, PersonDetector], clips: Path, wanted: int, tally: Tally) -> None:
    for path in sorted(p for p in clips.iterdir() if p.is_file()):
        frames, step = sampled_frames(path, wanted)
        before = len(tally.heights)
        for frame in frames:
            found, _ = detect_all(detectors, frame)
            tally.add(found["yolo"], found, frame.size_px)
        unit = {"source": "real", "unit": path.name, "frames": len(frames), "every": step,
                "truth_boxes": len(tally.heights) - before}
        tally.units.append(unit)
        print(json.dumps(unit), flush=True)


def run_world(world: str, detectors: dict[str, PersonDetector], folders: list[Path], wanted: int, tally: Tally) -> None:
    for folder in folders:
        scene = json.loads((folder / "scene.json").read_text())
        count = sum(1 for _ in (folder / "frames.csv").open()) - 1
        if world == "studio":
            ids = person_ids(folder / "truth.json")
            rows = read_mot_detections(folder / "detections.txt", count, Counter())
            truth = {f: d[np.isin(d.track_id, list(ids))] for f, d in rows.items()}
        else:
            truth = read_mot_detections(folder / "truth_boxes.txt", count, Counter())
        frames, step = sampled_frames(folder / "video.mp4", wanted)
        before, ms = len(tally.heights), {d: [] for d in DETECTORS}
        for frame in frames:
            found, cost = detect_all(detectors, frame)
            for name in DETECTORS:
                ms[name].append(cost[name])
            tally.add(truth.get(frame.index, Detections.empty()).xyxy_px, found, (scene["width"], scene["height"]))
        unit = {"source": world, "unit": folder.name, "size": f"{scene['width']}x{scene['height']}", "frames": len(frames),
                "every": step, "truth_boxes": len(tally.heights) - before,
                **{f"{d}_ms": round(float(np.median(ms[d])), 1) for d in DETECTORS}}
        tally.units.append(unit)
        print(json.dumps(unit), flush=True)


def markdown(report: dict) -> str:
    sources = [s for s in ("real", "studio", "street") if s in report]
    lines = []
    for key, title in (("by_source_px", "true box height, px of the source video"),
                       ("by_input_px", "true box height, px of MoveNet's 256-px input")):
        labels = [b["bin"] for b in report[sources[0]]["movenet"][key]]
        lines += [f"Recall by {title} (found / true boxes):", "",
                  "| source | detector | " + " | ".join(labels) + " | all | precision |",
                  "|---|---|" + "---|" * (len(labels) + 2)]
        for source in sources:
            for name in DETECTORS:
                cells = [f"{b['recall']:.2f} ({b['found']}/{b['truth']})" if b["truth"] else "—"
                         for b in report[source][name][key]]
                entry = report[source][name]
                note = " (= truth)" if source == "real" and name == "yolo" else ""
                lines.append(f"| {source} | {name}{note} | " + " | ".join(cells)
                             + f" | {entry['recall']:.2f} | {entry['precision']:.2f} |")
        lines.append("")
        lines += [f"MoveNet, renders minus real, points per bin ({title}):", "",
                  "| world | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
        real = report["real"]["movenet"][key] if "real" in report else None
        for source in (s for s in sources if s != "real" and real is not None):
            cells = []
            for r, s in zip(real, report[source]["movenet"][key]):
                cells.append(f"{100 * (s['recall'] - r['recall']):+.0f}" if r["truth"] and s["truth"] else "—")
            lines.append(f"| {source} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def figure(report: dict, path: Path) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    colours = {"real": "black", "studio": "tab:blue", "street": "tab:orange"}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, key, title in ((axes[0], "by_source_px", "true box height (px, source video)"),
                           (axes[1], "by_input_px", "true box height (px, MoveNet's 256-px input)")):
        for source in (s for s in ("real", "studio", "street") if s in report):
            for name, style in (("movenet", "-o"), ("yolo", "--s")):
                if source == "real" and name == "yolo":
                    continue  # the truth itself
                bins = report[source][name][key]
                xs = [i for i, b in enumerate(bins) if b["truth"] >= 10]
                ax.plot(xs, [bins[i]["recall"] for i in xs], style, color=colours[source],
                        label=f"{name} on {source}" + (" (vs YOLO boxes)" if source == "real" else ""))
        labels = [b["bin"] for b in report["real" if "real" in report else "studio"]["movenet"][key]]
        ax.set_xticks(range(len(labels)), labels)
        ax.set_xlabel(title)
        ax.grid(alpha=0.3)
        ax.set_ylim(0, 1.02)
    axes[0].set_ylabel("recall (IoU ≥ 0.5)")
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle("Recall by box height: real clips (YOLO-640 boxes as truth) and simulated renders "
                 "(bins with ≥ 10 true boxes)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__.split("\n\n", 2)[2],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--yolo-model", type=Path, required=True, help="YOLO11n-pose ONNX (640 px), the reference")
    parser.add_argument("--clips", type=Path, default=CLIPS, help=f"real clips (default {CLIPS})")
    parser.add_argument("--studio", type=Path, default=STUDIO, help=f"studio world folder (default {STUDIO})")
    parser.add_argument("--street", type=Path, default=STREET, help=f"street world folder (default {STREET})")
    parser.add_argument("--scenes", type=int, default=6, help="test scenes per world (default 6)")
    parser.add_argument("--frames", type=int, default=150, help="about this many frames per clip or scene (default 150)")
    parser.add_argument("--sources", default="real,studio,street", help="comma-separated subset to run")
    parser.add_argument("--json", type=Path, help="write the report here")
    parser.add_argument("--png", type=Path, help="draw the recall curves here")
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)
    detectors: dict[str, PersonDetector] = {
        "movenet": create_detector("movenet"),
        "yolo": create_detector("yolo", model_path=args.yolo_model, min_confidence=YOLO_FLOOR),
    }
    report: dict = {"yolo_model": args.yolo_model.name, "frames_per_unit": args.frames, "yolo_floor": YOLO_FLOOR}
    for source in args.sources.split(","):
        tally = Tally()
        if source == "real":
            run_real(detectors, args.clips, args.frames, tally)
        else:
            root = args.studio if source == "studio" else args.street
            folders = sorted(root.glob("test_*"))[: args.scenes]
            run_world(source, detectors, folders, args.frames, tally)
        report[source] = tally.summary()
    print(markdown(report))
    if args.json:
        args.json.write_text(json.dumps(report, indent=1, ensure_ascii=False))
    if args.png:
        figure(report, args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
