"""Orchestration: one sequence in stage order, an experiment as map and reduce.

- :mod:`pipeline.run.sequence`: :func:`analyse_sequence` (every stage on the
  arrays of one sequence, no I/O) and :func:`process_sequence` (load, analyse,
  write that sequence's folder and report row atomically);
- :mod:`pipeline.run.resume`: :func:`run_sequence`, the unit of work of
  ``pipeline run-sequence``: skipped when nothing it depends on changed;
- :mod:`pipeline.run.experiment`: :func:`report_experiment` (the reduce,
  ``pipeline report``) and :func:`run_experiment` (map and reduce in one
  process, ``pipeline run``);
- :mod:`pipeline.run.executors`: serial and process-pool executors;
- :mod:`pipeline.run.workflow`: what the Snakemake workflow (workflows/Snakefile)
  asks of the package.
"""

from ..report.tables import summarise
from .experiment import _versions, collect_rows, dependencies, find_sequence, report_experiment, run_experiment  # noqa: F401 (_versions: tests)
from .resume import fingerprint, run_sequence
from .sequence import (
    REPORT_COLUMNS,
    ROW_FILE,
    CellMotion,
    SequenceAnalysis,
    Timer,
    analyse_sequence,
    beads_under_cell,
    cell_motion,
    process_sequence,
    sequence_dir,
    write_sequence_outputs,
)

__all__ = [
    "REPORT_COLUMNS",
    "ROW_FILE",
    "CellMotion",
    "SequenceAnalysis",
    "Timer",
    "analyse_sequence",
    "beads_under_cell",
    "cell_motion",
    "collect_rows",
    "dependencies",
    "find_sequence",
    "fingerprint",
    "process_sequence",
    "report_experiment",
    "run_experiment",
    "run_sequence",
    "sequence_dir",
    "summarise",
    "write_sequence_outputs",
]
