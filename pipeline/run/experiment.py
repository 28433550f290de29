"""An experiment as map and reduce.

- map: one unit of work per sequence (:func:`~pipeline.run.resume.run_sequence`,
  the ``pipeline run-sequence`` command), each writing its own folder and
  report row, so that any engine can schedule them;
- reduce: :func:`report_experiment` (``pipeline report``) builds
  ``reports/<condition>.csv``, ``summary.csv``, ``run.json`` and
  ``report.html`` from the rows present. A sequence without a row is listed
  as missing, one whose inputs or settings changed since as stale: none is
  dropped.

:func:`run_experiment` (``pipeline run``) is both in one process.
"""

from __future__ import annotations

import functools
import logging
import platform
import re
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

from .. import __version__
from ..config import Settings
from ..io import Experiment, SequenceInfo, write_json
from ..report.tables import write_tables
from . import executors
from .resume import changes, fingerprint, read_row, run_sequence
from .sequence import REPORT_COLUMNS, sequence_dir

log = logging.getLogger(__name__)


def dependencies() -> list[str]:
    """Names of the package's run-time dependencies, from its metadata (pyproject.toml)."""
    try:
        requires = metadata.requires("pipeline") or []
    except metadata.PackageNotFoundError:  # run from a checkout that is not installed
        return []
    # "name[extra]>=1; marker": the name; the optional extras' requirements are not run-time ones
    return [re.match(r"[A-Za-z0-9._-]+", r).group(0) for r in requires if "extra ==" not in r.replace("'", '"')]


def _versions() -> dict[str, str]:
    versions = {"pipeline": __version__, "python": platform.python_version()}
    for name in dependencies():
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def find_sequence(experiment: Experiment, ref: str) -> SequenceInfo:
    """The sequence ``CONDITION/SEQUENCE`` of an experiment.

    Raises
    ------
    KeyError
        With the known sequences in the message.
    """
    for info in experiment.sequences:
        if f"{info.condition}/{info.name}" == ref.strip("/"):
            return info
    known = ", ".join(f"{s.condition}/{s.name}" for s in experiment.sequences)
    raise KeyError(f"{experiment.path}: no sequence {ref!r} (known: {known})")


def collect_rows(
    experiment: Experiment, settings: Settings, out_dir: Path, digests: dict[tuple[str, str], str] | None = None
) -> list[dict[str, Any]]:
    """The report row of every sequence of the experiment, in the experiment's order.

    Parameters
    ----------
    digests : dict, optional
        Current fingerprint digest per (condition, sequence), when the caller
        has just computed them; otherwise the inputs are hashed again.

    Returns
    -------
    list of dict
        Stored rows; ``missing: ...`` for a sequence without one and
        ``stale: ...`` (numbers dropped) for one analysed with other inputs,
        settings or package version than the current ones.
    """
    rows = []
    for info in experiment.sequences:
        key = (info.condition, info.name)
        base = {
            "condition": info.condition,
            "sequence": info.name,
            "young_modulus_kpa": info.declared["young_modulus_kpa"][0],
            "track_width_um": info.declared["track_width_um"][0],
            "seconds": None,
            "timings": {},
        }
        row = read_row(sequence_dir(out_dir, info))
        if row is None:
            rows.append({**base, "status": f"missing: not analysed (no {sequence_dir(out_dir, info)}/row.json)"})
            continue
        if digests is not None and key in digests:
            why = [] if (row.get("inputs") or {}).get("digest") == digests[key] else ["inputs changed"]
        else:
            why = changes(row.get("inputs"), fingerprint(info, settings))
        if why:
            rows.append(
                {
                    **base,
                    "status": f"stale: analysed with other inputs or settings ({', '.join(why)}); analyse it again",
                    "analysed_at": row.get("analysed_at"),
                }
            )
            continue
        rows.append(row)
    return rows


def report_experiment(
    experiment: Experiment,
    settings: Settings,
    out_dir: Path,
    *,
    preset: str = "balanced",
    jobs: int | None = None,
    started: str | None = None,
    digests: dict[tuple[str, str], str] | None = None,
) -> list[dict[str, Any]]:
    """The reduce: reports, summary, run.json and report.html from the rows present.

    Returns
    -------
    list of dict
        The rows reported, one per sequence of the experiment.
    """
    from ..report.html import write_report

    rows = collect_rows(experiment, settings, out_dir, digests)
    write_tables(rows, experiment.conditions, REPORT_COLUMNS, out_dir, experiment.empty_conditions)
    run = {
        "experiment": str(experiment.path.resolve()),
        "started": started or _now(),
        "finished": _now(),
        "preset": preset,
        "jobs": jobs,
        "versions": _versions(),
        "settings": settings.to_dict(),
        "sequences": [
            {
                "condition": r["condition"],
                "sequence": r["sequence"],
                "status": r["status"],
                "seconds": r.get("seconds"),
                "timings": r.get("timings", {}),
                "analysed_at": r.get("analysed_at"),
                "warnings": r.get("warnings", ""),
                **({"acquisition": r["acquisition"]} if "acquisition" in r else {}),
                **({"sampling": r["sampling"]} if "sampling" in r else {}),
                **({"traceback": r["traceback"]} if "traceback" in r else {}),
            }
            for r in rows
        ],
    }
    write_json(run, out_dir / "run.json")
    write_report(rows, run, out_dir, experiment.empty_conditions)
    return rows


def run_experiment(
    experiment: Experiment,
    settings: Settings,
    out_dir: Path,
    *,
    jobs: int = 1,
    preset: str = "balanced",
    force: bool = False,
    progress: Callable[[dict[str, Any]], Any] | None = None,
    on_stage: Callable[[SequenceInfo, str], Any] | None = None,
) -> list[dict[str, Any]]:
    """Analyse every sequence that needs it, then write the reports (map, then reduce).

    Parameters
    ----------
    experiment : Experiment
        A validated experiment (:func:`pipeline.io.load_experiment`).
    settings : Settings
        Stage settings (preset and overrides already applied).
    out_dir : Path
        Where ``reports/``, ``sequences/``, ``summary.csv``, ``run.json`` and
        ``report.html`` go.
    jobs : int
        Sequences analysed in parallel (processes).
    preset : str
        Name recorded in ``run.json``.
    force : bool
        Analyse every sequence, even those whose last analysis is current.
    progress : callable, optional
        Called with each sequence's row as it finishes (``reused`` tells a
        kept row).
    on_stage : callable, optional
        Called with (sequence, stage name) as each stage starts; only with
        ``jobs=1`` (workers do not report their stages).

    Returns
    -------
    list of dict
        The report rows, one per sequence, in the experiment's order; each has
        ``reused``.

    Notes
    -----
    On an interrupt (KeyboardInterrupt) the reports are written from the
    sequences finished so far (the others listed as missing) and the
    interrupt is raised again; running the same command again analyses only
    the rest.
    """
    started = _now()
    done: dict[tuple[str, str], dict[str, Any]] = {}

    def finished(row: dict[str, Any]) -> None:
        done[(row["condition"], row["sequence"])] = row
        if row.get("traceback"):
            log.error("%s/%s: %s\n%s", row["condition"], row["sequence"], row["status"], row["traceback"])
        if progress:
            progress(row)

    unit = functools.partial(_unit, settings=settings, out_dir=out_dir, force=force)
    try:
        if jobs > 1 and len(experiment.sequences) > 1:
            executors.processes(unit, experiment.sequences, finished, jobs=jobs)
        else:

            def staged(info: SequenceInfo) -> dict[str, Any]:
                stage = functools.partial(on_stage, info) if on_stage else None
                return _unit(info, settings=settings, out_dir=out_dir, force=force, on_stage=stage)

            executors.serial(staged, experiment.sequences, finished)
    finally:
        digests = {k: r["inputs"]["digest"] for k, r in done.items() if r.get("inputs")}
        rows = report_experiment(
            experiment, settings, out_dir, preset=preset, jobs=jobs, started=started, digests=digests
        )
    return [{**r, "reused": done.get((r["condition"], r["sequence"]), {}).get("reused", False)} for r in rows]


def _unit(
    info: SequenceInfo, *, settings: Settings, out_dir: Path, force: bool, on_stage: Callable[[str], Any] | None = None
) -> dict[str, Any]:
    return run_sequence(info, settings, out_dir, force=force, on_stage=on_stage)
