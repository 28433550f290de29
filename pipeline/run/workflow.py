"""What the Snakemake workflow (``workflows/Snakefile``) asks of the package.

The Snakefile only declares rules; reading its configuration, listing the
sequences of each experiment and sizing each job live here, where they are
tested without Snakemake.
"""

from __future__ import annotations

import math
import os
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from ..errors import InputError
from ..io import ACTIN, SequenceInfo, load_experiment, prepare_output_dir
from .resume import sequence_files

#: Peak memory of one sequence against its size, fitted to the scaling benchmark (workflows/benchmark/scaling.csv,
#: 2026-12-15 22:14-22:58, code 85f512d: peak RSS of `pipeline run` 0.39 GB at 256^2 x 15 frames to 1.49 GB at
#: 2048^2 x 15, balanced preset; residuals of the line <= 9 MB): 388 MB of fixed cost (imports, numba, figures)
#: plus 18.1 MB per million pixel-frames (~18 bytes per pixel-frame: the stacks and their copies).
BASE_MB, MB_PER_MPIXEL_FRAME = 388.0, 18.1
#: CPU time in the same benchmark (a job has its core to itself): 17 s of fixed cost plus 4.1 s per million
#: pixel-frames (residuals <= 3 s).
BASE_S, S_PER_MPIXEL_FRAME = 17.0, 4.1
#: Memory requested: the measured peak times this (other presets and other data were not measured:
#: the line is the balanced preset's on synthetic scenes).
MARGIN = 1.5
#: Time requested: the measured time times this (a slower or busier node: 3x was seen on a shared machine).
RUNTIME_MARGIN = 4.0


@dataclass(frozen=True)
class Planned:
    """One experiment of a workflow invocation."""

    experiment: str
    out: str
    sequences: tuple[SequenceInfo, ...]
    conditions: tuple[str, ...]

    def row_file(self, info: SequenceInfo) -> str:
        return f"{self.out}/sequences/{info.condition}/{info.name}/row.json"


def plan(config: Mapping[str, Any]) -> list[Planned]:
    """The experiments named by a workflow's config, with their output folders.

    Accepted keys: ``experiment`` (one folder) or ``experiments`` (a list of
    folders, or of ``{experiment: ..., out: ...}`` tables); ``out``: the output
    folder of a single experiment, or with several the parent folder of one
    sub-folder per experiment (named after it). Without ``out`` each
    experiment writes to ``EXPERIMENT/results``.

    Raises
    ------
    InputError
        No experiment named, an invalid experiment, or two experiments
        that would write to the same folder.
    """
    entries = config.get("experiments")
    if entries is None:
        if "experiment" not in config:
            raise InputError("workflow config: give experiment=EXP (and out=DIR), or experiments=[EXP1, EXP2, ...]")
        entries = [{"experiment": config["experiment"], "out": config.get("out")}]
    else:
        if isinstance(entries, str):
            entries = [entries]
        parent = config.get("out")
        entries = [
            e
            if isinstance(e, Mapping)
            else {"experiment": e, "out": None if parent is None else f"{parent}/{Path(str(e)).name}"}
            for e in entries
        ]
    planned, seen = [], {}
    for entry in entries:
        exp = str(entry["experiment"]).rstrip("/")
        experiment = load_experiment(exp)
        out = os.path.normpath(str(entry.get("out") or f"{exp}/results"))
        if out in seen:
            raise InputError(f"workflow config: {exp} and {seen[out]} would both write to {out}")
        seen[out] = exp
        planned.append(Planned(exp, out, experiment.sequences, experiment.conditions))
    return planned


def command(config: Mapping[str, Any]) -> str:
    """The command that runs the package (``config['pipeline']``, or this Python with ``-m pipeline``)."""
    return str(config.get("pipeline") or f"{shlex.quote(sys.executable)} -m pipeline")


def options(config: Mapping[str, Any]) -> str:
    """``--preset`` and ``--set`` options from the config, quoted for the shell."""
    sets = config.get("set", [])
    sets = [sets] if isinstance(sets, str) else list(sets)
    parts = ["--preset", str(config.get("preset", "balanced"))]
    for item in sets:
        parts += ["--set", str(item)]
    return " ".join(shlex.quote(p) for p in parts)


def sequence_options(config: Mapping[str, Any]) -> str:
    """:func:`options` and, with ``force`` in the config, ``--force`` (run-sequence only)."""
    return options(config) + (" --force" if config.get("force") else "")


def prepare_output(planned: Planned, force: bool = False) -> None:
    """Refuse or mark an experiment's output folder before any job (:func:`pipeline.io.prepare_output_dir`)."""
    prepare_output_dir(planned.out, force=force)


def input_files(info: SequenceInfo) -> list[str]:
    """Every file a sequence's analysis depends on (:func:`~pipeline.run.resume.sequence_files`)."""
    return [str(p) for p in sequence_files(info)]


def pixel_frames(info: SequenceInfo) -> float:
    """Pixels times frames of the actin stack, from its header (or, failing that, from the file sizes)."""
    try:
        import tifffile

        with tifffile.TiffFile(info.path / ACTIN) as tif:
            return float(math.prod(tif.series[0].shape))
    except Exception:  # another format or an unreadable file: the run will say which; size the job anyway
        # two 16-bit stacks take 4 bytes per pixel-frame; assume 2 to err on the large side
        return sum(Path(f).stat().st_size for f in input_files(info)) / 2.0


def memory_mb(info: SequenceInfo, attempt: int = 1) -> int:
    """Memory to request for one sequence (MB); doubled on each retry of a job that ran out."""
    return int(math.ceil(MARGIN * (BASE_MB + MB_PER_MPIXEL_FRAME * pixel_frames(info) / 1e6) * 2 ** (attempt - 1)))


def runtime_min(info: SequenceInfo, attempt: int = 1) -> int:
    """Wall time to request for one sequence (minutes, at least 10)."""
    seconds = RUNTIME_MARGIN * (BASE_S + S_PER_MPIXEL_FRAME * pixel_frames(info) / 1e6) * 2 ** (attempt - 1)
    return max(10, int(math.ceil(seconds / 60)))
