"""Version and dependencies come from one place, pyproject.toml (through the package metadata)."""

import re
import tomllib
from pathlib import Path

import pipeline
from pipeline.run import _versions, dependencies

PYPROJECT = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]


def test_the_version_is_the_one_in_pyproject():
    assert pipeline.__version__ == PYPROJECT["version"]


def test_run_json_records_every_declared_dependency_and_only_those():
    declared = [re.match(r"[A-Za-z0-9._-]+", r).group(0) for r in PYPROJECT["dependencies"]]
    assert dependencies() == declared
    versions = _versions()
    assert set(versions) == {"pipeline", "python", *declared}
    assert all(v != "not installed" for v in versions.values())


def _quick_start() -> list[str]:
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = readme.split("## Quick start", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    return [line.strip() for line in block.strip().splitlines()]


def test_the_quick_start_needs_only_python3_and_its_venv_module():
    # a stock Debian/Ubuntu has python3 but no `python`, and its pip refuses to install (PEP 668)
    lines = _quick_start()
    assert len(lines) == 2
    for line in lines:
        steps = [s.strip() for s in line.split("&&")]
        assert steps[0] == "python3 -m venv .venv", line
        assert all(s.startswith(".venv/bin/") for s in steps[1:]), line


def test_ci_runs_the_quick_starts_test_command():
    ci = (Path(__file__).resolve().parents[1] / ".ci" / "run").read_text()
    test_command = _quick_start()[1].split("&&")[-1].strip()
    assert "python3 -m venv .venv" in ci and f"\n{test_command}\n" in ci
