"""Where does hand-held body motion end and sensor noise begin? Spectra of the real recordings.

Resamples every real recording in ../shared/data/real_imu onto the 100 Hz grid (no low-pass),
estimates each axis's power spectral density (Welch: 4 s Hann windows, half overlap), and reports
per recording and signal: the frequency below which 95% and 99% of the variance lies, the noise
floor (median PSD over 35-50 Hz) and the highest frequency where the PSD still stands 10 dB
above that floor; then, for candidate cut-offs, the share of each signal's variance that the
second-order Butterworth keeps. Writes docs/phone_sdk_spectra.png.

    .venv/bin/python benchmarks/phone_sdk_spectra.py [--real-imu ../shared/data/real_imu]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from shared_proto.imu.filters import Biquad
from shared_proto.imu.grid import GridResampler, concatenate
from shared_proto.imu.recording import AndroidRecording, real_recordings
from shared_proto.imu.samples import FixedBootClock, from_android, from_core_motion

REPO = Path(__file__).resolve().parents[1]
RATE_HZ = 100.0


def welch(x: np.ndarray, segment: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD of x [N] (units²/Hz) by Welch's method."""
    window = np.hanning(segment)
    step = segment // 2
    frames = np.stack([x[i : i + segment] - x[i : i + segment].mean() for i in range(0, len(x) - segment, step)])
    spectrum = np.abs(np.fft.rfft(frames * window, axis=1)) ** 2 / (RATE_HZ * (window**2).sum())
    spectrum[:, 1:-1] *= 2
    return np.fft.rfftfreq(segment, 1 / RATE_HZ), spectrum.mean(axis=0)


def unfiltered_grid(recording) -> np.ndarray:
    """[N, 6] (a, ω) on the 100 Hz grid, physical sign, without the low-pass."""
    clock = FixedBootClock(0)
    if isinstance(recording, AndroidRecording):
        samples = from_android(recording.elapsed_realtime_ns, recording.linear_acceleration_mps2, recording.gyroscope_radps, clock)
    else:
        samples = from_core_motion(recording.seconds_since_boot, recording.user_acceleration_g, recording.rotation_rate_radps, clock)
    series = concatenate(GridResampler().push(samples))[0]
    return np.concatenate([series.acceleration_mps2, series.rotation_rate_radps], axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--real-imu", type=Path, default=REPO / ".." / "shared" / "data" / "real_imu")
    parser.add_argument("--figure", type=Path, default=REPO / "docs" / "phone_sdk_spectra.png")
    args = parser.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    spectra: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}
    print("| recording | signal | 95% of variance below | 99% below | noise floor | last 10 dB above floor |")
    print("|---|---|---|---|---|---|")
    for name, recording in real_recordings(args.real_imu).items():
        grid = unfiltered_grid(recording)
        for signal, columns, axis, unit in (("acceleration", slice(0, 3), axes[0], "(m/s²)²/Hz"), ("rotation rate", slice(3, 6), axes[1], "(rad/s)²/Hz")):
            frequency, psd = welch(grid[:, columns.start])
            for column in range(columns.start + 1, columns.stop):
                psd = psd + welch(grid[:, column])[1]
            spectra[(name, signal)] = (frequency, psd)
            cumulative = np.cumsum(psd) / psd.sum()
            floor = np.median(psd[frequency >= 35])
            above = frequency[psd > 10 * floor]
            print(
                f"| {name.replace('Guillaume_', '')} | {signal} | {frequency[np.searchsorted(cumulative, 0.95)]:.1f} Hz "
                f"| {frequency[np.searchsorted(cumulative, 0.99)]:.1f} Hz | {floor:.2e} {unit} | {above.max():.1f} Hz |"
            )
            axis.semilogy(frequency, psd, label=name.replace("Guillaume_", "").replace("_NoDist", ""))
            axis.set_title(f"{signal}, sum of 3 axes")
            axis.set_ylabel(unit)
    print("\n| cut-off | variance kept, per recording and signal | gain at 15 Hz |")
    print("|---|---|---|")
    for cutoff_hz in (5.0, 8.0, 10.0, 15.0):
        biquad = Biquad.butterworth_low_pass(cutoff_hz, RATE_HZ)
        kept = {
            f"{name.replace('Guillaume_', '')} {signal}": (biquad.gain(frequency, RATE_HZ) ** 2 * psd).sum() / psd.sum()
            for (name, signal), (frequency, psd) in spectra.items()
        }
        gain_db = 20 * np.log10(biquad.gain(np.array([15.0]), RATE_HZ)[0])
        print(f"| {cutoff_hz:g} Hz | " + ", ".join(f"{key} {value:.3f}" for key, value in kept.items()) + f" | {gain_db:.1f} dB |")
    for axis in axes:
        axis.axvline(8.0, color="k", linestyle="--", linewidth=1)
        axis.set_xlabel("frequency (Hz)")
        axis.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    figure.suptitle("Real hand-held phone IMU (TyRex), 100 Hz grid, no low-pass; dashed: default cut-off")
    figure.tight_layout()
    figure.savefig(args.figure, dpi=110)
    print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
