"""Calibrate the systematic part of the xi interval, then check its coverage on other seeds.

Run from the repository root (not part of the test suite)::

    python workflows/calibrate_interval.py                    # calibrate on seeds 0, 1; validate on seed 2
    python workflows/calibrate_interval.py --calibrate 0 --validate 1 --presets balanced

The bootstrap interval of xi resamples beads and PIV frame pairs: the
statistical error. The flow, mask and bead stages also err systematically (a
v1 read a few per cent low, a length off by a pixel), identically in every
resample. ``fit.systematic_rel_sd`` adds that part in quadrature to each side
of the interval in log xi. For each preset this script

1. analyses the benchmark grid (``workflows/benchmark.py``: noise x
   displacement x eps) on the calibration seeds with ``systematic_rel_sd = 0``
   and records, per sequence, the error ln(xi / xi_true) and the bootstrap
   half-width on the side of the truth;
2. takes as systematic SD the rms of ln(xi / xi_true) over those sequences
   (rounded up to 0.001): an upper bound, as if the whole error were
   systematic. The smaller moments estimate, mean(err^2) - mean((h/z)^2)
   with h the bootstrap half-width, held the truth in only 7 of 8
   cross-validated sequences of the fast preset (88%): with 8 scenes per
   seed the error's tail is not known well enough to take the bootstrap's
   share off it;
3. reports how often the interval widened by that SD holds the truth on the
   validation seeds (the coverage that the README quotes). The widened
   interval is a deterministic function of the bootstrap interval and xi
   (``pipeline.model.friction._interval``), so the validation sequences are
   analysed once, with ``systematic_rel_sd = 0``, like the others.

It writes ``workflows/benchmark/interval_calibration.csv`` (every sequence)
and ``interval_calibration.md`` (per preset: the SD, the calibration and
validation coverage).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchmark as bm  # noqa: E402

from pipeline.config import apply_overrides  # noqa: E402
from pipeline.errors import PipelineError  # noqa: E402
from pipeline.io import load_experiment, load_sequence  # noqa: E402
from pipeline.run import analyse_sequence  # noqa: E402

log = logging.getLogger("calibrate_interval")


def analyse(scenes: list[dict], preset: str, systematic_rel_sd: float) -> pd.DataFrame:
    """Errors and interval of every scene with one preset and one systematic SD."""
    settings = apply_overrides(
        bm.settings_for(preset), {"fit": {"systematic_rel_sd": systematic_rel_sd}}, where="calibration"
    )
    rows = []
    for scene in scenes:
        (info,) = load_experiment(scene["path"]).sequences
        truth, true_beads, profile = bm.truth_of(scene["path"])
        row = {k: v for k, v in scene.items() if k != "path"} | {
            "preset": preset,
            "systematic_rel_sd": systematic_rel_sd,
        }
        try:
            analysis = analyse_sequence(load_sequence(info), info.acquisition, settings)
        except PipelineError as exc:
            rows.append(row | {"failure": str(exc)})
            continue
        rows.append(row | bm.errors(analysis, truth, true_beads, profile))
        log.info(
            "%s %s s=%.3f: log err %+.3f, covered %s",
            scene["path"].name,
            preset,
            systematic_rel_sd,
            rows[-1]["xi_log_err"],
            rows[-1]["xi_covered"],
        )
    return pd.DataFrame(rows)


def needed_sd(results: pd.DataFrame, confidence: float = 0.95) -> np.ndarray:
    """Per sequence, the smallest systematic SD whose widened interval holds the truth."""
    z = stats.norm.ppf(0.5 + confidence / 2)
    err = results["xi_log_err"].to_numpy()
    half = np.where(err > 0, results["xi_log_halfwidth_low"], results["xi_log_halfwidth_high"])
    return np.sqrt(np.maximum(err**2 - half**2, 0.0)) / z


def calibrate(base: pd.DataFrame, check: pd.DataFrame, preset: str) -> tuple[float, str]:
    """The systematic SD from the calibration sequences, and the table line with both coverages."""
    sd = float(np.ceil(1000 * np.sqrt(np.mean(base["xi_log_err"] ** 2))) / 1000)
    covered = {name: float(np.mean(needed_sd(t) <= sd)) for name, t in (("calib", base), ("valid", check))}
    line = (
        f"| {preset} | {sd:g} | {base['xi_covered'].mean():.2f} | {covered['calib']:.2f} | "
        f"{check['xi_covered'].mean():.2f} | {covered['valid']:.2f} | {len(base)} | {len(check)} |"
    )
    return sd, line


def bootstrap_halfwidths(results: pd.DataFrame, sd: float, confidence: float = 0.95) -> pd.DataFrame:
    """The bootstrap-only log half-widths of intervals that were widened by ``sd`` (the inverse of
    ``pipeline.model.friction._interval``; a side the widening set from zero stays zero)."""
    z = stats.norm.ppf(0.5 + confidence / 2) * sd
    out = results.copy()
    for side in ("xi_log_halfwidth_low", "xi_log_halfwidth_high"):
        out[side] = np.sqrt(np.maximum(results[side] ** 2 - z**2, 0.0))
    return out


def validate_benchmark(
    path: Path, run_sd: dict[str, float] | None = None, eval_sd: dict[str, float] | None = None
) -> str:
    """Coverage per preset of the intervals widened by each preset's SD (``pipeline.config``) and of the
    bootstrap alone, from ``benchmark.py``'s results (e.g. run on seeds held out from the calibration).

    ``run_sd``: the SD a preset's intervals in ``path`` were widened with, where it is not the current one;
    ``eval_sd``: the SD to judge them with instead of the current one.
    """
    from pipeline.config import preset as preset_settings

    results = pd.read_csv(path).dropna(subset=["xi_log_err"])
    lines = [
        "| preset | systematic_rel_sd | seeds | n | coverage (bootstrap alone) | coverage |",
        "|---|---|---|---|---|---|",
    ]
    for name, g in results.groupby("preset", sort=False):
        if name == "baseline":
            continue
        current = preset_settings(name).fit.systematic_rel_sd
        sd = (eval_sd or {}).get(name, current)
        boot = bootstrap_halfwidths(g, (run_sd or {}).get(name, current))
        alone, widened = (needed_sd(boot) <= 0).mean(), (needed_sd(boot) <= sd + 1e-12).mean()
        seeds = ",".join(str(v) for v in sorted(g["seed"].unique()))
        lines.append(f"| {name} | {sd:g} | {seeds} | {len(g)} | {alone:.2f} | {widened:.2f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calibrate", type=int, nargs="+", default=[0, 1], help="calibration seeds")
    parser.add_argument("--validate", type=int, nargs="+", default=[2], help="validation seeds")
    parser.add_argument("--presets", default="fast,balanced,accurate")
    parser.add_argument("--data", type=Path, default=Path("/tmp/pipeline-benchmark"))
    parser.add_argument("--from-csv", type=Path, nargs="+", help="re-derive the table from earlier runs' CSVs")
    parser.add_argument("--out", type=Path, default=bm.ROOT / "workflows" / "benchmark")
    parser.add_argument(
        "--validate-benchmark", type=Path, help="print the coverage per preset of a benchmark.py results CSV, and stop"
    )
    parser.add_argument(
        "--run-sd",
        nargs="*",
        default=[],
        metavar="PRESET=SD",
        help="with --validate-benchmark: the SD a preset's run used, if not the current one",
    )
    parser.add_argument(
        "--sd",
        nargs="*",
        default=[],
        metavar="PRESET=SD",
        help="with --validate-benchmark: judge a preset's intervals with this SD instead",
    )
    args = parser.parse_args()
    if args.validate_benchmark:
        run_sd = {k: float(v) for k, v in (kv.split("=") for kv in args.run_sd)}
        eval_sd = {k: float(v) for k, v in (kv.split("=") for kv in args.sd)}
        print(validate_benchmark(args.validate_benchmark, run_sd, eval_sd))
        return
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    logging.getLogger("pipeline").setLevel(logging.ERROR)
    if not args.from_csv:
        calib = bm.make_scenes(args.data / "grid", bm.GRID, args.calibrate)
        valid = bm.make_scenes(args.data / "grid", bm.GRID, args.validate)
    tables, lines = (
        [],
        [
            "| preset | systematic_rel_sd | calibration coverage (bootstrap alone) | "
            "calibration coverage | validation coverage (bootstrap alone) | validation coverage | "
            "n calibration | n validation |",
            "|---|---|---|---|---|---|---|---|",
        ],
    )
    if args.from_csv:
        earlier = pd.concat([pd.read_csv(f) for f in args.from_csv], ignore_index=True)
        analysed = {
            p: (g[g["role"] == "calibration"], g[g["role"] == "validation"]) for p, g in earlier.groupby("preset")
        }
    for preset in args.presets.split(","):
        if args.from_csv:
            base, check = analysed[preset]
            sd, line = calibrate(base, check, preset)
            tables.append(pd.concat([base, check]).assign(calibrated_sd=sd))
            lines.append(line)
            continue
        base = analyse(calib, preset, 0.0).assign(role="calibration").dropna(subset=["xi_log_err"])
        check = analyse(valid, preset, 0.0).assign(role="validation").dropna(subset=["xi_log_err"])
        sd, line = calibrate(base, check, preset)
        tables += [base.assign(calibrated_sd=sd), check.assign(calibrated_sd=sd)]
        lines.append(line)
        log.info("%s", line)
    args.out.mkdir(parents=True, exist_ok=True)
    pd.concat(tables, ignore_index=True).to_csv(args.out / "interval_calibration.csv", index=False)
    text = "\n".join(lines)
    (args.out / "interval_calibration.md").write_text(
        f"Coverage of the nominal 95% interval of xi on the benchmark grid (seeds {args.calibrate} calibrate, "
        f"{args.validate} validate):\n\n{text}\n"
    )
    print(text)


if __name__ == "__main__":
    main()
