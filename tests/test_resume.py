"""Resume and safe outputs of one sequence: what changes trigger a new analysis, what an interrupt leaves.

These use a sequence that fails fast (noise, no cell) or a stand-in analysis,
so they cost no real run; tests/test_map_reduce.py runs the real thing.
"""

from __future__ import annotations

import dataclasses
import json

import pytest
from conftest import make_experiment

import pipeline.run.sequence as sequence_mod
from pipeline.cli import EXIT_INTERRUPTED, EXIT_INVALID, EXIT_SEQUENCE_FAILED, main
from pipeline.config import Settings, apply_overrides
from pipeline.io import atomic_dir, load_experiment, prepare_output_dir
from pipeline.run import ROW_FILE, fingerprint, run_sequence, sequence_dir
from pipeline.run.resume import changes


@pytest.fixture
def experiment(tmp_path):
    return load_experiment(make_experiment(tmp_path / "exp"))


def test_fingerprint_changes_with_content_settings_and_acquisition(experiment, tmp_path):
    info = experiment.sequences[0]
    base = fingerprint(info, Settings())
    assert changes(base, fingerprint(info, Settings())) == []
    other = apply_overrides(Settings(), {"piv": {"method": "farneback"}}, where="test")
    assert changes(base, fingerprint(info, other)) == ["settings changed"]
    # same size, same name, one byte different
    path = info.path / "beads_rest.tif"
    data = bytearray(path.read_bytes())
    data[-1] ^= 1
    path.write_bytes(bytes(data))
    assert changes(base, fingerprint(info, Settings())) == ["files changed"]
    toml = experiment.path / "experiment.toml"
    toml.write_text(toml.read_text().replace("track_width_um = 10.0", "track_width_um = 12.0"))
    moved = load_experiment(experiment.path).sequences[0]
    assert "acquisition changed" in changes(base, fingerprint(moved, Settings()))


def test_a_failed_sequence_is_retried_and_an_ok_one_is_kept(experiment, tmp_path, monkeypatch):
    info, out = experiment.sequences[0], tmp_path / "out"
    first = run_sequence(info, Settings(), out)
    assert first["status"].startswith("failed:") and not first["reused"]
    assert not run_sequence(info, Settings(), out)["reused"]  # only success is kept

    def ok(data, acq, settings, timer=None):
        fields = [f.name for f in dataclasses.fields(sequence_mod.SequenceAnalysis) if f.name not in ("row", "timings")]
        return sequence_mod.SequenceAnalysis(row={"xi_pa_s_per_m": 1.0}, **dict.fromkeys(fields))

    monkeypatch.setattr(sequence_mod, "analyse_sequence", ok)
    monkeypatch.setattr(sequence_mod, "write_sequence_outputs", lambda *a, **k: None)
    assert run_sequence(info, Settings(), out)["status"] == "ok"
    stored = (sequence_dir(out, info) / ROW_FILE).stat().st_mtime_ns
    again = run_sequence(info, Settings(), out)
    assert again["reused"] and again["xi_pa_s_per_m"] == 1.0
    assert (sequence_dir(out, info) / ROW_FILE).stat().st_mtime_ns == stored
    assert not run_sequence(info, Settings(), out, force=True)["reused"]


def test_a_failing_rerun_leaves_no_stale_figures(experiment, tmp_path):
    info, out = experiment.sequences[0], tmp_path / "out"
    folder = sequence_dir(prepare_output_dir(out), info)  # an earlier run's output folder
    folder.mkdir(parents=True)
    (folder / "profile.png").write_bytes(b"an earlier run's figure")
    assert main(["run", str(experiment.path), "--out", str(out), "-q"]) == EXIT_SEQUENCE_FAILED
    assert sorted(p.name for p in folder.iterdir()) == [ROW_FILE]
    assert json.loads((folder / ROW_FILE).read_text())["status"].startswith("failed: ")


def test_an_interrupt_keeps_the_previous_results_and_leaves_no_partial_file(experiment, tmp_path, monkeypatch, capsys):
    info, out = experiment.sequences[0], tmp_path / "out"
    folder = sequence_dir(prepare_output_dir(out), info)
    folder.mkdir(parents=True)
    (folder / "profile.png").write_bytes(b"previous")

    def interrupted(info):
        raise KeyboardInterrupt  # Ctrl-C while the sequence is being analysed

    monkeypatch.setattr(sequence_mod, "load_sequence", interrupted)
    assert main(["run", str(experiment.path), "--out", str(out), "-q"]) == EXIT_INTERRUPTED
    assert "run the same command again" in capsys.readouterr().err
    assert (folder / "profile.png").read_bytes() == b"previous"
    assert not [p for p in out.rglob(".*") if p.name.endswith((".tmp", ".old"))], "a temporary file was left"
    # the reports written on the way out list the sequence as not analysed
    assert "cell1,missing: not analysed" in (out / "reports" / "soft.csv").read_text()


def test_atomic_dir_replaces_a_folder_whole_and_cleans_a_killed_attempt(tmp_path):
    target = tmp_path / "seq"
    target.mkdir()
    (target / "old.csv").write_text("old")
    (tmp_path / ".seq.x1.tmp").mkdir()  # what a killed process leaves
    with atomic_dir(target) as new:
        (new / "new.csv").write_text("new")
        assert (target / "old.csv").exists()  # untouched until complete
    assert [p.name for p in tmp_path.iterdir()] == ["seq"]
    assert [p.name for p in target.iterdir()] == ["new.csv"]
    with pytest.raises(RuntimeError):
        with atomic_dir(target) as new:
            (new / "half.csv").write_text("half")
            raise RuntimeError
    assert [p.name for p in target.iterdir()] == ["new.csv"]
    assert [p.name for p in tmp_path.iterdir()] == ["seq"]


def test_run_sequence_names_the_known_sequences_for_an_unknown_one(experiment, capsys):
    assert main(["run-sequence", str(experiment.path), "soft/nope"]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert "no sequence 'soft/nope'" in err and "soft/cell1" in err and "Traceback" not in err


def test_progress_is_one_plain_line_per_sequence_when_not_on_a_terminal(experiment, tmp_path, capsys):
    out = tmp_path / "out"
    main(["run", str(experiment.path), "--out", str(out)])  # pytest's stderr is not a TTY
    err = capsys.readouterr().err
    assert "[1/1] soft/cell1: failed: " in err and "\r" not in err  # no bar redrawn in place
    main(["run", str(experiment.path), "--out", str(out), "-q"])
    assert "[1/1]" not in capsys.readouterr().err


def test_fingerprint_of_a_stack_changes_when_its_channels_are_swapped(tmp_path):
    from pipeline import synth

    root = synth.write_experiment(
        tmp_path / "e", seed=1, preset="tiny", conditions={"5kPa": 5.0}, n_frames=2, layout="ome-tiff"
    )
    base = fingerprint(load_experiment(root).sequences[0], Settings())
    toml = root / "experiment.toml"
    toml.write_text(toml.read_text().replace('actin = "FITC"\nbeads = "DAPI"', 'actin = "DAPI"\nbeads = "FITC"'))
    # same files, same acquisition values: only the [channels] table says the analysis would differ
    assert changes(base, fingerprint(load_experiment(root).sequences[0], Settings())) == ["channels changed"]
