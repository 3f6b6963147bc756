"""Motion sufficiency and the still-phone rule: is the phone moving enough for its motion to be matched?

Two thresholds on the standard deviation of |acceleration| over a window, one definition for both sides:

- **insufficient motion** (:data:`LOW_MOTION_STD_MPS2`, 0.02 m/s²): the paper drops such windows (about
  25% of its samples); the vehicle decides ``insufficient_motion`` for them (``vehicle_sdk.engine``).
- **the still-phone rule** (:data:`STILL_PHONE_STD_MPS2`, 0.1 m/s²): a phone under it (a rider standing
  with it in a pocket or a hand) cannot tell one still person from another, so the vehicle never says
  "match" from such a window among several people (``vehicle_sdk.matching.evidence``, docs/matching.md),
  and the phone asks its rider to move the phone a little under the same threshold
  (``phone_sdk.motion.MotionMonitor``): the rider hears it exactly when the vehicle cannot match.
"""

from __future__ import annotations

import numpy as np

LOW_MOTION_STD_MPS2 = 0.02
"""The paper's threshold on the std of |acceleration| over a window, m/s²."""

STILL_PHONE_STD_MPS2 = 0.1
"""Below this std of |acceleration| over a window (m/s²) a phone is still: chosen on the validation scenes as the
lowest value with the fewest fooled rider-absent rides (docs/matching.md, "The still-phone rule")."""


def acceleration_magnitude_std(acceleration_mps2: np.ndarray) -> float:
    """Standard deviation of |a| over a window; ``acceleration_mps2`` [N, 3] in m/s² (NaN rows ignored)."""
    magnitude = np.linalg.norm(np.asarray(acceleration_mps2, dtype=np.float64).reshape(-1, 3), axis=1)
    magnitude = magnitude[np.isfinite(magnitude)]
    return float(magnitude.std()) if len(magnitude) else 0.0


def is_sufficient_motion(acceleration_std_mps2: float, threshold_mps2: float = LOW_MOTION_STD_MPS2) -> bool:
    """The rule itself, on a window's |a| std (m/s²) already computed: moving enough when it is ≥ the threshold."""
    return acceleration_std_mps2 >= threshold_mps2


def has_sufficient_motion(acceleration_mps2: np.ndarray, threshold_mps2: float = LOW_MOTION_STD_MPS2) -> bool:
    """Whether a window moves enough to be matched (|a| std ≥ the threshold)."""
    return is_sufficient_motion(acceleration_magnitude_std(acceleration_mps2), threshold_mps2)


def is_still_phone(acceleration_std_mps2: float, threshold_mps2: float = STILL_PHONE_STD_MPS2) -> bool:
    """The still-phone rule on a window's |a| std (m/s²) already computed: still when it is under the threshold.

    The vehicle applies it only where two or more people are candidates; the phone, which cannot know how
    many there are, asks the rider to move the phone whenever it holds.
    """
    return acceleration_std_mps2 < threshold_mps2
