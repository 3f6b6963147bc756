"""The one IMU pipeline: raw phone samples to what a live phone sends (uniform, low-passed, UTC).

    raw samples -> units and sign -> checks -> boot clock to UTC -> 100 Hz UTC grid -> low-pass

:class:`ImuPipeline` is the streaming object; :class:`phone_sdk.sender.PhoneSender` feeds it
live, and :func:`process_csv` feeds it a recording. Every stage is causal and independent of how
the input is split into chunks, so an offline replay equals the live stream sample for sample.
The vehicle SDK and training call :func:`process_csv` for recordings.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shared_proto.imu.checks import ChunkError, ClockError, RawChunk, SampleChecker, as_chunk
from shared_proto.imu.clock import BootClockEstimator, ClockOptions
from shared_proto.imu.filters import DEFAULT_CUTOFF_HZ, LowPassFilter
from shared_proto.imu.grid import GridOptions, GridResampler, UniformImuSeries, concatenate
from shared_proto.imu.recording import AndroidRecording, CoreMotionRecording, read_recording_csv
from shared_proto.imu.samples import (
    FixedBootClock,
    ImuSamples,
    core_motion_user_acceleration_to_mps2,
    seconds_to_ns,
)

OFFLINE_CHUNK_SAMPLES = 1000


@dataclass(frozen=True)
class PipelineOptions:
    """Settings of :class:`ImuPipeline`.

    Attributes:
        cutoff_hz: low-pass cut-off (default measured on real recordings, docs/phone_sdk.md).
        grid: resampling settings.
        clock: boot-to-UTC estimator settings (used when samples come with a receipt time).
        boot_utc_ns: a known UTC of boot, for sources without a wall clock (TyRex files);
            ignored for samples that carry ``received_utc_ns``.
    """

    cutoff_hz: float = DEFAULT_CUTOFF_HZ
    grid: GridOptions = field(default_factory=GridOptions)
    clock: ClockOptions = field(default_factory=ClockOptions)
    boot_utc_ns: int | None = None


class ImuPipeline:
    """Streaming: push raw chunks, get the grid samples they complete (filtered, gaps marked)."""

    def __init__(self, options: PipelineOptions | None = None) -> None:
        self.options = options or PipelineOptions()
        self.checker = SampleChecker()
        self.clock = BootClockEstimator(self.options.clock)
        self.resampler = GridResampler(self.options.grid)
        self.low_pass = LowPassFilter(self.options.cutoff_hz, self.options.grid.period_ns)

    @property
    def rejections(self) -> Counter:
        """Samples rejected so far, by reason (checks and resampling together)."""
        return self.checker.rejections + self.resampler.rejections

    @property
    def clock_uncertainty_ns(self) -> int:
        """One-sigma uncertainty of the boot-to-UTC mapping now, ns (0 with a fixed boot time)."""
        return self.clock.uncertainty_ns if self.clock.ready else 0

    def push_core_motion(
        self,
        seconds_since_boot: np.ndarray,
        user_acceleration_g: np.ndarray,
        rotation_rate_radps: np.ndarray,
        received_utc_ns: np.ndarray | None = None,
        *,
        gravity_g: np.ndarray | None = None,
    ) -> list[UniformImuSeries]:
        """Push CMDeviceMotion-like samples (one or many).

        Args:
            seconds_since_boot: float [N], ``CMLogItem.timestamp``.
            user_acceleration_g: [N, 3], ``userAcceleration``, g, Core Motion's sign.
            rotation_rate_radps: [N, 3], ``rotationRate``, rad/s.
            received_utc_ns: int64 [N], wall clock when the app received each sample (None:
                use ``options.boot_utc_ns``).
            gravity_g: optional [N, 3], ``gravity`` in g (used only to catch unit mistakes).

        Raises:
            LikelyUnitsError: the values look like m/s² passed as g.
            ChunkError: shapes disagree or the chunk is too large.
            ClockError: no receipt times and no ``boot_utc_ns``.
        """
        try:
            user_acceleration_g = np.asarray(user_acceleration_g, dtype=np.float64).reshape(-1, 3)
            seconds = np.asarray(seconds_since_boot, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as error:
            raise ChunkError(f"chunk is not numeric arrays of the documented shapes: {error}") from error
        self.checker.check_core_motion_units(user_acceleration_g, gravity_g)
        # A NaN time cannot become an int: give it a sentinel that the checks reject as non-finite.
        since_boot_ns = seconds_to_ns(np.where(np.isfinite(seconds), seconds, 0.0))
        acceleration = core_motion_user_acceleration_to_mps2(user_acceleration_g)
        if len(seconds) == len(acceleration):
            acceleration[~np.isfinite(seconds)] = np.nan
        return self.push_chunk(as_chunk(since_boot_ns, acceleration, rotation_rate_radps, received_utc_ns))

    def push_android(
        self,
        elapsed_realtime_ns: np.ndarray,
        linear_acceleration_mps2: np.ndarray,
        gyroscope_radps: np.ndarray,
        received_utc_ns: np.ndarray | None = None,
    ) -> list[UniformImuSeries]:
        """Push Android-style samples: linear acceleration m/s², gyroscope rad/s, ns since boot."""
        return self.push_chunk(as_chunk(elapsed_realtime_ns, linear_acceleration_mps2, gyroscope_radps, received_utc_ns))

    def push_chunk(self, chunk: RawChunk) -> list[UniformImuSeries]:
        """Push samples already in SI units and physical sign (see :func:`shared_proto.imu.checks.as_chunk`)."""
        if chunk.received_utc_ns is None and self.options.boot_utc_ns is None:
            raise ClockError("samples carry no receipt time and PipelineOptions.boot_utc_ns is not set")
        accepted = self.checker.accept(chunk)
        if len(accepted) == 0:
            return []
        if accepted.received_utc_ns is not None:
            utc_ns = self.clock.update(accepted.since_boot_ns, accepted.received_utc_ns)
        else:
            utc_ns = FixedBootClock(self.options.boot_utc_ns).utc_ns(accepted.since_boot_ns)
        samples = ImuSamples(utc_ns, accepted.acceleration_mps2, accepted.rotation_rate_radps)
        runs = self.resampler.push(samples, self.clock_uncertainty_ns)
        return [self.low_pass.process(run) for run in runs]


def join_runs(runs: list[UniformImuSeries]) -> UniformImuSeries:
    """One series from consecutive runs; the time between runs (after a restart) becomes gap points."""
    runs = concatenate(runs)
    if not runs:
        return UniformImuSeries.empty()
    period = runs[0].period_ns
    parts = []
    for previous, run in zip([None, *runs[:-1]], runs):
        if previous is not None and run.start_utc_ns > previous.end_utc_ns:
            missing = (run.start_utc_ns - previous.end_utc_ns) // period
            hold_a = np.repeat(previous.acceleration_mps2[-1:], missing, axis=0)
            hold_w = np.repeat(previous.rotation_rate_radps[-1:], missing, axis=0)
            parts.append(UniformImuSeries(previous.end_utc_ns, period, hold_a, hold_w, np.ones(missing, bool)))
        parts.append(run)
    joined = concatenate(parts)
    if len(joined) != 1:
        raise ValueError("runs overlap in time; they cannot form one series")
    return joined[0]


def _feed(pipeline: ImuPipeline, recording: CoreMotionRecording | AndroidRecording) -> list[UniformImuSeries]:
    runs: list[UniformImuSeries] = []
    for start in range(0, len(recording), OFFLINE_CHUNK_SAMPLES):
        rows = slice(start, start + OFFLINE_CHUNK_SAMPLES)
        if isinstance(recording, CoreMotionRecording):
            runs += pipeline.push_core_motion(
                recording.seconds_since_boot[rows],
                recording.user_acceleration_g[rows],
                recording.rotation_rate_radps[rows],
                None if recording.received_utc_ns is None else recording.received_utc_ns[rows],
                gravity_g=None if recording.gravity_g is None else recording.gravity_g[rows],
            )
        else:
            runs += pipeline.push_android(
                recording.elapsed_realtime_ns[rows], recording.linear_acceleration_mps2[rows], recording.gyroscope_radps[rows]
            )
    return runs


def process_recording(
    recording: CoreMotionRecording | AndroidRecording,
    *,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    boot_utc_ns: int | None = None,
    options: PipelineOptions | None = None,
) -> UniformImuSeries:
    """Run a whole recording through :class:`ImuPipeline` and join the result into one series.

    ``boot_utc_ns`` is needed only for recordings without receipt times; an Android recording
    that states its start time uses that by default.
    """
    if boot_utc_ns is None and isinstance(recording, AndroidRecording):
        boot_utc_ns = recording.boot_utc_ns
    base = options or PipelineOptions()
    pipeline = ImuPipeline(
        PipelineOptions(cutoff_hz=cutoff_hz, grid=base.grid, clock=base.clock, boot_utc_ns=boot_utc_ns)
    )
    return join_runs(_feed(pipeline, recording))


def process_csv(
    path: str | Path, *, cutoff_hz: float = DEFAULT_CUTOFF_HZ, options: PipelineOptions | None = None
) -> UniformImuSeries:
    """A recording's ``imu/<device>.csv`` turned into exactly what a live phone would send.

    Returns one :class:`UniformImuSeries` (100 Hz, UTC grid, low-passed, gaps marked) covering
    the recording.
    """
    return process_recording(read_recording_csv(path), cutoff_hz=cutoff_hz, options=options)
