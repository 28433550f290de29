"""Speed against accuracy of the whole pipeline, per preset, on data with a known answer.

Run from the repository root (not part of the test suite)::

    python workflows/benchmark.py                 # the grid, all presets; rewrites the README table
    python workflows/benchmark.py --quick         # a smaller grid, for a look
    python workflows/benchmark.py --scaling       # time and memory against frame size, frames, sequences
    python workflows/benchmark.py --realistic     # each realistic nuisance alone, then all (issue 11)

What it does:

1. writes synthetic experiments (``pipeline.synth``) over a grid of noise
   (photons), displacement size (xi) and eps (track width), several seeds each;
2. analyses every sequence with each preset *and* a plain baseline (whole-frame
   registration, single-pass OpenPIV, trackpy's centroid defaults), all in this
   one process, so that time ratios against the baseline hold on a noisy
   machine;
3. compares with the truth: relative error of xi and of v1, rms error of the
   bead displacements under the cell (um) and of the axial flow (um/s);
4. writes ``workflows/benchmark/results.csv``, ``summary.md`` and
   ``front.png`` (time against xi error), and rewrites the table of the
   README's "Speed and accuracy" section between its markers.

Time is the wall time (``seconds``) and the CPU time of this process
(``cpu_seconds``, ``time.process_time``: steadier than the wall time on a
shared machine) of :func:`pipeline.run.analyse_sequence` (loading and
figures excluded: they cost the same for every preset), median over repeats;
``time_vs_library`` (wall) and ``cpu_vs_library`` (CPU) the median over
repeats of each run's time over that of the plain libraries
(:func:`library_baseline`) run just before it on the same frames in the same
process;
peak memory is the traced peak of numpy allocations (tracemalloc) of one
more run, not timed (``--no-memory``: not measured).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import itertools
import json
import logging
import os
import re
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline import synth  # noqa: E402
from pipeline.config import PRESETS, apply_overrides, preset  # noqa: E402
from pipeline.errors import PipelineError  # noqa: E402
from pipeline.io import load_experiment, load_sequence  # noqa: E402
from pipeline.run import Timer, analyse_sequence  # noqa: E402

log = logging.getLogger("benchmark")

#: The plain baseline every preset is compared with: what a user gets from
#: the libraries' defaults.
BASELINE = {
    "registration": {"method": "whole-frame", "refine_with_beads": False},
    "beads": {"refine": "centroid"},
    "piv": {"method": "openpiv", "windows": (32,), "highpass_px": None, "edge_margin_px": 0.0},
    "fit": {"n_bootstrap": 50},
}
#: Size of the benchmark scenes: a realistic pixel size on a field that
#: holds a 40-60 um cell with room around it.
SCENE = dict(pixel_size_um=0.2, shape_yx=(320, 384), n_frames=15)
GRID = {
    "noise": {
        "default": {},
        "low-light": dict(bead_photons=600.0, actin_diffuse_photons=40.0, speckle_photons=130.0, read_noise_e=4.0),
    },
    "displacement": {"small": dict(xi_pa_s_per_m=4e9), "large": dict(xi_pa_s_per_m=2.5e10)},
    "eps": {"0.2": dict(track_width_um=5.0), "0.5": dict(track_width_um=12.5)},
}
QUICK_GRID = {k: dict(itertools.islice(v.items(), 1)) for k, v in GRID.items()} | {"displacement": GRID["displacement"]}


def make_scenes(folder: Path, grid: dict, seeds: list[int]) -> list[dict]:
    """Write one single-sequence experiment per grid point and seed.

    Grid points in half-fraction order: first those whose level indices sum
    to an even number (on the 2 x 2 x 2 grid, 4 points that vary every axis
    against every other), then the rest, so that an unfinished run
    (``results.partial.csv``) has already seen every level of every axis.
    """
    scenes = []
    combos = sorted(
        itertools.product(*[list(enumerate(v.items())) for v in grid.values()]), key=lambda c: sum(i for i, _ in c) % 2
    )
    for combo in ([kv for _, kv in c] for c in combos):
        labels = dict(zip(grid, [name for name, _ in combo]))
        overrides = {**SCENE}
        for _, values in combo:
            overrides.update(values)
        for seed in seeds:
            name = "_".join(f"{k}-{v}" for k, v in labels.items()) + f"_s{seed}"
            exp = folder / name
            if not (exp / "experiment.toml").exists():
                synth.write_experiment(
                    exp,
                    seed=seed,
                    preset="default",
                    conditions={"E8kPa": 8.0},
                    n_sequences=1,
                    cell_length_um=50.0,
                    angle_deg=15.0 + 40 * seed,
                    **overrides,
                )
            scenes.append({"path": exp, "seed": seed, **labels})
    return scenes


def truth_of(exp: Path, first: bool = False) -> tuple[dict, pd.DataFrame, pd.DataFrame]:
    """The truth of the experiment's one sequence (``first``: of its first sequence, of several)."""
    truth = json.loads((synth.truth_dir(exp) / "truth.json").read_text())
    (cond,) = truth["conditions"]
    names = sorted(truth["conditions"][cond]["sequences"])
    (seq,) = names[:1] if first else names
    t = truth["conditions"][cond]["sequences"][seq]
    folder = synth.truth_dir(exp) / cond / seq
    return t, pd.read_csv(folder / "beads.csv"), pd.read_csv(folder / "profiles.csv")


def errors(analysis, truth: dict, true_beads: pd.DataFrame, profile: pd.DataFrame) -> dict:
    """Errors of one analysis against the truth."""
    row = analysis.row
    out = {
        "xi_rel_err": row["xi_pa_s_per_m"] / truth["xi_pa_s_per_m"] - 1,
        "xi_m0_rel_err": row["xi_m0_pa_s_per_m"] / truth["xi_pa_s_per_m"] - 1,
        "v1_rel_err": row["v1_um_per_s"] / truth["v1_fit_um_per_s"] - 1,
        "length_rel_err": row["cell_length_um"] / truth["cell_length_um"] - 1,
        "model": row["model"],
        # the reported interval against the truth (calibrate_interval.py uses the log half-widths)
        "xi_covered": bool(row["xi_low_pa_s_per_m"] <= truth["xi_pa_s_per_m"] <= row["xi_high_pa_s_per_m"]),
        "xi_log_err": float(np.log(row["xi_pa_s_per_m"] / truth["xi_pa_s_per_m"])),
        "xi_log_halfwidth_low": float(np.log(row["xi_pa_s_per_m"] / row["xi_low_pa_s_per_m"])),
        "xi_log_halfwidth_high": float(np.log(row["xi_high_pa_s_per_m"] / row["xi_pa_s_per_m"])),
    }
    # bead displacements: measured beads matched to true beads by rest position
    meas = analysis.beads
    under = set(analysis.points["bead"].unique())
    meas = meas[meas["bead"].isin(under)]
    t0 = true_beads[true_beads["frame"] == 0]
    tree = cKDTree(t0[["x_rest_px", "y_rest_px"]].to_numpy())
    dist, idx = tree.query(meas[["x_px", "y_px"]].to_numpy())
    ok = dist < 0.5
    true_id = t0["bead"].to_numpy()[idx[ok]]
    m = meas[ok].assign(true_bead=true_id)
    joined = m.merge(true_beads, left_on=["true_bead", "frame"], right_on=["bead", "frame"], suffixes=("", "_t"))
    out["bead_rms_err_um"] = float(
        np.sqrt(np.mean((joined["dx_um"] - joined["dx_um_t"]) ** 2 + (joined["dy_um"] - joined["dy_um_t"]) ** 2))
    )
    out["bead_median_um"] = float(np.median(np.hypot(joined["dx_um_t"], joined["dy_um_t"]))) if len(joined) else np.nan
    # scale of the measured displacements against the true ones (least squares through 0): a bias, not noise
    tt = (joined["dx_um_t"] ** 2 + joined["dy_um_t"] ** 2).sum()
    mt = (joined["dx_um"] * joined["dx_um_t"] + joined["dy_um"] * joined["dy_um_t"]).sum()
    out["bead_scale_err"] = float(mt / tt - 1) if tt > 0 else np.nan
    out["n_beads_matched"] = int(joined["true_bead"].nunique())
    # flow: measured axial samples against the true profile at the same x
    prof = profile.dropna(subset=["v_um_per_s"])
    v_true = np.interp(analysis.flow["x"], prof["x_norm"], prof["v_um_per_s"])
    out["flow_rms_err_um_per_s"] = float(np.sqrt(np.mean((analysis.flow["v_um_per_s"] - v_true) ** 2)))
    return out


#: Name of the plain-library reference in the results: not a preset of the pipeline but the
#: ten lines a user could string together from the field's libraries (:func:`library_baseline`).
LIBRARY = "library"


def library_baseline(data, diameter: int) -> tuple[float, float]:
    """Wall and CPU seconds of the plain-library analysis of one sequence: the time reference.

    trackpy.locate on the rest image and on every bead frame, scikit-image's
    phase correlation of every bead frame and of the rest image with frame 0
    (drift), and one OpenPIV pass (32 px windows, 50% overlap) on every pair
    of consecutive actin frames: what the pipeline's stages do, at the
    libraries' defaults. No xi (the ``baseline`` preset is the pipeline with
    such plain settings, for accuracy). ``diameter`` (px) is trackpy's feature
    size, measured outside the timing.
    """
    import trackpy
    from openpiv import pyprocess
    from skimage.registration import phase_cross_correlation

    logging.getLogger("trackpy").setLevel(logging.WARNING)
    start, cpu = time.perf_counter(), time.process_time()
    trackpy.locate(data.rest, diameter)
    for frame in data.beads:
        trackpy.locate(frame, diameter)
    for frame in [*data.beads[1:], data.rest]:
        phase_cross_correlation(data.beads[0], frame, upsample_factor=10)
    for a, b in zip(data.actin[:-1], data.actin[1:]):
        pyprocess.extended_search_area_piv(a, b, window_size=32, overlap=16, search_area_size=32)
    return time.perf_counter() - start, time.process_time() - cpu


def _library_diameter(data) -> int:
    from pipeline.stages.beads import default_diameter, estimate_psf_sigma

    return default_diameter(estimate_psf_sigma(data.rest.astype(float)))


def settings_for(name: str):
    if name == "baseline":
        return apply_overrides(preset("balanced"), BASELINE, where="baseline")
    return preset(name)


def bench(
    scenes: list[dict],
    presets: list[str],
    repeats: int,
    partial: Path | None = None,
    resume: bool = False,
    memory: bool = True,
) -> pd.DataFrame:
    """Every scene with every preset; with ``partial``, the rows so far are written there after each scene.

    ``memory``: the traced peak (tracemalloc) of one more, untimed, run of each preset on each scene.

    ``resume``: the scenes already in ``partial`` (every preset) are taken from it, not run again.
    """
    rows = []
    keys = ["seed", "noise", "displacement", "eps"]
    if resume and partial is not None and partial.exists():
        earlier = pd.read_csv(partial, dtype={"eps": str, "noise": str, "displacement": str})
        complete = earlier.groupby(keys)["preset"].agg(set)
        done = {k for k, p in complete.items() if set(presets) <= p}
        rows = earlier[[tuple(r) in done for r in earlier[keys].itertuples(index=False)]].to_dict("records")
        scenes = [s for s in scenes if tuple(s[k] for k in keys) not in done]
        log.info("resuming: %d scenes from %s", len(done), partial)
    for scene in scenes:
        exp = load_experiment(scene["path"])
        (info,) = exp.sequences
        data = load_sequence(info)
        truth, true_beads, profile = truth_of(scene["path"])
        diameter = _library_diameter(data)
        for name in presets:
            if name == LIBRARY:
                times = [library_baseline(data, diameter) for _ in range(repeats)]
                rows.append(
                    {
                        **{k: v for k, v in scene.items() if k != "path"},
                        "preset": name,
                        "seconds": float(np.median([t[0] for t in times])),
                        "cpu_seconds": float(np.median([t[1] for t in times])),
                        "load_1min": os.getloadavg()[0],
                    }
                )
                log.info("%s %s: %.2f s", scene["path"].name, name, rows[-1]["seconds"])
                continue
            settings = settings_for(name)
            times, cpus, ratios, cpu_ratios, analysis, failure = [], [], [], [], None, None
            for _ in range(repeats):
                # the plain libraries just before, for a ratio of two runs under the same load
                library, library_cpu = library_baseline(data, diameter)
                timer = Timer()
                start, cpu = time.perf_counter(), time.process_time()
                try:
                    analysis = analyse_sequence(data, info.acquisition, settings, timer)
                except PipelineError as exc:
                    failure = str(exc)
                times.append(time.perf_counter() - start)
                cpus.append(time.process_time() - cpu)
                ratios.append(times[-1] / library)
                cpu_ratios.append(cpus[-1] / library_cpu)
                stages = dict(timer.seconds)
                if failure:
                    break
            # the memory in a run of its own, not timed: tracing every allocation slows a run down
            peak = np.nan
            if memory and not failure:
                tracemalloc.start()
                analyse_sequence(data, info.acquisition, settings, Timer())
                peak = tracemalloc.get_traced_memory()[1]
                tracemalloc.stop()
            row = {
                **{k: v for k, v in scene.items() if k != "path"},
                "preset": name,
                "seconds": float(np.median(times)),
                "cpu_seconds": float(np.median(cpus)),
                "time_vs_library": float(np.median(ratios)),
                "cpu_vs_library": float(np.median(cpu_ratios)),
                "load_1min": os.getloadavg()[0],
                "peak_mb": peak / 2**20,  # NaN when not measured
                **{f"t_{k}": v for k, v in stages.items()},
            }
            if failure:
                row["failure"] = failure
            else:
                row.update(errors(analysis, truth, true_beads, profile))
            log.info(
                "%s %s: %.2f s, xi err %s",
                scene["path"].name,
                name,
                row["seconds"],
                f"{row.get('xi_rel_err', float('nan')):+.3f}",
            )
            rows.append(row)
        if partial is not None:
            pd.DataFrame(rows).to_csv(partial, index=False)
    return pd.DataFrame(rows)


def rewiden(results: pd.DataFrame, run_sd: dict[str, float], confidence: float = 0.95) -> pd.DataFrame:
    """The rows of presets whose runs widened xi's interval by ``run_sd[preset]``, as the preset's current
    ``fit.systematic_rel_sd`` widens them: exact, the interval being a function of the bootstrap interval and
    the SD (``pipeline.model.friction._interval``)."""
    from scipy import stats

    out = results.copy()
    z = stats.norm.ppf(0.5 + confidence / 2)
    for name, old in run_sd.items():
        rows = out["preset"] == name
        new = preset(name).fit.systematic_rel_sd
        for side in ("xi_log_halfwidth_low", "xi_log_halfwidth_high"):
            boot = np.sqrt(np.maximum(out.loc[rows, side] ** 2 - (z * old) ** 2, 0.0))
            out.loc[rows, side] = np.hypot(boot, z * new)
        err = out.loc[rows, "xi_log_err"]
        out.loc[rows, "xi_covered"] = np.where(
            err > 0, err <= out.loc[rows, "xi_log_halfwidth_low"], -err <= out.loc[rows, "xi_log_halfwidth_high"]
        )
    return out


def _ratio(runs: pd.DataFrame, library: pd.DataFrame, name: str, col: str, paired: str) -> float:
    """Median time ratio of a preset's runs (indexed by scene) to the library's: the paired per-run
    ratios when recorded, else the ratio of the medians per scene (NaN when ``col`` was not measured)."""
    if col not in runs or col not in library:
        return np.nan
    if name == LIBRARY or paired not in runs:
        return float((runs[col] / library[col].reindex(runs.index)).median())
    return float(runs[paired].median())


def summarise(results: pd.DataFrame) -> pd.DataFrame:
    """Per preset: medians over scenes and repeats, and ratios to the baseline."""
    df = results.copy()
    for col in ("xi_rel_err", "v1_rel_err", "xi_m0_rel_err"):
        df[f"abs_{col}"] = df[col].abs()
    base = df[df["preset"] == LIBRARY].set_index(["path_name"])
    out = []
    for name, g in df.groupby("preset", sort=False):
        gi = g.set_index("path_name")
        # per run, against the plain libraries run just before it on the same scene (paired: the load of a
        # shared machine changes by more than 2x within minutes); the library rows are the reference itself
        ratio = _ratio(gi, base, name, "seconds", "time_vs_library")
        cpu_ratio = _ratio(gi, base, name, "cpu_seconds", "cpu_vs_library")
        out.append(
            {
                "preset": name,
                "seconds_per_sequence": g["seconds"].median(),
                "time_vs_library": ratio,
                "cpu_seconds_per_sequence": g["cpu_seconds"].median() if "cpu_seconds" in g else np.nan,
                "cpu_vs_library": cpu_ratio,
                "peak_mb": g["peak_mb"].median(),
                "xi_abs_rel_err_median": g["abs_xi_rel_err"].median(),
                "xi_abs_rel_err_p90": g["abs_xi_rel_err"].quantile(0.9),
                "v1_abs_rel_err_median": g["abs_v1_rel_err"].median(),
                "bead_rms_err_um": g["bead_rms_err_um"].median(),
                "flow_rms_err_um_per_s": g["flow_rms_err_um_per_s"].median(),
                "xi_coverage_95": g["xi_covered"].astype(float).mean() if "xi_covered" in g else np.nan,
                "load_1min": g["load_1min"].median() if "load_1min" in g else np.nan,
                "failed": int(g["failure"].notna().sum()) if "failure" in g else 0,
                "n": len(g),
            }
        )
    return pd.DataFrame(out)


def by_scene(results: pd.DataFrame) -> pd.DataFrame:
    """|xi error| of each preset per grid cell: where the data, not the method, limit accuracy."""
    df = results.assign(abs_xi=results["xi_rel_err"].abs())
    return df.pivot_table(index=["noise", "displacement", "eps"], columns="preset", values="abs_xi", aggfunc="median")


def markdown(table: pd.DataFrame, floatfmt: dict | None = None) -> str:
    cols = list(table.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in table.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            cells.append(f"{v:.3g}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_front(summary: pd.DataFrame, results: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, g in results.groupby("preset", sort=False):
        if name == LIBRARY:  # a time reference without xi
            ax.axvline(g["seconds"].median(), color="0.5", ls=":", label="plain libraries (time)")
            continue
        dots = ax.scatter(g["seconds"], g["xi_rel_err"].abs() * 100, alpha=0.35, s=14)
        s = summary[summary["preset"] == name].iloc[0]
        ax.scatter(
            s["seconds_per_sequence"],
            s["xi_abs_rel_err_median"] * 100,
            s=90,
            marker="D",
            color=dots.get_facecolor()[0][:3],
            edgecolor="k",
            label=name,
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time per sequence (s)")
    ax.set_ylabel("|xi error| (%)")
    ax.legend(title="preset (median: diamond)", fontsize=8)
    ax.set_title("speed against accuracy on the synthetic grid", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def rewrite_readme(text: str, marker: str = "benchmark-table") -> None:
    readme = ROOT / "README.md"
    content = readme.read_text()
    start, end = f"<!-- {marker}:start -->", f"<!-- {marker}:end -->"
    if start not in content or end not in content:
        log.warning("README has no benchmark markers; table not written there")
        return
    head, rest = content.split(start, 1)
    _, tail = rest.split(end, 1)
    readme.write_text(head + start + "\n" + text + "\n" + end + tail)


# --- realistic axis (issue 11) -------------------------------------------------------------------------

#: The realistic families: the clean scene, each family of nuisances alone
#: (``realistic-<family>`` presets: the clean scene of the same seed plus that
#: family, so per-family costs are paired differences), then all at once.
FAMILIES = ["clean", *synth.REALISTIC_NUISANCES, "all"]


#: Diagnostic families, on request (--families): everything but one family.
EXTRA_FAMILIES = {"all-but-camera": dict(hot_pixel_fraction=0.0, fixed_pattern_adu=0.0)}


def _family_preset(family: str) -> str:
    if family in EXTRA_FAMILIES:
        return "realistic"
    return {"clean": "default", "all": "realistic"}.get(family, f"realistic-{family}")


def make_realistic(
    folder: Path, families: list[str], seeds: list[int], all_seeds: list[int], sequences: set[str] | None = None
) -> list[dict]:
    """One experiment (3 rigidities x 2 sequences) per family and seed; one entry per sequence
    (only the named ``sequences``, e.g. {"seq01"}, for the single families when given)."""
    scenes = []
    for family in families:
        every = family == "all" or family in EXTRA_FAMILIES
        for seed in all_seeds if every else seeds:
            exp = folder / f"{family}_s{seed}"
            if not (exp / "experiment.toml").exists():
                synth.write_experiment(
                    exp, seed=seed, preset=_family_preset(family), **SCENE, **EXTRA_FAMILIES.get(family, {})
                )
            for info in load_experiment(exp).sequences:
                if sequences and not every and info.name not in sequences:
                    continue
                scenes.append(
                    {
                        "path": exp,
                        "info": info,
                        "family": family,
                        "seed": seed,
                        "condition": info.condition,
                        "sequence": info.name,
                    }
                )
    return scenes


def _sequence_truth(exp: Path, cond: str, seq: str) -> tuple[dict, pd.DataFrame, pd.DataFrame]:
    truth = json.loads((synth.truth_dir(exp) / "truth.json").read_text())
    folder = synth.truth_dir(exp) / cond / seq
    return (
        truth["conditions"][cond]["sequences"][seq],
        pd.read_csv(folder / "beads.csv"),
        pd.read_csv(folder / "profiles.csv"),
    )


def bench_realistic(scenes: list[dict], presets: list[str], bead_layer: str = "stated") -> pd.DataFrame:
    """Errors of every preset on every realistic sequence (one run each: accuracy, not timing).

    ``bead_layer``: "stated" analyses with the ``bead_layer_um`` the experiment's metadata gives (the
    generator states its surface layer, as a lab's protocol would); "surface": without it (the default of
    an experiment that states none: every bead on the surface)."""
    rows = []
    for scene in scenes:
        info = scene["info"]
        data = load_sequence(info)
        acq = info.acquisition if bead_layer == "stated" else dataclasses.replace(info.acquisition, bead_layer_um=None)
        truth, true_beads, profile = _sequence_truth(scene["path"], info.condition, info.name)
        for name in presets:
            row = {k: v for k, v in scene.items() if k not in ("path", "info")} | {"preset": name}
            row["bead_layer_um"] = acq.bead_layer_um or 0.0
            row |= {
                "true_xi": truth["xi_pa_s_per_m"],
                "true_L_um": truth["cell_length_um"],
                "epsilon": truth["epsilon"],
                "bead_density": truth["params"]["bead_density_per_um2"],
            }
            start = time.perf_counter()
            try:
                analysis = analyse_sequence(data, acq, settings_for(name), Timer())
                row |= errors(analysis, truth, true_beads, profile)
                row["n_beads_used"] = int(analysis.points["bead"].nunique())
            except PipelineError as exc:
                row["failure"] = str(exc)
            row["seconds"] = time.perf_counter() - start
            log.info(
                "%s/%s/%s %s: xi %s, v1 %s, L %s",
                scene["path"].name,
                info.condition,
                info.name,
                name,
                *(f"{row.get(k, float('nan')):+.3f}" for k in ("xi_rel_err", "v1_rel_err", "length_rel_err")),
            )
            rows.append(row)
    return pd.DataFrame(rows)


_ERRS = {"xi": "xi_rel_err", "v1": "v1_rel_err", "L": "length_rel_err"}


def summarise_realistic(results: pd.DataFrame) -> pd.DataFrame:
    """Per family and preset: signed median, median |.| and worst |.| of the xi, v1 and L errors (%),
    the bead rms error, and the paired change of the xi, v1 and L errors against the clean scene."""
    df = results.copy()
    if "failure" not in df:
        df["failure"] = np.nan
    key = ["seed", "condition", "sequence", "preset"]
    clean = df[df["family"] == "clean"].set_index(key)
    out = []
    for (family, name), g in df.groupby(["family", "preset"], sort=False):
        ok = g[g["failure"].isna()]
        row = {"family": family, "preset": name, "n": len(g), "failed": int(g["failure"].notna().sum())}
        for short, col in _ERRS.items():
            row[f"{short} med %"] = 100 * ok[col].median()
            row[f"|{short}| med %"] = 100 * ok[col].abs().median()
            row[f"|{short}| max %"] = 100 * ok[col].abs().max()
        row["bead rms um"] = ok["bead_rms_err_um"].median()
        row["bead scale med %"] = 100 * ok["bead_scale_err"].median()
        # the shape family draws shorter cells: not the clean scene's, no pairing
        if family not in ("clean", "all", "shape", *EXTRA_FAMILIES):
            paired = ok.set_index(key)
            both = paired.index.intersection(clean.index)
            for short, col in _ERRS.items():
                row[f"d{short} vs clean %"] = 100 * (paired.loc[both, col] - clean.loc[both, col]).median()
        out.append(row)
    return pd.DataFrame(out)


def realistic_main(args) -> None:
    families = args.families.split(",") if args.families else FAMILIES
    seeds = list(range(args.seeds))
    all_seeds = list(range(max(args.seeds, args.all_seeds)))
    only = set(args.sequences.split(",")) if args.sequences else None
    scenes = make_realistic(args.data / "realistic", families, seeds, all_seeds, only)
    presets = args.presets.split(",")
    results = bench_realistic(scenes, presets, args.bead_layer)
    path = args.out / (args.tag + ".csv")
    if path.exists() and args.append:
        old = pd.read_csv(path)
        keep = ~old.set_index(["family", "seed", "condition", "sequence", "preset"]).index.isin(
            results.set_index(["family", "seed", "condition", "sequence", "preset"]).index
        )
        results = pd.concat([old[keep], results], ignore_index=True)
    results.to_csv(path, index=False)
    print(write_realistic_summary(results, args.out / (args.tag + ".md")))


def write_realistic_summary(results: pd.DataFrame, path: Path) -> str:
    """The realistic table (markdown) of ``results``, written to ``path``."""
    summary = summarise_realistic(results)
    table = markdown(summary.round(3))
    n_all = int(((results["family"] == "all") & (results["preset"] == "balanced")).sum())
    path.write_text(
        f"Realistic scenes (`pipeline synth` presets `realistic-<family>` and `realistic`), "
        f"{SCENE['shape_yx'][0]}x{SCENE['shape_yx'][1]} px at {SCENE['pixel_size_um']} um, "
        f"{SCENE['n_frames']} frames; {n_all} sequences with everything on; errors in % of the truth "
        f"(signed: measured / true - 1); d.. vs clean: median paired change against the clean scene of the same "
        f"seed and sequence. Measured {time.strftime('%Y-%m-%d %H:%M')}.\n\n{table}\n"
    )
    return table


# --- scaling ------------------------------------------------------------------------------------------

_CHILD = """
import resource, sys
from pipeline.cli import main
code = main(sys.argv[1:])
# VmHWM is the peak RSS of this process's own address space (ru_maxrss would
# inherit the parent's high-water mark across fork and exec)
hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]
print('VmHWM_kB', hwm, file=sys.stderr)
# --jobs > 1: the largest peak RSS of the worker processes, all waited for by now (Linux: kB; a forked
# worker's count starts with the pages it shares with this process)
print('workers_maxrss_kB', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr)
sys.exit(code)
"""


def _child_run(exp: Path, jobs: int, preset_name: str = "balanced") -> dict:
    """One `pipeline run` in a child process: wall and CPU time, peak RSS (MB) of that process and of its largest
    worker process (``--jobs`` > 1; 0 without workers), and from its run.json and report the status, seconds per
    stage, sampling factor and xi of the (first) sequence."""
    import resource

    out_dir = exp.parent / (exp.name + ".results")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, "run", str(exp), "-q", "--jobs", str(jobs), "--preset", preset_name]
        + ["--force", "--out", str(out_dir)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)

    def reported_mb(key):
        kb = [line.split()[1] for line in out.stderr.splitlines() if line.startswith(key)]
        return float(kb[0]) / 1024 if kb else float("nan")

    result = {
        "wall_s": wall,
        "cpu_s": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
        "peak_rss_mb": reported_mb("VmHWM_kB"),
        "workers_peak_rss_mb": reported_mb("workers_maxrss_kB") if jobs > 1 else 0.0,
    }
    run_json = out_dir / "run.json"
    if run_json.exists():
        first = json.loads(run_json.read_text())["sequences"][0]
        result["status"] = first["status"][:80]
        result["sampling_factor"] = first.get("sampling", {}).get("factor", float("nan"))
        result.update({f"{k}_s": v for k, v in first.get("timings", {}).items()})
        report = pd.read_csv(next((out_dir / "reports").glob("*.csv")))
        result["xi_pa_s_per_m"] = float(report["xi_pa_s_per_m"].iloc[0])
        result["v1_um_per_s"] = float(report["v1_um_per_s"].iloc[0])
    return result


def _resampled(src: Path, dst: Path, n: int) -> None:
    """The experiment ``src`` on an ``n`` times finer grid (the pixel size / n, the same truth): each image
    interpolated by cubic splines, as a finer camera behind the same optics would see it (pixel replication
    would add the coarse pixels' edges, a static pattern the PIV correlates at zero displacement)."""
    import re
    import shutil

    import tifffile
    from scipy import ndimage

    def finer(image):
        # coarse pixel i covers fine pixels n i .. n i + n - 1: its centre is at n i + (n - 1) / 2
        y, x = ((np.arange(k * n) - (n - 1) / 2) / n for k in image.shape)
        return ndimage.map_coordinates(image.astype(float), np.meshgrid(y, x, indexing="ij"), order=3, mode="nearest")

    shutil.copytree(src, dst)
    shutil.copytree(synth.truth_dir(src), synth.truth_dir(dst))
    toml = (dst / "experiment.toml").read_text()
    px = float(re.search(r"pixel_size_um = ([0-9.eE+-]+)", toml).group(1))
    (dst / "experiment.toml").write_text(re.sub(r"pixel_size_um = [0-9.eE+-]+", f"pixel_size_um = {px / n!r}", toml))
    for tif in dst.rglob("*.tif"):
        images = tifffile.imread(tif)
        fine = np.stack([finer(im) for im in images]) if images.ndim == 3 else finer(images)
        tifffile.imwrite(tif, np.clip(np.rint(fine), 0, 65535).astype(np.uint16))


def _same_exposure(pixel_size_um: float, reference_um: float = 76.8 / 512) -> dict[str, float]:
    """The generator's per-pixel photon counts (diffuse actin, actin and bead backgrounds) at ``pixel_size_um``
    for the photons per um^2 they have at ``reference_um``; the speckles' and beads' own photons are per spot."""
    defaults = synth.SceneParams()
    area = (pixel_size_um / reference_um) ** 2
    names = ("actin_diffuse_photons", "actin_background_photons", "bead_background_photons")
    return {name: round(getattr(defaults, name) * area, 4) for name in names}


def _scaling_cases(sizes, groups) -> list[tuple[str, dict, int, int]]:
    """(group, scene overrides, sequences, jobs) of the scaling study; "resampled": the smallest frame-size
    scene (``resample`` n: on an n times finer grid)."""
    # the same 77 um field (a 50 um cell with room) sampled on more pixels
    cases = [("frame size", dict(shape_yx=(n, n), pixel_size_um=round(76.8 / n, 5)), 1, 1) for n in sizes]
    cases += [
        ("resampled", dict(shape_yx=(sizes[0], sizes[0]), pixel_size_um=round(76.8 / sizes[0], 5), resample=k), 1, 1)
        for k in (2, 4)
    ]
    # "same exposure": the same field on a finer (or coarser) camera behind the same optics and exposure, the
    # photons per um^2 of the diffuse actin and of both backgrounds those of the 512^2 case (the "frame size"
    # cases keep them per PIXEL, so their speckles and beads stand out ever less on a finer grid)
    cases += [
        ("same exposure", dict(shape_yx=(n, n), pixel_size_um=round(76.8 / n, 5), **_same_exposure(76.8 / n)), 1, 1)
        for n in sizes
        if n != 512
    ]
    cases += [("frames", dict(shape_yx=(320, 384), n_frames=t), 1, 1) for t in (5, 10, 15)]
    cases += [("sequences", dict(shape_yx=(320, 384)), n, j) for n in (1, 2, 4) for j in (1, 2)]
    return [c for c in cases if c[0] in groups]


def scaling(
    folder: Path,
    sizes=(256, 512, 1024, 2048),
    groups=("frame size", "resampled", "frames", "sequences"),
    preset_name: str = "balanced",
    partial: Path | None = None,
) -> pd.DataFrame:
    """One ``pipeline run`` per case in a child process: wall and CPU time, seconds per stage, peak RSS, xi
    and v1 against the truth, and the CPU time per million pixel-frames beyond the fixed cost (a line through
    the frame-size and resampled cases: the time must grow linearly with pixels x frames). ``partial``: the
    rows so far are written there after every case (a run cut short keeps its finished cases)."""
    rows = []
    for what, overrides, n_seq, jobs in _scaling_cases(tuple(sizes), groups):
        scene = {k: v for k, v in overrides.items() if k != "resample"}
        base = "_".join(f"{k}{v}" for k, v in scene.items()).replace("(", "").replace(")", "").replace(", ", "x")
        exp = folder / f"{'frame_size' if 'resample' in overrides else what.replace(' ', '_')}_{base}_n{n_seq}"
        if not (exp / "experiment.toml").exists():
            synth.write_experiment(
                exp,
                seed=1,
                preset="default",
                conditions={"E8kPa": 8.0},
                n_sequences=n_seq,
                cell_length_um=50.0,
                angle_deg=20.0,
                **scene,
            )
        k = overrides.get("resample", 1)
        if k > 1:
            fine = exp.with_name(f"{exp.name}_x{k}")
            if not (fine / "experiment.toml").exists():
                _resampled(exp, fine, k)
            exp = fine
        result = _child_run(exp, jobs, preset_name)
        shape = scene.get("shape_yx", SCENE["shape_yx"])
        truth, _, _ = truth_of(exp, first=True)  # xi and v1 are the first sequence's (_child_run)
        rows.append(
            {
                "what": what,
                **{key: str(v) for key, v in overrides.items()},
                "sequences": n_seq,
                "jobs": jobs,
                "preset": preset_name,
                "mpx_frames": shape[0] * shape[1] * k * k * scene.get("n_frames", SCENE["n_frames"]) * n_seq / 1e6,
                **result,
                "xi_rel_err": result.get("xi_pa_s_per_m", float("nan")) / truth["xi_pa_s_per_m"] - 1,
                "v1_rel_err": result.get("v1_um_per_s", float("nan")) / truth["v1_fit_um_per_s"] - 1,
                "load_1min": os.getloadavg()[0],
            }
        )
        if partial is not None:
            pd.DataFrame(rows).to_csv(partial, index=False)
        log.info(
            "%s: %.1f s (CPU %.1f s), %.0f MB (load %.1f)",
            exp.name,
            result["wall_s"],
            result["cpu_s"],
            result["peak_rss_mb"],
            os.getloadavg()[0],
        )
    table = pd.DataFrame(rows)
    sized = table[table["what"].isin(["frame size", "resampled"])]
    if len(sized) >= 2:
        for col in ("wall_s", "cpu_s"):
            slope, intercept = np.polyfit(sized["mpx_frames"], sized[col], 1)
            table[f"fit_{col}"] = intercept + slope * table["mpx_frames"]
            log.info("frame size: %s = %.1f s + %.3f s per million pixel-frames", col, intercept, slope)
    return table


def _scaling_case(row) -> str:
    """A scaling row's case, as the README's table names it (its overrides are strings, absent ones NaN)."""

    def given(key, default):
        value = row.get(key)
        return default if value is None or (isinstance(value, float) and np.isnan(value)) else value

    shape = "×".join(re.findall(r"\d+", str(given("shape_yx", SCENE["shape_yx"]))))
    frames = int(float(given("n_frames", SCENE["n_frames"])))
    if row["what"] == "resampled":
        k = int(float(row["resample"]))
        return f"{shape} resampled {k}× to {int(shape.split('×')[0]) * k}²"
    if row["what"] == "sequences":
        many = "s" * (row["sequences"] > 1)
        return f"{int(row['sequences'])} sequence{many} of 320×384×15, `--jobs {int(row['jobs'])}`"
    return f"{shape} px, {frames} frames" + (", same exposure" if row["what"] == "same exposure" else "")


def scaling_markdown(table: pd.DataFrame) -> str:
    """The README's scaling table (one row per case of a ``--scaling`` run) and the lines fitted through its cases
    of one field on more pixels (frame size, resampled, same exposure: CPU time and peak RSS against million
    pixel-frames)."""

    def pct(x):
        return "—" if not np.isfinite(x) else f"{100 * x:+.1f}%".replace("-", "−")

    def gb(mb):
        return "—" if not (np.isfinite(mb) and mb > 0) else f"{mb / 1024:.2f} GB"

    lines = [
        "| case | Mpx·frames | wall | CPU | peak RSS | workers' peak RSS | sampling factor "
        "| ξ / true − 1 | v1 / true − 1 | load |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in table.to_dict("records"):
        lines.append(
            f"| {_scaling_case(row)} | {row['mpx_frames']:.1f} | {row['wall_s']:.0f} s | {row['cpu_s']:.0f} s "
            f"| {gb(row['peak_rss_mb'])} | {gb(row.get('workers_peak_rss_mb', np.nan))} "
            f"| {row.get('sampling_factor', np.nan):.2f} "
            f"| {pct(row['xi_rel_err'])} | {pct(row['v1_rel_err'])} | {row['load_1min']:.1f} |"
        )
    sized = table[table["what"].isin(["frame size", "resampled", "same exposure"])]
    if len(sized) >= 2:
        lines.append("")
        for col, what, unit in (("cpu_s", "CPU time", "s"), ("peak_rss_mb", "peak RSS", "MB")):
            slope, intercept = np.polyfit(sized["mpx_frames"], sized[col], 1)
            res = sized[col] - (intercept + slope * sized["mpx_frames"])
            lo, hi = (f"{v:+.1f}".replace("-", "−") for v in (res.min(), res.max()))
            lines.append(
                f"*{what}* = {intercept:.1f} {unit} + {slope:.2f} {unit} per million pixel-frames (one field on "
                f"more pixels; residuals {lo} to {hi} {unit})."
            )
    return "\n".join(lines)


class _CpuTimer(Timer):
    """:class:`pipeline.run.Timer` in CPU seconds of the process (``time.process_time``), not wall seconds."""

    @contextlib.contextmanager
    def __call__(self, stage: str):
        start = time.process_time()
        try:
            yield
        finally:
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.process_time() - start


def profile_one(scene: Path, out: Path) -> str:
    """cProfile of one balanced analysis: where the CPU time goes (the profiler's clock and the
    stage split in ``time.process_time``: on a shared machine the wall time is mostly the others' load)."""
    import cProfile
    import io
    import pstats

    exp = load_experiment(scene)
    (info,) = exp.sequences
    data = load_sequence(info)
    analyse_sequence(data, info.acquisition, preset("balanced"), Timer())  # warm: imports, numba
    library, library_cpu = library_baseline(data, _library_diameter(data))
    timer = _CpuTimer()
    cpu = time.process_time()
    prof = cProfile.Profile(time.process_time)
    prof.enable()
    analyse_sequence(data, info.acquisition, preset("balanced"), timer)
    prof.disable()
    cpu = time.process_time() - cpu
    text = io.StringIO()
    total = sum(timer.seconds.values())
    shape = "x".join(str(n) for n in data.actin.shape[::-1])
    text.write(
        f"{scene.name} ({shape} px x frames), load {os.getloadavg()[0]:.1f}: balanced {cpu:.2f} s CPU "
        f"(under cProfile, its clock the CPU time); plain libraries {library:.2f} s wall, {library_cpu:.2f} s CPU "
        "(same process, just before)\n"
    )
    text.write(
        "stage CPU seconds (balanced): "
        + ", ".join(f"{k} {v:.2f} ({100 * v / total:.0f}%)" for k, v in timer.seconds.items())
        + "\n\n"
    )
    pstats.Stats(prof, stream=text).sort_stats("cumulative").print_stats(30)
    out.write_text(text.getvalue())
    return "\n".join(text.getvalue().splitlines()[:2])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller grid, 1 seed, 1 repeat (unless --repeats)")
    parser.add_argument("--repeats", type=int, default=None, help="timed runs per preset and scene (3; --quick: 1)")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument(
        "--resume",
        action="store_true",
        help="grid: keep the scenes of an unfinished run (DATA/results.partial.csv), run the rest",
    )
    parser.add_argument("--from-csv", type=Path, help="grid: summarise this results CSV instead of running")
    parser.add_argument("--load", default="", help="with --from-csv: the load averages 'START,END' of that run")
    parser.add_argument(
        "--run-sd",
        nargs="*",
        default=[],
        metavar="PRESET=SD",
        help="with --from-csv: the systematic SD a preset's run used, if not the current one "
        "(its intervals are re-widened with the current one)",
    )
    parser.add_argument("--note", default="", help="a sentence added to the README table's footnote")
    parser.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help="grid: seeds FIRST..FIRST+SEEDS-1 (1: held out from the interval calibration on seed 0)",
    )
    parser.add_argument("--presets", default=f"{LIBRARY},baseline," + ",".join(PRESETS))
    parser.add_argument(
        "--data",
        type=Path,
        default=Path("/tmp/pipeline-benchmark"),
        help="where the synthetic scenes are written (reused if present)",
    )
    parser.add_argument("--out", type=Path, default=ROOT / "workflows" / "benchmark")
    parser.add_argument("--scaling", action="store_true", help="run the scaling study instead")
    parser.add_argument("--sizes", default="256,512,1024,2048", help="scaling: frame sizes (px, square)")
    parser.add_argument(
        "--groups",
        default="frame size,resampled,same exposure,frames,sequences",
        help="scaling: which groups of cases",
    )
    parser.add_argument("--scaling-preset", default="balanced", help="scaling: the preset run")
    parser.add_argument("--no-readme", action="store_true", help="do not rewrite the README table")
    parser.add_argument("--no-memory", action="store_true", help="grid: no extra traced run for the peak memory")
    parser.add_argument("--profile", action="store_true", help="profile one balanced run instead")
    parser.add_argument(
        "--profile-scene",
        type=Path,
        default=None,
        help="profile: this single-sequence experiment (default: the first grid scene)",
    )
    parser.add_argument(
        "--realistic", action="store_true", help="the realistic axis instead: each nuisance alone, then all (issue 11)"
    )
    parser.add_argument(
        "--families",
        default="",
        help="realistic: comma-separated subset of " + ",".join(FAMILIES + list(EXTRA_FAMILIES)),
    )
    parser.add_argument("--all-seeds", type=int, default=2, help="realistic: seeds of the all-on family (6 each)")
    parser.add_argument("--tag", default="realistic", help="realistic: output name (OUT/TAG.csv, OUT/TAG.md)")
    parser.add_argument(
        "--sequences", default="", help="realistic: analyse only these sequences of the single families, e.g. seq01"
    )
    parser.add_argument(
        "--combine", default="", help="realistic: summarise OUT/<tag>.csv of these comma-separated tags into OUT/TAG.md"
    )
    parser.add_argument("--append", action="store_true", help="realistic: replace matching rows of OUT/TAG.csv")
    parser.add_argument(
        "--bead-layer",
        choices=("stated", "surface"),
        default="stated",
        help="realistic: analyse with the bead layer the metadata states, or as if it stated none",
    )
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    logging.getLogger("pipeline").setLevel(logging.WARNING)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.combine:
        frames = [pd.read_csv(args.out / f"{t}.csv") for t in args.combine.split(",")]
        table = write_realistic_summary(pd.concat(frames, ignore_index=True), args.out / (args.tag + ".md"))
        print(table)
        if not args.no_readme:
            rewrite_readme(
                f"{table}\n\n*Written by `python workflows/benchmark.py --realistic` (then `--combine`); "
                f"every sequence: `workflows/benchmark/{args.combine.split(',')[0]}*.csv`.*",
                marker="realistic-table",
            )
        return
    if args.realistic:
        if args.presets == parser.get_default("presets"):
            args.presets = "balanced,accurate"
        realistic_main(args)
        return
    if args.scaling:
        sizes = tuple(int(n) for n in args.sizes.split(","))
        table = scaling(
            args.data / "scaling",
            sizes,
            tuple(args.groups.split(",")),
            args.scaling_preset,
            partial=args.data / "scaling.partial.csv",
        )
        table.to_csv(args.out / "scaling.csv", index=False)
        text = scaling_markdown(table)
        print(text)
        if not args.no_readme:
            rewrite_readme(text, marker="scaling-table")
        return
    grid = QUICK_GRID if args.quick else GRID
    seeds = list(range(args.first_seed, args.first_seed + (1 if args.quick else args.seeds)))
    repeats = args.repeats or (1 if args.quick else 3)
    scenes = make_scenes(args.data / "grid", grid, seeds)
    if args.profile:
        scene = args.profile_scene or scenes[0]["path"]
        print(profile_one(scene, args.out / "profile.txt"))
        return
    if args.from_csv:  # the table again from an earlier (perhaps unfinished: results.partial.csv) run
        results = pd.read_csv(args.from_csv).drop(columns=["path_name"], errors="ignore")
        scenes = results.drop_duplicates(["noise", "displacement", "eps", "seed"]).to_dict("records")
        seeds = sorted(results["seed"].unique().tolist())
        load = tuple(float(v) for v in args.load.split(",")) if args.load else (float("nan"), float("nan"))
        results = rewiden(results, {k: float(v) for k, v in (kv.split("=") for kv in args.run_sd)})
    else:
        load_before = os.getloadavg()[0]
        results = bench(
            scenes,
            args.presets.split(","),
            repeats,
            partial=args.data / "results.partial.csv",
            resume=args.resume,
            memory=not args.no_memory,
        )
        load = (load_before, os.getloadavg()[0])
    results.insert(0, "path_name", [f"{r.noise}_{r.displacement}_{r.eps}_{r.seed}" for r in results.itertuples()])
    results.to_csv(args.out / "results.csv", index=False)
    summary = summarise(results)
    table = markdown(summary)
    cells = by_scene(results)
    cell_table = markdown(cells.reset_index())
    (args.out / "summary.md").write_text(f"{table}\n\n|xi error| per grid cell (median over seeds):\n\n{cell_table}\n")
    plot_front(summary, results, args.out / "front.png")
    print(table)
    print()
    print(cell_table)
    if not args.no_readme:
        machine = f"{os.cpu_count()} cores (shared)"
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
        rewrite_readme(
            f"{table}\n\n*{len(scenes)} scenes (noise x displacement x eps, seed{'s' * (len(seeds) > 1)} "
            f"{', '.join(map(str, seeds))}) x {repeats} repeat{'s' * (repeats > 1)}; medians; "
            f"`xi_coverage_95`: fraction of the scenes whose 95% interval holds the true xi. Measured "
            f"{time.strftime('%Y-%m-%d')} on {machine}, load average {load[0]:.1f} at the start and "
            f"{load[1]:.1f} at the end, commit {commit}. Per grid cell: `workflows/benchmark/summary.md`; "
            f"every run: `workflows/benchmark/results.csv`.{' ' + args.note if args.note else ''}*"
        )


if __name__ == "__main__":
    main()
