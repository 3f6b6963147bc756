"""Opt-in debug recording of opened batches: the only thing the receiver ever writes to disk.

Off unless ``VehicleReceiverOptions.debug_recording_dir`` is set. Consent still wins: a grant's
recording is deleted with the grant (revocation, expiry, end of the rendezvous).
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

from shared_proto.keys import check_id, grant_id_hex

from vehicle_sdk.receiver.batches import OpenedBatch


class DebugRecorder:
    """Appends each opened batch as one JSON line to ``{dir}/{ride_id}_{grant hex}.jsonl``."""

    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()

    def path(self, ride_id: str, grant_id: bytes) -> Path:
        """The recording file of one grant (ids are key-safe, so they are path-safe too)."""
        return self.directory / f"{check_id(ride_id, 'ride id')}_{grant_id_hex(grant_id)}.jsonl"

    def record(self, ride_id: str, grant_id: bytes, batch: OpenedBatch) -> None:
        line = {
            "sequence": batch.sequence,
            "first_sample_utc_ns": batch.first_sample_utc_ns,
            "sample_period_ns": batch.sample_period_ns,
            "fields": sorted(batch.fields),
            "samples": batch.samples.tolist(),
            "is_gap": batch.is_gap.tolist(),
        }
        with self._lock, self.path(ride_id, grant_id).open("a", encoding="utf-8") as handle:
            handle.write(json.dumps(line) + "\n")

    def delete(self, ride_id: str, grant_id: bytes) -> None:
        with self._lock:
            self.path(ride_id, grant_id).unlink(missing_ok=True)
