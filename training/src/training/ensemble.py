"""``python -m training ensemble``: exported encoder sets joined into one models folder, measured on the test split.

Each member is a folder that ``python -m training export`` wrote. It is copied under the destination by its
folder name (its card and ONNX files; a member's own ``matching.json`` is left behind, because the ensemble's
distances are not the member's). The ensemble card (:mod:`vehicle_sdk.ensemble`) records the combination rule,
the checksums of every member file, and the accuracy of the combination and of each member at both
precisions on the given windows. The distance combination is :func:`vehicle_sdk.ensemble.combine_distances`,
the one the vehicle runs.
"""

from __future__ import annotations

import json
import shutil
from datetime import datetime, timezone
from pathlib import Path
from typing import Sequence

import numpy as np

from vehicle_sdk.encoders import CARD_NAME, PRECISIONS, OnnxEncoders, read_card
from vehicle_sdk.ensemble import (
    ENSEMBLE_FORMAT,
    MEAN_OF_MEMBERS,
    combine_distances,
    read_models_card,
    validate_ensemble_card,
)

from training.embedding import candidate_distances, embed_windows
from training.evaluation import score
from training.export import git_commit
from training.normalisation import Normalisation
from training.windows import WindowSet


def member_distances(folder: Path, card: dict, windows: WindowSet, precision: str) -> list[np.ndarray]:
    """One exported set's distances per sample of ``windows`` under its card (normalisation, rule): [N] each."""
    files = card["files"]
    encoders = OnnxEncoders(folder / files["imu_encoder"][precision], folder / files["visual_encoder"][precision])
    embeddings = embed_windows(encoders, windows, Normalisation.from_json(card["normalisation"]))
    return candidate_distances(windows, embeddings, card["matching"]["distance"])


def exported_distances(folder: Path, windows: WindowSet, precision: str) -> list[np.ndarray]:
    """A models folder's distances per sample of ``windows`` ([N] each), as the vehicle forms them: one exported
    set under its card, or an ensemble's members combined by :func:`vehicle_sdk.ensemble.combine_distances`."""
    card = read_models_card(folder)
    if card.get("format") != ENSEMBLE_FORMAT:
        return member_distances(folder, card, windows, precision)
    per_member = [member_distances(folder / name, read_card(folder / name), windows, precision) for name in card["members"]]
    return [combine_distances([d[q] for d in per_member]) for q in range(windows.sample_count)]


def copy_member(source: Path, destination: Path) -> Path:
    """Copy one exported set's card and ONNX files into ``destination/<source name>``; returns that folder."""
    target = destination / source.name
    if source.resolve() == target.resolve():
        return target
    card = read_card(source)
    target.mkdir(parents=True, exist_ok=True)
    names = [card["files"][encoder][precision] for encoder in ("imu_encoder", "visual_encoder") for precision in PRECISIONS]
    for name in [CARD_NAME, *names]:
        shutil.copy2(source / name, target / name)
    return target


def build_ensemble(members: Sequence[Path], destination: Path, windows: WindowSet, data: str) -> dict:
    """Copy ``members`` under ``destination``, measure them alone and combined on ``windows``, write the card.

    ``data`` says what ``windows`` are (for the card). Returns the card.

    Raises:
        ValueError: fewer than two members, two with the same folder name, or members whose windows differ.
    """
    names = [Path(m).name for m in members]
    if len(members) < 2 or len(set(names)) != len(names):
        raise ValueError(f"an ensemble needs two or more members with distinct folder names, got {names}")
    destination.mkdir(parents=True, exist_ok=True)
    folders = [copy_member(Path(m), destination) for m in members]
    cards = [read_card(folder) for folder in folders]
    if any(card["window"] != cards[0]["window"] for card in cards):
        raise ValueError("the members' windows differ: they cannot score the same windows")
    member_tables: dict[str, dict[str, dict]] = {name: {} for name in names}
    accuracy: dict[str, object] = {"split": "test", "simulated": True, "data": data, "members": member_tables}
    for precision in PRECISIONS:
        per_member = [member_distances(folder, card, windows, precision) for folder, card in zip(folders, cards)]
        for name, distances in zip(names, per_member):
            member_tables[name][precision] = score(windows, distances).to_json()
        combined = [combine_distances([d[q] for d in per_member]) for q in range(windows.sample_count)]
        accuracy[precision] = score(windows, combined).to_json()
    card = {
        "format": ENSEMBLE_FORMAT,
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "members": names,
        "combination": MEAN_OF_MEMBERS,
        "window": cards[0]["window"],
        "files": {"sha256": {f"{name}/{file}": digest for name, card in zip(names, cards)
                             for file, digest in card["files"]["sha256"].items()}},
        "default_precision": "int8",
        "training": {
            "simulated": all(card["training"].get("simulated") for card in cards),
            "data": "; ".join(f"{name}: {card['training'].get('data')}" for name, card in zip(names, cards)),
            "commit": git_commit(Path(__file__).resolve().parents[3]),
            "members": {name: {key: card["training"].get(key) for key in ("commit", "train_seconds", "checkpoint_epoch")}
                        for name, card in zip(names, cards)},
        },
        "accuracy": accuracy,
    }
    validate_ensemble_card(card, destination)
    (destination / CARD_NAME).write_text(json.dumps(card, indent=2) + "\n")
    return card
