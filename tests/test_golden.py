"""Golden outputs: `pipeline run` must give the same reports as when the golden files were made.

A safety net for refactoring (issue 18): two small runs are pinned,

- ``demo``: the committed ``sample_data/demo`` with the default preset
  (balanced: multi-pass OpenPIV, Gaussian bead refinement), as the README's
  quick start runs it;
- ``synthetic``: a tiny experiment written by :mod:`pipeline.synth` inside
  the test (fixed seed, one condition, 4 frames) run with the ``fast`` preset
  (OpenCV Farneback flow, 3 Gauss-Newton steps), so both flow backends are
  pinned.

Each run goes to a temporary folder (the sample folder is only read). The
comparison covers every column of ``reports/<condition>.csv`` and of
``summary.csv`` (numbers within a tight relative tolerance, everything else
exactly, except the wall-clock ``seconds``) and the structure of ``run.json``
(its keys, the sequence records' keys, the stage names of the timings and
the settings sections; the recorded settings must equal the preset's).

Regenerating the golden files
-----------------------------
Only for a change that is *meant* to move results (PLAN.md: in a commit of its
own that says which change moved them, by how much, and that the error
against the truth did not grow)::

    python tests/test_golden.py --regenerate          # or
    PIPELINE_REGENERATE_GOLDEN=1 python -m pytest -q tests/test_golden.py

then review ``git diff tests/golden/``. Never loosen the tolerance instead.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).resolve().parent / "golden"
REGENERATE = os.environ.get("PIPELINE_REGENERATE_GOLDEN", "") not in ("", "0")

#: Relative tolerance of every numeric report value. The run is deterministic
#: on one machine (two runs agree bit for bit); another BLAS/FFT build may
#: differ in the last digits (~1e-16), which the iterative fits (Gauss-Newton
#: beads, multi-pass PIV, bootstrap) can amplify by their conditioning (up to
#: ~1e6 here), hence 1e-8 relative rather than exact equality. Any real
#: change of a stage (one bead more or less, a moved window) shifts xi, v1
#: or L by 1e-4 or more, far outside it.
RTOL = 1e-8
#: Absolute floor for values that are zero up to rounding (a cell speed or
#: drift that vanishes): 1e-12 in the column's own units (um/s, px, Pa s/m...)
#: is far below any resolvable quantity.
ATOL = 1e-12
#: Columns not compared: wall-clock time.
UNPINNED = {"seconds"}

#: The pinned runs: (experiment factory name, `pipeline run` preset).
CASES = {"demo": "balanced", "synthetic": "fast"}


def _synthetic_experiment(folder: Path) -> Path:
    from pipeline import synth

    # one condition, 4 frames of 128 x 224 px: a few seconds per stage
    return synth.write_experiment(folder / "exp", seed=11, preset="tiny", conditions={"5kPa": 5.0})


def _experiment(case: str, tmp: Path) -> Path:
    return ROOT / "sample_data" / "demo" if case == "demo" else _synthetic_experiment(tmp)


def _input_fingerprint(exp: Path) -> str:
    """sha256 of the decoded input images: tells a changed generator from a changed pipeline."""
    import tifffile

    digest = hashlib.sha256()
    for path in sorted(exp.rglob("*.tif")):
        digest.update(str(path.relative_to(exp)).encode())
        digest.update(np.ascontiguousarray(tifffile.imread(path)).tobytes())
    return digest.hexdigest()


def _csv_records(path: Path) -> list[dict]:
    """Rows of a CSV as plain Python values (floats at full precision, NaN as None)."""
    table = pd.read_csv(path)
    table = table.drop(columns=[c for c in UNPINNED if c in table])
    rows = []
    for rec in table.to_dict(orient="records"):
        rows.append(
            {
                k: (None if isinstance(v, float) and math.isnan(v) else v.item() if isinstance(v, np.generic) else v)
                for k, v in rec.items()
            }
        )
    return rows


def _run_structure(run: dict) -> dict:
    return {
        "keys": sorted(run),
        "sequence_keys": sorted({k for s in run["sequences"] for k in s}),
        "timing_stages": sorted({k for s in run["sequences"] for k in s.get("timings", {})}),
        "settings_sections": sorted(run["settings"]),
    }


def run_case(case: str, tmp: Path) -> dict:
    """Run `pipeline run` on a case into ``tmp`` and collect what is pinned."""
    from pipeline.cli import main

    exp = _experiment(case, tmp)
    out = tmp / "out"
    code = main(["run", str(exp), "--out", str(out), "--preset", CASES[case], "-q"])
    run = json.loads((out / "run.json").read_text())
    return {
        "exit_code": code,
        "preset": CASES[case],
        "input_sha256": _input_fingerprint(exp),
        "reports": {p.stem: _csv_records(p) for p in sorted((out / "reports").glob("*.csv"))},
        "summary": _csv_records(out / "summary.csv"),
        "run_json": _run_structure(run),
        "settings": run["settings"],
    }


def _golden_path(case: str) -> Path:
    return GOLDEN / f"{case}.json"


def write_golden(case: str, result: dict) -> None:
    GOLDEN.mkdir(exist_ok=True)
    pinned = {k: v for k, v in result.items() if k != "settings"}
    _golden_path(case).write_text(json.dumps(pinned, indent=1, sort_keys=True) + "\n")


def _same(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str) or a is None or b is None:
        return a == b
    if isinstance(a, int) and isinstance(b, int):
        return a == b  # counts (beads, points, frames) are exact
    return math.isclose(float(a), float(b), rel_tol=RTOL, abs_tol=ATOL)


def _table_differences(name: str, got: list[dict], want: list[dict]) -> list[str]:
    if len(got) != len(want):
        return [f"{name}: {len(got)} rows, golden {len(want)}"]
    out = []
    for i, (g, w) in enumerate(zip(got, want)):
        # a new column adds information and leaves the pinned ones as they were;
        # a pinned column that disappears is a change of the report
        if set(w) - set(g):
            out.append(f"{name} row {i}: columns {sorted(set(w) - set(g))} removed")
        for col in sorted(set(g) & set(w)):
            if not _same(g[col], w[col]):
                out.append(
                    f"{name} row {i} ({g.get('sequence', g.get('condition'))}) {col}: {g[col]!r}, golden {w[col]!r}"
                )
    return out


@pytest.fixture(scope="module", params=sorted(CASES))
def case_result(request, tmp_path_factory):
    case = request.param
    result = run_case(case, tmp_path_factory.mktemp(f"golden-{case}"))
    if REGENERATE:
        write_golden(case, result)
    return case, result


def _golden(case: str) -> dict:
    path = _golden_path(case)
    if not path.exists():
        pytest.fail(f"{path} missing: run `python tests/test_golden.py --regenerate`")
    return json.loads(path.read_text())


def _hint(case: str, result: dict, golden: dict) -> str:
    if result["input_sha256"] != golden["input_sha256"]:
        return (
            " (the input images differ from the golden run's: pipeline.synth or sample_data changed; "
            "if on purpose, regenerate, see this module's docstring)"
        )
    return " (same inputs: the pipeline's output changed)"


def test_reports_match_the_golden_run(case_result):
    case, result = case_result
    golden = _golden(case)
    assert result["exit_code"] == golden["exit_code"]
    assert sorted(result["reports"]) == sorted(golden["reports"]), "report files (conditions) changed"
    problems = []
    for condition, rows in golden["reports"].items():
        problems += _table_differences(f"reports/{condition}.csv", result["reports"][condition], rows)
    assert not problems, "\n".join(problems) + _hint(case, result, golden)


def test_summary_matches_the_golden_run(case_result):
    case, result = case_result
    golden = _golden(case)
    problems = _table_differences("summary.csv", result["summary"], golden["summary"])
    assert not problems, "\n".join(problems) + _hint(case, result, golden)


def test_run_json_keeps_its_structure_and_records_the_settings_used(case_result):
    from pipeline.config import preset

    case, result = case_result
    assert result["run_json"] == _golden(case)["run_json"]
    # the settings recorded are the complete settings of the preset (the
    # demo and the synthetic experiment carry no [settings] of their own)
    assert result["settings"] == json.loads(json.dumps(preset(result["preset"]).to_dict()))


def test_golden_runs_are_nontrivial():
    """The pinned runs analyse every sequence (a golden file of failures would pin little)."""
    for case in CASES:
        golden = _golden(case)
        rows = [r for rows in golden["reports"].values() for r in rows]
        assert rows and all(r["status"] == "ok" for r in rows), case
        assert all(r["n_beads"] >= 10 and r["xi_pa_s_per_m"] > 0 for r in rows), case


def test_the_comparison_catches_a_real_change_and_tolerates_rounding_and_new_columns():
    row = {"sequence": "seq01", "status": "ok", "n_beads": 98, "xi_pa_s_per_m": 1.059e10, "cell_speed_um_per_s": 0.0}
    assert not _table_differences("t", [row], [{**row, "xi_pa_s_per_m": 1.059e10 * (1 + 1e-14)}])
    assert not _table_differences("t", [row], [{**row, "cell_speed_um_per_s": 1e-17}])
    assert _table_differences("t", [row], [{**row, "xi_pa_s_per_m": 1.059e10 * (1 + 1e-6)}])
    assert _table_differences("t", [row], [{**row, "n_beads": 97}])
    assert _table_differences("t", [row], [{**row, "status": "failed: no cell"}])
    assert _table_differences("t", [{k: v for k, v in row.items() if k != "status"}], [row])  # column removed
    assert not _table_differences("t", [{**row, "warnings": ""}], [row])  # a new column leaves the pinned ones


if __name__ == "__main__":
    if sys.argv[1:] != ["--regenerate"]:
        sys.exit(f"usage: python {Path(__file__).name} --regenerate   (rewrites {GOLDEN}/*.json)")
    import subprocess

    # `python -m pytest` from the checkout's root, so that this checkout's
    # package (not an installed one) makes the golden files
    env = {**os.environ, "PIPELINE_REGENERATE_GOLDEN": "1"}
    sys.exit(
        subprocess.call(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(Path(__file__).relative_to(ROOT))],
            cwd=ROOT,
            env=env,
        )
    )
