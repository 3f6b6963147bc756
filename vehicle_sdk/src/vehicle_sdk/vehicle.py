"""The vehicle in one object: :class:`Vehicle`, made from a frozen :class:`VehicleOptions` (docs/vehicle_sdk.md).

In the style of mediapipe Tasks: options in, ``Vehicle.create_from_options(options)`` out, used as a context
manager, in one of two running modes:

- ``RunningMode.LIVE``: the vehicle opens its receiver (Zenoh) and follows its rides; the app feeds it camera
  frames (:meth:`Vehicle.process`) and every stride each phone that granted this vehicle its IMU gets a decision,
  signed and published back to the phone and handed to ``on_decision``.
- ``RunningMode.OFFLINE``: no receiver, no keys; :meth:`Vehicle.locate` decides a recording folder's phones
  (``imu/<device>.csv``) from its frames (or a feature cache).

The vehicle owns the encoders, the matching engine, the perception front end (from a :class:`FrontEndConfig`),
the receiver, the rides it follows (fixed ones, and those a booking agent writes to a rides file, which the vehicle
polls while it runs) and the wiring between them: when the receiver deletes a grant's IMU (revoked, expired, rendezvous
complete, ride unfollowed) the engine forgets the evidence it derived from it before ``on_deleted`` is called.
Boxes in decisions are always in the source's pixels (the frames the app passed in), whatever the front end's
working size.
"""

from __future__ import annotations

import sys
import time
import warnings
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from types import TracebackType
from typing import Callable

import numpy as np
from shared_proto.grant_id import GrantId

from vehicle_sdk.encoders import Encoders, ModelsMissingError
from vehicle_sdk.engine import EngineOptions, MatchEngine
from vehicle_sdk.ensemble import EncoderEnsemble, load_models
from vehicle_sdk.features import PerceptionLog, read_feature_cache
from vehicle_sdk.live import LiveDecision, LiveMatcher, device_name
from vehicle_sdk.matching.fusion import FusionOptions
from vehicle_sdk.perception.config import FrontEndConfig, create_front_end
from vehicle_sdk.perception.pipeline import FrameResult, FrontEnd
from vehicle_sdk.perception.recording import Recording
from vehicle_sdk.perception.types import Frame
from vehicle_sdk.receiver import CoreLimits, DeletionReason, VehicleReceiver, VehicleReceiverOptions
from vehicle_sdk.results_file import WindowResult
from vehicle_sdk.rides_file import RidesChange, RidesFile
from vehicle_sdk.show_policy import ShowPolicy, ShowPolicyOptions
from vehicle_sdk.vehicle_keys import VehicleKeys

DecisionCallback = Callable[[LiveDecision], None]
DeletedCallback = Callable[[str, GrantId, DeletionReason], None]
RidesCallback = Callable[[RidesChange], None]


class RunningMode(str, Enum):
    """LIVE: receiver on, frames fed one by one; OFFLINE: recordings decided whole, no receiver."""

    LIVE = "live"
    OFFLINE = "offline"


@dataclass(frozen=True)
class VehicleOptions:
    """Everything a :class:`Vehicle` is made from.

    Attributes:
        models: the exported encoders' folder (model card and ONNX files, or an ensemble); None: ``models/``.
        precision: "int8" or "fp32"; None: the card's.
        allow_missing_models: without exported encoders, run everything else and decide every window
            ``uncertain`` (else :class:`~vehicle_sdk.encoders.ModelsMissingError`).
        running_mode: :attr:`RunningMode.LIVE` or :attr:`RunningMode.OFFLINE`.
        front_end: the perception stages (:class:`FrontEndConfig`).
        key_file: the vehicle's key file (``python -m vehicle_sdk keygen``); LIVE needs it or ``keys``.
        keys: the vehicle's keys, already loaded (instead of ``key_file``).
        booking_keys: public keys (``rdzv-booking-v1:...``) of the booking services whose ride tickets are trusted;
            LIVE needs at least one.
        tombstones_file: where deleted grants are remembered across restarts; None: the key file's path plus
            ``.tombstones`` (in memory only when the keys were given as ``keys``).
        rides: ride ids to follow all along (more with :meth:`Vehicle.follow`).
        rides_file: LIVE only: a text file of the rides booked for this vehicle now, one ride id per line, that a
            booking agent replaces whole while the vehicle runs (:mod:`vehicle_sdk.rides_file`); read when the
            vehicle is made (:class:`~vehicle_sdk.rides_file.RidesFileError` if it cannot be), then every
            ``rides_poll_s`` from :meth:`Vehicle.process` (or :meth:`Vehicle.poll_rides`): rides added are
            followed, rides removed unfollowed (never one of ``rides``).
        connect_endpoints, listen_endpoints, zenoh_config_file: the receiver's Zenoh session.
        recording: LIVE only: a recording folder whose frames the app plays as the camera; its ``detections.txt``
            and ``keypoints.csv`` may stand in for the detector and pose model, its frame rate for ``frame_rate``.
        frame_rate: the camera's frames per second (the tracker's motion model).
        settle_ms: how long after a window's last frame its decision waits for the phones' last batches.
        retain_after_match_s: a grant's IMU is deleted this long after its first ``match``.
        on_decision: called with every :class:`~vehicle_sdk.live.LiveDecision`, on the thread calling ``process``.
        on_deleted: called ``(ride_id, grant_id, reason)`` after a grant's IMU was deleted and the engine forgot
            its evidence (on the receiver's thread).
        show_requests: LIVE: when to ask a phone for a gesture (:class:`~vehicle_sdk.show_policy.ShowPolicyOptions`;
            each decision says whether it asked, and how well the phone followed); None: never ask.
        on_rides: called with what a poll of ``rides_file`` changed (``removed``: the rides it unfollowed), on the
            thread polling.
        physics_fusion: None: fuse the physics cue with the encoders' distances when ``matching.json`` says so
            (:mod:`vehicle_sdk.matching.fusion`); True: fuse (with the calibration's spreads if it has a fusion, else
            none: what a first calibration run needs); False: the encoders alone.
    """

    models: Path | None = None
    precision: str | None = None
    allow_missing_models: bool = False
    running_mode: RunningMode = RunningMode.LIVE
    front_end: FrontEndConfig = field(default_factory=FrontEndConfig)
    key_file: Path | None = None
    keys: VehicleKeys | None = None
    booking_keys: tuple[str, ...] = ()
    tombstones_file: Path | None = None
    rides: tuple[str, ...] = ()
    rides_file: Path | None = None
    rides_poll_s: float = 1.0
    connect_endpoints: tuple[str, ...] = ()
    listen_endpoints: tuple[str, ...] = ()
    zenoh_config_file: Path | None = None
    recording: Path | None = None
    frame_rate: float = 30.0
    settle_ms: float = 500.0
    retain_after_match_s: float = 30.0
    show_requests: ShowPolicyOptions | None = None
    on_decision: DecisionCallback | None = None
    on_deleted: DeletedCallback | None = None
    on_rides: RidesCallback | None = None
    physics_fusion: bool | None = None

    def __post_init__(self) -> None:
        mode = RunningMode(self.running_mode)
        object.__setattr__(self, "running_mode", mode)
        for name in ("models", "key_file", "tombstones_file", "zenoh_config_file", "recording", "rides_file"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, Path(value))
        for name in ("booking_keys", "rides", "connect_endpoints", "listen_endpoints"):
            value = getattr(self, name)
            object.__setattr__(self, name, (value,) if isinstance(value, str) else tuple(value))
        if mode is RunningMode.LIVE:
            if self.keys is None and self.key_file is None:
                raise ValueError("a LIVE vehicle needs key_file (python -m vehicle_sdk keygen) or keys")
            if not self.booking_keys:
                raise ValueError("a LIVE vehicle needs booking_keys: the booking service's public keys")
        elif self.recording is not None or self.rides_file is not None:
            raise ValueError("recording and rides_file are LIVE options; OFFLINE, pass recordings to Vehicle.locate")
        if self.frame_rate <= 0 or self.settle_ms < 0 or self.retain_after_match_s < 0 or self.rides_poll_s <= 0:
            raise ValueError("frame_rate and rides_poll_s must be positive, settle_ms and retain_after_match_s not "
                             "negative")

    def resolved_tombstones_file(self) -> Path | None:
        """``tombstones_file``, or the key file's path with ``.tombstones`` appended (None without a key file)."""
        if self.tombstones_file is not None:
            return self.tombstones_file
        return self.key_file.with_name(self.key_file.name + ".tombstones") if self.key_file is not None else None


class Vehicle:
    """The vehicle SDK's entry point; make it with :meth:`create_from_options` and use it in a ``with`` block."""

    def __init__(self, options: VehicleOptions) -> None:
        self.options = options
        self._closed = False
        self._receiver: VehicleReceiver | None = None
        self._front_end: FrontEnd | None = None
        self._matcher: LiveMatcher | None = None
        self.recording: Recording | None = None
        self.stages: dict[str, str] = {}  # LIVE: the front-end stages chosen (detector, tracker, shoulders, ...)
        self._rides_file: RidesFile | None = None
        self._first_rides: RidesChange | None = None
        self._next_rides_poll = 0.0
        live = options.running_mode is RunningMode.LIVE
        # The key file is read first: a bad one is the operator's first problem, whatever else is wrong.
        keys = options.keys if options.keys is not None or not live else VehicleKeys.load(options.key_file)
        try:
            self.encoders: Encoders | EncoderEnsemble | None = load_models(options.models, options.precision)
        except ModelsMissingError:
            if not options.allow_missing_models:
                raise
            self.encoders = None
        self.engine = MatchEngine(self.encoders, self._engine_options(options.physics_fusion))
        if not live:
            return
        if options.rides_file is not None:
            self._rides_file = RidesFile(options.rides_file)
            self._first_rides = self._rides_file.first_poll()
        self.recording = Recording.open(options.recording) if options.recording is not None else None
        fps = self.recording.scene.fps if self.recording is not None else options.frame_rate
        self._front_end, self.stages = create_front_end(options.front_end, self.recording, fps)
        receiver_options = VehicleReceiverOptions(
            keys=keys, booking_keys=options.booking_keys, tombstones_file=options.resolved_tombstones_file(),
            limits=CoreLimits(retain_after_final_match_ns=int(options.retain_after_match_s * 1e9)),
            rides=options.rides, connect_endpoints=options.connect_endpoints,
            listen_endpoints=options.listen_endpoints, zenoh_config_file=options.zenoh_config_file,
            on_deleted=self._deleted)
        try:
            self._receiver = VehicleReceiver(receiver_options)
        except BaseException:
            self._front_end.close()
            raise
        policy = ShowPolicy(options.show_requests) if options.show_requests is not None else None
        self._matcher = LiveMatcher(self._receiver, self._front_end, self.engine, settle_ms=options.settle_ms,
                                    on_decision=options.on_decision, show_policy=policy)

    @classmethod
    def create_from_options(cls, options: VehicleOptions) -> Vehicle:
        """The vehicle of ``options``, started (LIVE: its receiver is listening and following ``options.rides``).

        Raises:
            VehicleKeyFileError: a missing, malformed or world-readable key file.
            ModelsMissingError, ModelCardError: no usable encoders (unless ``allow_missing_models``).
            ValueError, OSError, zenoh.ZError: a bad booking key, tombstones file, recording or endpoint.
        """
        return cls(options)

    def _deleted(self, ride_id: str, grant_id: GrantId, reason: DeletionReason) -> None:
        """The receiver deleted a grant's IMU: what the engine derived from it goes too, then the app hears of it."""
        self.engine.forget(device_name(ride_id, grant_id))
        if self.options.on_deleted is not None:
            self.options.on_deleted(ride_id, grant_id, reason)

    def _live(self, what: str) -> LiveMatcher:
        if self._closed:
            raise RuntimeError(f"{what}: the vehicle is closed")
        if self._matcher is None:
            raise RuntimeError(f"{what} needs running_mode=RunningMode.LIVE")
        return self._matcher

    # LIVE

    def process(self, frame: Frame | np.ndarray, utc_ns: int | None = None) -> FrameResult:
        """Take one camera frame (a :class:`Frame`, or a BGR image stamped ``utc_ns``, default now); decide every
        window whose IMU has had time to arrive. Frames must come in capture order."""
        matcher = self._live("process")
        self.poll_rides()
        if not isinstance(frame, Frame):
            frame = Frame(matcher.frames_processed, time.time_ns() if utc_ns is None else int(utc_ns),
                          np.asarray(frame))
        width, height = frame.size_px
        working_width, working_height = self._front_end.options.size_px
        matcher.box_scale_xy = (width / working_width, height / working_height)
        return matcher.process(frame)

    def schedule_show_request(self, start_utc_ns: int, beats_s) -> None:
        """LIVE: ask every grant held for the rhythm ``beats_s`` (s after the start) starting at ``start_utc_ns``
        (vehicle clock), sent once a frame comes close to it: a recording played as the camera asks again what the
        recorded vehicle asked (``requests.jsonl``), when it asked."""
        self._live("schedule_show_request").schedule_request(start_utc_ns, beats_s)

    def finish(self) -> None:
        """Decide the windows still waiting for their IMU (the end of the stream), waiting out their settle time."""
        self._live("finish").finish()

    def follow(self, ride_id: str) -> None:
        """Follow one more ride (its riders' phones can now grant this vehicle their IMU)."""
        self._live("follow")
        self._receiver.follow(ride_id)

    def unfollow(self, ride_id: str) -> None:
        """Stop following a ride; what was held of it is deleted (and forgotten by the engine)."""
        self._live("unfollow")
        self._receiver.unfollow(ride_id)

    def poll_rides(self) -> RidesChange | None:
        """Follow what ``rides_file`` added and unfollow what it removed, once ``rides_poll_s`` has passed since the
        last poll (the first call applies the file as it was read at start); what changed, also handed to
        ``on_rides``, or None. :meth:`process` calls it; call it yourself while no frames come."""
        self._live("poll_rides")
        if self._rides_file is None or time.monotonic() < self._next_rides_poll:
            return None
        self._next_rides_poll = time.monotonic() + self.options.rides_poll_s
        change = self._first_rides if self._first_rides is not None else self._rides_file.poll()
        self._first_rides = None
        if change is None:
            return None
        for ride_id in change.added:
            self._receiver.follow(ride_id)
        unfollowed = tuple(ride_id for ride_id in change.removed if ride_id not in self.options.rides)
        for ride_id in unfollowed:
            self._receiver.unfollow(ride_id)
        change = replace(change, removed=unfollowed)
        if self.options.on_rides is not None:
            self.options.on_rides(change)
        return change

    def rides(self) -> list[str]:
        return self._receiver.rides() if self._receiver is not None else []

    def grants(self, ride_id: str | None = None) -> list[GrantId]:
        """The grants held (of ``ride_id``, or of every ride)."""
        return self._receiver.grants(ride_id) if self._receiver is not None else []

    def first_imu_utc_ns(self) -> int | None:
        """The vehicle-clock stamp of the first IMU sample held of any grant, or None while none is held."""
        self._live("first_imu_utc_ns")
        for ride_id in self._receiver.rides():
            for grant_id in self._receiver.grants(ride_id):
                utc_ns = self._receiver.core.buffered_samples(ride_id, grant_id)[0]
                if len(utc_ns):
                    return int(utc_ns[0])
        return None

    def rejection_counts(self) -> dict[str, int]:
        """Messages the receiver refused, by reason."""
        return self._receiver.rejection_counts() if self._receiver is not None else {}

    @property
    def decisions(self) -> list[LiveDecision]:
        """Every live decision so far, in decision order."""
        return list(self._matcher.decisions) if self._matcher is not None else []

    def results(self) -> list[WindowResult]:
        """Every live decision's results line so far."""
        return self._matcher.results() if self._matcher is not None else []

    @property
    def frames_processed(self) -> int:
        return self._matcher.frames_processed if self._matcher is not None else 0

    @property
    def front_end(self) -> FrontEnd | None:
        """The LIVE front end (OFFLINE, each :meth:`locate` builds its own)."""
        return self._front_end

    # OFFLINE

    def perceive(self, recording: Recording, progress: bool = False) -> PerceptionLog:
        """The perception log of ``recording``'s frames through the front end the options configure."""
        from tqdm import tqdm

        front_end, _ = create_front_end(self.options.front_end, recording, recording.scene.fps)
        source = recording.frames()
        with source, front_end:
            for frame in tqdm(source, total=recording.frame_count, unit="frame", desc="perception",
                              disable=not progress, file=sys.stderr):
                front_end.process(frame)
        return front_end.log()

    def locate(self, recording: Recording | str | Path, features: str | Path | None = None,
               progress: bool = False) -> list[WindowResult]:
        """OFFLINE: every window's decision for every ``imu/<device>.csv`` of a recording folder, from its frames
        (or the feature cache ``features``); each device starts from no evidence."""
        from vehicle_sdk.locate import locate

        if self._closed:
            raise RuntimeError("locate: the vehicle is closed")
        if self.options.running_mode is not RunningMode.OFFLINE:
            raise RuntimeError("locate needs running_mode=RunningMode.OFFLINE")
        if not isinstance(recording, Recording):
            recording = Recording.open(Path(recording))
        log = read_feature_cache(Path(features)).log if features is not None else self.perceive(recording, progress)
        return locate(recording, log, self.engine)

    # Both

    def describe_models(self) -> str:
        """What was loaded, in words (and whether the physics cue is fused with it)."""
        if self.encoders is None:
            return "none: no exported encoders, every window is uncertain"
        fused = ", fused with the physics cue" if self.engine.options.fusion is not None else ""
        return self.encoders.describe() + fused

    def _engine_options(self, physics_fusion: bool | None) -> EngineOptions | None:
        """The engine's options for ``VehicleOptions.physics_fusion`` (None: as the models folder says).

        Evidence fitted on one kind of distance (fused or the encoders' alone) is never applied to the other: asked
        for the kind the calibration was not fitted on, the engine runs uncalibrated, and says so.
        """
        if self.encoders is None or physics_fusion is None:
            return None
        options = EngineOptions.for_models(self.encoders)
        if physics_fusion == (options.fusion is not None):
            return options
        if options.calibrated:
            fitted_for = "fused" if options.fusion is not None else "the encoders' own"
            warnings.warn(f"matching.json was fitted on {fitted_for} distances; with physics_fusion={physics_fusion} the "
                          "open-set decisions use default, uncalibrated parameters", stacklevel=3)
        return EngineOptions(window=options.window, fusion=FusionOptions() if physics_fusion else None)

    @property
    def calibrated(self) -> bool:
        """Whether the open-set decision's parameters were fitted (``matching.json`` beside the card)."""
        return self.engine.options.calibrated

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Close the receiver (it stops listening) and the front end; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._receiver is not None:
                self._receiver.close()
        finally:
            if self._front_end is not None:
                self._front_end.close()

    def __enter__(self) -> Vehicle:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()

