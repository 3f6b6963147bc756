"""Who each of the vehicle's own tracks really is, from boxes that carry true identities.

When the front end ran our tracker (ByteTrack) instead of trusting recorded ids, its track ids mean nothing to
``truth.json``. A recording that knows who is where gives per-frame identity boxes (MOTChallenge rows whose id is a
person, not a track): ``truth.json``'s ``identity_boxes`` file (the street world writes ``truth_boxes.txt``), or,
for a folder whose recorded tracks were replaced by ours, ``detections.txt`` itself. Each frame, tracker boxes
are paired with identity boxes greedily by IoU (at least :data:`MIN_IOU`); a device's carrier is then every run of
frames in which some tracker id sits on the carrier's identity — identity switches and fragments included, as a
real vehicle would have them.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from vehicle_sdk.boxes import pairwise_iou
from vehicle_sdk.features import PerceptionLog
from vehicle_sdk.perception.recording import read_mot_detections, read_scene
from vehicle_sdk.perception.track_metrics import MIN_IOU, greedy_pairs

MAX_GAP_FRAMES = 15
"""Frames a tracker id may be off its person before a carrier span is split."""


@dataclass(frozen=True)
class CarrierTrack:
    """One track id of a phone's carrier and the frames it covers (inclusive, 0-based)."""

    track_id: int
    first_frame: int
    last_frame: int


def read_carriers(folder: Path) -> dict[str, list[CarrierTrack]]:
    """Per device, the carrier's track ids from ``truth.json``; empty when the recording has none.

    The recording folder's ``carriers`` gives one id per device; a person who leaves and re-enters gets a new
    id, which the simulator lists in ``carrier_tracks`` ({device: [{id, first_frame, last_frame}]}),
    used when present.

    Raises:
        ValueError: when truth.json exists but has no ``carriers`` object.
    """
    path = folder / "truth.json"
    if not path.is_file():
        return {}
    data = json.loads(path.read_text())
    carriers = data.get("carriers")
    if not isinstance(carriers, dict):
        raise ValueError(f"{path}: no 'carriers' object")
    spans = data.get("carrier_tracks", {})
    out: dict[str, list[CarrierTrack]] = {}
    for device, track in carriers.items():
        listed = spans.get(device) if isinstance(spans, dict) else None
        if listed:
            out[str(device)] = [CarrierTrack(int(t["id"]), int(t["first_frame"]), int(t["last_frame"])) for t in listed]
        else:
            out[str(device)] = [CarrierTrack(int(track), 0, 2**62)]
    return out


def names_identity_boxes(folder: Path) -> bool:
    """Whether ``truth.json`` names an identity-box file (its carriers are then people, never track ids)."""
    path = folder / "truth.json"
    return path.is_file() and "identity_boxes" in json.loads(path.read_text())


def track_identities(log: PerceptionLog, identity: dict[int, object], scale_xy: tuple[float, float]) -> dict[int, dict[int, int]]:
    """{frame: {tracker id: identity id}} from greedy IoU pairing per frame.

    Args:
        log: the front end's log (track boxes in ``log.size_px`` pixels).
        identity: Detections per 0-based frame whose ``track_id`` is the identity.
        scale_xy: factors taking log pixels to the identity boxes' pixels.
    """
    out: dict[int, dict[int, int]] = {}
    scale = np.array([scale_xy[0], scale_xy[1], scale_xy[0], scale_xy[1]])
    order = np.argsort(log.track_frame, kind="stable")
    frames, starts = np.unique(log.track_frame[order], return_index=True)
    ends = np.append(starts[1:], len(order))
    for frame, lo, hi in zip(frames.tolist(), starts, ends):
        known = identity.get(frame)
        if known is None or not len(known):  # type: ignore[arg-type]
            continue
        rows = order[lo:hi]
        iou = pairwise_iou(log.track_xyxy_px[rows].astype(np.float64) * scale, known.xyxy_px.astype(np.float64))  # type: ignore[attr-defined]
        out[frame] = {int(log.track_id[rows[r]]): int(known.track_id[c])  # type: ignore[attr-defined]
                      for r, c in greedy_pairs(iou, MIN_IOU)}
    return out


def carrier_spans(pairs: dict[int, dict[int, int]], identities: list[CarrierTrack]) -> list[CarrierTrack]:
    """Runs of frames in which a tracker id sits on the carrier (gaps up to MAX_GAP_FRAMES bridged).

    ``identities`` are the carrier's identity ids with the frames each one is the carrier's (a recorded id that
    a simulated tracker swapped to someone else stops counting where the swap happened).
    """
    frames_by_track: dict[int, list[int]] = {}
    for frame in sorted(pairs):
        for track, who in pairs[frame].items():
            if any(i.track_id == who and i.first_frame <= frame <= i.last_frame for i in identities):
                frames_by_track.setdefault(track, []).append(frame)
    spans: list[CarrierTrack] = []
    for track, frames in sorted(frames_by_track.items()):
        first = last = frames[0]
        for frame in frames[1:]:
            if frame - last > MAX_GAP_FRAMES:
                spans.append(CarrierTrack(track, first, last))
                first = frame
            last = frame
        spans.append(CarrierTrack(track, first, last))
    return spans


def tracked_carriers(folder: Path, log: PerceptionLog, carriers: dict[str, list[CarrierTrack]]) -> dict[str, list[CarrierTrack]]:
    """``carriers`` (device -> identity ids, from truth.json) re-expressed as the log's own track ids.

    The identity boxes are ``truth.json``'s ``identity_boxes`` file when it names one, else ``detections.txt``.
    """
    truth = json.loads((folder / "truth.json").read_text())
    identity_file = folder / str(truth.get("identity_boxes", "detections.txt"))
    identity = read_mot_detections(identity_file, log.frame_count, Counter())
    scene = read_scene(folder / "scene.json")
    width, height = scene.width_px, scene.height_px
    pairs = track_identities(log, identity, (width / log.size_px[0], height / log.size_px[1]))
    return {device: carrier_spans(pairs, tracks) for device, tracks in carriers.items()}
