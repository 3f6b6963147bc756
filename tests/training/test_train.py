import json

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


def test_no_trainable_sample_is_a_clear_error(make_window, tiny, tmp_path):
    import numpy as np

    from training.windows import WindowSet

    rng = np.random.default_rng(0)
    lonely = WindowSet.from_windows([make_window(rng, 1)], tiny)
    with pytest.raises(ValueError, match="no training sample"):
        train(lonely, lonely, tmp_path, tiny, progress=False)
