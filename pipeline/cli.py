"""The ``pipeline`` command: ``run``, ``check``, ``synth`` and ``predict``.

Exit codes of ``pipeline run``: 0 every sequence ok, 1 some sequence failed,
2 the experiment itself (or the command line) is invalid. ``pipeline check``:
0 no problem found, 2 some problem (all of them are listed).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tomllib
from pathlib import Path
from typing import Any, Sequence

from . import __version__, predict
from .config import PRESETS, apply_overrides, preset
from .errors import PipelineError
from .logs import configure as configure_logging

EXIT_OK, EXIT_SEQUENCE_FAILED, EXIT_INVALID = 0, 1, 2


def _parse_set(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``["piv.windows=[64,32]", ...]`` -> ``{"piv": {"windows": [64, 32]}}`` (values read as TOML)."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        stage, dot, name = key.strip().partition(".")
        if not sep or not dot or not name:
            raise PipelineError(f"--set {item!r}: expected STAGE.KEY=VALUE, e.g. piv.method=\"farneback\"")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw  # a bare word is taken as a string
        out.setdefault(stage, {})[name] = value
    return out


def _cmd_run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .io import load_experiment, prepare_output_dir
    from .run import run_experiment

    try:
        experiment = load_experiment(args.experiment)
        settings = experiment.settings(preset(args.preset))
        settings = apply_overrides(settings, _parse_set(args.set), where="--set")
        out_dir = prepare_output_dir(Path(args.out) if args.out else experiment.path / "results", force=args.force)
    except PipelineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    for condition in experiment.empty_conditions:
        print(f"warning: condition {condition} has no sequence", file=sys.stderr)
    jobs = args.jobs or 1
    with tqdm(total=len(experiment.sequences), desc="sequences", unit="seq", disable=args.quiet) as bar:
        rows = run_experiment(experiment, settings, out_dir, jobs=jobs, preset=args.preset, progress=bar.update)
    failed = [r for r in rows if r["status"] != "ok"]
    for r in failed:
        print(f"{r['condition']}/{r['sequence']}: {r['status']}", file=sys.stderr)
    _print_summary(rows, experiment.empty_conditions)
    print(f"results in {out_dir}")
    return EXIT_SEQUENCE_FAILED if failed else EXIT_OK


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
        path = synth.write_experiment(Path(args.out), seed=args.seed, preset=args.preset, force=args.force,
                                      layout=args.format, interleaved=args.interleaved, **knobs)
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pipeline", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log messages (-vv: debug)")
    # -v is also accepted after the subcommand (SUPPRESS: absent there, the top-level count stays)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                        help="more log messages (-vv: debug)")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", parents=[common], help="analyse every sequence of an experiment folder")
    run.add_argument("experiment", help="experiment folder (with experiment.toml)")
    run.add_argument("--out", help="output folder (default: EXPERIMENT/results)")
    run.add_argument("--jobs", type=int, default=1, help="sequences analysed in parallel (default 1)")
    run.add_argument("--preset", default="balanced", choices=list(PRESETS), help="speed/accuracy preset")
    run.add_argument("--set", action="append", default=[], metavar="STAGE.KEY=VALUE",
                     help="override one setting, e.g. --set piv.method=farneback (repeatable)")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    run.add_argument("--force", action="store_true",
                     help="write into an existing non-empty --out folder that pipeline did not make")
    run.set_defaults(func=_cmd_run)

    chk = sub.add_parser("check", parents=[common],
                         help="validate every input of an experiment (files, shapes, metadata, settings), no analysis")
    chk.add_argument("experiment", help="experiment folder (with experiment.toml)")
    chk.add_argument("--preset", default="balanced", choices=list(PRESETS), help="preset the settings go over")
    chk.add_argument("--set", action="append", default=[], metavar="STAGE.KEY=VALUE", help="as for run")
    chk.set_defaults(func=_cmd_check)

    syn = sub.add_parser("synth", parents=[common],
                         help="write a synthetic experiment with known xi (truth beside it)")
    syn.add_argument("out", help="folder to create")
    syn.add_argument("--seed", type=int, default=0)
    syn.add_argument("--preset", default="default", choices=list(synth_presets()),
                     help="scene preset (see docs/synthetic.md)")
    syn.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="fix one scene parameter for every sequence, e.g. --set hot_pixel_fraction=0.001 "
                          "(repeatable; names in docs/synthetic.md)")
    syn.add_argument("--force", action="store_true",
                     help="write into an existing non-empty folder that pipeline did not make")
    syn.add_argument("--format", default="separate", choices=list(synth_layouts()),
                     help="image layout: separate single-channel TIFFs, OME-TIFF or ImageJ hyperstacks "
                          "(see the README's input contract)")
    syn.add_argument("--interleaved", action="store_true",
                     help="with --format ome-tiff|imagej: the two channels alternate in time in the stack")
    syn.set_defaults(func=_cmd_synth)

    pre = sub.add_parser("predict", parents=[common], help="crawling speed and profiles of a motile cell (traveling waves)")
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
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
