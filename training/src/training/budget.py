"""Fitting a training run into a wall-clock budget: how many epochs the measured step time allows.

The issue's bound is "a full run on the 2-core machine takes at most 60 minutes", and how fast one
step is depends on the machine a run gets (46 minutes for 20 epochs on one, about 90 on another).
So a run given a budget measures its own step and validation times first and plans the largest
epoch count that fits; the one-cycle schedule is then laid over those epochs, exactly as if they
had been asked for with ``--epochs``, and the run can be repeated without the budget.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class BudgetPlan:
    """What a budgeted run measured and chose.

    Attributes:
        budget_s: the wall-clock budget of the training loop, seconds.
        probe_s: seconds spent measuring before training (probe steps and one validation pass).
        step_s: median seconds of one training step (draw, forward, backward, optimiser) in the probe.
        validation_s: seconds of one validation pass.
        steps_per_epoch: training steps per epoch.
        epochs: epochs planned, between 1 and the configured epoch count.
    """

    budget_s: float
    probe_s: float
    step_s: float
    validation_s: float
    steps_per_epoch: int
    epochs: int

    @property
    def planned_s(self) -> float:
        """Seconds the plan expects the whole loop to take, probe included."""
        return self.probe_s + self.epochs * (self.steps_per_epoch * self.step_s + self.validation_s)

    def to_json(self) -> dict[str, float | int]:
        """The plan as JSON-ready numbers, with the expected total."""
        return {**asdict(self), "planned_s": round(self.planned_s, 1)}


def check_budget(budget_s: float | None) -> None:
    """Raise ValueError unless ``budget_s`` is None or a positive finite number of seconds."""
    if budget_s is not None and not (math.isfinite(budget_s) and budget_s > 0):
        raise ValueError(f"the training budget must be a positive number of seconds, not {budget_s!r}")


def plan_epochs(budget_s: float, spent_s: float, step_s: float, steps_per_epoch: int, validation_s: float,
                max_epochs: int) -> int:
    """Most whole epochs, at least 1 and at most ``max_epochs``, that fit in what is left of the budget.

    An epoch costs ``steps_per_epoch * step_s + validation_s`` seconds; ``spent_s`` of the
    ``budget_s`` are already gone. One epoch is planned even when none fits, so that a run always
    leaves a checkpoint.
    """
    epoch_s = steps_per_epoch * step_s + validation_s
    left_s = budget_s - spent_s
    fitting = math.floor(left_s / epoch_s) if epoch_s > 0 else max_epochs
    return max(1, min(max_epochs, fitting))
