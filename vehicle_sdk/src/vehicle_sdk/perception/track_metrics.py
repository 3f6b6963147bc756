"""How well a tracker keeps identities: pure functions over per-frame :class:`Detections`.

With identity truth (a simulated recording's boxes whose ``track_id`` is a person), each frame's tracker boxes are
paired with the people's boxes greedily by IoU (at least ``min_iou``), and :func:`score_identities` counts, per
person, over the frames the person has a truth box:

- *identity switches*: the person's paired track id differs from the id they were last paired with (gaps in
  between do not reset it), as in CLEAR-MOT's IDSW;
- *ids per person*: how many distinct track ids ever sat on them (1 is perfect);
- *interruptions*: how often their coverage stops and later resumes (a covered run, uncovered truth frames,
  covered again), as in MOT's "fragmentations"; *long* interruptions are those whose gap is longer than
  ``bridged_gap_frames`` (what :mod:`vehicle_sdk.features` interpolates within one track: 15 frames), the ones a
  detector's one-frame misses do not make;
- *coverage*: the share of truth boxes paired with a track; *precision*: the share of track boxes paired with a
  person.

Without identity truth (real clips), :func:`relink_fragments` is a proxy for fragments: a track that ends and a
new id that starts within a few frames at an overlapping box are counted as one person split in two. It cannot
see a switch between two people, and it counts a real exit and re-entry at the same place as a fragment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vehicle_sdk.boxes import pairwise_iou
from vehicle_sdk.perception.types import Detections

MIN_IOU = 0.5
"""Overlap a tracker box needs with a truth box to count as that person in that frame."""


def greedy_pairs(iou: np.ndarray, min_iou: float = MIN_IOU) -> list[tuple[int, int]]:
    """(row, column) pairs of ``iou`` [N, M], best overlap first, each row and column used once, all ≥ ``min_iou``."""
    iou = np.array(iou, np.float64, copy=True)
    pairs: list[tuple[int, int]] = []
    while iou.size and iou.max() >= min_iou:
        row, column = np.unravel_index(int(np.argmax(iou)), iou.shape)
        pairs.append((int(row), int(column)))
        iou[row, :], iou[:, column] = -1.0, -1.0
    return pairs


@dataclass(frozen=True)
class IdentityScore:
    """Identity figures of one tracker run against identity truth (see the module docstring).

    Attributes:
        duration_s: the run's length in seconds (frames / fps).
        people: people with at least one truth box.
        truth_boxes: truth boxes in all frames.
        covered_boxes: truth boxes paired with a track box.
        track_boxes: track boxes in all frames.
        identity_switches: summed over people.
        ids_per_person: distinct track ids per person, mean over the people ever covered.
        interruptions: summed over people, any gap.
        long_interruptions: summed over people, gaps longer than the ``bridged_gap_frames`` scored with.
    """

    duration_s: float
    people: int
    truth_boxes: int
    covered_boxes: int
    track_boxes: int
    identity_switches: int
    ids_per_person: float
    interruptions: int
    long_interruptions: int

    @property
    def coverage(self) -> float:
        """Share of truth boxes covered by a track (0 with no truth)."""
        return self.covered_boxes / self.truth_boxes if self.truth_boxes else 0.0

    @property
    def precision(self) -> float:
        """Share of track boxes that sit on a person (1 with no track boxes)."""
        return self.covered_boxes / self.track_boxes if self.track_boxes else 1.0

    @property
    def switches_per_minute(self) -> float:
        """Identity switches per minute of video."""
        return 60.0 * self.identity_switches / self.duration_s if self.duration_s > 0 else 0.0

    @property
    def interruptions_per_person(self) -> float:
        """Interruptions (any gap) per person with a truth box."""
        return self.interruptions / self.people if self.people else 0.0

    @property
    def long_interruptions_per_person(self) -> float:
        """Long interruptions per person with a truth box."""
        return self.long_interruptions / self.people if self.people else 0.0


def pair_identities(tracks: dict[int, Detections], truth: dict[int, Detections],
                    min_iou: float = MIN_IOU) -> dict[int, dict[int, int]]:
    """{frame: {person: track id}} for every frame with truth; both inputs are Detections per 0-based frame in
    the same pixels, ``truth``'s ``track_id`` being the person and ``tracks``' the tracker's id."""
    out: dict[int, dict[int, int]] = {}
    for frame, people in truth.items():
        found = tracks.get(frame, Detections.empty())
        pairs = greedy_pairs(pairwise_iou(found.xyxy_px, people.xyxy_px), min_iou) if len(found) and len(people) else []
        out[frame] = {int(people.track_id[c]): int(found.track_id[r]) for r, c in pairs}
    return out


def score_identities(tracks: dict[int, Detections], truth: dict[int, Detections], frame_count: int, fps: float,
                     min_iou: float = MIN_IOU, bridged_gap_frames: int = 15) -> IdentityScore:
    """Identity switches, ids per person, interruptions and coverage of ``tracks`` against ``truth``.

    Args:
        tracks: the tracker's output per 0-based frame (``track_id`` ≥ 0), pixels.
        truth: identity boxes per 0-based frame (``track_id`` = person), the same pixels.
        frame_count: frames in the run (sets the duration).
        fps: frames per second.
        min_iou: overlap for a track box to count as a person.
        bridged_gap_frames: an interruption is long when more frames than this lie between the last covered frame
            and the next.
    """
    pairs = pair_identities(tracks, truth, min_iou)
    history: dict[int, list[tuple[int, int | None]]] = {}
    for frame in sorted(truth):
        for person in truth[frame].track_id.tolist():
            history.setdefault(int(person), []).append((frame, pairs[frame].get(int(person))))
    switches = interruptions = long_interruptions = 0
    distinct: list[int] = []
    for sequence in history.values():
        last: int | None = None
        last_frame, gap_after_cover = -1, False
        for frame, track in sequence:
            if track is None:
                gap_after_cover = gap_after_cover or last is not None
                continue
            if last is not None and track != last:
                switches += 1
            if gap_after_cover:
                interruptions += 1
                long_interruptions += frame - last_frame - 1 > bridged_gap_frames
            last, last_frame, gap_after_cover = track, frame, False
        ids = {t for _, t in sequence if t is not None}
        if ids:
            distinct.append(len(ids))
    truth_boxes = sum(len(d) for d in truth.values())
    covered = sum(len(p) for p in pairs.values())
    track_boxes = sum(len(d) for d in tracks.values())
    return IdentityScore(
        duration_s=frame_count / fps, people=len(history), truth_boxes=truth_boxes, covered_boxes=covered,
        track_boxes=track_boxes, identity_switches=switches,
        ids_per_person=float(np.mean(distinct)) if distinct else 0.0, interruptions=interruptions,
        long_interruptions=long_interruptions,
    )


@dataclass(frozen=True)
class TrackSummary:
    """What a tracker run shows without identity truth.

    Attributes:
        tracks: distinct track ids.
        median_length_frames: median frames a track id is seen in.
        relinked: fragments found by box continuity (:func:`relink_fragments`).
        tracked_people: ``tracks - relinked``, the people the run would have if every re-link were right.
    """

    tracks: int
    median_length_frames: float
    relinked: int

    @property
    def tracked_people(self) -> int:
        """Track ids less the re-linked fragments."""
        return self.tracks - self.relinked


def relink_fragments(tracks: dict[int, Detections], max_gap_frames: int = 30, min_iou: float = 0.3) -> int:
    """How many track ids look like the continuation of an earlier one: the new id's first box overlaps (IoU ≥
    ``min_iou``) the old id's last box and starts 1..``max_gap_frames`` frames after it ended. Each old and new id
    is linked at most once, shortest gaps first. ``tracks``: the tracker's output per 0-based frame."""
    first: dict[int, tuple[int, np.ndarray]] = {}
    last: dict[int, tuple[int, np.ndarray]] = {}
    for frame in sorted(tracks):
        found = tracks[frame]
        for row, track in enumerate(found.track_id.tolist()):
            first.setdefault(int(track), (frame, found.xyxy_px[row]))
            last[int(track)] = (frame, found.xyxy_px[row])
    candidates: list[tuple[int, int, int]] = []
    for old, (end, end_box) in last.items():
        for new, (start, start_box) in first.items():
            gap = start - end
            if new != old and 1 <= gap <= max_gap_frames and pairwise_iou(end_box, start_box)[0, 0] >= min_iou:
                candidates.append((gap, old, new))
    ended: set[int] = set()
    started: set[int] = set()
    for _, old, new in sorted(candidates):
        if old not in ended and new not in started:
            ended.add(old)
            started.add(new)
    return len(started)


def summarise_tracks(tracks: dict[int, Detections], max_gap_frames: int = 30, min_iou: float = 0.3) -> TrackSummary:
    """Track count, median track length and re-linked fragments of a run without identity truth."""
    lengths: dict[int, int] = {}
    for found in tracks.values():
        for track in found.track_id.tolist():
            lengths[int(track)] = lengths.get(int(track), 0) + 1
    median = float(np.median(list(lengths.values()))) if lengths else 0.0
    return TrackSummary(len(lengths), median, relink_fragments(tracks, max_gap_frames, min_iou))
