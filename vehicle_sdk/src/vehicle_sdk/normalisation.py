"""How raw features become encoder inputs: the model card's normalisation rule and its divisors.

Two rules exist; the card names the one its encoders were trained with.

- :data:`PIXEL_RULE`: every channel divided by its divisor (the first exported models).
- :data:`BODY_HEIGHT_RULE`: superpixel flow and shoulder offsets are first divided by the track's
  box height in the same frame, so they are in box heights (per frame) rather than pixels, then every
  channel by its divisor. A body part's flow in pixels grows as the person comes nearer (focal length /
  depth), and so does the box; their ratio is the body's own motion over its height whatever the
  distance, which is what the phone's IMU can be compared with. Box size stays in pixels.

Neither rule shifts a value, so the feature contract's zeros for "out of view" stay zeros; a frame
whose box is under :data:`MIN_BOX_HEIGHT_PX` tall gives zero flow and shoulders under the body-height
rule. Training imports these functions so that both sides normalise with one implementation.
"""

from __future__ import annotations

import numpy as np

# A card names its rule by a short id that never changes; RULE_TEXT says what each id means. Cards written
# before the ids named the rule by that sentence, which still reads as its id (normalisation_rule_id).
PIXEL_RULE = "pixels/1"
BODY_HEIGHT_RULE = "body-height/1"
RULE_TEXT = {
    PIXEL_RULE: "input / divisor per channel (no shift, so zero padding stays zero)",
    BODY_HEIGHT_RULE: ("flow and shoulders / the track's box height in that frame (0 where it is under 1 px), "
                       "then input / divisor per channel (no shift, so zero padding stays zero)"),
}
NORMALISATION_RULES = (BODY_HEIGHT_RULE, PIXEL_RULE)
MIN_BOX_HEIGHT_PX = 1.0


def normalisation_rule_id(rule: str) -> str:
    """The id of ``rule`` (an id of :data:`NORMALISATION_RULES`, or an older card's sentence for one).

    Raises:
        ValueError: for anything else.
    """
    if rule in RULE_TEXT:
        return rule
    for rule_id, text in RULE_TEXT.items():
        if rule == text:
            return rule_id
    raise ValueError(f"unknown normalisation rule {rule!r}")


def offset_scale(rule: str, box_size_px: np.ndarray) -> np.ndarray:
    """The factor that takes pixel offsets (flow, shoulders) of each frame to ``rule``'s unit.

    Args:
        rule: one of :data:`NORMALISATION_RULES`.
        box_size_px: [..., T, 2] (height, width) in pixels.

    Returns:
        [..., T, 1] float32: 1 under :data:`PIXEL_RULE`; 1 / box height under :data:`BODY_HEIGHT_RULE`,
        0 where the box is under :data:`MIN_BOX_HEIGHT_PX` tall.

    Raises:
        ValueError: for a rule that is not one of :data:`NORMALISATION_RULES`.
    """
    height = np.asarray(box_size_px, np.float32)[..., :1]
    rule = normalisation_rule_id(rule)
    if rule == BODY_HEIGHT_RULE:
        return np.where(height >= MIN_BOX_HEIGHT_PX, 1.0 / np.maximum(height, MIN_BOX_HEIGHT_PX), 0.0).astype(np.float32)
    if rule == PIXEL_RULE:
        return np.ones_like(height)
    raise ValueError(f"unknown normalisation rule {rule!r}")


def visual_inputs(rule: str, flow_px: np.ndarray, shoulders_px: np.ndarray, box_size_px: np.ndarray,
                  flow_divisor: np.ndarray, shoulders_divisor: np.ndarray,
                  box_size_divisor: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The visual encoder's normalised float32 inputs: flow [..., T, 2], shoulders [..., T, 4], box [..., T, 2].

    ``box_size_px`` [..., T, 2] is each row's own box (repeat a track's box for each of its superpixels).
    Divisors are per channel (2, 4 and 2 values), in the units ``rule`` leaves each channel in.
    """
    scale = offset_scale(rule, box_size_px)
    return (
        (np.asarray(flow_px, np.float32) * scale / np.asarray(flow_divisor, np.float32)).astype(np.float32),
        (np.asarray(shoulders_px, np.float32) * scale / np.asarray(shoulders_divisor, np.float32)).astype(np.float32),
        (np.asarray(box_size_px, np.float32) / np.asarray(box_size_divisor, np.float32)).astype(np.float32),
    )
