"""The matching engine: per window and phone, distances to every candidate track, then a decision.

At every stride, for every phone (one grant), the IMU window is embedded once and compared with
every candidate track's visual window; the distances feed that phone's
:class:`~vehicle_sdk.matching.SequentialEvidence`, which follows track identities across
overlapping windows and says ``match``, ``uncertain`` or ``not_visible`` (the open-set rule: the
rider may be out of view, so no pick is forced). A phone that barely moved gets
``insufficient_motion`` by the one motion rule of ``shared_proto.imu.motion``; a still one among several
candidates adds no evidence and is not named MATCH (the still-phone rule of
:mod:`vehicle_sdk.matching.evidence`). Where the calibration says so, the encoders' distances are fused with the
physics cue first (:mod:`vehicle_sdk.matching.fusion`) and the evidence reads the fusion.

The engine is pure over arrays (features, IMU windows, encoders); the offline command and the live
loop feed it (:mod:`vehicle_sdk.locate`, :mod:`vehicle_sdk.live`).

The evidence's parameters, the match threshold and the fusion's prior spreads are fitted on validation sequences
(:func:`vehicle_sdk.matching.calibration.fit_evidence`) and stored as ``matching.json`` beside the model card.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from shared_proto.imu.motion import acceleration_magnitude_std, is_sufficient_motion

from vehicle_sdk.encoders import Encoders
from vehicle_sdk.ensemble import EncoderEnsemble
from vehicle_sdk.features import FeatureOptions, PerceptionLog, TrackWindow, WindowStep, window_step
from vehicle_sdk.imu_window import ImuWindow
from vehicle_sdk.matching import Decision, EvidenceOptions, SequentialEvidence, WindowVerdict
from vehicle_sdk.matching.fusion import FUSION_RULE, FusionOptions, OnlineFusion
from vehicle_sdk.matching.physics import track_bounces, track_physics_distances
from vehicle_sdk.results_file import WindowResult
from vehicle_sdk.window import WindowSpec

CALIBRATION_NAME = "matching.json"
CALIBRATION_FORMAT = "rendezvous-matching/3"
# Version 2 is version 3 without a fusion: read as the encoders' distances alone.
READABLE_CALIBRATION_FORMATS = ("rendezvous-matching/2", CALIBRATION_FORMAT)


@dataclass(frozen=True)
class Calibration:
    """What ``matching.json`` holds: the evidence's options, and the fusion they were fitted on (None: none)."""

    evidence: EvidenceOptions
    fusion: FusionOptions | None = None


@dataclass(frozen=True)
class EngineOptions:
    """Window and decision settings; :meth:`from_card` takes them from the model card.

    Attributes:
        window: the card's window (length, stride, candidates' sightings, IMU coverage, motion threshold).
        evidence: the sequential open-set decision's parameters.
        calibrated: whether ``evidence`` was fitted on validation data (else defaults).
        fusion: how the physics cue is fused with the encoders' distances, None for the encoders alone.
    """

    window: WindowSpec = field(default_factory=WindowSpec)
    evidence: EvidenceOptions = field(default_factory=EvidenceOptions)
    calibrated: bool = False
    fusion: FusionOptions | None = None

    @classmethod
    def from_card(cls, card: dict, calibration: Calibration | None = None) -> EngineOptions:
        if calibration is None:
            return cls(window=WindowSpec.from_card(card))
        return cls(window=WindowSpec.from_card(card), evidence=calibration.evidence, calibrated=True,
                   fusion=calibration.fusion)

    @classmethod
    def for_models(cls, encoders: Encoders | EncoderEnsemble) -> EngineOptions:
        """The card's settings with the calibration stored beside it, when it was fitted for these files."""
        return cls.from_card(encoders.card, read_calibration(encoders.folder, encoders.card))

    def feature_options(self) -> FeatureOptions:
        return FeatureOptions.for_window(self.window)


def read_calibration(folder: str | Path, card: dict | None = None) -> Calibration | None:
    """The :class:`Calibration` in ``folder/matching.json``, or None when there is none.

    With ``card``, a calibration fitted for other encoder files (another export) is ignored with a
    warning: its distances meant something else. So is one of another ``rendezvous-matching`` version
    (another evidence model) or with a fusion rule this runtime does not compute; anything else raises ValueError.
    """
    path = Path(folder) / CALIBRATION_NAME
    if not path.is_file():
        return None
    document = json.loads(path.read_text())
    found = str(document.get("format", ""))
    if found not in READABLE_CALIBRATION_FORMATS:
        if found.startswith("rendezvous-matching/"):
            warnings.warn(f"{path} is {found}, fitted for another evidence model; using default, uncalibrated "
                          "options (refit it with `vehicle_sdk evaluate --fit-calibration`)", stacklevel=2)
            return None
        raise ValueError(f"{path}: not a {CALIBRATION_FORMAT} file")
    fitted_for = document.get("model_files_sha256")
    if card is not None and fitted_for is not None and fitted_for != card["files"].get("sha256"):
        warnings.warn(f"{path} was fitted for other encoder files; using default, uncalibrated options", stacklevel=2)
        return None
    fusion = document.get("fusion")
    if fusion is not None and fusion.get("rule") != FUSION_RULE:
        warnings.warn(f"{path} fuses by {fusion.get('rule')!r}, which this runtime does not compute; using default, "
                      "uncalibrated options", stacklevel=2)
        return None
    try:
        return Calibration(EvidenceOptions(**document["evidence"]),
                           None if fusion is None else FusionOptions(**{k: v for k, v in fusion.items() if k != "rule"}))
    except TypeError as error:
        raise ValueError(f"{path}: {error}") from error


def write_calibration(folder: str | Path, evidence: EvidenceOptions, meta: Mapping[str, object],
                      fusion: FusionOptions | None = None) -> Path:
    """Write ``matching.json`` (the fitted options, the fusion they were fitted on, how) into ``folder``."""
    path = Path(folder) / CALIBRATION_NAME
    document = {"format": CALIBRATION_FORMAT, "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "evidence": asdict(evidence),
                "fusion": None if fusion is None else {"rule": FUSION_RULE, **asdict(fusion)}, **meta}
    path.write_text(json.dumps(document, indent=2) + "\n")
    return path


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

    def __init__(self, encoders: Encoders | EncoderEnsemble | None, options: EngineOptions | None = None) -> None:
        self.encoders = encoders
        if options is None:
            options = EngineOptions.for_models(encoders) if encoders is not None else EngineOptions()
        self.options = options
        self.imu_samples = encoders.imu_samples if encoders is not None else options.window.imu_samples
        self._evidence: dict[str, SequentialEvidence] = {}
        # One pooled spread per engine: a camera's world sets the learned distances' scale for all its phones.
        self._fusion = OnlineFusion(options.fusion) if options.fusion is not None else None

    def forget(self, device: str) -> None:
        """Drop what was derived from a phone's IMU (its grant was revoked, expired or deleted)."""
        self._evidence.pop(device, None)

    def window_step(self, log: PerceptionLog, start_frame: int) -> WindowStep:
        """The window of ``log`` at ``start_frame`` cut as this engine's window (the card's)."""
        return window_step(log, start_frame, self.options.feature_options())

    def decide_window(self, step: WindowStep, imu_by_device: Mapping[str, ImuWindow | None],
                      box_scale_xy: tuple[float, float] = (1.0, 1.0)) -> dict[str, Decided]:
        """Every phone's decision in one window: ``imu_by_device`` maps each phone to its IMU window (or None).

        The window step of live and offline matching: boxes (in the source's pixels, ``box_scale_xy`` from
        the log's) and overlaps are taken once for the window, then each phone is decided on them.
        """
        boxes = step.boxes(box_scale_xy)
        overlaps = step.overlaps()
        # The window's tracks are embedded once for all its phones (Encoders.distances_by_phone).
        usable = {device: imu.samples for device, imu in imu_by_device.items() if self._usable(imu)}
        batched = getattr(self.encoders, "distances_by_phone", None)
        known = batched(usable, step.tracks) if batched is not None else {}
        # So are their bounces for the physics cue.
        bounces = self._bounces(step.tracks) if self._fusion is not None and usable else None
        return {device: self.decide(device, step.start_frame, step.tracks, imu, boxes, overlaps, known.get(device),
                                    bounces)
                for device, imu in imu_by_device.items()}

    def _bounces(self, tracks: Sequence[TrackWindow]) -> dict[int, np.ndarray]:
        return track_bounces(tracks, self.options.window.fps)

    def _usable(self, imu: ImuWindow | None) -> bool:
        return self.encoders is not None and imu is not None and imu.coverage >= self.options.window.min_imu_coverage

    def decide(
        self,
        device: str,
        start_frame: int,
        tracks: Sequence[TrackWindow],
        imu: ImuWindow | None,
        boxes: Mapping[int, tuple[float, float, float, float] | None] | None = None,
        overlaps: Mapping[int, float] | None = None,
        distances: Mapping[int, float] | None = None,
        bounces: Mapping[int, np.ndarray] | None = None,
    ) -> Decided:
        """The decision for ``device`` in the window starting at ``start_frame``.

        Args:
            tracks: the window's candidate tracks (``vehicle_sdk.features.window_features``).
            imu: the phone's IMU window over the same UTC interval, or None when none is held.
            boxes: track id → box ``(x, y, w, h)`` px at the window's last frame, for the results line.
            overlaps: track id → largest box overlap with another track in the window
                (``vehicle_sdk.features.track_overlaps``); a crossing track is not named MATCH.
            distances: this phone's distances to ``tracks`` when already measured (``decide_window`` measures
                every phone of a window at once); else the encoders measure them here.
            bounces: the tracks' bounces for the physics cue (:func:`vehicle_sdk.matching.physics.track_bounces`)
                when already made for the window's phones; else made here where the engine fuses.

        A window without IMU (or with under ``min_imu_coverage`` of it measured) adds no evidence and is
        ``uncertain`` with no candidate: nothing is known about that phone there. So is every window
        when the engine has no encoders.
        """
        end_frame = start_frame + self.options.window.frames - 1
        boxes = boxes or {}
        if self.encoders is None or imu is None or not self._usable(imu):
            result = WindowResult(device, start_frame, end_frame, Decision.UNCERTAIN, None, None, 0.0, {})
            return Decided(result, None)
        # Candidates are the tracks window_features kept (min_track_frames, as in training) that have
        # superpixels; Encoders.distances (each member's, for an ensemble) skips the others.
        if distances is None:
            distances = self.encoders.distances(imu.samples, tracks)
        std_mps2 = acceleration_magnitude_std(imu.samples[:, :3])
        moving = is_sufficient_motion(std_mps2, self.options.window.low_motion_std_mps2)
        parts: tuple[Mapping[int, float], Mapping[int, float]] | None = None
        if self._fusion is not None:
            if bounces is None:
                bounces = self._bounces(tracks)
            physics = track_physics_distances(imu.samples, {t: bounces[t] for t in distances},
                                              self.options.window.fps)
            fused = self._fusion.fuse(distances, physics, pool=moving)
            parts = ({t: distances[t] for t in fused}, {t: physics[t] for t in fused})
            distances = fused
        evidence = self._evidence.setdefault(device, SequentialEvidence(self.options.evidence))
        candidate_overlaps = {t: float((overlaps or {}).get(t, 0.0)) for t in distances}
        return _decided(evidence, device, start_frame, end_frame, distances, moving, boxes, candidate_overlaps,
                        std_mps2, parts)


def _decided(evidence: SequentialEvidence, device: str, start_frame: int, end_frame: int,
             distances: Mapping[int, float], moving: bool,
             boxes: Mapping[int, tuple[float, float, float, float] | None], overlaps: Mapping[int, float],
             acceleration_std_mps2: float | None,
             parts: tuple[Mapping[int, float], Mapping[int, float]] | None = None) -> Decided:
    verdict = evidence.update(distances, sufficient_motion=moving, overlaps=overlaps,
                              acceleration_std_mps2=acceleration_std_mps2)
    nearest = min(distances, key=distances.__getitem__) if distances else None
    # The results line names the nearest candidate (the paper's protocol scores it in every window);
    # when the evidence has picked one it is the evidence's pick, which the confidence belongs to.
    track = verdict.track_id if verdict.decision is Decision.MATCH else nearest
    confidence = verdict.posteriors.get(track, 0.0) if track is not None else 0.0
    learned, physics = parts if parts is not None else ({}, {})
    result = WindowResult(device, start_frame, end_frame, verdict.decision, track,
                          boxes.get(track) if track is not None else None, float(confidence), dict(distances),
                          dict(overlaps), acceleration_std_mps2, dict(learned), dict(physics))
    return Decided(result, verdict)


def replay(results: Sequence[WindowResult], evidence: EvidenceOptions,
           drop_tracks: Mapping[str, Sequence[int]] | None = None,
           fusion: FusionOptions | None = None) -> list[WindowResult]:
    """Decide stored results again from their distances with other evidence options (pure, no encoders).

    With ``fusion``, lines that carry both methods' distances are fused again under it (one pooled scale over the
    whole replay, in the order ``locate`` decides: window by window, devices by name; a live vehicle pools over
    everything it has decided since it started, so its lines replay from the prior only approximately) and decided
    on that; lines without them keep ``distances``.

    Each device's windows are replayed in time order with fresh evidence, as the engine would have
    decided them; ``insufficient_motion`` windows stay so. ``drop_tracks`` (device → track ids) removes
    those candidates from every window first: the camera's view without that person (rider absent).
    Windows the engine decided without looking (``uncertain`` with no distances: no IMU, or no encoders)
    stay as they were and add nothing; a window with IMU but no candidate still ages the evidence, as in
    the engine. A line keeps its stored box only when it names the same track as before (results hold
    one box per window).
    """
    states: dict[str, SequentialEvidence] = {}
    fusing = OnlineFusion(fusion) if fusion is not None else None
    out = []
    for result in sorted(results, key=lambda r: (r.window_start_frame, r.device)):
        dropped = set((drop_tracks or {}).get(result.device, ()))
        distances = {t: d for t, d in result.distances.items() if t not in dropped}
        if not result.distances and result.decision is Decision.UNCERTAIN:
            out.append(result)
            continue
        parts = None
        if fusing is not None and result.learned_distances:
            parts = ({t: d for t, d in result.learned_distances.items() if t not in dropped},
                     {t: d for t, d in result.physics_distances.items() if t not in dropped})
            distances = fusing.fuse(*parts, pool=result.decision is not Decision.INSUFFICIENT_MOTION)
        state = states.setdefault(result.device, SequentialEvidence(evidence))
        moving = result.decision is not Decision.INSUFFICIENT_MOTION
        boxes = {result.track_id: result.box_px} if result.track_id is not None else {}
        overlaps = {t: v for t, v in result.overlaps.items() if t in distances}
        out.append(_decided(state, result.device, result.window_start_frame, result.window_end_frame,
                            distances, moving, boxes, overlaps, result.acceleration_std_mps2, parts).result)
    return out
