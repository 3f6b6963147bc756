import json
from dataclasses import replace

import pytest

from training.train import Checkpoint, evaluate_torch, train


def test_training_learns_the_synthetic_match(trained):
    result, test_windows = trained
    assert result.best_val.pooled() >= 0.8
    assert len(result.history) == 25
    assert result.history[-1].loss < result.history[0].loss
    checkpoint = Checkpoint.load(result.checkpoint)
    table = evaluate_torch(checkpoint.imu_encoder, checkpoint.visual_encoder, test_windows, checkpoint.normalisation)
    assert table.pooled() >= 0.7


def test_run_writes_checkpoint_history_and_curve(trained):
    result, _ = trained
    folder = result.checkpoint.parent
    history = json.loads((folder / "history.json").read_text())
    assert [h["epoch"] for h in history] == list(range(1, 26))
    assert (folder / "training_curve.png").read_bytes()[:4] == b"\x89PNG"
    checkpoint = Checkpoint.load(result.checkpoint)
    assert checkpoint.extra["epoch"] == result.best_epoch
    assert checkpoint.encoder.hidden_size == 16


def test_a_checkpoint_from_before_the_imu_magnitudes_loads_as_the_papers_encoder(trained, tmp_path):
    import torch

    result, _ = trained
    data = torch.load(result.checkpoint, map_location="cpu", weights_only=True)
    del data["encoder"]["imu_magnitudes"]
    data["imu_encoder"]["conv.weight"] = data["imu_encoder"]["conv.weight"][:, :6]  # what a 6-channel Conv1D saved
    old = tmp_path / "old.pt"
    torch.save(data, old)
    checkpoint = Checkpoint.load(old)
    assert checkpoint.encoder.imu_magnitudes is False
    assert checkpoint.imu_encoder.conv.in_channels == 6


def test_no_trainable_sample_is_a_clear_error(make_window, tiny, tmp_path):
    import numpy as np

    from training.windows import WindowSet

    rng = np.random.default_rng(0)
    lonely = WindowSet.from_windows([make_window(rng, 1)], tiny)
    with pytest.raises(ValueError, match="no training sample"):
        train(lonely, lonely, tmp_path, tiny, progress=False)


def test_hard_negatives_start_after_the_warm_up(make_window, tiny, tmp_path, monkeypatch):
    """Mining runs once per epoch from ``hard_negatives_from_epoch`` on (epochs 3 and 4 of 4)."""
    import numpy as np

    from training import train as train_module
    from training.config import EncoderConfig, TrainConfig
    from training.windows import WindowSet

    rng = np.random.default_rng(1)
    windows = WindowSet.from_windows([make_window(rng, 3) for _ in range(8)], tiny)
    mined = []
    real_picker = train_module._hard_negative_picker

    def counting_picker(*args):
        mined.append(len(mined))
        return real_picker(*args)

    monkeypatch.setattr(train_module, "_hard_negative_picker", counting_picker)
    config = TrainConfig(epochs=4, batch_size=4, threads=1, hard_negatives=True, hard_negatives_from_epoch=3,
                         hard_negative_fraction=0.5)
    result = train(windows, windows, tmp_path, tiny, EncoderConfig(hidden_size=8, imu_conv_channels=4), config,
                   progress=False)
    assert len(mined) == 2 and len(result.history) == 4


def test_window_negatives_learn_the_synthetic_match(make_window, tiny, tmp_path):
    import numpy as np

    from training.config import EncoderConfig, TrainConfig
    from training.windows import WindowSet

    def windows(count: int, seed: int) -> WindowSet:
        rng = np.random.default_rng(seed)
        return WindowSet.from_windows([make_window(rng, int(rng.integers(2, 6))) for _ in range(count)], tiny)

    config = TrainConfig(epochs=25, batch_size=32, learning_rate=1e-2, threads=1, negatives="window")
    result = train(windows(200, 0), windows(40, 1), tmp_path, tiny, EncoderConfig(hidden_size=16, imu_conv_channels=8),
                   config, progress=False)
    assert result.best_val.pooled() >= 0.8
    assert result.history[-1].loss < result.history[0].loss
    assert Checkpoint.load(result.checkpoint).train.negatives == "window"


@pytest.mark.parametrize("config", [{"negatives": "window", "hard_negatives": True}, {"negatives": "some"}])
def test_contradictory_negative_settings_are_a_clear_error(make_window, tiny, tmp_path, config):
    import numpy as np

    from training.config import TrainConfig
    from training.windows import WindowSet

    rng = np.random.default_rng(0)
    windows = WindowSet.from_windows([make_window(rng, 3) for _ in range(2)], tiny)
    with pytest.raises(ValueError, match="negatives"):
        train(windows, windows, tmp_path, tiny, config=TrainConfig(threads=1, **config), progress=False)


def test_the_distance_rule_is_checked_and_kept_in_the_checkpoint(make_window, tiny, tmp_path, trained):
    import numpy as np

    from training.config import TrainConfig
    from training.windows import WindowSet
    from vehicle_sdk.encoders import IN_VIEW_DISTANCE

    assert Checkpoint.load(trained[0].checkpoint).distance_rule == IN_VIEW_DISTANCE
    windows = WindowSet.from_windows([make_window(np.random.default_rng(0), 3) for _ in range(2)], tiny)
    with pytest.raises(ValueError, match="distance"):
        train(windows, windows, tmp_path, tiny, config=TrainConfig(threads=1, distance="cosine"), progress=False)


def test_a_budgeted_run_plans_its_epochs_and_then_trains_as_if_they_were_asked_for(make_window, tiny, tmp_path):
    """Generous budget: the planned epochs are capped by ``epochs``, and the losses equal an unbudgeted run's."""
    import numpy as np

    from training.config import EncoderConfig, TrainConfig
    from training.windows import WindowSet

    rng = np.random.default_rng(3)
    windows = WindowSet.from_windows([make_window(rng, 3) for _ in range(12)], tiny)
    encoder = EncoderConfig(hidden_size=8, imu_conv_channels=4)
    config = TrainConfig(epochs=3, batch_size=4, threads=1, negatives="window")
    budgeted = train(windows, windows, tmp_path / "budget", tiny, encoder, replace(config, budget_s=3600.0),
                     progress=False)
    plain = train(windows, windows, tmp_path / "plain", tiny, encoder, config, progress=False)
    assert budgeted.plan is not None and budgeted.plan.epochs == 3 and not budgeted.stopped_for_budget
    assert budgeted.plan.steps_per_epoch == 3 and budgeted.plan.step_s > 0 and budgeted.plan.validation_s > 0
    assert [r.loss for r in budgeted.history] == [r.loss for r in plain.history]
    assert Checkpoint.load(budgeted.checkpoint).train.budget_s == 3600.0
    assert plain.plan is None


def test_a_budget_too_small_for_the_epochs_plans_fewer(make_window, tiny, tmp_path):
    import numpy as np

    from training.config import EncoderConfig, TrainConfig
    from training.windows import WindowSet

    rng = np.random.default_rng(4)
    windows = WindowSet.from_windows([make_window(rng, 3) for _ in range(12)], tiny)
    config = TrainConfig(epochs=1000, batch_size=4, threads=1, budget_s=1e-3)
    result = train(windows, windows, tmp_path, tiny, EncoderConfig(hidden_size=8, imu_conv_channels=4), config,
                   progress=False)
    assert result.plan is not None and result.plan.epochs == 1 and len(result.history) == 1
    assert Checkpoint.load(result.checkpoint).train.epochs == 1


def test_a_budget_that_is_not_a_positive_number_of_seconds_is_a_clear_error(make_window, tiny, tmp_path):
    import numpy as np

    from training.config import TrainConfig
    from training.windows import WindowSet

    windows = WindowSet.from_windows([make_window(np.random.default_rng(0), 3) for _ in range(2)], tiny)
    with pytest.raises(ValueError, match="budget"):
        train(windows, windows, tmp_path, tiny, config=TrainConfig(threads=1, budget_s=-5.0), progress=False)


def test_a_run_that_falls_behind_its_plan_stops_after_the_epoch_that_would_overrun(make_window, tiny, tmp_path,
                                                                                  monkeypatch):
    """A plan of 5 epochs that the budget cannot hold (as if the machine slowed down after the probe)."""
    import numpy as np

    from training import train as train_module
    from training.budget import BudgetPlan
    from training.config import EncoderConfig, TrainConfig
    from training.windows import WindowSet

    def optimistic_plan(*args):
        return BudgetPlan(budget_s=1e-3, probe_s=0.0, step_s=0.0, validation_s=0.0, steps_per_epoch=3, epochs=5)

    monkeypatch.setattr(train_module, "plan_budget", optimistic_plan)
    windows = WindowSet.from_windows([make_window(np.random.default_rng(5), 3) for _ in range(12)], tiny)
    config = TrainConfig(epochs=5, batch_size=4, threads=1, budget_s=1e-3)
    result = train(windows, windows, tmp_path, tiny, EncoderConfig(hidden_size=8, imu_conv_channels=4), config,
                   progress=False)
    assert result.stopped_for_budget and len(result.history) == 1
    assert json.loads((tmp_path / "history.json").read_text())[0]["epoch"] == 1
