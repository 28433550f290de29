"""The Snakemake workflow's side in the package: its config, its jobs and their sizes.

The full workflow on the sample data is compared with `pipeline run` in
tests/test_map_reduce.py; here Snakemake only plans (a dry run).
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import make_experiment

from pipeline.errors import InputError
from pipeline.run import workflow as wf

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "demo"


def test_one_experiment_writes_where_told_or_beside_itself(tmp_path):
    (planned,) = wf.plan({"experiment": str(SAMPLE), "out": str(tmp_path / "out")})
    assert planned.out == str(tmp_path / "out") and len(planned.sequences) == 3
    (default,) = wf.plan({"experiment": str(SAMPLE)})
    assert default.out == str(SAMPLE / "results")


def test_several_experiments_get_one_folder_each_and_may_not_share_one(tmp_path):
    other = make_experiment(tmp_path / "other")
    plans = wf.plan({"experiments": [str(SAMPLE), str(other)], "out": "results"})
    assert [p.out for p in plans] == ["results/demo", "results/other"]
    explicit = wf.plan({"experiments": [{"experiment": str(other), "out": "a"}, {"experiment": str(SAMPLE)}]})
    assert [p.out for p in explicit] == ["a", str(SAMPLE / "results")]
    twin = make_experiment(tmp_path / "twin" / "other")
    with pytest.raises(InputError, match="would both write to results/other"):
        wf.plan({"experiments": [str(other), str(twin)], "out": "results"})
    with pytest.raises(InputError, match="experiment=EXP"):
        wf.plan({})


def test_options_are_passed_on_quoted():
    assert (
        wf.options({"preset": "fast", "set": ["piv.windows=[64, 32]"]}) == "--preset fast --set 'piv.windows=[64, 32]'"
    )
    assert wf.options({}) == "--preset balanced"


def test_memory_and_time_grow_with_the_stacks_and_double_on_a_retry(tmp_path):
    small = wf.plan({"experiment": str(make_experiment(tmp_path / "s", frames=3, shape=(32, 40)))})[0].sequences[0]
    large = wf.plan({"experiment": str(make_experiment(tmp_path / "l", frames=20, shape=(256, 256)))})[0].sequences[0]
    assert wf.pixel_frames(large) == 20 * 256 * 256
    # the fixed cost of the scaling benchmark with its margin, then the per-pixel cost
    assert wf.memory_mb(small) == pytest.approx(wf.MARGIN * wf.BASE_MB, rel=0.01)
    assert wf.memory_mb(large) == pytest.approx(wf.MARGIN * (wf.BASE_MB + wf.MB_PER_MPIXEL_FRAME * 1.31072), abs=1)
    assert wf.memory_mb(large, attempt=2) == pytest.approx(2 * wf.memory_mb(large), abs=1)
    assert wf.runtime_min(small) == 10 and wf.runtime_min(large, attempt=3) >= 10


@pytest.mark.skipif(
    importlib.util.find_spec("snakemake") is None,
    reason="Snakemake is not installed: pip install -e '.[workflow]' (.ci/run installs it)",
)
def test_snakemake_plans_one_job_per_sequence_and_one_report_per_experiment(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    shutil.copytree(SAMPLE, work / "demo")
    make_experiment(work / "small")
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "-s",
        str(ROOT / "workflows" / "Snakefile"),
        "--cores",
        "2",
        "--dry-run",
        "--printshellcmds",
        "--directory",
        str(work),
        "--config",
        "experiments=[demo,small]",
        "out=results",
        "preset=fast",
    ]
    done = subprocess.run(
        cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)}
    )
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.splitlines()
    jobs = sorted(line.split(" run-sequence ")[1].split(" --preset")[0] for line in lines if " run-sequence " in line)
    assert jobs == [
        "demo 28kPa/seq01 --out results/demo",
        "demo 5kPa/seq01 --out results/demo",
        "demo 8kPa/seq01 --out results/demo",
        "small soft/cell1 --out results/small",
    ]
    reports = sorted(line.split(" report ")[1].split(" --preset")[0] for line in lines if " report " in line)
    assert reports == ["demo --out results/demo", "small --out results/small"]


@pytest.mark.skipif(
    importlib.util.find_spec("snakemake_executor_plugin_slurm") is None,
    reason="the SLURM executor plugin is not installed: pip install -e '.[workflow]'",
)
def test_the_slurm_profile_is_valid_and_sizes_each_job(tmp_path):
    """A dry run with the cluster profile (no SLURM needed to plan): its keys parse, each job gets its memory."""
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "-s",
        str(ROOT / "workflows" / "Snakefile"),
        "--dry-run",
        "--profile",
        str(ROOT / "workflows" / "profiles" / "slurm"),
        "--config",
        f"experiment={SAMPLE}",
        f"out={tmp_path / 'out'}",
    ]
    done = subprocess.run(
        cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)}
    )
    assert done.returncode == 0, done.stderr[-3000:]
    expected = wf.memory_mb(wf.plan({"experiment": str(SAMPLE)})[0].sequences[0])  # all three are 160 x 256 x 10
    sized = [line for line in done.stdout.splitlines() if f"mem_mb={expected}," in line and "cpus_per_task=1" in line]
    assert len(sized) == 3, done.stdout[-3000:]
