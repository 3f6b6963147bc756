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
