"""The ``pipeline`` command: ``run``, ``run-sequence``, ``report``, ``check``, ``synth`` and ``predict``.

Exit codes of ``pipeline run``, ``run-sequence`` and ``report``: 0 every
sequence ok, 1 some sequence failed (or, for ``report``, is missing or stale),
2 the experiment itself (or the command line) is invalid, 130 interrupted.
``pipeline check``: 0 no problem found, 2 some problem (all of them are listed).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import tomllib
from pathlib import Path
from typing import Any, Sequence

from . import __version__, predict
from .config import PRESETS, apply_overrides, preset
from .errors import PipelineError
from .logs import configure as configure_logging

EXIT_OK, EXIT_SEQUENCE_FAILED, EXIT_INVALID = 0, 1, 2
#: Ctrl-C or SIGTERM (128 + SIGINT, as shells report it).
EXIT_INTERRUPTED = 130


def _parse_set(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``["piv.windows=[64,32]", ...]`` -> ``{"piv": {"windows": [64, 32]}}`` (values read as TOML)."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        stage, dot, name = key.strip().partition(".")
        if not sep or not dot or not name:
            raise PipelineError(f'--set {item!r}: expected STAGE.KEY=VALUE, e.g. piv.method="farneback"')
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw  # a bare word is taken as a string
        out.setdefault(stage, {})[name] = value
    return out


def _load(args: argparse.Namespace):
    """The experiment, its settings and the output folder named on the command line."""
    from .io import load_experiment, prepare_output_dir

    experiment = load_experiment(args.experiment)
    settings = experiment.settings(preset(args.preset))
    settings = apply_overrides(settings, _parse_set(args.set), where="--set")
    if getattr(args, "no_figures", False):
        settings = apply_overrides(settings, {"sequence": {"figures": False}}, where="--no-figures")
    out = Path(args.out) if args.out else experiment.path / "results"
    return experiment, settings, prepare_output_dir(out, force=getattr(args, "force", False))


class _Progress:
    """A bar over the sequences (with the running stage) on a terminal; plain log lines otherwise."""

    def __init__(self, total: int, quiet: bool) -> None:
        self.total, self.count, self.quiet = total, 0, quiet
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc="sequences", unit="seq")

    def stage(self, info, stage: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(f"{info.condition}/{info.name}: {stage}")

    def done(self, row: dict[str, Any]) -> None:
        self.count += 1
        what = "unchanged, kept" if row.get("reused") else f"{row['status']} in {row.get('seconds') or 0:.1f} s"
        if self.bar is not None:
            self.bar.update(1)
        elif not self.quiet:
            print(
                f"[{self.count}/{self.total}] {row['condition']}/{row['sequence']}: {what}", file=sys.stderr, flush=True
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _cmd_run(args: argparse.Namespace) -> int:
    from .run import run_experiment

    try:
        experiment, settings, out_dir = _load(args)
    except PipelineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    for condition in experiment.empty_conditions:
        print(f"warning: condition {condition} has no sequence", file=sys.stderr)
    jobs = args.jobs or 1
    progress = _Progress(len(experiment.sequences), args.quiet)
    try:
        rows = run_experiment(
            experiment,
            settings,
            out_dir,
            jobs=jobs,
            preset=args.preset,
            force=args.force,
            progress=progress.done,
            on_stage=progress.stage,
        )
    except KeyboardInterrupt:
        progress.close()
        print(
            f"interrupted: the {progress.count} finished sequence(s) are kept in {out_dir}; "
            "run the same command again to analyse the rest",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    progress.close()
    return _finish(rows, out_dir, experiment.empty_conditions)


def _finish(rows: list[dict[str, Any]], out_dir: Path, empty_conditions: tuple[str, ...]) -> int:
    failed = [r for r in rows if r["status"] != "ok"]
    for r in failed:
        print(f"{r['condition']}/{r['sequence']}: {r['status']}", file=sys.stderr)
    kept = sum(1 for r in rows if r.get("reused"))
    if kept:
        print(f"{kept} sequence(s) unchanged since their last analysis, not analysed again (--force to redo)")
    _print_summary(rows, empty_conditions)
    print(f"results in {out_dir} (open {out_dir / 'report.html'})")
    return EXIT_SEQUENCE_FAILED if failed else EXIT_OK


def _cmd_run_sequence(args: argparse.Namespace) -> int:
    from .run import find_sequence, run_sequence

    try:
        experiment, settings, out_dir = _load(args)
        info = find_sequence(experiment, args.sequence)
    except (PipelineError, KeyError) as exc:
        print(f"error: {exc.args[0] if isinstance(exc, KeyError) else exc}", file=sys.stderr)
        return EXIT_INVALID
    try:
        row = run_sequence(info, settings, out_dir, force=args.force)
    except KeyboardInterrupt:
        print(f"interrupted: {args.sequence} not analysed, its previous results (if any) kept", file=sys.stderr)
        return EXIT_INTERRUPTED
    what = "unchanged since its last analysis, kept" if row["reused"] else row["status"]
    print(f"{info.condition}/{info.name}: {what}")
    if row.get("traceback"):
        print(row["traceback"], file=sys.stderr)
    return EXIT_OK if row["status"] == "ok" else EXIT_SEQUENCE_FAILED


def _cmd_report(args: argparse.Namespace) -> int:
    from .run import report_experiment

    try:
        experiment, settings, out_dir = _load(args)
    except PipelineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    rows = report_experiment(experiment, settings, out_dir, preset=args.preset)
    return _finish(rows, out_dir, experiment.empty_conditions)


def _cmd_check(args: argparse.Namespace) -> int:
    from .io import check_experiment

    try:
        base = apply_overrides(preset(args.preset), _parse_set(args.set), where="--set")
    except PipelineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    experiment, problems, warnings = check_experiment(args.experiment, base)
    for message in warnings:
        print(f"warning: {message}")
    for message in problems:
        print(f"error: {message}")
    n = len(experiment.sequences) if experiment else 0
    print(f"{args.experiment}: {n} sequence(s) checked, {len(problems)} problem(s), {len(warnings)} warning(s)")
    return EXIT_INVALID if problems else EXIT_OK


def _print_summary(rows: list[dict[str, Any]], empty_conditions: tuple[str, ...]) -> None:
    from .run import summarise

    table = summarise(rows, empty_conditions)
    print(f"{'condition':<16}{'E (kPa)':>9}{'n ok':>6}{'median xi (Pa s/m)':>21}{'IQR xi':>24}")
    for _, r in table.iterrows():
        iqr = f"{r['xi_pa_s_per_m_q1']:.3g} - {r['xi_pa_s_per_m_q3']:.3g}" if r["n_ok"] else "-"
        med = f"{r['xi_pa_s_per_m_median']:.3g}" if r["n_ok"] else "-"
        print(f"{r['condition']:<16}{r['young_modulus_kpa']:>9.3g}{r['n_ok']:>3}/{r['n']:<2}{med:>21}{iqr:>24}")


def _cmd_synth(args: argparse.Namespace) -> int:
    from . import synth

    try:
        knobs = _synth_knobs(args.set)
        path = synth.write_experiment(
            Path(args.out),
            seed=args.seed,
            preset=args.preset,
            force=args.force,
            layout=args.format,
            interleaved=args.interleaved,
            **knobs,
        )
    except PipelineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    print(f"synthetic experiment in {path} (ground truth beside it)")
    return EXIT_OK


def _synth_knobs(items: Sequence[str]) -> dict[str, Any]:
    # KEY=VALUE scene knobs; VALUE is JSON (numbers, lists) or else a string
    import json

    from .errors import InputError

    knobs: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--set expects KEY=VALUE, not '{item}'")
        try:
            knobs[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            knobs[key.strip()] = value
    return knobs


def synth_presets():
    from .synth import PRESETS as SYNTH_PRESETS

    return SYNTH_PRESETS


def synth_layouts():
    from .synth import LAYOUTS

    return LAYOUTS


def _experiment_arguments(parser: argparse.ArgumentParser, positional: bool = True) -> None:
    """Options shared by run, run-sequence and report (they must agree for a resume to be recognised)."""
    if positional:
        parser.add_argument("experiment", help="experiment folder (with experiment.toml)")
    parser.add_argument("--out", help="output folder (default: EXPERIMENT/results)")
    parser.add_argument("--preset", default="balanced", choices=list(PRESETS), help="speed/accuracy preset")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="STAGE.KEY=VALUE",
        help="override one setting, e.g. --set piv.method=farneback (repeatable)",
    )
    parser.add_argument(
        "--no-figures",
        action="store_true",
        help="no QC figures per sequence (tables and reports only; as --set sequence.figures=false)",
    )


def _synth_parser(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    syn = sub.add_parser("synth", parents=[common], help="write a synthetic experiment with known xi (truth beside it)")
    syn.add_argument("out", help="folder to create")
    syn.add_argument("--seed", type=int, default=0)
    syn.add_argument(
        "--preset", default="default", choices=list(synth_presets()), help="scene preset (see docs/synthetic.md)"
    )
    syn.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="fix one scene parameter for every sequence, e.g. --set hot_pixel_fraction=0.001 "
        "(repeatable; names in docs/synthetic.md)",
    )
    syn.add_argument(
        "--force", action="store_true", help="write into an existing non-empty folder that pipeline did not make"
    )
    syn.add_argument(
        "--format",
        default="separate",
        choices=list(synth_layouts()),
        help="image layout: separate single-channel TIFFs, OME-TIFF or ImageJ hyperstacks "
        "(see the README's input contract)",
    )
    syn.add_argument(
        "--interleaved",
        action="store_true",
        help="with --format ome-tiff|imagej: the two channels alternate in time in the stack",
    )
    syn.set_defaults(func=_cmd_synth)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pipeline", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log messages (-vv: debug)")
    # -v is also accepted after the subcommand (SUPPRESS: absent there, the top-level count stays)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "-v", "--verbose", action="count", default=argparse.SUPPRESS, help="more log messages (-vv: debug)"
    )
    sub = parser.add_subparsers(dest="command", required=True)

    force_help = (
        "analyse again even the sequences that did not change, and write into a non-empty --out "
        "folder that pipeline did not make"
    )
    run = sub.add_parser(
        "run", parents=[common], help="analyse every sequence of an experiment folder, then write the reports"
    )
    _experiment_arguments(run)
    run.add_argument("--jobs", type=int, default=1, help="sequences analysed in parallel (default 1)")
    run.add_argument("--force", action="store_true", help=force_help)
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar or progress lines")
    run.set_defaults(func=_cmd_run)

    one = sub.add_parser(
        "run-sequence", parents=[common], help="analyse one sequence (a unit of work for a workflow engine)"
    )
    one.add_argument("experiment", help="experiment folder (with experiment.toml)")
    one.add_argument("sequence", help="CONDITION/SEQUENCE, e.g. 5kPa/seq01")
    _experiment_arguments(one, positional=False)
    one.add_argument("--force", action="store_true", help=force_help)
    one.set_defaults(func=_cmd_run_sequence)

    rep = sub.add_parser(
        "report", parents=[common], help="write reports, summary, run.json and report.html from the sequences done"
    )
    _experiment_arguments(rep)
    rep.set_defaults(func=_cmd_report)

    chk = sub.add_parser(
        "check",
        parents=[common],
        help="validate every input of an experiment (files, shapes, metadata, settings), no analysis",
    )
    chk.add_argument("experiment", help="experiment folder (with experiment.toml)")
    chk.add_argument("--preset", default="balanced", choices=list(PRESETS), help="preset the settings go over")
    chk.add_argument("--set", action="append", default=[], metavar="STAGE.KEY=VALUE", help="as for run")
    chk.set_defaults(func=_cmd_check)

    _synth_parser(sub, common)

    pre = sub.add_parser(
        "predict", parents=[common], help="crawling speed and profiles of a motile cell (traveling waves)"
    )
    predict.add_arguments(pre)
    pre.set_defaults(func=predict.main)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    if args.command == "run" and args.jobs is not None and args.jobs < 1:
        parser.error("--jobs must be at least 1")
    if args.command == "run" and args.jobs > (os.cpu_count() or 1):
        logging.getLogger(__name__).warning("--jobs %d exceeds the %d cores", args.jobs, os.cpu_count())
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a scheduler's stop: clean up as for Ctrl-C
    try:
        return args.func(args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


if __name__ == "__main__":
    sys.exit(main())
