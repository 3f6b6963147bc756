import json

import pytest

from training.sim.__main__ import main


def test_scene_command_writes_a_recording(tmp_path, capsys) -> None:
    assert main(["scene", "--seed", "2", "--people", "2", "--seconds", "1", "--out", str(tmp_path / "s")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 30 and (tmp_path / "s" / "video.mp4").is_file()
    assert main(["sheet", str(tmp_path / "s"), "--out", str(tmp_path / "s.png"), "--tiles", "2"]) == 0
    assert (tmp_path / "s.png").is_file()


def test_help_lists_the_commands(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for command in ("scene", "dataset", "sheet", "realism", "baselines"):
        assert command in out
