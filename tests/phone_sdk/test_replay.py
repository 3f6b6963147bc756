import numpy as np
import pytest

from phone_sdk.__main__ import main as cli
from phone_sdk.recording import write_recording_csv
from phone_sdk.replay import build_parser, main


def test_help_names_the_command_and_its_options(capsys):
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for option in ("--ride", "--vehicle-key", "--speed", "--connect", "--listen", "--fields"):
        assert option in text
    assert cli([]) == 2 and cli(["--help"]) == 0 and cli(["nonsense"]) == 2


def test_bad_inputs_exit_with_a_message_not_a_traceback(tmp_path, capsys, vehicle):
    csv = write_recording_csv(tmp_path / "r.csv", np.array([1.0, 1.01]), np.array([1, 2]) + 10**18, np.zeros((2, 3)), np.zeros((2, 3)))
    assert main([str(csv), "--ride", "r1", "--vehicle-key", "not-a-key"]) == 2
    assert "--vehicle-key" in capsys.readouterr().err
    assert main([str(tmp_path / "missing.csv"), "--ride", "r1", "--vehicle-key", vehicle.text]) == 2
    assert main([str(csv), "--ride", "r1", "--vehicle-key", vehicle.text, "--speed", "0"]) == 2
    assert main([str(csv), "--ride", "r1", "--vehicle-key", vehicle.text, "--fields", "location"]) == 2
    assert main([str(csv), "--ride", "bad/ride", "--vehicle-key", vehicle.text]) == 2
    empty = write_recording_csv(tmp_path / "empty.csv", np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))
    assert main([str(empty), "--ride", "r1", "--vehicle-key", vehicle.text]) == 2
