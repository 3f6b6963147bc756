"""Difficulty of a simulated data set: the paper's baselines 1–4 on its test split, accuracy per N.

The windows are cut by the training side exactly as for the learned method
(:func:`training.dataset.load_split` over the vehicle SDK's feature caches and the phone SDK's
IMU pipeline), so the baselines are scored on the same samples, with the same low-motion and
single-candidate exclusions, as everything else in Table II.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from vehicle_sdk.evaluation import AccuracyTable, format_table
from vehicle_sdk.matching.physics import per_frame

from training.baselines.handcrafted import METHODS, cosine_distance
from training.dataset import feature_cache_path, load_split, scene_split
from training.evaluation import BUCKETS, random_guess, score
from training.sim.figures import table_png
from training.windows import WindowSet

PAPER_ROWS: dict[str, list[float]] = {
    "1) velocity magnitude": [0.500, 0.379, 0.429, 0.456],
    "2) velocity magnitude histogram": [0.500, 0.379, 0.464, 0.474],
    "3) acceleration magnitude": [0.500, 0.379, 0.536, 0.456],
    "4) acceleration magnitude histogram": [0.500, 0.379, 0.429, 0.456],
}
"""The paper's Table II values of baselines 1–4 at N = 2, 3, 4, 5 (PAPER.md)."""

VISIBILITY_ROW = "check: step rhythm (not in the paper)"


def _rhythm(signal: np.ndarray) -> np.ndarray:
    """Power spectrum of ``signal`` [T] (30 fps) between about 0.6 and 8 Hz, Hann-windowed."""
    centred = signal - signal.mean()
    power = np.abs(np.fft.rfft(centred * np.hanning(len(centred)))) ** 2
    frequencies = np.fft.rfftfreq(len(centred), 1.0 / 30.0)
    return power[(frequencies >= 0.6) & (frequencies <= 8.0)]


def rhythm_distances(windows: WindowSet) -> list[np.ndarray]:
    """Distance per candidate: the best cosine distance between the spectrum of the IMU's ‖a‖ (per
    frame) and the spectrum of one of the candidate's superpixels' vertical flow.

    Not one of the paper's methods: a check that the carrier's gait is visible in the video at all
    (it should beat chance clearly even where the magnitude baselines do not).
    """
    out = []
    for sample in range(windows.sample_count):
        imu = _rhythm(per_frame(np.linalg.norm(windows.imu_window(sample)[:, :3], axis=-1), windows.frames))
        distances = []
        for track in windows.candidate_tracks(sample):
            rows = windows.superpixel_rows(int(track))
            best = min((cosine_distance(imu, _rhythm(windows.flow_px[row][:, 1])) for row in rows), default=1.0)
            distances.append(best)
        out.append(np.array(distances))
    return out


def baseline_table(
    recordings: Path, features: Path, cache: Path, png: Path | None = None, progress: bool = True
) -> tuple[str, dict[str, AccuracyTable]]:
    """Score random guessing, baselines 1–4 and the step-rhythm visibility check on the test split.

    Scenes of the split without a feature cache in ``features`` are left out and counted in the text.

    Returns the markdown table (simulated test split) and the tables by row name; draws the
    table with the paper's values beside it into ``png`` when given.
    """
    listed = scene_split(recordings)["test"]
    scenes = [scene for scene in listed if feature_cache_path(features, recordings, scene).is_file()]
    windows, _ = load_split(recordings, scenes, features, cache, progress=progress)
    rows: dict[str, AccuracyTable] = {"random guess": random_guess(windows)}
    for name, method in METHODS.items():
        rows[name] = score(windows, method(windows))
    rows[VISIBILITY_ROW] = score(windows, rhythm_distances(windows))
    first = rows["random guess"]
    text = (
        f"Simulated test split: {len(scenes)} scenes ({len(listed) - len(scenes)} listed without a feature cache "
        f"left out), {sum(first.total.values())} samples, "
        f"{first.low_motion_excluded} low-motion and {first.single_candidate_excluded} single-candidate "
        "samples excluded.\n\n" + format_table(rows)
    )
    if png is not None:
        _draw(rows, len(scenes), png)
    return text, rows


def _draw(rows: dict[str, AccuracyTable], scene_count: int, png: Path) -> None:
    columns = [b for b in BUCKETS if b in ("2", "3", "4", "5")]

    def cell(value: float | None) -> str:
        return "–" if value is None else f"{value:.3f}"

    body = []
    for name, table in rows.items():
        ours = [cell(table.accuracy(b)) for b in columns]
        paper = PAPER_ROWS.get(name)
        reference = " / ".join(f"{v:.2f}" for v in paper) if paper else ("1/N" if name == "random guess" else "–")
        body.append([name] + ours + [reference])
    first = next(iter(rows.values()))
    body.append(["samples"] + [str(first.total.get(b, 0)) for b in columns] + [""])
    header = ["method (simulated)"] + [f"N={b}" for b in columns] + ["paper N=2/3/4/5"]
    table_png(header, body, f"Baselines 1-4 on the simulated test split ({scene_count} scenes)", png)
