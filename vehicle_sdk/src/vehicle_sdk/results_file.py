"""The offline results format of docs/contracts.md: one JSON object a line, one line per device per window."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from vehicle_sdk.matching.decisions import Decision


class ResultsFormatError(ValueError):
    """A results line does not follow the format; says which line and why."""


@dataclass(frozen=True)
class WindowResult:
    """The decision for one device in one window.

    Attributes:
        device: stem of ``imu/<device>.csv``.
        window_start_frame: 0-based index into frames.csv of the window's first frame.
        window_end_frame: the window's last frame (start + window length − 1).
        decision: the window's decision.
        track_id: the nearest candidate (also when the decision is not MATCH), ``None`` if there
            was no candidate.
        box_px: ``(x, y, w, h)`` of that track at ``window_end_frame``, pixels, or ``None``.
        confidence: probability that ``track_id`` carries the phone, [0, 1].
        distances: embedding distance of every candidate track in the window.
        overlaps: largest box overlap (IoU) of every candidate with another track in the window, the
            reason a near track may be left ``uncertain`` (an addition to the design notes' keys, written as
            ``overlap_iou``; optional when read, lines without it read as no overlaps).
        acceleration_std_mps2: the phone's std of |a| over the window (m/s²), what the still-phone
            rule of :mod:`vehicle_sdk.matching.evidence` reads (an addition to the design notes' keys;
            ``None`` where no IMU was held, and lines without it read as not known).
        learned_distances: where the engine fused the physics cue (:mod:`vehicle_sdk.matching.fusion`), the
            encoders' distance of every candidate, and ``physics_distances`` the cue's; ``distances`` is then their
            fusion, what the decision read. Both empty otherwise (additions to the design notes' keys, written only
            when fused, so that calibration can refit the fusion and replay it).
    """

    device: str
    window_start_frame: int
    window_end_frame: int
    decision: Decision
    track_id: int | None
    box_px: tuple[float, float, float, float] | None
    confidence: float
    distances: Mapping[int, float] = field(default_factory=dict)
    overlaps: Mapping[int, float] = field(default_factory=dict)
    acceleration_std_mps2: float | None = None
    learned_distances: Mapping[int, float] = field(default_factory=dict)
    physics_distances: Mapping[int, float] = field(default_factory=dict)

    def to_json(self) -> dict:
        """The line's JSON object, keys as docs/contracts.md names them."""
        line = {
            "device": self.device,
            "window_start_frame": self.window_start_frame,
            "window_end_frame": self.window_end_frame,
            "decision": self.decision.value,
            "track_id": self.track_id,
            "box": list(self.box_px) if self.box_px is not None else None,
            "confidence": self.confidence,
            "distances": {str(track): distance for track, distance in self.distances.items()},
            "overlap_iou": {str(track): overlap for track, overlap in self.overlaps.items()},
            "acceleration_std_mps2": self.acceleration_std_mps2,
        }
        if self.learned_distances or self.physics_distances:
            line["learned_distances"] = {str(track): d for track, d in self.learned_distances.items()}
            line["physics_distances"] = {str(track): d for track, d in self.physics_distances.items()}
        return line

    @classmethod
    def from_json(cls, document: Mapping) -> "WindowResult":
        """Parse one line's object; :class:`ResultsFormatError` if it does not fit the format."""
        try:
            box = document["box"]
            result = cls(
                device=str(document["device"]),
                window_start_frame=int(document["window_start_frame"]),
                window_end_frame=int(document["window_end_frame"]),
                decision=Decision(document["decision"]),
                track_id=None if document["track_id"] is None else int(document["track_id"]),
                box_px=None if box is None else tuple(float(v) for v in box),
                confidence=float(document["confidence"]),
                distances={int(track): float(d) for track, d in document["distances"].items()},
                overlaps={int(track): float(v) for track, v in document.get("overlap_iou", {}).items()},
                acceleration_std_mps2=_optional_float(document.get("acceleration_std_mps2")),
                learned_distances={int(track): float(d) for track, d in document.get("learned_distances", {}).items()},
                physics_distances={int(track): float(d) for track, d in document.get("physics_distances", {}).items()},
            )
        except (KeyError, TypeError, ValueError, AttributeError) as error:
            raise ResultsFormatError(f"not a results line: {error!r}") from error
        if result.box_px is not None and len(result.box_px) != 4:
            raise ResultsFormatError("box must be [x, y, w, h]")
        if result.window_end_frame < result.window_start_frame or not math.isfinite(result.confidence):
            raise ResultsFormatError("window end before start, or confidence not finite")
        if result.acceleration_std_mps2 is not None and not (math.isfinite(result.acceleration_std_mps2)
                                                             and result.acceleration_std_mps2 >= 0):
            raise ResultsFormatError("acceleration_std_mps2 must be finite and >= 0")
        if set(result.learned_distances) != set(result.physics_distances):
            raise ResultsFormatError("learned_distances and physics_distances must name the same tracks")
        return result


def _optional_float(value: Any) -> float | None:
    return None if value is None else float(value)


def write_results(path: Path, results: Iterable[WindowResult]) -> int:
    """Write ``results`` as JSON lines; returns how many lines were written."""
    count = 0
    with Path(path).open("w") as stream:
        for result in results:
            stream.write(json.dumps(result.to_json(), separators=(",", ":")) + "\n")
            count += 1
    return count


def read_results(path: Path) -> list[WindowResult]:
    """Read a results file; :class:`ResultsFormatError` names the first bad line."""
    results = []
    with Path(path).open() as stream:
        for number, line in enumerate(stream, start=1):
            if not line.strip():
                continue
            try:
                results.append(WindowResult.from_json(json.loads(line)))
            except (json.JSONDecodeError, ResultsFormatError) as error:
                raise ResultsFormatError(f"{path}:{number}: {error}") from error
    return results
