"""The model card: one JSON file beside the ONNX encoders with everything the runtime needs.

The vehicle SDK reads window, rates, input names and shapes, normalisation divisors, the branch
weights, the distance rule and which files to load from here, so none of it is hard-coded there.
"""

from __future__ import annotations

import json
from pathlib import Path

CARD_NAME = "model_card.json"
CARD_FORMAT = "rendezvous-model-card/1"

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

DISTANCE_RULE = "sqrt(mean over steps t of sum over h of (imu[t, h] - visual[t, h])**2)"
VISUAL_REDUCTION = "mean of the visual embeddings [T, H] over the candidate's superpixels, then the distance"
NORMALISATION_RULE = "input / divisor per channel (no shift, so zero padding stays zero)"


class ModelCardError(ValueError):
    """The card is missing a field the runtime needs, or has the wrong format."""


def validate(card: dict) -> None:
    """Raise :class:`ModelCardError` naming the first missing field.

    Raises:
        ModelCardError: on a wrong ``format`` or a missing field.
    """
    if card.get("format") != CARD_FORMAT:
        raise ModelCardError(f"format is {card.get('format')!r}, expected {CARD_FORMAT!r}")
    for section, keys in REQUIRED.items():
        holder = card if not section else card.get(section)
        if not isinstance(holder, dict):
            raise ModelCardError(f"missing section {section!r}")
        for key in keys:
            if key not in holder:
                raise ModelCardError(f"missing {section + '.' if section else ''}{key}")


def write(card: dict, folder: Path) -> Path:
    """Validate and write ``model_card.json`` into ``folder``."""
    validate(card)
    path = folder / CARD_NAME
    path.write_text(json.dumps(card, indent=2, sort_keys=False) + "\n")
    return path


def read(folder: Path) -> dict:
    """Read and validate ``folder/model_card.json``."""
    card = json.loads((folder / CARD_NAME).read_text())
    validate(card)
    return card
