"""The runtime of the exported encoders: model card, onnxruntime sessions, normalisation, distance.

Everything the encoders need at run time comes from ``models/model_card.json`` (written by
``python -m training export``): which files to load, their sha256, the window, the per-channel
divisors and the distance rule. Nothing here imports torch.

    IMU window [450, 6] (m/s², rad/s)      ──/ divisors ──► imu_encoder    ──► [T, H]
    track: v [K, T, 2], k [T, 4], b [T, 2] ──the card's rule (vehicle_sdk.normalisation)──► visual_encoder
                                           ──► [K, T, H] ─mean over K─► [T, H]
           (run as its flow part on the K rows and its body part once per track, vehicle_sdk.encoder_graphs:
            the same sum, a third of the LSTM rows)
    distance = sqrt(mean_t sum_h (imu[t, h] − visual[t, h])²), t over every step or, under the card's
               in-view rule, over the steps where the candidate's box height is above zero
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Hashable, Mapping, Sequence, TypeVar

import numpy as np

from vehicle_sdk.features import TrackWindow
from vehicle_sdk.normalisation import BODY_HEIGHT_RULE, normalisation_rule_id, visual_inputs
from vehicle_sdk.window import WindowSpec

K = TypeVar("K", bound=Hashable)

CARD_NAME = "model_card.json"
CARD_FORMAT = "rendezvous-model-card/1"
PRECISIONS = ("int8", "fp32")

REQUIRED: dict[str, tuple[str, ...]] = {
    "": ("format", "files", "default_precision", "inputs", "outputs", "window", "normalisation", "encoder",
         "matching", "training", "accuracy"),
    "window": ("frames", "stride_frames", "fps", "imu_rate_hz", "imu_samples", "low_motion_std_mps2", "min_track_frames"),
    "encoder": ("hidden_size", "embedding_shape", "alpha", "beta"),
    "matching": ("distance", "visual_reduction", "margin_kappa"),
    "normalisation": ("rule", "imu", "flow_px", "shoulders_px", "box_size_px"),
    "training": ("data", "simulated", "commit"),
    "accuracy": ("fp32", "int8"),
}

# Rules in a card are short ids that never change; RULE_TEXT says what each means. Cards written before the
# ids named a rule by its sentence, which still reads as its id (rule_id).
ALL_STEPS_DISTANCE = "all-steps/1"
IN_VIEW_DISTANCE = "in-view/1"
VISUAL_REDUCTION = "superpixel-mean/1"
RULE_TEXT = {
    ALL_STEPS_DISTANCE: "sqrt(mean over steps t of sum over h of (imu[t, h] - visual[t, h])**2)",
    IN_VIEW_DISTANCE: ("sqrt(mean over the steps t where the candidate's box height is above 0 (every step when it "
                       "is at none) of sum over h of (imu[t, h] - visual[t, h])**2)"),
    VISUAL_REDUCTION: "mean of the visual embeddings [T, H] over the candidate's superpixels, then the distance",
}
# The distance rules this runtime computes; the card names the one its encoders were trained with.
DISTANCE_RULES = (IN_VIEW_DISTANCE, ALL_STEPS_DISTANCE)


def rule_id(rule: str) -> str:
    """The id of a distance or reduction rule (an id of :data:`RULE_TEXT`, or an older card's sentence for one);
    anything else comes back unchanged, so it matches no known id."""
    return next((known for known, text in RULE_TEXT.items() if rule in (known, text)), rule)


# What a new export writes; cards naming any of NORMALISATION_RULES load.
NORMALISATION_RULE = BODY_HEIGHT_RULE
_CHANNELS = {"imu": 6, "flow_px": 2, "shoulders_px": 4, "box_size_px": 2}


class ModelCardError(ValueError):
    """The card is missing a field the runtime needs, has the wrong format, or its files do not match."""


class ModelsMissingError(FileNotFoundError):
    """No model card (or one of its files) in the models folder: nothing has been exported there."""


def default_models_dir() -> Path:
    """``$RENDEZVOUS_MODELS`` if set, else ``./models`` if it exists, else the repository's ``models/``."""
    if os.environ.get("RENDEZVOUS_MODELS"):
        return Path(os.environ["RENDEZVOUS_MODELS"])
    local = Path("models")
    if (local / CARD_NAME).is_file():
        return local
    return Path(__file__).resolve().parents[3] / "models"


def validate_card(card: dict) -> None:
    """Raise :class:`ModelCardError` naming the first wrong or missing field the runtime reads."""
    if not isinstance(card, dict) or card.get("format") != CARD_FORMAT:
        found = card.get("format") if isinstance(card, dict) else type(card).__name__
        raise ModelCardError(f"format is {found!r}, expected {CARD_FORMAT!r}")
    for section, keys in REQUIRED.items():
        holder = card if not section else card.get(section)
        if not isinstance(holder, dict):
            raise ModelCardError(f"missing section {section!r}")
        for key in keys:
            if key not in holder:
                raise ModelCardError(f"missing {section + '.' if section else ''}{key}")
    matching = card["matching"]
    if rule_id(matching["distance"]) not in DISTANCE_RULES or rule_id(matching["visual_reduction"]) != VISUAL_REDUCTION:
        raise ModelCardError("the card's distance rule or visual reduction is not the one this runtime computes")
    try:
        normalisation_rule_id(card["normalisation"]["rule"])
    except ValueError as error:
        raise ModelCardError("the card's normalisation rule is not one this runtime applies") from error
    for name, count in _CHANNELS.items():
        divisors = card["normalisation"][name]
        if len(divisors) != count or not all(isinstance(d, (int, float)) and d > 0 for d in divisors):
            raise ModelCardError(f"normalisation.{name} must be {count} positive numbers")
    if card["default_precision"] not in PRECISIONS:
        raise ModelCardError(f"default_precision must be one of {PRECISIONS}")
    try:
        WindowSpec.from_card(card)
    except (TypeError, ValueError) as error:
        raise ModelCardError(f"window: {error}") from error


def read_card_json(folder: str | Path) -> dict:
    """``folder/model_card.json`` as JSON, unchecked; :class:`ModelsMissingError` when there is none,
    :class:`ModelCardError` when it is not a JSON object."""
    path = Path(folder) / CARD_NAME
    if not path.is_file():
        raise ModelsMissingError(f"no {CARD_NAME} in {Path(folder).resolve()} (run python -m training export)")
    try:
        card = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ModelCardError(f"{path}: not JSON ({error})") from error
    if not isinstance(card, dict):
        raise ModelCardError(f"{path}: not a JSON object")
    return card


def read_card(folder: str | Path) -> dict:
    """Read and validate ``folder/model_card.json``; :class:`ModelsMissingError` when there is none."""
    card = read_card_json(folder)
    validate_card(card)
    return card


def write_card(card: dict, folder: str | Path) -> Path:
    """Validate and write ``model_card.json`` into ``folder``."""
    validate_card(card)
    path = Path(folder) / CARD_NAME
    path.write_text(json.dumps(card, indent=2, sort_keys=False) + "\n")
    return path


@dataclass(frozen=True)
class InputScales:
    """The card's rule and per-channel divisors: ``imu`` 6, ``flow_px`` 2, ``shoulders_px`` 4, ``box_size_px`` 2."""

    rule: str
    imu: np.ndarray
    flow_px: np.ndarray
    shoulders_px: np.ndarray
    box_size_px: np.ndarray

    @classmethod
    def from_card(cls, card: dict) -> InputScales:
        section = card["normalisation"]
        return cls(rule=normalisation_rule_id(section["rule"]), **{name: np.asarray(section[name], np.float32) for name in _CHANNELS})

    def visual(self, flow_px: np.ndarray, shoulders_px: np.ndarray,
               box_size_px: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Raw rows (flow [B, T, 2], shoulders [B, T, 4], box [B, T, 2], pixels) → normalised encoder inputs."""
        return visual_inputs(self.rule, flow_px, shoulders_px, box_size_px, self.flow_px, self.shoulders_px,
                             self.box_size_px)


def in_view_steps(box_size_px: np.ndarray) -> np.ndarray:
    """Steps where a candidate is in view: box (height, width) [..., T, 2] → bool [..., T], height above 0.

    The feature contract writes a zero box where a track was not seen, so this is the in-view rule's mask.
    """
    return np.asarray(box_size_px)[..., 0] > 0


def embedding_distance(imu_embedding: np.ndarray, visual_embeddings: np.ndarray,
                       in_view: np.ndarray | None = None) -> np.ndarray:
    """The card's distance: ``imu_embedding`` [T, H] against ``visual_embeddings`` [..., T, H] → [...].

    With ``in_view`` (bool [..., T], :func:`in_view_steps`) the mean runs over each candidate's in-view
    steps (:data:`IN_VIEW_DISTANCE`; every step for a candidate in view at none), else over every step
    (:data:`ALL_STEPS_DISTANCE`).
    """
    gap = visual_embeddings.astype(np.float64) - imu_embedding.astype(np.float64)
    squares = (gap**2).sum(axis=-1)
    if in_view is None:
        return np.sqrt(squares.mean(axis=-1) + 1e-12)
    steps = np.asarray(in_view, bool)
    steps = np.where(steps.any(axis=-1, keepdims=True), steps, True)
    return np.sqrt((squares * steps).sum(axis=-1) / steps.sum(axis=-1) + 1e-12)


def sums_by_owner(values: np.ndarray, owner: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The owners present in ``owner`` [R] (ascending) and the float64 sum of their rows of ``values`` [R, ...].

    How superpixel embeddings become a track's (divided by the count after). Rows are grouped by
    owner and summed with ``np.add.reduceat``, many times faster than ``np.add.at`` on these shapes.
    Returns ([U] owners, [U, ...] sums).
    """
    if len(owner) == 0:
        return np.zeros(0, np.int64), np.zeros((0, *values.shape[1:]), np.float64)
    order = np.argsort(owner, kind="stable")
    grouped = owner[order]
    starts = np.concatenate([[0], np.flatnonzero(np.diff(grouped)) + 1])
    return grouped[starts], np.add.reduceat(values[order], starts, axis=0, dtype=np.float64)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class OnnxEncoders:
    """The two encoder files on onnxruntime's CPU provider, over *normalised* float32 inputs.

    With ``split_visual`` (the default) the visual file is also opened as its flow and body parts
    (:func:`vehicle_sdk.encoder_graphs.split_visual_encoder`) when its graph is that sum; ``split`` says
    whether it was, and :meth:`visual_parts` runs them.
    """

    def __init__(self, imu_path: str | Path, visual_path: str | Path, threads: int = 1,
                 split_visual: bool = True) -> None:
        import onnxruntime as ort

        from vehicle_sdk.encoder_graphs import GraphSplitError, split_visual_encoder

        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        providers = ["CPUExecutionProvider"]
        self._imu = ort.InferenceSession(str(imu_path), options, providers=providers)
        self._visual = ort.InferenceSession(str(visual_path), options, providers=providers)
        self._flow = self._body = None
        if split_visual:
            try:
                flow, body = split_visual_encoder(Path(visual_path).read_bytes())
            except GraphSplitError:
                pass  # another architecture: the whole graph on every row
            else:
                self._flow = ort.InferenceSession(flow, options, providers=providers)
                self._body = ort.InferenceSession(body, options, providers=providers)

    @property
    def split(self) -> bool:
        """Whether the visual encoder runs as its flow part per row and its body part per person."""
        return self._flow is not None

    def imu(self, imu: np.ndarray) -> np.ndarray:
        """Normalised [B, 3 T, 6] → [B, T, H]."""
        return self._imu.run(None, {"imu": np.ascontiguousarray(imu, np.float32)})[0]

    def visual(self, flow: np.ndarray, shoulders: np.ndarray, box_size: np.ndarray) -> np.ndarray:
        """Normalised [B, T, 2], [B, T, 4], [B, T, 2] → [B, T, H] (the whole graph, one row per superpixel)."""
        feeds = {"flow": flow, "shoulders": shoulders, "box_size": box_size}
        return self._visual.run(None, {k: np.ascontiguousarray(v, np.float32) for k, v in feeds.items()})[0]

    def visual_parts(self, flow: np.ndarray, shoulders: np.ndarray,
                     box_size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised flow rows [R, T, 2] and people's shoulders [P, T, 4] and boxes [P, T, 2] → the flow part
        [R, T, H] and the body part [P, T, H]; a row's embedding is its flow part plus its person's body part.
        Only when :attr:`split`."""
        if self._flow is None or self._body is None:
            raise RuntimeError("the visual encoder's graph was not split (see OnnxEncoders.split)")
        flow_part = self._flow.run(None, {"flow": np.ascontiguousarray(flow, np.float32)})[0]
        body_part = self._body.run(None, {"shoulders": np.ascontiguousarray(shoulders, np.float32),
                                          "box_size": np.ascontiguousarray(box_size, np.float32)})[0]
        return flow_part, body_part


class Encoders:
    """The vehicle's encoders as the model card describes them: raw units in, embeddings and distances out.

    Build with :meth:`load`. ``card`` is the validated card, ``precision`` "int8" or "fp32".
    """

    def __init__(self, card: dict, sessions: OnnxEncoders, precision: str, folder: Path) -> None:
        self.card = card
        self.sessions = sessions
        self.precision = precision
        self.folder = folder
        self.scales = InputScales.from_card(card)
        self.in_view_distance = rule_id(card["matching"]["distance"]) == IN_VIEW_DISTANCE
        self.window = WindowSpec.from_card(card)
        self.window_frames = self.window.frames
        self.imu_samples = self.window.imu_samples

    @classmethod
    def load(cls, folder: str | Path | None = None, precision: str | None = None, threads: int = 1,
             verify_checksums: bool = True) -> Encoders:
        """Read the card in ``folder`` (default :func:`default_models_dir`) and open its ``precision`` files.

        Raises:
            ModelsMissingError: no card or a missing encoder file.
            ModelCardError: an invalid card, an unknown precision, or a file whose sha256 differs from the card's.
        """
        folder = Path(folder) if folder is not None else default_models_dir()
        card = read_card(folder)
        precision = precision or card["default_precision"]
        if precision not in PRECISIONS:
            raise ModelCardError(f"precision must be one of {PRECISIONS}, got {precision!r}")
        paths = []
        for encoder in ("imu_encoder", "visual_encoder"):
            try:
                path = folder / card["files"][encoder][precision]
            except (KeyError, TypeError) as error:
                raise ModelCardError(f"card names no {precision} file for {encoder}") from error
            if not path.is_file():
                raise ModelsMissingError(f"{path} named by the card is missing")
            expected = card["files"].get("sha256", {}).get(path.name)
            if verify_checksums and expected is not None and _sha256(path) != expected:
                raise ModelCardError(f"{path.name}: sha256 differs from the card's (a file from another export?)")
            paths.append(path)
        return cls(card, OnnxEncoders(paths[0], paths[1], threads), precision, folder)

    def embed_imu(self, imu: np.ndarray) -> np.ndarray:
        """IMU windows [B, 450, 6] or [450, 6] (a in m/s², ω in rad/s) → embeddings [B, T, H] or [T, H]."""
        batch = np.asarray(imu, np.float32)
        single = batch.ndim == 2
        batch = batch[None] if single else batch
        if batch.shape[1:] != (self.imu_samples, 6):
            raise ValueError(f"IMU window must be [B, {self.imu_samples}, 6], got {list(batch.shape)}")
        embedded = self.sessions.imu(batch / self.scales.imu)
        return embedded[0] if single else embedded

    def embed_tracks(self, tracks: Sequence[TrackWindow]) -> np.ndarray:
        """Each track's embedding, the mean over its superpixels: [N, T, H] (tracks without superpixels: NaN).

        Every superpixel row of every track goes through the encoder in one call; with a split graph
        (:attr:`OnnxEncoders.split`) the flow part runs on the rows and the body part once per track.
        """
        hidden = int(self.card["encoder"]["hidden_size"])
        rows = [len(t.v) for t in tracks]
        if not tracks:
            return np.zeros((0, self.window_frames, hidden), np.float32)
        owner = np.repeat(np.arange(len(tracks)), rows)
        if owner.size == 0:
            return np.full((len(tracks), self.window_frames, hidden), np.nan, np.float32)
        flow = np.concatenate([t.v for t in tracks if len(t.v)])
        shoulders = np.stack([t.k for t in tracks])
        box_size = np.stack([t.b for t in tracks])
        if self.sessions.split:
            seen = np.flatnonzero(np.asarray(rows) > 0)
            flow_in, _, _ = self.scales.visual(flow, shoulders[owner], box_size[owner])
            _, shoulders_in, box_in = self.scales.visual(np.zeros((len(seen), *flow.shape[1:]), np.float32),
                                                         shoulders[seen], box_size[seen])
            per_superpixel, body = self.sessions.visual_parts(flow_in, shoulders_in, box_in)
        else:
            per_superpixel = self.sessions.visual(*self.scales.visual(flow, shoulders[owner], box_size[owner]))
        # Rows are grouped by track in track order, so each track's mean is over one slice (float64 sums, as
        # sums_by_owner; a fifth of the time of its sort and np.add.reduceat at 60 rows of [150, 64]).
        means = np.full((len(tracks), *per_superpixel.shape[1:]), np.nan, np.float64)
        ends = np.cumsum(rows)
        for index, (start, end) in enumerate(zip(ends - rows, ends)):
            if end > start:
                means[index] = per_superpixel[start:end].sum(axis=0, dtype=np.float64) / (end - start)
        if self.sessions.split:
            means[seen] += body
        return means.astype(np.float32)

    def distances(self, imu: np.ndarray, tracks: Sequence[TrackWindow]) -> dict[int, float]:
        """Distance from one IMU window [450, 6] to every track that has superpixels: track id → distance."""
        return self.distances_by_phone({None: imu}, tracks)[None]

    def distances_by_phone(self, imu_by_phone: Mapping[K, np.ndarray],
                           tracks: Sequence[TrackWindow]) -> dict[K, dict[int, float]]:
        """Every phone's distances to the same window's tracks: phone → (track id → distance).

        The tracks are embedded once for all phones (the visual side does not depend on the phone). Each
        phone's IMU window [450, 6] is embedded on its own: in one batch, int8's dynamic quantisation would
        share one scale across the batch, so one rider's distances would move with another rider's motion
        (by 2e-4 of a distance, measured), to save about 0.2 ms per phone and set (BENCHMARKS.md).
        """
        usable = [t for t in tracks if len(t.v)]
        if not usable or not imu_by_phone:
            return {phone: {} for phone in imu_by_phone}
        in_view = in_view_steps(np.stack([t.b for t in usable])) if self.in_view_distance else None
        visual = self.embed_tracks(usable)
        out = {}
        for phone, samples in imu_by_phone.items():
            values = embedding_distance(self.embed_imu(samples), visual, in_view)
            out[phone] = {t.track_id: float(d) for t, d in zip(usable, values)}
        return out

    def describe(self) -> str:
        """One line naming what was loaded, for logs."""
        training = self.card["training"]
        simulated = "simulated" if training.get("simulated") else "real"
        return (f"{self.precision} encoders from {self.folder} (trained on {simulated} data, "
                f"commit {training.get('commit')}, card created {self.card.get('created_utc', '?')})")
