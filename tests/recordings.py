"""A synthetic phone recording the two-process tests and the phone core's CPU bench stream."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from shared_proto.imu.recording import write_recording_csv
from shared_proto.imu.samples import STANDARD_GRAVITY_MPS2

BOOT_UTC_NS = 1_796_000_000_000_000_000
"""UTC ns of the simulated phone's boot (receipt times are this plus seconds since boot, plus delivery delay)."""


def swinging_recording_csv(path: Path, seconds: float, seed: int, start_s: float = 500.0) -> Path:
    """A recording CSV of a phone swinging (1.7 Hz, up to 1 m/s² physical) sampled at about 97 Hz, irregularly,
    from ``start_s`` seconds since boot, with jittery receipt times (0.3 ms plus an exponential 2 ms delay)."""
    rng = np.random.default_rng(seed)
    times = start_s + np.cumsum(rng.uniform(0.0099, 0.0106, int(seconds * 97)))
    physical = np.stack([np.sin(2 * np.pi * 1.7 * times), 0.5 * np.cos(2 * np.pi * 0.8 * times), 0.2 * np.sin(times)], axis=1)
    rotation = np.stack([0.4 * np.cos(2 * np.pi * 1.2 * times), 0.1 * np.sin(times), 0 * times], axis=1)
    received = (BOOT_UTC_NS + times * 1e9 + rng.exponential(2e6, len(times)) + 3e5).astype(np.int64)
    return write_recording_csv(path, times, np.maximum.accumulate(received), -physical / STANDARD_GRAVITY_MPS2, rotation)
