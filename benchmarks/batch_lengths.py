"""Unpadded ImuBatch sizes at several batch lengths over every real recording, against the padded sizes.

Each recording in ``../shared/data/real_imu`` goes through the phone's own path: the IMU pipeline
(``shared_proto.imu.pipeline.process_recording``), the ``Batcher`` (cut where ``sequence`` is a multiple
of the batch length, a partial batch at gaps and at the end), ``encode_batch`` with both granted fields,
and ``pad_batch``. Prints, per batch length, the serialised sizes (bytes) before padding, the share that
fit each padded size, and the SealedBatch payload per second of data that the padding gives.

    .venv/bin/python benchmarks/batch_lengths.py [--batch-samples 20 40 50]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from shared_proto import contract
from shared_proto.batch import ALL_FIELDS, Batcher
from shared_proto.imu.grid import SAMPLE_PERIOD_NS
from shared_proto.imu.pipeline import process_recording
from shared_proto.imu.recording import AndroidRecording, real_recordings
from shared_proto.sealing import pad_batch
from rendezvous.v1 import imu_pb2

REAL_IMU = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real_imu"
# UTC of boot given to recordings without receipt times (the TyRex iPhone ones), ns.
BOOT_UTC_NS = 1_796_000_000_000_000_000
# SealedBatch bytes around the padded ImuBatch: grant id (2 + 16), sequence (1 + up to 3), nonce (2 + 12),
# ciphertext field header (1 + 2) and the Poly1305 tag (16).
SEALED_OVERHEAD_BYTES = 18 + 4 + 14 + 3 + contract.TAG_BYTES


def recording_batches(batch_samples: int) -> dict[str, tuple[list[imu_pb2.ImuBatch], float]]:
    """Per real recording: its batches of ``batch_samples`` samples and its span of grid data, s."""
    out = {}
    for name, recording in real_recordings(REAL_IMU).items():
        boot_utc_ns = None if isinstance(recording, AndroidRecording) else BOOT_UTC_NS
        series = process_recording(recording, boot_utc_ns=boot_utc_ns)
        batcher = Batcher(series.start_utc_ns, ALL_FIELDS, batch_samples)
        out[name] = (batcher.push(series) + batcher.flush(), len(series) * SAMPLE_PERIOD_NS / 1e9)
    return out


def size_report(batch_samples: int) -> dict:
    """Sizes in bytes over all real recordings for one batch length; rates in bytes per second of data."""
    sizes: list[int] = []
    padded: list[int] = []
    full_sizes: list[int] = []
    data_s = 0.0
    for batches, seconds in recording_batches(batch_samples).values():
        sizes += [batch.ByteSize() for batch in batches]
        padded += [len(pad_batch(batch)) for batch in batches]
        full_sizes += [batch.ByteSize() for batch in batches if batch.sample_count == batch_samples]
        data_s += seconds
    fit = {str(bucket): round(float(np.mean([size <= bucket for size in padded])), 4) for bucket in contract.PADDED_BATCH_BYTES[:2]}
    return {
        "batch_samples": batch_samples,
        "batches": len(sizes),
        "full_batches": len(full_sizes),
        "unpadded_bytes": {"min": int(np.min(sizes)), "median": float(np.median(sizes)), "max": int(np.max(sizes))},
        "full_batch_unpadded_bytes": {"min": int(np.min(full_sizes)), "median": float(np.median(full_sizes)), "max": int(np.max(full_sizes))},
        "share_padded_within": fit,
        "padded_sizes": sorted(set(padded)),
        "sealed_payload_bytes_per_s": round((sum(padded) + SEALED_OVERHEAD_BYTES * len(padded)) / data_s),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch-samples", type=int, nargs="+", default=[20, 40, 50], help="batch lengths (default 20 40 50)")
    args = parser.parse_args()
    for batch_samples in args.batch_samples:
        print(json.dumps(size_report(batch_samples)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
