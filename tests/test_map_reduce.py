"""An experiment as map and reduce, on the sample data, as users run it.

`pipeline run`, `pipeline run-sequence` for every sequence then `pipeline
report`, and the Snakemake workflow must give the same report files byte for
byte; a killed run re-run analyses only what did not finish; the HTML report
loads in a real headless browser.

Every run here uses the fast preset on the first 4 frames (`OPTIONS`): what is
compared is how the work is scheduled, not the analysis, and the sample data
run this way in a fraction of the default preset's time. One uninterrupted
`pipeline run` (module fixture) is the reference of every comparison.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.cli import EXIT_OK, EXIT_SEQUENCE_FAILED, main
from pipeline.io import load_experiment

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "demo"
OPTIONS = ["--preset", "fast", "--set", "sequence.max_frames=4"]
SEQUENCES = [f"{s.condition}/{s.name}" for s in load_experiment(SAMPLE).sequences]


def report_files(out: Path) -> dict[str, bytes]:
    """The reduce's tables: every reports/<condition>.csv and summary.csv, as bytes."""
    files = sorted((out / "reports").glob("*.csv")) + [out / "summary.csv"]
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in files}


def leftovers(out: Path) -> list[Path]:
    """Temporary files and folders of the atomic writers (hidden, ``.tmp`` or ``.old``)."""
    return [p for p in out.rglob(".*") if p.name.endswith((".tmp", ".old"))]


def child_env() -> dict[str, str]:
    """Environment of a child process that imports this checkout's package."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference") / "out"
    assert main(["run", str(SAMPLE), "--out", str(out), "-q", *OPTIONS]) == EXIT_OK
    return out


def test_reference_run_reports_every_sequence(reference):
    files = report_files(reference)
    assert sorted(files) == ["reports/28kPa.csv", "reports/5kPa.csv", "reports/8kPa.csv", "summary.csv"]
    rows = [json.loads(p.read_text()) for p in sorted(reference.glob("sequences/*/*/row.json"))]
    assert sorted(f"{r['condition']}/{r['sequence']}" for r in rows) == sorted(SEQUENCES)
    assert all(r["status"] == "ok" for r in rows)
    # wall time is in run.json, not in the reports (a report must not change with the machine's load)
    assert b"seconds" not in files["reports/5kPa.csv"].splitlines()[0]
    run = json.loads((reference / "run.json").read_text())
    assert all(s["seconds"] > 0 for s in run["sequences"])


def test_run_sequence_for_each_then_report_equals_run(reference, tmp_path):
    out = tmp_path / "out"
    for ref in SEQUENCES:
        assert main(["run-sequence", str(SAMPLE), ref, "--out", str(out), *OPTIONS]) == EXIT_OK
    assert main(["report", str(SAMPLE), "--out", str(out), *OPTIONS]) == EXIT_OK
    assert report_files(out) == report_files(reference)


def test_report_lists_sequences_not_yet_analysed(reference, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    for condition in ("8kPa", "28kPa"):  # as if only 5kPa had been analysed
        shutil.rmtree(out / "sequences" / condition)
    assert main(["report", str(SAMPLE), "--out", str(out), *OPTIONS]) == EXIT_SEQUENCE_FAILED
    assert report_files(out)["reports/5kPa.csv"] == report_files(reference)["reports/5kPa.csv"]
    for condition in ("8kPa", "28kPa"):
        text = (out / "reports" / f"{condition}.csv").read_text()
        assert "seq01,missing: not analysed" in text
    # the same row under other settings is stale, not silently reported
    assert main(["report", str(SAMPLE), "--out", str(out), "--preset", "fast"]) == EXIT_SEQUENCE_FAILED
    assert "seq01,stale: " in (out / "reports" / "5kPa.csv").read_text()


@pytest.mark.skipif(
    importlib.util.find_spec("snakemake") is None,
    reason="Snakemake is not installed: pip install -e '.[workflow]' (.ci/run installs it)",
)
def test_snakemake_workflow_equals_run(reference, tmp_path):
    """Two cores, started from an unrelated folder with --directory: relative paths are the workdir's."""
    work = tmp_path / "work"
    work.mkdir()
    shutil.copytree(SAMPLE, work / "demo")
    sets = "[" + ",".join(OPTIONS[3::2]) + "]"
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "-s",
        str(ROOT / "workflows" / "Snakefile"),
        "--cores",
        "2",
        "--directory",
        str(work),
        "--config",
        "experiment=demo",
        "out=results",
        f"preset={OPTIONS[1]}",
        f"set={sets}",
    ]
    done = subprocess.run(cmd, cwd=tmp_path, env=child_env(), capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr[-3000:]
    assert report_files(work / "results") == report_files(reference)
    assert (work / "results" / "report.html").exists()


def _wait_for(path: Path, proc: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        assert proc.poll() is None, "the run ended before its first sequence was written"
        assert time.monotonic() < deadline, f"{path} not written within {timeout_s} s"
        time.sleep(0.05)


def test_a_killed_run_rerun_analyses_only_the_rest(reference, tmp_path, capsys):
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipeline", "run", str(SAMPLE), "--out", str(out), "-q", *OPTIONS],
        env=child_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    first = out / "sequences" / SEQUENCES[0] / "row.json"
    try:
        _wait_for(first, proc, timeout_s=900)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finished = sorted(out.glob("sequences/*/*/row.json"))
    assert first in finished and len(finished) < len(SEQUENCES)
    kept = {p: p.stat().st_mtime_ns for p in finished}
    # the sequence being analysed when the run was killed left no visible folder, only hidden leftovers
    visible = sorted(p for p in out.glob("sequences/*/*") if not p.name.startswith("."))
    assert visible == sorted(p.parent for p in finished)

    capsys.readouterr()
    assert main(["run", str(SAMPLE), "--out", str(out), "-q", *OPTIONS]) == EXIT_OK
    assert f"{len(finished)} sequence(s) unchanged since their last analysis" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # not written again
    assert report_files(out) == report_files(reference)
    assert not leftovers(out), "leftovers of the killed run remain"


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def browse(url: str) -> dict:
    """Load a page in headless chromium: console errors, failed requests and the state of every image."""
    from playwright.sync_api import sync_playwright

    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=_chromium(), args=["--no-sandbox"])
        try:
            page = browser.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
            page.goto(url, wait_until="load")
            images = page.evaluate(
                "Array.from(document.images, i => [i.getAttribute('src'), i.complete && i.naturalWidth > 0])"
            )
            links = page.evaluate("Array.from(document.links, a => a.getAttribute('href'))")
            rows = page.evaluate(
                "Array.from(document.querySelectorAll('tr[data-sequence]'), "
                "r => [r.dataset.sequence, r.dataset.status])"
            )
        finally:
            browser.close()
    return {"errors": errors, "images": images, "links": links, "rows": rows}


@pytest.mark.skipif(
    importlib.util.find_spec("playwright") is None or _chromium() is None,
    reason="no headless browser: needs the playwright package and Debian's chromium "
    "(apt-get install chromium; .ci/run installs both)",
)
def test_html_report_loads_in_headless_chromium(reference):
    page = browse((reference / "report.html").as_uri())
    assert page["errors"] == []
    assert page["images"] and all(ok for _, ok in page["images"]), page["images"]
    # overview figure and three QC thumbnails per sequence
    assert len(page["images"]) == 1 + 3 * len(SEQUENCES)
    assert sorted(page["rows"]) == sorted([s, "ok"] for s in SEQUENCES)
    for href in page["links"]:
        assert not href.startswith(("http:", "https:", "//")), href  # nothing from the network
        if not href.startswith("#"):
            assert (reference / href).is_file(), href  # every full-size figure opens
