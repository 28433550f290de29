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


def _tree(root):
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_synth_refuses_a_non_empty_folder_and_leaves_it_byte_identical(tmp_path, capsys):
    root = make_experiment(tmp_path / "exp")
    before = _tree(root)
    assert main(["synth", str(root), "--preset", "tiny"]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert "not empty and not made by pipeline" in err and "experiment.toml" in err and "--force" in err
    assert _tree(root) == before and not (tmp_path / "exp.truth").exists()


def test_verbose_is_accepted_after_the_subcommand(tmp_path, capsys):
    assert main(["check", str(tmp_path / "nowhere"), "-v"]) == EXIT_INVALID
    assert "not a folder" in capsys.readouterr().out


def test_check_lists_all_problems_of_a_broken_copy_of_the_sample_data(tmp_path, capsys):
    import shutil
    from pathlib import Path

    root = tmp_path / "demo"
    shutil.copytree(Path(__file__).parents[1] / "sample_data" / "demo", root, ignore=shutil.ignore_patterns("results"))
    first, second, third = sorted(p for p in root.glob("*/*") if p.is_dir())
    (first / "beads.tif").write_bytes((first / "beads.tif").read_bytes()[:5000])  # truncated
    (second / "actin_blank.tif").write_bytes(b"not a tiff")
    (third / "sequence.toml").write_text("young_modulus_kpa = 8e6\n")  # Pa typed as kPa, and 1000x more
    assert main(["check", str(root)]) == EXIT_INVALID
    out = capsys.readouterr().out
    assert "3 problem(s)" in out, out
    assert f"{first / 'beads.tif'}: unreadable or truncated TIFF" in out
    assert f"{second / 'actin_blank.tif'}: unreadable or truncated TIFF" in out
    assert "young_modulus_kpa = 8e+06 is not plausible" in out
