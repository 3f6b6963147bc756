"""Several exported encoder sets used as one: each member scores the tracks under its own card, the vehicle
takes the mean of their distances.

A models folder is either one exported set (``model_card.json`` of :data:`vehicle_sdk.encoders.CARD_FORMAT`)
or an ensemble::

    models/
      model_card.json     {"format": ENSEMBLE_FORMAT, "members": ["run-n", "run-g"], "combination": ...,
                           "window": {...}, "files": {"sha256": {"run-n/imu_encoder.int8.onnx": ..., ...}},
                           "default_precision": "int8", "training": {...}, "accuracy": {...}}
      run-n/              one exported set: its own model_card.json and ONNX files
      run-g/

Every member keeps its own normalisation and distance rule; they must share the window (frames, stride,
rates, minimum track length), which the ensemble card repeats for the engine. :func:`load_models` opens
either kind, :func:`read_models_card` reads either card.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from vehicle_sdk.encoders import (PRECISIONS, Encoders, K, ModelCardError, default_models_dir, read_card,
                                  read_card_json)
from vehicle_sdk.features import TrackWindow
from vehicle_sdk.window import WindowSpec

ENSEMBLE_FORMAT = "rendezvous-model-ensemble/1"
# The card's combination is a short id that never changes; older cards wrote MEAN_OF_MEMBERS_TEXT, which reads as it.
MEAN_OF_MEMBERS = "member-mean/1"
MEAN_OF_MEMBERS_TEXT = "mean over the members of each member's distance, each under its own card's rule"
REQUIRED = ("format", "members", "combination", "window", "files", "default_precision", "training", "accuracy")


def combine_distances(per_member: Sequence[np.ndarray]) -> np.ndarray:
    """:data:`MEAN_OF_MEMBERS`: the members' distances to the same candidates, M × [N] → [N]."""
    if not per_member:
        raise ValueError("an ensemble needs at least one member's distances")
    return np.mean(np.stack([np.asarray(d, np.float64) for d in per_member]), axis=0)


def validate_ensemble_card(card: dict, folder: Path) -> list[dict]:
    """Check an ensemble card against its members' cards in ``folder``; returns the members' cards.

    Raises:
        ModelCardError: a missing field, another combination, a member whose window differs, or member
            checksums that are not the ones the ensemble card names.
        ModelsMissingError: a member folder without its card.
    """
    for key in REQUIRED:
        if key not in card:
            raise ModelCardError(f"ensemble card: missing {key}")
    if card["combination"] not in (MEAN_OF_MEMBERS, MEAN_OF_MEMBERS_TEXT):
        raise ModelCardError("the ensemble card's combination is not the one this runtime computes")
    members = card["members"]
    if not isinstance(members, list) or not members or not all(isinstance(m, str) and m for m in members):
        raise ModelCardError("ensemble card: members must be a non-empty list of folder names")
    if card["default_precision"] not in PRECISIONS:
        raise ModelCardError(f"default_precision must be one of {PRECISIONS}")
    cards = [read_card(folder / member) for member in members]
    for member, member_card in zip(members, cards):
        if member_card["window"] != card["window"]:
            raise ModelCardError(f"member {member}'s window differs from the ensemble card's")
    expected = {f"{member}/{name}": digest for member, member_card in zip(members, cards)
                for name, digest in member_card["files"].get("sha256", {}).items()}
    if card["files"].get("sha256") != expected:
        raise ModelCardError("the ensemble card's checksums are not its members' (a member from another export?)")
    return cards


def read_models_card(folder: str | Path) -> dict:
    """The validated card of a models folder, one exported set or an ensemble of them."""
    folder = Path(folder)
    card = read_card_json(folder)
    if card.get("format") == ENSEMBLE_FORMAT:
        validate_ensemble_card(card, folder)
        return card
    return read_card(folder)


class EncoderEnsemble:
    """Member :class:`~vehicle_sdk.encoders.Encoders` behind the interface the engine uses.

    ``card`` is the ensemble card, ``members`` the opened sets in the card's order.
    """

    def __init__(self, card: dict, members: Sequence[Encoders], precision: str, folder: Path) -> None:
        self.card = card
        self.members = list(members)
        self.precision = precision
        self.folder = folder
        self.window = WindowSpec.from_card(card)
        self.window_frames = self.window.frames
        self.imu_samples = self.window.imu_samples

    def distances(self, imu: np.ndarray, tracks: Sequence[TrackWindow]) -> dict[int, float]:
        """Distance from one IMU window [450, 6] to every track with superpixels: track id → mean over members."""
        return self.distances_by_phone({None: imu}, tracks)[None]

    def distances_by_phone(self, imu_by_phone: Mapping[K, np.ndarray],
                           tracks: Sequence[TrackWindow]) -> dict[K, dict[int, float]]:
        """Every phone's distances to the same window's tracks (each member embeds the tracks once for all
        phones, :meth:`Encoders.distances_by_phone`): phone → (track id → mean over members)."""
        per_member = [member.distances_by_phone(imu_by_phone, tracks) for member in self.members]
        out = {}
        for phone in imu_by_phone:
            ids = list(per_member[0][phone])
            combined = combine_distances([[scores[phone][i] for i in ids] for scores in per_member])
            out[phone] = {track_id: float(d) for track_id, d in zip(ids, combined)}
        return out

    def describe(self) -> str:
        """One line naming what was loaded, for logs."""
        names = ", ".join(self.card["members"])
        simulated = "simulated" if self.card["training"].get("simulated") else "real"
        return (f"{self.precision} ensemble of {len(self.members)} encoder sets ({names}) from {self.folder} "
                f"(trained on {simulated} data, card created {self.card.get('created_utc', '?')})")


def load_models(folder: str | Path | None = None, precision: str | None = None, threads: int = 1,
                verify_checksums: bool = True) -> Encoders | EncoderEnsemble:
    """Open the models folder (default :func:`~vehicle_sdk.encoders.default_models_dir`), whichever kind it holds.

    Raises:
        ModelsMissingError: no card, or a file or member it names is missing.
        ModelCardError: an invalid card, an unknown precision, or a file whose sha256 differs from the card's.
    """
    folder = Path(folder) if folder is not None else default_models_dir()
    card = read_card_json(folder)
    if card.get("format") != ENSEMBLE_FORMAT:
        return Encoders.load(folder, precision, threads, verify_checksums)
    validate_ensemble_card(card, folder)
    precision = precision or card["default_precision"]
    members = [Encoders.load(folder / member, precision, threads, verify_checksums) for member in card["members"]]
    return EncoderEnsemble(card, members, precision, folder)
