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
