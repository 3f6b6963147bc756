"""Where the encoders go wrong: nearest-candidate accuracy by the carrier's box height, phone placement and
role, by what the tracker did to the carrier's identity in the window, and who the confuser is.

    .venv/bin/python benchmarks/nearest_errors.py --dataset /work/cache/training/bench-f [--png FIGURE.png]

Reads each test scene's ``results.jsonl`` (``python -m vehicle_sdk locate SCENE --features SCENE/features.npz
--out SCENE/results.jsonl``), its ``features.npz`` and the simulator's ``truth.json``. A window counts when the
carrier is among two or more candidates and the phone moved. Height is the median box height of a track over the
window, px. The confuser is the person whose tracker span holds the nearest (wrong) candidate for most of the
window; a "group-mate" walks beside the carrier at the same speed and heading. The carrier's track is "whole"
when the simulated tracker reported the carrier under that one id in every frame of the window and under it no one
else, "part" when that id held only the carrier but not for the whole window (entering, leaving, or the id moved
to someone else), and "shared" when the id also held someone else in the window (an identity swap). SIMULATED.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vehicle_sdk.evaluate_command import Truth
from vehicle_sdk.features import PerceptionLog, read_feature_cache
from vehicle_sdk.matching import Decision
from vehicle_sdk.results_file import read_results

HEIGHT_BINS_PX = (0, 40, 60, 90, 140, np.inf)
SHARE_BINS = (0.0, 0.6, 0.8, 1.01)


@dataclass(frozen=True)
class CountedWindow:
    """One window where the carrier is a candidate among two or more."""

    carrier_height_px: float
    nearest_height_px: float
    right: bool
    placement: str
    role: str
    confuser: str
    track_state: str
    carrier_share: float
    candidates: int


def median_height_px(log: PerceptionLog, track: int, first_frame: int, last_frame: int) -> float:
    rows = (log.track_id == track) & (log.track_frame >= first_frame) & (log.track_frame <= last_frame)
    heights = log.track_xyxy_px[rows, 3] - log.track_xyxy_px[rows, 1]
    return float(np.median(heights)) if rows.any() else float("nan")


def frames_by_person(people: list[dict], track: int, first_frame: int, last_frame: int) -> dict[int, int]:
    """Per simulated person index, how many of frames first..last the tracker reported them under id ``track``."""
    frames: dict[int, int] = defaultdict(int)
    for person in people:
        for span in person["tracks"]:
            if span["id"] == track:
                overlap = min(span["last_frame"], last_frame) - max(span["first_frame"], first_frame) + 1
                if overlap > 0:
                    frames[person["person"]] += overlap
    return frames


def owner(people: list[dict], track: int, first_frame: int, last_frame: int) -> dict | None:
    """The simulated person the tracker reported under id ``track`` in most of frames first..last."""
    frames = frames_by_person(people, track, first_frame, last_frame)
    return people[max(frames, key=frames.__getitem__)] if frames else None


def track_state(people: list[dict], carrier: dict, track: int, first_frame: int, last_frame: int) -> tuple[str, float]:
    """What the tracker's id ``track`` held over frames first..last: "whole", "part" or "shared" (module doc),
    and the carrier's share of the frames the id was reported in."""
    frames = frames_by_person(people, track, first_frame, last_frame)
    share = frames[carrier["person"]] / max(1, sum(frames.values()))
    if any(count > 0 for person, count in frames.items() if person != carrier["person"]):
        return "shared", share
    return ("whole" if frames[carrier["person"]] >= last_frame - first_frame + 1 else "part"), share


def placement_at(person: dict, t_s: float) -> str:
    """The phone placement the simulator had ``person`` use at scene time ``t_s``."""
    current = "none"
    for entry in person["placements"]:
        if entry["start_s"] <= t_s:
            current = entry["placement"]
    return current


def relation(carrier: dict, confuser: dict | None) -> str:
    if confuser is None:
        return "none (no person)"
    if carrier["group"] is not None and confuser["group"] == carrier["group"]:
        return "group-mate"
    if confuser["device"] is not None:
        return "other phone carrier"
    return "other person"


def windows_of(scene: Path, results_name: str) -> list[CountedWindow]:
    truth, log = Truth.read(scene), read_feature_cache(scene / "features.npz").log
    document = json.loads((scene / "truth.json").read_text())
    fps = float(json.loads((scene / "scene.json").read_text())["fps"])
    people = document["people"]
    out = []
    for result in read_results(scene / results_name):
        carrier_track = truth.carrier_in(result)
        if (carrier_track not in result.distances or len(result.distances) < 2
                or result.decision is Decision.INSUFFICIENT_MOTION):
            continue
        carrier = people[document["devices"][result.device]["person"]]
        nearest = min(result.distances, key=result.distances.__getitem__)
        span = (result.window_start_frame, result.window_end_frame)
        middle_s = 0.5 * (span[0] + span[1]) / fps
        right = nearest == carrier_track
        confuser = "" if right else relation(carrier, owner(people, nearest, *span))
        out.append(CountedWindow(median_height_px(log, carrier_track, *span), median_height_px(log, nearest, *span),
                                 right, placement_at(carrier, middle_s), carrier["role"], confuser,
                                 *track_state(people, carrier, carrier_track, *span), len(result.distances)))
    return out


def print_breakdown(title: str, windows: list[CountedWindow], key: str) -> None:
    groups: dict[str, list[bool]] = defaultdict(list)
    for window in windows:
        groups[getattr(window, key)].append(window.right)
    print(f"\n| {title} | windows | nearest is the carrier |\n|---|---|---|")
    for name, rights in sorted(groups.items()):
        print(f"| {name} | {len(rights)} | {np.mean(rights):.3f} |")


TRACK_STATE_ROWS = {"whole": {"whole"}, "part": {"part"}, "shared": {"shared"}, "part or shared": {"part", "shared"},
                    "all": {"whole", "part", "shared"}}
"""Rows of the track-state table: their label and the carrier track states they pool."""


def accuracy_by_n(windows: list[CountedWindow], states: set[str]) -> list[list[bool]]:
    """Right/wrong of the windows whose carrier track state is in ``states``, per N = 2, 3, 4, 5, 6+."""
    members = [w for w in windows if w.track_state in states]
    return [[w.right for w in members if min(w.candidates, 6) == n] for n in range(2, 7)]


def print_by_track_state(windows: list[CountedWindow]) -> None:
    """Accuracy by the carrier's track state, pooled and by candidates (Table II's N, 6+ pooled)."""
    print("\n| carrier's track in the window | windows | nearest is the carrier | N = 2 | 3 | 4 | 5 | 6+ | mean N = 2..5 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for state, states in TRACK_STATE_ROWS.items():
        by_n = accuracy_by_n(windows, states)
        pooled = [right for column in by_n for right in column]
        cells = [f"{np.mean(r):.3f} ({len(r)})" if r else "–" for r in by_n]
        mean = np.mean([np.mean(r) for r in by_n[:4] if r])
        print(f"| {state} | {len(pooled)} | {np.mean(pooled):.3f} | {' | '.join(cells)} | {mean:.3f} |")
    shared = [w for w in windows if w.track_state == "shared"]
    print("\n| shared id: the carrier's share of its frames | windows | nearest is the carrier |\n|---|---|---|")
    for low, high in zip(SHARE_BINS[:-1], SHARE_BINS[1:]):
        rights = [w.right for w in shared if low <= w.carrier_share < high]
        if rights:
            print(f"| {low:.1f}–{min(high, 1.0):.1f} | {len(rights)} | {np.mean(rights):.3f} |")


def plot_by_track_state(windows: list[CountedWindow], path: Path) -> None:
    """Bars of accuracy per N for each track state, with the 0.95 goal drawn across."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    states = ("whole", "part", "shared", "all")
    labels = ["N = 2", "3", "4", "5", "6+"]
    fig, ax = plt.subplots(figsize=(8, 3.6))
    width = 0.8 / len(states)
    for k, state in enumerate(states):
        by_n = accuracy_by_n(windows, TRACK_STATE_ROWS[state])
        heights = [np.mean(r) if r else 0.0 for r in by_n]
        x = np.arange(len(labels)) + (k - (len(states) - 1) / 2) * width
        bars = ax.bar(x, heights, width, label=f"{state} ({sum(map(len, by_n))} windows)")
        for bar, column in zip(bars, by_n):
            ax.text(bar.get_x() + bar.get_width() / 2, 0.02, str(len(column)), ha="center", va="bottom",
                    fontsize=6, rotation=90, color="white")
    ax.axhline(0.95, color="black", linestyle="--", linewidth=0.8)
    ax.text(len(labels) - 0.45, 0.935, "goal 0.95", fontsize=7, ha="right", va="top")
    ax.set_xticks(np.arange(len(labels)), labels)
    ax.set_ylim(0, 1.2)
    ax.set_yticks(np.arange(0, 1.01, 0.2))
    ax.set_ylabel("nearest candidate is the carrier")
    ax.set_title("by what the tracker did to the carrier's id in the window (SIMULATED)", fontsize=9)
    ax.legend(fontsize=7, loc="upper center", ncol=len(states), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, required=True, help="dataset with test_* (or a_test_*) scene folders")
    parser.add_argument("--results", default="results.jsonl", help="results file name inside each scene")
    parser.add_argument("--png", type=Path, help="also draw accuracy by track state and N into this PNG")
    args = parser.parse_args()
    scenes = sorted(p for p in args.dataset.glob("*test_*") if (p / args.results).is_file())
    windows = [window for scene in scenes for window in windows_of(scene, args.results)]
    right = np.array([w.right for w in windows])
    height = np.array([w.carrier_height_px for w in windows])
    print(f"{len(scenes)} test scenes, {len(windows)} windows, nearest candidate right in {right.mean():.3f} (SIMULATED)")
    print("\n| carrier height, px | windows | nearest is the carrier |\n|---|---|---|")
    for low, high in zip(HEIGHT_BINS_PX[:-1], HEIGHT_BINS_PX[1:]):
        members = (height >= low) & (height < high)
        label = f"{low:g}–{high:g}" if np.isfinite(high) else f"≥ {low:g}"
        print(f"| {label} | {int(members.sum())} | {right[members].mean():.3f} |")
    print_breakdown("carrier's phone placement", windows, "placement")
    print_breakdown("carrier's role", windows, "role")
    print_by_track_state(windows)
    if args.png is not None:
        plot_by_track_state(windows, args.png)
    wrong = [w for w in windows if not w.right]
    wrong_carrier = np.array([w.carrier_height_px for w in wrong])
    wrong_nearest = np.array([w.nearest_height_px for w in wrong])
    print(f"\nwrong windows: {len(wrong)}; median height carrier {np.median(wrong_carrier):.0f} px, confuser "
          f"{np.median(wrong_nearest):.0f} px; confuser the taller in {(wrong_nearest > wrong_carrier).mean():.2f} of them")
    print("\n| confuser | wrong windows | share |\n|---|---|---|")
    for name in sorted({w.confuser for w in wrong}):
        count = sum(w.confuser == name for w in wrong)
        print(f"| {name} | {count} | {count / len(wrong):.2f} |")


if __name__ == "__main__":
    main()
