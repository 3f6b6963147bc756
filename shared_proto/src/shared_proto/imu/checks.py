"""Input checks: which raw samples are usable, which are rejected (and why), and unit mistakes.

Rejections are per sample and counted by reason, so one bad sample never costs the valid ones
around it. A mistake that makes a whole chunk meaningless (values in m/s² passed as g, a chunk
too large to be a sensor delivery) raises a typed error instead, before anything is accepted.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass

import numpy as np

from shared_proto.imu.samples import STANDARD_GRAVITY_MPS2

MAX_ACCELERATION_MPS2 = 16 * STANDARD_GRAVITY_MPS2
"""Phone accelerometers saturate at ±8 g or ±16 g: anything beyond 16 g is not a measurement."""

MAX_ROTATION_RATE_RADPS = 35.0
"""Phone gyroscopes saturate at ±2000 °/s (34.9 rad/s)."""

MAX_CHUNK_SAMPLES = 100_000
"""Largest chunk accepted in one call (1000 s at 100 Hz); larger inputs must be split."""

EARLIEST_UTC_NS = 946_684_800_000_000_000
"""2000-01-01 UTC: a wall clock before it is unset or garbage."""

UNITS_WINDOW_SAMPLES = 200
UNITS_CHECK_SAMPLES = 20
UNITS_MEDIAN_LIMIT_G = 2.0
"""A hand-held phone's user acceleration has a median magnitude of 0.03–0.4 g in the real
recordings (Swinging the highest); a median over 2 g means m/s² (or gravity) passed as g."""


class ImuInputError(ValueError):
    """Base of the typed input errors of the phone SDK."""


class LikelyUnitsError(ImuInputError):
    """The values look like they are in the wrong unit (m/s² passed as g, gravity included)."""


class ChunkError(ImuInputError):
    """A chunk is malformed as a whole: shapes disagree or it is larger than MAX_CHUNK_SAMPLES."""


class ClockError(ImuInputError):
    """No boot-to-UTC mapping is available for these samples."""


@dataclass(frozen=True)
class RawChunk:
    """One delivery of raw samples after unit conversion, before any check.

    Attributes:
        since_boot_ns: int64 [N], sensor time since boot.
        acceleration_mps2: float64 [N, 3], physical acceleration, m/s².
        rotation_rate_radps: float64 [N, 3], rad/s.
        received_utc_ns: int64 [N] wall clock at delivery, or None.
    """

    since_boot_ns: np.ndarray
    acceleration_mps2: np.ndarray
    rotation_rate_radps: np.ndarray
    received_utc_ns: np.ndarray | None

    def __getitem__(self, mask: np.ndarray) -> RawChunk:
        return RawChunk(
            self.since_boot_ns[mask],
            self.acceleration_mps2[mask],
            self.rotation_rate_radps[mask],
            None if self.received_utc_ns is None else self.received_utc_ns[mask],
        )

    def __len__(self) -> int:
        return len(self.since_boot_ns)


def as_chunk(
    since_boot_ns: np.ndarray,
    acceleration_mps2: np.ndarray,
    rotation_rate_radps: np.ndarray,
    received_utc_ns: np.ndarray | None = None,
) -> RawChunk:
    """Shape-check and convert arrays into a :class:`RawChunk`; raises :class:`ChunkError`."""
    try:
        since_boot = np.asarray(since_boot_ns, dtype=np.int64).reshape(-1)
        acceleration = np.asarray(acceleration_mps2, dtype=np.float64).reshape(-1, 3)
        rotation = np.asarray(rotation_rate_radps, dtype=np.float64).reshape(-1, 3)
        received = None if received_utc_ns is None else np.asarray(received_utc_ns, dtype=np.int64).reshape(-1)
    except (TypeError, ValueError) as error:
        raise ChunkError(f"chunk is not numeric arrays of the documented shapes: {error}") from error
    count = len(since_boot)
    if count > MAX_CHUNK_SAMPLES:
        raise ChunkError(f"chunk of {count} samples exceeds {MAX_CHUNK_SAMPLES}: split it")
    if len(acceleration) != count or len(rotation) != count or (received is not None and len(received) != count):
        raise ChunkError("time, acceleration, rotation rate and receipt time must have the same length")
    return RawChunk(since_boot, acceleration, rotation, received)


class SampleChecker:
    """Streaming per-sample checks; remembers the last accepted sensor time across chunks."""

    def __init__(self) -> None:
        self.rejections: Counter = Counter()
        self._last_since_boot_ns: int | None = None
        self._recent_magnitude_g: deque[float] = deque(maxlen=UNITS_WINDOW_SAMPLES)
        self._unchecked_g: list[float] = []
        self._unchecked_gravity_g: list[float] = []

    def _count(self, reason: str, count: int) -> None:
        if count:
            self.rejections[reason] += count

    def check_core_motion_units(self, user_acceleration_g: np.ndarray, gravity_g: np.ndarray | None) -> None:
        """Raise :class:`LikelyUnitsError` when g-valued inputs look like m/s².

        Judged once at least UNITS_CHECK_SAMPLES new samples have come in, over the last
        UNITS_WINDOW_SAMPLES: a live phone pushing one sample at a time pays for it a few times
        a second only.
        """
        magnitude = np.linalg.norm(np.asarray(user_acceleration_g, dtype=np.float64).reshape(-1, 3), axis=1)
        self._unchecked_g.extend(magnitude[np.isfinite(magnitude)].tolist())
        if gravity_g is not None:
            gravity = np.linalg.norm(np.asarray(gravity_g, dtype=np.float64).reshape(-1, 3), axis=1)
            self._unchecked_gravity_g.extend(gravity[np.isfinite(gravity)].tolist())
        if len(self._unchecked_g) < UNITS_CHECK_SAMPLES and len(self._unchecked_gravity_g) < UNITS_CHECK_SAMPLES:
            return
        gravity, self._unchecked_gravity_g = self._unchecked_gravity_g, []
        if gravity and float(np.median(gravity)) > 2.0:
            self._unchecked_g = []
            raise LikelyUnitsError(
                f"gravity has magnitude {np.median(gravity):.2f}: Core Motion gravity is in g (≈1), not m/s²"
            )
        fresh, self._unchecked_g = self._unchecked_g, []
        recent = np.array([*self._recent_magnitude_g, *fresh][-UNITS_WINDOW_SAMPLES:])
        if len(recent) == 0:
            return
        median = float(np.median(recent))
        if median > UNITS_MEDIAN_LIMIT_G:
            raise LikelyUnitsError(
                f"user acceleration has a median magnitude of {median:.1f} g over the last "
                f"{len(recent)} samples: that is m/s² (or gravity included) passed as g"
            )
        self._recent_magnitude_g.extend(fresh)

    def accept(self, chunk: RawChunk) -> RawChunk:
        """The samples of ``chunk`` that pass every check, in order; the others are counted."""
        if len(chunk) == 0:
            return chunk
        finite = np.isfinite(chunk.acceleration_mps2).all(axis=1) & np.isfinite(chunk.rotation_rate_radps).all(axis=1)
        plausible = (np.abs(np.nan_to_num(chunk.acceleration_mps2)) <= MAX_ACCELERATION_MPS2).all(axis=1) & (
            np.abs(np.nan_to_num(chunk.rotation_rate_radps)) <= MAX_ROTATION_RATE_RADPS
        ).all(axis=1)
        clocked = np.ones(len(chunk), dtype=bool) if chunk.received_utc_ns is None else chunk.received_utc_ns >= EARLIEST_UTC_NS
        self._count("non_finite", int((~finite).sum()))
        self._count("impossible_magnitude", int((finite & ~plausible).sum()))
        self._count("bad_receipt_time", int((finite & plausible & ~clocked).sum()))
        good = finite & plausible & clocked
        # Sensor time must increase: compare each sample with the latest accepted before it.
        times = chunk.since_boot_ns
        floor = np.iinfo(np.int64).min if self._last_since_boot_ns is None else self._last_since_boot_ns
        candidates = np.where(good, times, np.iinfo(np.int64).min)
        latest_before = np.maximum.accumulate(np.concatenate([np.array([floor], np.int64), candidates[:-1]]))
        forward = times > latest_before
        self._count("duplicate_time", int((good & (times == latest_before)).sum()))
        self._count("time_backwards", int((good & (times < latest_before)).sum()))
        good &= forward
        accepted = chunk[good]
        if len(accepted):
            self._last_since_boot_ns = int(accepted.since_boot_ns[-1])
        return accepted
