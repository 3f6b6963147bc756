"""How much a simulated phone moves like a real one: three statistics, real and simulated.

The statistics are those of the realism requirement: the standard deviation of the user
acceleration's magnitude (m/s²), the dominant frequency of that magnitude between 0.8 and 5 Hz
(the step frequency, for a phone carried by a walker), and the standard deviation of the rotation
rate's magnitude (rad/s). Both sides go through the phone SDK's own pipeline first (units, sign,
100 Hz grid, low-pass), so they are compared exactly as the vehicle would see them. The real side
is the TyRex iPhone 5 recordings (``../shared/data/real_imu``), without their first and last 10 s
(the walker starts, stops and handles the phone there).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from shared_proto.imu.grid import UniformImuSeries
from shared_proto.imu.pipeline import process_recording
from shared_proto.imu.recording import CoreMotionRecording, read_tyrex_ios

from training.sim.cast import single_walker
from training.sim.imu import random_clock, random_errors, simulate_imu
from training.sim.paths import Stage
from training.sim.phone import Placement, PlacementSchedule

REAL_RECORDINGS: dict[str, str] = {
    "front": "Guillaume_iPhone5_NoDist_Texting",
    "swing": "Guillaume_iPhone5_NoDist_Swinging",
}
"""Which TyRex iPhone recording each simulated placement is compared with."""

FINE_HZ = 300.0
TRIM_S = 10.0


@dataclass(frozen=True)
class MotionStats:
    """Realism statistics of one recording (or the median over several)."""

    accel_magnitude_std_mps2: float
    dominant_hz: float
    gyro_magnitude_std_radps: float

    def relative_error(self, reference: MotionStats) -> dict[str, float]:
        """|self − reference| / reference for each statistic."""
        mine, theirs = asdict(self), asdict(reference)
        return {name: abs(mine[name] - theirs[name]) / theirs[name] for name in mine}


def series_stats(series: UniformImuSeries, trim_s: float = 0.0) -> MotionStats:
    """Statistics of a pipeline output (100 Hz grid), dropping ``trim_s`` at each end and gap points."""
    period_s = series.period_ns * 1e-9
    trim = int(round(trim_s / period_s))
    keep = slice(trim, len(series.gap) - trim if trim else None)
    valid = ~series.gap[keep]
    accel = np.linalg.norm(series.acceleration_mps2[keep][valid], axis=-1)
    gyro = np.linalg.norm(series.rotation_rate_radps[keep][valid], axis=-1)
    centred = accel - accel.mean()
    spectrum = np.abs(np.fft.rfft(centred * np.hanning(len(centred)))) ** 2
    freqs = np.fft.rfftfreq(len(centred), period_s)
    band = (freqs >= 0.8) & (freqs <= 5.0)
    smoothed = np.convolve(spectrum, np.ones(5) / 5.0, mode="same")
    return MotionStats(
        accel_magnitude_std_mps2=float(accel.std()),
        dominant_hz=float(freqs[band][np.argmax(smoothed[band])]),
        gyro_magnitude_std_radps=float(gyro.std()),
    )


def real_stats(real_imu_dir: str | Path) -> dict[Placement, MotionStats]:
    """Statistics of the real TyRex iPhone recordings, by the placement they show."""
    out: dict[Placement, MotionStats] = {}
    for placement, name in REAL_RECORDINGS.items():
        recording = read_tyrex_ios(Path(real_imu_dir) / "tyrex" / "ios" / name)
        out[placement] = series_stats(process_recording(recording, boot_utc_ns=0), TRIM_S)  # type: ignore[index]
    return out


def simulated_stats(placement: Placement, seeds: range | list[int], seconds: float = 40.0) -> MotionStats:
    """Median statistics over one simulated walker per seed, phone kept at ``placement``.

    Each walker is drawn exactly as the scene simulator draws a person (body, cadence, path, grip,
    sensor errors, clocks); only the placement is fixed.
    """
    results = []
    t_s = np.arange(int(seconds * FINE_HZ) + 1) / FINE_HZ
    start_utc_ns = 1_700_000_000_000_000_000
    for seed in seeds:
        rng = np.random.default_rng(seed)
        stage = Stage(tan_half_fov=np.tan(np.radians(40.0)))
        person = single_walker(rng, stage, t_s, PlacementSchedule(placement))
        assert person.phone is not None
        log = simulate_imu(rng, person.phone, t_s, start_utc_ns, random_clock(rng, start_utc_ns), random_errors(rng))
        recording = CoreMotionRecording(
            log.seconds_since_boot, log.received_utc_ns, log.user_acceleration_g, log.rotation_rate_radps, log.gravity_g
        )
        results.append(series_stats(process_recording(recording), trim_s=2.0))
    return MotionStats(
        accel_magnitude_std_mps2=float(np.median([r.accel_magnitude_std_mps2 for r in results])),
        dominant_hz=float(np.median([r.dominant_hz for r in results])),
        gyro_magnitude_std_radps=float(np.median([r.gyro_magnitude_std_radps for r in results])),
    )


def realism_table(real_imu_dir: str | Path, seeds: range | list[int], png: str | Path | None = None) -> str:
    """Markdown table of real against simulated statistics for each compared placement (and a PNG)."""
    real = real_stats(real_imu_dir)
    header = ["placement (recording)", "statistic", "real", "simulated (median)", "error"]
    rows: list[list[str]] = []
    names = {
        "accel_magnitude_std_mps2": "‖a‖ std, m/s²",
        "dominant_hz": "‖a‖ dominant frequency, Hz",
        "gyro_magnitude_std_radps": "‖ω‖ std, rad/s",
    }
    for placement, reference in real.items():
        simulated = simulated_stats(placement, seeds)
        for key, label in names.items():
            rows.append([
                f"{placement} ({REAL_RECORDINGS[placement].split('_NoDist_')[-1]})",
                label,
                f"{getattr(reference, key):.3f}",
                f"{getattr(simulated, key):.3f}",
                f"{100 * (getattr(simulated, key) / getattr(reference, key) - 1.0):+.0f}%",
            ])
    text = "| " + " | ".join(header) + " |\n|" + "---|" * len(header) + "\n"
    text += "\n".join("| " + " | ".join(row) + " |" for row in rows) + "\n"
    if png is not None:
        from training.sim.figures import table_png

        table_png(header, rows, f"Simulated ({len(seeds)} walkers each) vs real iPhone 5 (TyRex)", png)
    return text
