"""The command line: exit codes and messages for a user's mistakes (no tracebacks)."""

import subprocess
import sys

from conftest import make_experiment

from pipeline.cli import EXIT_INVALID, main


def test_invalid_experiment_exits_2_with_a_message_naming_it(tmp_path, capsys):
    (tmp_path / "exp").mkdir()
    code = main(["run", str(tmp_path / "exp"), "-q"])
    err = capsys.readouterr().err
    assert code == EXIT_INVALID
    assert "experiment.toml: file not found" in err and "Traceback" not in err


def test_missing_folder_exits_2(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nowhere"), "-q"]) == EXIT_INVALID
    assert "not a folder" in capsys.readouterr().err


def test_bad_set_option_exits_2(tmp_path, capsys):
    root = make_experiment(tmp_path / "exp")
    assert main(["run", str(root), "-q", "--set", "piv.bogus=1"]) == EXIT_INVALID
    assert "unknown setting 'bogus'" in capsys.readouterr().err


def test_console_entry_point_runs_as_a_module():
    out = subprocess.run([sys.executable, "-m", "pipeline", "--help"], capture_output=True, text=True, check=True)
    assert "run" in out.stdout and "synth" in out.stdout
