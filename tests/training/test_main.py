"""``python -m training``: windows, train, evaluate and export over recording folders and feature caches."""

import json

import pytest
from vehicle_sdk.features import FeatureOptions, write_feature_cache

from training.__main__ import main
from training.export import IMU_INT8, VISUAL_INT8


def _make_data(root, write_recording):
    recordings, features = root / "recordings", root / "features"
    for index in range(4):
        folder, log = write_recording(recordings / f"scene-{index:04d}", frames=230, phase=index, video_scale=0.2)
        write_feature_cache(features / f"{folder.name}.npz", log, FeatureOptions())
    (recordings / "splits.json").write_text(json.dumps({"train": ["scene-0000", "scene-0001"], "val": ["scene-0002"], "test": ["scene-0003"]}))
    return ["--recordings", str(recordings), "--features", str(features), "--cache", str(root / "cache"), "--quiet"]


@pytest.mark.slow
def test_windows_train_evaluate_export(tmp_path, write_recording, capsys):
    data = _make_data(tmp_path, write_recording)
    assert main(["windows", *data]) == 0
    counts = json.loads(capsys.readouterr().out)
    assert counts["train"]["scenes"] == 2 and counts["train"]["carrier_not_in_view"] == counts["train"]["windows"]

    run = tmp_path / "run"
    assert main(["train", *data, "--out", str(run), "--epochs", "2", "--budget-minutes", "60", "--hidden", "8",
                 "--threads", "1"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["best_epoch"] in (1, 2) and (run / "training_curve.png").is_file()
    assert summary["epochs"] == 2 and summary["budget"]["epochs"] == 2 and summary["budget"]["budget_s"] == 3600
    assert summary["stopped_for_budget"] is False

    report = tmp_path / "report.md"
    assert main(["evaluate", *data, "--checkpoint", str(run / "best.pt"), "--baselines", "--baseline-epochs", "1",
                 "--ablations", "window", "lowpass", "--ablation-epochs", "1", "--report", str(report)]) == 0
    text = report.read_text()
    assert "| ours (torch fp32) |" in text and "| 6) 2D optical flow" in text and "simulated" in text
    assert "| 7) physics cue (no training) |" in text and "| ours + 7) physics cue, fused |" in text
    assert "| 5) 3D orientation (small CNN from scratch" in text
    assert "| T = 100 frames |" in text and "| T = 200 frames |" in text and "| no low-pass" in text
    assert json.loads(report.with_suffix(".json").read_text())["simulated"] is True
    capsys.readouterr()

    # A held-out set scored on its own: without --baselines no train split is needed.
    heldout = tmp_path / "heldout"
    heldout.mkdir()
    (heldout / "scene-0003").symlink_to(tmp_path / "recordings" / "scene-0003")
    (heldout / "splits.json").write_text(json.dumps({"train": [], "val": [], "test": ["scene-0003"]}))
    assert main(["evaluate", "--recordings", str(heldout), "--features", str(tmp_path / "features"), "--cache",
                 str(tmp_path / "cache"), "--quiet", "--checkpoint", str(run / "best.pt")]) == 0
    assert "| ours (torch fp32) |" in capsys.readouterr().out

    models = tmp_path / "models"
    assert main(["export", *data, "--checkpoint", str(run / "best.pt"), "--out", str(models)]) == 0
    assert (models / IMU_INT8).is_file() and (models / VISUAL_INT8).is_file()
    card = json.loads((models / "model_card.json").read_text())
    assert card["training"]["simulated"] is True and card["training"]["scenes"] == {"train": 2, "val": 1, "test": 1}
    assert card["training"]["train_seconds"] == pytest.approx(summary["train_seconds"])
    capsys.readouterr()

    # The same export twice more under other names, joined into one folder the vehicle loads.
    members = []
    for name in ("first", "second"):
        members.append(tmp_path / "exports" / name)
        assert main(["export", *data, "--checkpoint", str(run / "best.pt"), "--out", str(members[-1])]) == 0
    joined = tmp_path / "joined"
    capsys.readouterr()
    assert main(["ensemble", *data, "--members", *map(str, members), "--out", str(joined)]) == 0
    printed = json.loads(capsys.readouterr().out)
    ensemble = json.loads((joined / "model_card.json").read_text())
    assert ensemble["members"] == ["first", "second"] and printed["accuracy"] == ensemble["accuracy"]
    assert "test scenes: 1;" in ensemble["accuracy"]["data"] and (joined / "second" / IMU_INT8).is_file()


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for command in ("windows", "train", "evaluate", "export", "ensemble"):
        assert command in out
