"""The one ImuBatch codec (shared_proto/proto/rendezvous/v1/imu.proto), used by phone and vehicle.

Values travel as integer counts of a fixed scale, interleaved per sample (x0, y0, z0, x1, ...),
delta-coded along time per axis, as protobuf zig-zag varints (``sint32``): the low-passed
signals change little from one 10 ms sample to the next, so most deltas take one byte.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from google.protobuf.message import DecodeError

from shared_proto.imu.grid import UniformImuSeries, concatenate
from rendezvous.v1 import common_pb2, imu_pb2

ACCELERATION = common_pb2.IMU_FIELD_ACCELERATION
ROTATION_RATE = common_pb2.IMU_FIELD_ROTATION_RATE
ALL_FIELDS = frozenset({ACCELERATION, ROTATION_RATE})

# The proto carries scales as float32: the encoder uses exactly the value the decoder will read.
ACCELERATION_SCALE_MPS2 = float(np.float32(0.002))
"""m/s² per count: ±65.5 m/s² (6.7 g) in int16; its quantisation noise (0.6 mm/s² rms) is 30×
below the paper's 0.02 m/s² motion threshold and far below phone accelerometer noise."""

ROTATION_RATE_SCALE_RADPS = float(np.float32(0.001))
"""rad/s per count: ±32.8 rad/s in int16 (phone gyroscopes saturate near 34.9 rad/s)."""

BATCH_SAMPLES = 40
"""Samples per batch: 400 ms at 100 Hz (docs/protocol.md). Each batch carries ~100 bytes of headers,
nonce and tag, and is padded to one of ``contract.PADDED_BATCH_BYTES``: 20-sample batches padded to
264 B cost 1.6 KB/s of SealedBatch payload, over the 1.5 KB/s goal; 40-sample batches (every one of
the real recordings' within 512 B) cost 1.42 KB/s (``benchmarks/batch_lengths.py``)."""

MAX_BATCH_SAMPLES = 1000
"""A decoder refuses batches claiming more samples (nothing legitimate is that large)."""

_INT16 = (-32768, 32767)


class BatchDecodeError(ValueError):
    """Bytes or an ImuBatch that do not decode into a valid batch."""


@dataclass(frozen=True)
class DecodedBatch:
    """One decoded ImuBatch.

    Attributes:
        sequence: grid index of the first sample counted from the grant's not-before point.
        start_utc_ns: UTC ns of the first sample.
        period_ns: sample period, ns.
        acceleration_mps2: float64 [N, 3] or None when the field is absent.
        rotation_rate_radps: float64 [N, 3] or None when the field is absent.
        gap: bool [N], True where the sample is a gap (values unusable).
        clock_uncertainty_ns: one-sigma uncertainty of the phone's UTC estimate, ns.
    """

    sequence: int
    start_utc_ns: int
    period_ns: int
    acceleration_mps2: np.ndarray | None
    rotation_rate_radps: np.ndarray | None
    gap: np.ndarray
    clock_uncertainty_ns: int

    def __len__(self) -> int:
        return len(self.gap)

    def utc_ns(self) -> np.ndarray:
        """UTC ns of every sample, int64 [N]."""
        return self.start_utc_ns + np.arange(len(self), dtype=np.int64) * self.period_ns

    def to_series(self) -> UniformImuSeries:
        """As a :class:`UniformImuSeries`; an absent field becomes NaN."""
        nan = np.full((len(self), 3), np.nan)
        return UniformImuSeries(
            self.start_utc_ns,
            self.period_ns,
            nan if self.acceleration_mps2 is None else self.acceleration_mps2,
            nan if self.rotation_rate_radps is None else self.rotation_rate_radps,
            self.gap,
            self.clock_uncertainty_ns,
        )


def sequence_of(first_sample_utc_ns: int, not_before_utc_ns: int, period_ns: int) -> int:
    """docs/protocol.md: ``first_sample_utc_ns // period − not_before_utc_ns // period``."""
    return first_sample_utc_ns // period_ns - not_before_utc_ns // period_ns


def _delta_counts(values: np.ndarray, scale: float, gap: np.ndarray) -> tuple[list[int], int]:
    """Delta-coded interleaved counts of [N, 3] values; also how many counts saturated int16."""
    counts = np.rint(values / scale)
    saturated = int((np.abs(counts) > _INT16[1]).sum())
    counts = np.clip(counts, *_INT16).astype(np.int64)
    # Gap samples repeat the previous sample's counts (the proto says so): their delta is zero.
    for i in np.flatnonzero(gap):
        counts[i] = counts[i - 1] if i > 0 else 0
    deltas = counts.copy()
    deltas[1:] -= counts[:-1]
    return deltas.reshape(-1).tolist(), saturated


def _gap_mask(gap: np.ndarray) -> bytes:
    if not gap.any():
        return b""
    return np.packbits(gap, bitorder="little").tobytes()


def encode_batch(
    series: UniformImuSeries,
    sequence: int,
    fields: frozenset[int] = ALL_FIELDS,
) -> tuple[imu_pb2.ImuBatch, int]:
    """One ImuBatch of every sample of ``series``, carrying only ``fields``.

    Returns the message and the number of counts that saturated int16 (clipped; the caller
    counts them). A field not in ``fields`` is never computed into the message.
    """
    if not fields or not fields <= ALL_FIELDS:
        raise ValueError(f"fields must be a non-empty subset of {sorted(ALL_FIELDS)}")
    if len(series) == 0:
        raise ValueError("an ImuBatch holds at least one sample")
    batch = imu_pb2.ImuBatch(
        sequence=sequence,
        first_sample_utc_ns=series.start_utc_ns,
        sample_period_ns=series.period_ns,
        sample_count=len(series),
        fields=sorted(fields),
        gap_mask=_gap_mask(series.gap),
        clock_uncertainty_ns=series.clock_uncertainty_ns,
    )
    saturated = 0
    if ACCELERATION in fields:
        batch.acceleration_scale = ACCELERATION_SCALE_MPS2
        deltas, clipped = _delta_counts(series.acceleration_mps2, ACCELERATION_SCALE_MPS2, series.gap)
        batch.acceleration_delta_counts.extend(deltas)
        saturated += clipped
    if ROTATION_RATE in fields:
        batch.rotation_rate_scale = ROTATION_RATE_SCALE_RADPS
        deltas, clipped = _delta_counts(series.rotation_rate_radps, ROTATION_RATE_SCALE_RADPS, series.gap)
        batch.rotation_rate_delta_counts.extend(deltas)
        saturated += clipped
    return batch, saturated


def _values(deltas, count: int, scale: float, name: str) -> np.ndarray:
    if len(deltas) != 3 * count:
        raise BatchDecodeError(f"{name}: {len(deltas)} counts for {count} samples")
    if not (math.isfinite(scale) and scale > 0):
        raise BatchDecodeError(f"{name}: scale {scale} is not a positive number")
    counts = np.cumsum(np.asarray(deltas, dtype=np.int64).reshape(count, 3), axis=0)
    return counts * float(scale)


def decode_batch(message: bytes | imu_pb2.ImuBatch) -> DecodedBatch:
    """Decode ImuBatch bytes (or a parsed message); raises :class:`BatchDecodeError` if invalid."""
    if isinstance(message, (bytes, bytearray, memoryview)):
        try:
            batch = imu_pb2.ImuBatch.FromString(bytes(message))
        except DecodeError as error:
            raise BatchDecodeError(f"not an ImuBatch: {error}") from error
    else:
        batch = message
    count = batch.sample_count
    if not 0 < count <= MAX_BATCH_SAMPLES:
        raise BatchDecodeError(f"sample_count {count} outside 1..{MAX_BATCH_SAMPLES}")
    if batch.sample_period_ns <= 0:
        raise BatchDecodeError(f"sample_period_ns {batch.sample_period_ns} is not positive")
    fields = set(batch.fields)
    if not fields or not fields <= ALL_FIELDS or len(fields) != len(batch.fields):
        raise BatchDecodeError(f"fields {list(batch.fields)} are not a set of known fields")
    if (ACCELERATION in fields) != bool(batch.acceleration_delta_counts) or (
        ROTATION_RATE in fields
    ) != bool(batch.rotation_rate_delta_counts):
        raise BatchDecodeError("the counts present disagree with the fields listed")
    if len(batch.gap_mask) > (count + 7) // 8:
        raise BatchDecodeError("gap_mask is longer than the batch")
    gap = np.zeros(count, dtype=bool)
    if batch.gap_mask:
        bits = np.unpackbits(np.frombuffer(batch.gap_mask, dtype=np.uint8), bitorder="little")
        gap[: min(count, len(bits))] = bits[:count].astype(bool)
    acceleration = (
        _values(batch.acceleration_delta_counts, count, batch.acceleration_scale, "acceleration")
        if ACCELERATION in fields
        else None
    )
    rotation = (
        _values(batch.rotation_rate_delta_counts, count, batch.rotation_rate_scale, "rotation rate")
        if ROTATION_RATE in fields
        else None
    )
    return DecodedBatch(
        batch.sequence,
        batch.first_sample_utc_ns,
        batch.sample_period_ns,
        acceleration,
        rotation,
        gap,
        batch.clock_uncertainty_ns,
    )


class Batcher:
    """Cuts a stream of grid series into batches aligned on the grant's sequence numbers.

    Batch boundaries fall where ``sequence % batch_samples == 0``, so batches from the same grant
    line up even across app restarts. A batch is emitted when it is full, or early when the grid
    jumps (its run ended). Samples before the grant's not-before instant or after its not-after
    instant are never batched (counted in ``early_samples`` and ``expired_samples``).
    """

    def __init__(
        self,
        not_before_utc_ns: int,
        fields: frozenset[int] = ALL_FIELDS,
        batch_samples: int = BATCH_SAMPLES,
        not_after_utc_ns: int | None = None,
    ) -> None:
        if batch_samples < 1:
            raise ValueError("batch_samples must be at least 1")
        self.not_before_utc_ns = not_before_utc_ns
        self.not_after_utc_ns = not_after_utc_ns
        self.early_samples = 0
        self.expired_samples = 0
        self.fields = frozenset(fields)
        self.batch_samples = batch_samples
        self.saturated_counts = 0
        self._pending: list[UniformImuSeries] = []
        self._next_start: tuple[int, int] | None = None  # (UTC ns, period) where the stream continues

    def push(self, series: UniformImuSeries) -> list[imu_pb2.ImuBatch]:
        """Add grid samples; returns the batches they complete."""
        first_allowed = -(-self.not_before_utc_ns // series.period_ns) * series.period_ns
        if series.end_utc_ns <= first_allowed:
            self.early_samples += len(series)
            return []
        if series.start_utc_ns < first_allowed:
            early = (first_allowed - series.start_utc_ns) // series.period_ns
            self.early_samples += early
            series = series[early:]
        if self.not_after_utc_ns is not None and series.utc_ns()[-1] > self.not_after_utc_ns:
            allowed = max(0, (self.not_after_utc_ns - series.start_utc_ns) // series.period_ns + 1)
            self.expired_samples += len(series) - allowed
            series = series[:allowed]
            if len(series) == 0:
                return []
        out: list[imu_pb2.ImuBatch] = []
        if self._pending and self._pending[-1].end_utc_ns != series.start_utc_ns:
            out += self.flush()
        self._pending.append(series)
        run = concatenate(self._pending)[0]
        sequence = sequence_of(run.start_utc_ns, self.not_before_utc_ns, run.period_ns)
        offset = 0
        while True:
            end = offset + (self.batch_samples - (sequence + offset) % self.batch_samples)
            if end > len(run):
                break
            out.append(self._encode(run[offset:end]))
            offset = end
        self._pending = [run[offset:]] if offset < len(run) else []
        self._next_start = (run.end_utc_ns, run.period_ns)
        return out

    def next_completion_utc_ns(self) -> int | None:
        """UTC of the grid sample that will complete the batch being filled (None: nothing pending).

        A live sender runs the pipeline only once an input sample reaches this instant, so the
        pipeline's per-call cost is paid about once per batch, with no added latency.
        """
        if self._pending:
            start, period = self._pending[0].start_utc_ns, self._pending[0].period_ns
        elif self._next_start is not None:
            start, period = self._next_start
        else:
            return None
        sequence = sequence_of(start, self.not_before_utc_ns, period)
        last_sequence = (sequence // self.batch_samples + 1) * self.batch_samples - 1
        return (self.not_before_utc_ns // period + last_sequence) * period

    def flush(self) -> list[imu_pb2.ImuBatch]:
        """Emit the partial batch now (end of stream, or a jump in the grid)."""
        runs = concatenate(self._pending)
        self._pending = []
        return [self._encode(run) for run in runs]

    def _encode(self, series: UniformImuSeries) -> imu_pb2.ImuBatch:
        sequence = sequence_of(series.start_utc_ns, self.not_before_utc_ns, series.period_ns)
        batch, saturated = encode_batch(series, sequence, self.fields)
        self.saturated_counts += saturated
        return batch
