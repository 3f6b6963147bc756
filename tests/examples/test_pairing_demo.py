import re
import subprocess
import sys
from pathlib import Path

import pytest

DEMO = Path(__file__).resolve().parents[2] / "examples" / "pairing_demo.py"


@pytest.mark.slow
def test_the_demo_runs_end_to_end_with_short_settings(tmp_path):
    """Simulated scene, phone processes over Zenoh, the vehicle process: outputs written, told plainly."""
    done = subprocess.run([sys.executable, str(DEMO), "--people", "3", "--seconds", "7.5", "--seed", "3",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "SIMULATED" in done.stdout and "decision timeline" in done.stdout
    assert done.stdout.count("frames ") >= 2  # two windows in 7.5 s at stride 20
    for name in ("annotated.mp4", "summary.png", "results.jsonl"):
        assert (tmp_path / name).stat().st_size > 0
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) >= 2


def test_the_standing_demo_asks_the_rider_and_matches_who_answered(tmp_path):
    """Everyone stands; the vehicle sends the recorded request, the rider's replayed phone holds the answer, and the
    person who moved on the beats is matched: the rider, never anyone else (simulated)."""
    done = subprocess.run([sys.executable, str(DEMO), "--standing", "--people", "4", "--seconds", "16", "--seed", "7",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "-> asked the phone to raise it on the beats" in done.stdout
    assert "moved on the beats" in done.stdout and " WRONG " not in done.stdout
    # The answer makes a match; the fused evidence may match the rider's raised phone before it: always the rider.
    named = re.search(r"match decisions naming the rider: (\d+) of (\d+)", done.stdout)
    assert named and int(named[1]) == int(named[2]) >= 1, done.stdout
