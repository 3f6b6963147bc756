"""Pictures for docs/phone_sdk.md: the pipeline on a real recording, and the boot clock at work.

    .venv/bin/python benchmarks/phone_sdk_figures.py

Writes docs/phone_sdk_pipeline.png (2 s of the real TyRex iPhone Texting recording: Core Motion's
irregular samples, sign-flipped to physical, and the 100 Hz low-passed UTC grid the phone sends)
and docs/phone_sdk_clock.png (a simulated delivery with jitter and stalls: the receipt offsets,
the lower-envelope estimate and the truth).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shared_proto.imu.clock import BootClockEstimator
from shared_proto.imu.pipeline import process_recording
from shared_proto.imu.recording import read_tyrex_ios
from shared_proto.imu.samples import core_motion_user_acceleration_to_mps2

REPO = Path(__file__).resolve().parents[1]
TEXTING = REPO / ".." / "shared" / "data" / "real_imu" / "tyrex" / "ios" / "Guillaume_iPhone5_NoDist_Texting"
BOOT_UTC_NS = 1_796_000_000_000_000_000


def pipeline_figure(plt, path: Path) -> None:
    recording = read_tyrex_ios(TEXTING)
    series = process_recording(recording, boot_utc_ns=BOOT_UTC_NS)
    start_s = recording.seconds_since_boot[0] + 40.0
    raw = (recording.seconds_since_boot >= start_s) & (recording.seconds_since_boot < start_s + 2.0)
    grid_s = (series.utc_ns() - BOOT_UTC_NS) / 1e9
    sent = (grid_s >= start_s) & (grid_s < start_s + 2.0)
    physical = core_motion_user_acceleration_to_mps2(recording.user_acceleration_g)
    figure, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    for axis, values, grid_values, label in (
        (axes[0], physical[:, 2], series.acceleration_mps2[:, 2], "acceleration z (m/s², physical sign)"),
        (axes[1], recording.rotation_rate_radps[:, 0], series.rotation_rate_radps[:, 0], "rotation rate x (rad/s)"),
    ):
        axis.plot(recording.seconds_since_boot[raw] - start_s, values[raw], ".", color="0.55", markersize=4, label="Core Motion samples (irregular, ~94.5 Hz)")
        axis.plot(grid_s[sent] - start_s, grid_values[sent], "-", color="C0", linewidth=1.6, label="sent: 100 Hz UTC grid, 8 Hz causal low-pass")
        axis.set_ylabel(label)
        axis.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[1].set_xlabel("seconds")
    figure.suptitle("Real TyRex iPhone 5 'Texting' recording through shared_proto.imu.pipeline (2 s while walking)")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def clock_figure(plt, path: Path) -> None:
    rng = np.random.default_rng(4)
    count = 60 * 100
    since_boot = 2_000_000_000 + np.arange(count, dtype=np.int64) * 10_000_000
    true_offset = BOOT_UTC_NS + (since_boot * 40e-6).astype(np.int64)  # 40 ppm drift
    delay = (rng.exponential(3e6, count) + 4e5).astype(np.int64)
    for start in np.flatnonzero(rng.random(count) < 0.004):
        delay[start : start + 30] += np.linspace(150e6, 0, len(delay[start : start + 30])).astype(np.int64)
    received = np.maximum.accumulate(since_boot + true_offset + delay)
    utc = BootClockEstimator().update(since_boot, received)
    t = (since_boot - since_boot[0]) / 1e9
    reference = true_offset[0]
    figure, axis = plt.subplots(figsize=(10, 4))
    axis.plot(t, (received - since_boot - reference) / 1e6, ".", color="0.7", markersize=2, label="received − since-boot (delivery delay on top)")
    axis.plot(t, (true_offset - reference) / 1e6, "-", color="k", linewidth=1, label="truth (40 ppm drift)")
    axis.plot(t, (utc - since_boot - reference) / 1e6, "-", color="C3", linewidth=1.4, label="estimate: lower envelope, drift line after 20 s")
    axis.set_ylim(-1, 12)
    axis.set_xlabel("seconds since the phone started sending")
    axis.set_ylabel("boot → UTC offset (ms, relative)")
    error = (utc - since_boot - true_offset) / 1e6
    axis.set_title(f"Boot clock on simulated delivery (jitter + stalls): error median {np.median(error):.2f} ms, p99 {np.percentile(np.abs(error), 99):.2f} ms")
    axis.legend(fontsize=8, loc="upper right")
    axis.grid(True, alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pipeline_figure(plt, REPO / "docs" / "phone_sdk_pipeline.png")
    clock_figure(plt, REPO / "docs" / "phone_sdk_clock.png")
    print("wrote docs/phone_sdk_pipeline.png, docs/phone_sdk_clock.png")


if __name__ == "__main__":
    main()
