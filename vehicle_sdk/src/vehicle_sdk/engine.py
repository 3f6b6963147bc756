"""The matching engine: per window and phone, distances to every candidate track, then a decision.

At every stride, for every phone (one grant), the IMU window is embedded once and compared with
every candidate track's visual window; the distances feed that phone's
:class:`~vehicle_sdk.matching.SequentialEvidence`, which follows track identities across
overlapping windows and says ``match``, ``uncertain`` or ``not_visible`` (the open-set rule: the
rider may be out of view, so no pick is forced). A phone that barely moved gets
``insufficient_motion`` by the one motion rule of ``phone_sdk.motion``.

The engine is pure over arrays (features, IMU windows, encoders); the offline command and the live
loop feed it (:mod:`vehicle_sdk.locate`, :mod:`vehicle_sdk.live`).

The open-set parameters (τ, δ and the thresholds) are fitted on validation windows
(:func:`fit_evidence_options`) and stored as ``matching.json`` beside the model card.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import asdict, dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from phone_sdk.motion import has_sufficient_motion

from vehicle_sdk.encoders import Encoders
from vehicle_sdk.features import FeatureOptions, PerceptionLog, TrackWindow
from vehicle_sdk.imu_window import WINDOW_SAMPLES, ImuWindow
from vehicle_sdk.matching import Decision, EvidenceOptions, SequentialEvidence, WindowVerdict
from vehicle_sdk.matching.calibration import LabelledWindow, fit, with_absent_copies
from vehicle_sdk.results import WindowResult

CALIBRATION_NAME = "matching.json"
CALIBRATION_FORMAT = "rendezvous-matching/1"
# Below this share of measured IMU samples a window says nothing about the phone (as in training).
MIN_IMU_COVERAGE = 0.9


@dataclass(frozen=True)
class EngineOptions:
    """Window and decision settings; :meth:`from_card` takes them from the model card.

    Attributes:
        window_frames: T, frames per window.
        stride_frames: frames between window starts.
        min_track_frames: sightings a track needs in a window to be a candidate.
        low_motion_std_mps2: below this std of |a| (m/s²) a window is ``insufficient_motion``.
        min_imu_coverage: share of measured IMU samples a window needs to be matched.
        evidence: the sequential open-set decision's parameters.
        calibrated: whether ``evidence`` was fitted on validation data (else defaults).
    """

    window_frames: int = 150
    stride_frames: int = 20
    min_track_frames: int = 30
    low_motion_std_mps2: float = 0.02
    min_imu_coverage: float = MIN_IMU_COVERAGE
    evidence: EvidenceOptions = field(default_factory=EvidenceOptions)
    calibrated: bool = False

    @classmethod
    def from_card(cls, card: dict, evidence: EvidenceOptions | None = None) -> EngineOptions:
        window = card["window"]
        return cls(
            window_frames=int(window["frames"]),
            stride_frames=int(window["stride_frames"]),
            min_track_frames=int(window["min_track_frames"]),
            low_motion_std_mps2=float(window["low_motion_std_mps2"]),
            evidence=evidence or EvidenceOptions(),
            calibrated=evidence is not None,
        )

    @classmethod
    def for_models(cls, encoders: Encoders) -> EngineOptions:
        """The card's settings with the calibration stored beside it, when it was fitted for these files."""
        return cls.from_card(encoders.card, read_calibration(encoders.folder, encoders.card))

    def feature_options(self) -> FeatureOptions:
        return FeatureOptions(window_frames=self.window_frames, stride_frames=self.stride_frames,
                              min_track_frames=self.min_track_frames)


def read_calibration(folder: str | Path, card: dict | None = None) -> EvidenceOptions | None:
    """The :class:`EvidenceOptions` in ``folder/matching.json``, or None when there is none.

    With ``card``, a calibration fitted for other encoder files (another export) is ignored with a
    warning: its distances meant something else.
    """
    path = Path(folder) / CALIBRATION_NAME
    if not path.is_file():
        return None
    document = json.loads(path.read_text())
    if document.get("format") != CALIBRATION_FORMAT:
        raise ValueError(f"{path}: not a {CALIBRATION_FORMAT} file")
    fitted_for = document.get("model_files_sha256")
    if card is not None and fitted_for is not None and fitted_for != card["files"].get("sha256"):
        warnings.warn(f"{path} was fitted for other encoder files; using default, uncalibrated options", stacklevel=2)
        return None
    return EvidenceOptions(**document["evidence"])


def write_calibration(folder: str | Path, evidence: EvidenceOptions, meta: Mapping[str, object]) -> Path:
    """Write ``matching.json`` (the fitted options and how they were fitted) into ``folder``."""
    path = Path(folder) / CALIBRATION_NAME
    document = {"format": CALIBRATION_FORMAT, "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "evidence": asdict(evidence), **meta}
    path.write_text(json.dumps(document, indent=2) + "\n")
    return path


@dataclass(frozen=True)
class DecisionRates:
    """How the decisions of an :class:`EvidenceOptions` fare on labelled sequences.

    Attributes:
        coverage: share of windows with the carrier among the candidates that were decided MATCH.
        match_accuracy: share of those MATCH decisions that named the carrier (None without any).
        absent_false_match_rate: share of windows without the carrier (the rider-absent copies) decided MATCH.
    """

    coverage: float
    match_accuracy: float | None
    absent_false_match_rate: float


def decision_rates(sequences: Sequence[Sequence[LabelledWindow]], options: EvidenceOptions) -> DecisionRates:
    """Run each sequence (and its rider-absent copy) through :class:`SequentialEvidence` and count decisions."""
    visible = matches = correct = absent = false = 0
    for sequence in list(sequences) + _absent_sequences(sequences):
        evidence = SequentialEvidence(options)
        for window in sequence:
            verdict = evidence.update(window.distances)
            is_match = verdict.decision is Decision.MATCH
            if window.carrier_track_id is None:
                absent += 1
                false += is_match
            else:
                visible += 1
                matches += is_match
                correct += is_match and verdict.track_id == window.carrier_track_id
    return DecisionRates(matches / max(visible, 1), correct / matches if matches else None, false / max(absent, 1))


def _absent_sequences(sequences: Sequence[Sequence[LabelledWindow]]) -> list[list[LabelledWindow]]:
    """Each sequence as the camera would show it without the rider: the carrier left out of every window."""
    out = []
    for sequence in sequences:
        windows = [LabelledWindow({t: d for t, d in w.distances.items() if t != w.carrier_track_id}, None)
                   for w in sequence if w.carrier_track_id is not None]
        out.append([w for w in windows if w.distances])
    return out


def fit_evidence_options(sequences: Sequence[Sequence[LabelledWindow]], base: EvidenceOptions | None = None, *,
                         min_match_accuracy: float = 0.95, max_absent_false_match_rate: float = 0.02,
                         forgetting_grid: Sequence[float] = (0.2, 0.4, 0.6, 0.8, 0.9),
                         temperature_scales: Sequence[float] = (0.35, 0.5, 0.7, 1.0, 1.4)) -> tuple[EvidenceOptions, float]:
    """Fit the evidence on validation sequences (per phone, its windows in time order).

    1. τ and δ of the single-window model by minimum NLL, each window also shown without its carrier
       (the open set: the rider may be out of view).
    2. Overlapping windows repeat much of the same evidence, so λ and a factor on τ are then chosen on the
       sequences: the most MATCH decisions (coverage) whose accuracy is at least ``min_match_accuracy``
       and whose false-match rate with the rider removed from view is at most
       ``max_absent_false_match_rate``; if no setting meets both, the one with the lowest sequential NLL.

    Returns the options (``base``'s thresholds kept) and their sequential NLL in nats per window.
    """
    windows = [w for sequence in sequences for w in sequence]
    single = fit(with_absent_copies(windows))
    everything = [list(s) for s in sequences] + _absent_sequences(sequences)
    candidates = []
    for forgetting in forgetting_grid:
        for scale in temperature_scales:
            options = replace(base or EvidenceOptions(), temperature=single.temperature * scale,
                              absent_distance=single.absent_distance, forgetting=forgetting)
            rates = decision_rates(sequences, options)
            safe = (rates.match_accuracy is not None and rates.match_accuracy >= min_match_accuracy
                    and rates.absent_false_match_rate <= max_absent_false_match_rate)
            candidates.append((safe, rates.coverage if safe else 0.0, -sequential_nll(everything, options), options))
    best = max(candidates, key=lambda c: c[:3])
    return best[3], -best[2]


def sequential_nll(sequences: Sequence[Sequence[LabelledWindow]], options: EvidenceOptions) -> float:
    """Mean −log posterior of the truth (the carrier, or "not in view") over every window of every sequence."""
    total, count = 0.0, 0
    for sequence in sequences:
        evidence = SequentialEvidence(options)
        for window in sequence:
            verdict = evidence.update(window.distances)
            truth = (verdict.posteriors.get(window.carrier_track_id, 0.0) if window.carrier_track_id is not None
                     else verdict.absent_probability)
            total -= math.log(max(truth, 1e-12))
            count += 1
    return total / max(count, 1)


def box_at(log: PerceptionLog, track_id: int, frame: int, scale_xy: tuple[float, float] = (1.0, 1.0)) -> tuple[float, float, float, float] | None:
    """``(x, y, w, h)`` of ``track_id`` at ``frame`` (else at its last sighting before it), px times ``scale_xy``."""
    rows = np.flatnonzero((log.track_id == track_id) & (log.track_frame <= frame))
    if not len(rows):
        return None
    x0, y0, x1, y1 = (float(v) for v in log.track_xyxy_px[rows[np.argmax(log.track_frame[rows])]])
    sx, sy = scale_xy
    return (x0 * sx, y0 * sy, (x1 - x0) * sx, (y1 - y0) * sy)


@dataclass(frozen=True)
class Decided:
    """One window's outcome for one phone: the results line and the verdict behind it (None without IMU)."""

    result: WindowResult
    verdict: WindowVerdict | None


class MatchEngine:
    """Decides, window after window, which track carries each phone. One evidence state per phone.

    ``encoders`` None (no exported models) keeps every other part running and makes every window
    ``uncertain`` with no distances: nothing is claimed that no model measured.
    """

    def __init__(self, encoders: Encoders | None, options: EngineOptions | None = None) -> None:
        self.encoders = encoders
        if options is None:
            options = EngineOptions.for_models(encoders) if encoders is not None else EngineOptions()
        self.options = options
        self.imu_samples = encoders.imu_samples if encoders is not None else WINDOW_SAMPLES
        self._evidence: dict[str, SequentialEvidence] = {}

    def forget(self, device: str) -> None:
        """Drop what was derived from a phone's IMU (its grant was revoked, expired or deleted)."""
        self._evidence.pop(device, None)

    def decide(
        self,
        device: str,
        start_frame: int,
        tracks: Sequence[TrackWindow],
        imu: ImuWindow | None,
        boxes: Mapping[int, tuple[float, float, float, float] | None] | None = None,
    ) -> Decided:
        """The decision for ``device`` in the window starting at ``start_frame``.

        Args:
            tracks: the window's candidate tracks (``vehicle_sdk.features.window_features``).
            imu: the phone's IMU window over the same UTC interval, or None when none is held.
            boxes: track id → box ``(x, y, w, h)`` px at the window's last frame, for the results line.

        A window without IMU (or with under ``min_imu_coverage`` of it measured) adds no evidence and is
        ``uncertain`` with no candidate: nothing is known about that phone there. So is every window
        when the engine has no encoders.
        """
        end_frame = start_frame + self.options.window_frames - 1
        boxes = boxes or {}
        if self.encoders is None or imu is None or imu.coverage < self.options.min_imu_coverage:
            result = WindowResult(device, start_frame, end_frame, Decision.UNCERTAIN, None, None, 0.0, {})
            return Decided(result, None)
        # Candidates are the tracks window_features kept (min_track_frames, as in training) that have
        # superpixels; Encoders.distances skips the others.
        distances = self.encoders.distances(imu.samples, tracks)
        moving = has_sufficient_motion(imu.samples[:, :3], self.options.low_motion_std_mps2)
        evidence = self._evidence.setdefault(device, SequentialEvidence(self.options.evidence))
        return _decided(evidence, device, start_frame, end_frame, distances, moving, boxes)


def _decided(evidence: SequentialEvidence, device: str, start_frame: int, end_frame: int,
             distances: Mapping[int, float], moving: bool,
             boxes: Mapping[int, tuple[float, float, float, float] | None]) -> Decided:
    verdict = evidence.update(distances, sufficient_motion=moving)
    nearest = min(distances, key=distances.__getitem__) if distances else None
    # The results line names the nearest candidate (the paper's protocol scores it in every window);
    # when the evidence has picked one it is the evidence's pick, which the confidence belongs to.
    track = verdict.track_id if verdict.decision is Decision.MATCH else nearest
    confidence = verdict.posteriors.get(track, 0.0) if track is not None else 0.0
    result = WindowResult(device, start_frame, end_frame, verdict.decision, track,
                          boxes.get(track) if track is not None else None, float(confidence), dict(distances))
    return Decided(result, verdict)


def replay(results: Sequence[WindowResult], evidence: EvidenceOptions,
           drop_tracks: Mapping[str, Sequence[int]] | None = None) -> list[WindowResult]:
    """Decide stored results again from their distances with other evidence options (pure, no encoders).

    Each device's windows are replayed in time order with fresh evidence, as the engine would have
    decided them; ``insufficient_motion`` windows stay so. ``drop_tracks`` (device → track ids) removes
    those candidates from every window first: the camera's view without that person (rider absent).
    Windows without distances stay as they were (no IMU). A line keeps its stored box only when it
    names the same track as before (results hold one box per window).
    """
    states: dict[str, SequentialEvidence] = {}
    out = []
    for result in sorted(results, key=lambda r: (r.window_start_frame, r.device)):
        dropped = set((drop_tracks or {}).get(result.device, ()))
        distances = {t: d for t, d in result.distances.items() if t not in dropped}
        if not result.distances:
            out.append(result)
            continue
        state = states.setdefault(result.device, SequentialEvidence(evidence))
        moving = result.decision is not Decision.INSUFFICIENT_MOTION
        boxes = {result.track_id: result.box_px} if result.track_id is not None else {}
        out.append(_decided(state, result.device, result.window_start_frame, result.window_end_frame,
                            distances, moving, boxes).result)
    return out
