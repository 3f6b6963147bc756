"""Standing riders answering a show request (issue #21), simulated: does the vehicle find who answered?

Simulates standing scenes of the studio world (``python -m training.sim scene --standing``: everyone stands,
the rider is asked for a rhythm and answers, partly, late or not at all; bystanders wave, raise a phone or
answer another vehicle's request), runs the vehicle's front end over each (the simulator's boxes and ids: our own
detector and tracker are not in this loop yet), and scores ``vehicle_sdk.show_answer.answer_of`` with the
rider's phone:

- rider in view: is the answering person named, and is it the rider (never anyone else)?
- rider out of view (the rider's track removed from the candidates, the phone still answering): is anyone named?
- a bystander's phone (one that answered another vehicle's request, or did nothing) scored against this
  vehicle's request: does it "follow"?

    .venv/bin/python benchmarks/standing_riders.py --scenes 30 --out /work/cache/standing

Every figure is simulated.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
from shared_proto.imu.checks import ImuInputError
from shared_proto.imu.pipeline import process_csv
from tqdm import tqdm
from training.sim.scene import SceneOptions, simulate_scene
from vehicle_sdk.features import read_feature_cache
from vehicle_sdk.gesture import RhythmFit
from vehicle_sdk.imu_window import imu_window_of_series, series_covers
from vehicle_sdk.show_answer import answer_end_utc_ns, answer_imu_span, answer_of, phone_fit
from vehicle_sdk.show_requests_file import read_show_requests
from vehicle_sdk.window import WindowSpec


def phone_fit_of(folder: Path, device: str, start_utc_ns: int, beats_s: np.ndarray) -> RhythmFit:
    """The rhythm fit of ``device``'s IMU to a request starting at ``start_utc_ns``, as the vehicle scores it (a
    phone whose samples the pipeline refuses, as the phone SDK would, fits nothing)."""
    try:
        series = process_csv(folder / "imu" / f"{device}.csv")
    except ImuInputError:
        return RhythmFit(0.0, 0.0)
    t0_utc_ns, t1_utc_ns, samples = answer_imu_span(start_utc_ns, beats_s, series.start_utc_ns)
    if not series_covers(series, t0_utc_ns, t1_utc_ns):
        return RhythmFit(0.0, 0.0)
    return phone_fit(imu_window_of_series(series, t0_utc_ns, t1_utc_ns, samples), start_utc_ns, beats_s)


def answer_candidates(log, start_utc_ns: int, beats_s: np.ndarray) -> list[int]:
    """The people the vehicle would score: tracks seen in at least ``min_track_frames`` frames of the answer time
    (as live and ``locate`` score a window's candidates)."""
    first, last = np.searchsorted(log.frame_utc_ns, [start_utc_ns, answer_end_utc_ns(start_utc_ns, beats_s)])
    inside = (log.track_frame >= first) & (log.track_frame < last)
    ids, counts = np.unique(log.track_id[inside], return_counts=True)
    return [int(t) for t, n in zip(ids, counts) if n >= WindowSpec().min_track_frames]


def make_scene(folder: Path, seed: int, seconds: float) -> None:
    """One standing scene and its feature cache (skipped when both exist)."""
    if not (folder / "truth.json").exists():
        simulate_scene(SceneOptions(seed=seed, seconds=seconds, standing=True), folder)
    if not (folder / "features.npz").exists():
        subprocess.run([sys.executable, "-m", "vehicle_sdk", "features", str(folder), "--quiet"], check=True,
                       capture_output=True)


def score_scene(folder: Path) -> dict[str, object]:
    """What the answer says in one scene, rider in view and out of view, and for the bystanders' phones."""
    truth = json.loads((folder / "truth.json").read_text())
    (request,) = read_show_requests(folder)
    beats_s = np.array(request.beats_ms) / 1000.0
    log = read_feature_cache(folder / "features.npz").log
    rider = next(p for p in truth["people"] if p["device"] == request.device)
    rider_tracks = {span["id"] for span in truth["carrier_tracks"].get(request.device, [])}
    fit = phone_fit_of(folder, request.device, request.start_utc_ns, beats_s)
    candidates = answer_candidates(log, request.start_utc_ns, beats_s)
    present = answer_of(fit, log, request.start_utc_ns, beats_s, candidates)
    absent = answer_of(fit, log, request.start_utc_ns, beats_s, [t for t in candidates if t not in rider_tracks])
    bystander_phones = [(p["gesture"]["kind"], phone_fit_of(folder, p["device"], request.start_utc_ns, beats_s).matches)
                        for p in truth["people"] if p["device"] and p["device"] != request.device]
    named = present.track_id
    return {
        "folder": folder.name, "rider_answer": rider["gesture"]["kind"], "people": len(truth["people"]),
        "phone_followed": fit.matches, "phone_score": round(fit.score, 3), "phone_lag_s": round(fit.lag_s, 2),
        "named": "none" if named is None else ("rider" if named in rider_tracks else "wrong"),
        "rider_fit": max((present.people[t].score for t in rider_tracks if t in present.people), default=None),
        "absent_named": absent.track_id is not None,
        "bystander_phones_following": bystander_phones,
    }


def summary(rows: list[dict[str, object]]) -> str:
    """The Markdown table of the rows."""
    lines = ["| rider answer | scenes | phone followed | rider named | someone else named | nobody named | "
             "named with the rider out of view |", "|---|---|---|---|---|---|---|"]
    for kind in ("answers", "partly", "late", "none"):
        mine = [r for r in rows if r["rider_answer"] == kind]
        if not mine:
            continue
        named = Counter(r["named"] for r in mine)
        lines.append(f"| {kind} | {len(mine)} | {sum(r['phone_followed'] for r in mine)} | {named['rider']} | "
                     f"{named['wrong']} | {named['none']} | {sum(r['absent_named'] for r in mine)} |")
    phones = [kind for r in rows for kind, followed in r["bystander_phones_following"] if followed]
    total = sum(len(r["bystander_phones_following"]) for r in rows)
    lines.append("")
    lines.append(f"Bystanders' phones that followed this vehicle's request: {len(phones)} of {total} "
                 f"({dict(Counter(phones))}).")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=30, help="standing scenes (default %(default)s)")
    parser.add_argument("--seconds", type=float, default=14.0, help="scene length (default %(default)s)")
    parser.add_argument("--seed", type=int, default=100, help="seed of the first scene (default %(default)s)")
    parser.add_argument("--out", type=Path, required=True, help="folder for the scenes (outside the repository)")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = parser.parse_args(argv)
    rows = []
    for index in tqdm(range(args.scenes), desc="standing scenes", unit="scene"):
        folder = args.out / f"standing_{args.seed + index:05d}"
        make_scene(folder, args.seed + index, args.seconds)
        rows.append(score_scene(folder))
    print(f"Standing riders, simulated ({args.scenes} scenes of {args.seconds:g} s, the simulator's boxes):\n")
    print(summary(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
