"""Who in view answered a show request: the phone's rhythm and each person's, at the same reaction time.

Pure (numpy over a :class:`~vehicle_sdk.features.PerceptionLog`). The phone says *that* its rider answered and
with which reaction time (:func:`vehicle_sdk.gesture.rhythm_fit`: the best lag); the video says *who*: each
person's limb motion, from the superpixels the front end already tracks, is the same kind of envelope
(:func:`visual_envelope`: per frame, the 90th percentile over the person's superpixels of how far each one's
flow departs from the person's median flow, over the box height, so a raised arm stands out of a body at rest
whatever the distance), scored against the rhythm at the phone's lag only (±:data:`LAG_TOLERANCE_S`). A
bystander who waves steadily, raises a phone once, or answers another vehicle's request at another time does
not fit there. The answer names a person only when the phone followed the rhythm, exactly one person fits at
its lag (:data:`VISUAL_MATCH_SCORE`) and that person fits clearly better than the next (:data:`MARGIN`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from vehicle_sdk.engine import Decided
from vehicle_sdk.features import PerceptionLog
from vehicle_sdk.gesture import MAX_LAG_S, TAIL_S, RhythmFit, envelope_fit, rhythm_fit
from vehicle_sdk.imu_window import ImuWindow
from vehicle_sdk.matching import Decision

ANSWER_RATE_HZ = 100.0
"""Hz: the grid a request's IMU is resampled to before its rhythm fit."""
LEAD_IN_S = 2.0
"""Seconds of IMU before the request's start taken with it: the band-pass needs them, or the start's edge (the
window's first samples, filtered as if the motion began there) pulls the fit down."""

LAG_TOLERANCE_S = 0.3
"""A person's answer counts at the phone's reaction time give or take this much (video and IMU clocks agree to
tens of milliseconds; the envelopes smooth differently)."""
VISUAL_MATCH_SCORE = 0.5
"""A person's fit at the phone's lag at or above this says they moved on the beats."""
MARGIN = 0.15
"""The answering person's fit must beat every other person's by this much."""


@dataclass(frozen=True)
class ShowAnswer:
    """One request's answer.

    Attributes:
        phone: how well the phone followed the rhythm, and at which lag.
        people: track id → that person's fit at the phone's lag (±:data:`LAG_TOLERANCE_S`).
        track_id: the person who answered, or None (the phone did not follow, nobody or several people did).
    """

    phone: RhythmFit
    people: dict[int, RhythmFit] = field(default_factory=dict)
    track_id: int | None = None


def answer_end_utc_ns(start_utc_ns: int, beats_s) -> int:
    """When a request's answer time is over: its start plus the longest reaction, the rhythm and the tail."""
    return int(start_utc_ns + (MAX_LAG_S + float(np.asarray(beats_s)[-1]) + TAIL_S) * 1e9)


def answer_imu_span(start_utc_ns: int, beats_s, earliest_utc_ns: int | None = None) -> tuple[int, int, int]:
    """``(t0_utc_ns, t1_utc_ns, n_samples)`` of the IMU window a request's answer is scored on: from
    :data:`LEAD_IN_S` before its start (or ``earliest_utc_ns``, the first sample held, when later) to
    :func:`answer_end_utc_ns`, at :data:`ANSWER_RATE_HZ`."""
    t0 = int(start_utc_ns - LEAD_IN_S * 1e9)
    if earliest_utc_ns is not None:
        t0 = min(max(t0, int(earliest_utc_ns)), int(start_utc_ns))
    t1 = answer_end_utc_ns(start_utc_ns, beats_s)
    return t0, t1, int((t1 - t0) / 1e9 * ANSWER_RATE_HZ) + 1


def phone_fit(window: ImuWindow, start_utc_ns: int, beats_s) -> RhythmFit:
    """The rhythm fit of a phone's IMU window over :func:`answer_imu_span` to a request starting at
    ``start_utc_ns``, its gaps as the window filled them (a constant put in a gap would step, and the band-pass
    would ring on the step)."""
    start_s = (int(start_utc_ns) - int(window.utc_ns[0])) / 1e9
    return rhythm_fit(window.samples[:, :3], ANSWER_RATE_HZ, beats_s, start_s)


def visual_envelope(log: PerceptionLog, track_id: int) -> np.ndarray:
    """[F] a person's limb motion in each frame of ``log`` (F = its frames): the 90th percentile over the track's
    superpixels of |flow − the track's median flow| (px/frame) divided by its box height (px); 0 in frames
    where the track has fewer than three superpixels."""
    envelope = np.zeros(len(log.frame_utc_ns))
    rows = log.superpixel_track_id == track_id
    frames, flows = log.superpixel_frame[rows], log.superpixel_flow_px[rows].astype(np.float64)
    mine = log.track_id == track_id
    heights = dict(zip(log.track_frame[mine].tolist(), (log.track_xyxy_px[mine, 3] - log.track_xyxy_px[mine, 1]).tolist()))
    order = np.argsort(frames, kind="stable")
    frames, flows = frames[order], flows[order]
    starts = np.flatnonzero(np.r_[True, frames[1:] != frames[:-1]]) if len(frames) else np.zeros(0, int)
    for first, last in zip(starts, np.r_[starts[1:], len(frames)]):
        frame = int(frames[first])
        height = heights.get(frame, 0.0)
        if last - first < 3 or height <= 0 or not 0 <= frame < len(envelope):
            continue
        flow = flows[first:last]
        envelope[frame] = np.percentile(np.linalg.norm(flow - np.median(flow, axis=0), axis=1), 90) / height
    return envelope


def answer_of(phone: RhythmFit, log: PerceptionLog, start_utc_ns: int, beats_s, track_ids=None) -> ShowAnswer:
    """The answer to a request whose rhythm ``beats_s`` (s after the start) started at ``start_utc_ns`` (the
    clock of the log's frames), given the phone's fit; ``track_ids`` (default: every track in the log) are the
    people scored."""
    ids = sorted(set(log.track_id.tolist())) if track_ids is None else sorted(set(track_ids))
    if not phone.matches or len(log.frame_utc_ns) < 2:
        return ShowAnswer(phone)
    rate_hz = 1e9 / float(np.median(np.diff(log.frame_utc_ns)))
    start_s = (start_utc_ns - int(log.frame_utc_ns[0])) / 1e9
    step = 1.0 / rate_hz
    lags = np.arange(phone.lag_s - LAG_TOLERANCE_S, phone.lag_s + LAG_TOLERANCE_S + step / 2, step)
    people = {track: envelope_fit(visual_envelope(log, track), rate_hz, beats_s, start_s, lags_s=lags[lags >= 0])
              for track in ids}
    ranked = sorted(people, key=lambda track: people[track].score, reverse=True)
    best = ranked[0] if ranked else None
    runner_up = people[ranked[1]].score if len(ranked) > 1 else 0.0
    named = (best is not None and people[best].score >= VISUAL_MATCH_SCORE
             and people[best].score - runner_up >= MARGIN)
    return ShowAnswer(phone, people, best if named else None)


def matched_by(decided: Decided, answer: ShowAnswer, boxes: dict[int, tuple[float, float, float, float] | None]) -> Decided:
    """A window's decision made a ``match`` for the person ``answer`` names (one of the window's candidates, whose
    boxes ``boxes`` gives); the confidence stays the encoders' posterior for that person (the answer's own evidence
    is in the answer)."""
    track = answer.track_id
    if track is None:
        return decided
    posterior = decided.verdict.posteriors.get(track, 0.0) if decided.verdict is not None else 0.0
    result = replace(decided.result, decision=Decision.MATCH, track_id=track, box_px=boxes.get(track),
                     confidence=float(posterior))
    return Decided(result, decided.verdict)
