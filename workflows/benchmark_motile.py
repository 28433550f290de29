"""Crawling cells: the motile fit of xi against the truth (issue 12).

Run from the repository root (not part of the test suite)::

    python workflows/benchmark_motile.py                    # 2 seeds x 6 crawling cells, writes the results
    python workflows/benchmark_motile.py --seeds 0 1 2      # more seeds
    python workflows/benchmark_motile.py --work /tmp/bench  # keep (and reuse) the experiments there

What it does:

1. writes ``pipeline synth`` experiments with the ``crawling`` preset (cells of
   the paper's crawling model: both directions, tip layers 2-5 um wide, 5, 8
   and 28 kPa, coupling 3 xi V / (2E) up to ~1.5), one per seed, on a reduced
   field (256 x 512 px, 8 frames, cells along the image rows) to keep the run
   short on a shared machine;
2. runs ``pipeline run`` on each with the default (balanced) preset;
3. joins the reports with the truth and writes
   ``workflows/benchmark/motile_results.csv`` (one row per sequence) and
   ``motile_summary.md`` (the issue's "Done when" figures).

The pipeline's axis sign is its own choice: speeds are compared in absolute
value, and ``dV``, ``Vm`` with the sign of the measured speed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline import synth  # noqa: E402
from pipeline.cli import main  # noqa: E402

OUT = ROOT / "workflows" / "benchmark"
#: Reduced field: see the module notes.
OVERRIDES = dict(shape_yx=(256, 512), n_frames=8, angle_deg=8.0)


def experiment(work: Path, seed: int) -> Path:
    exp = work / f"seed{seed}" / "exp"
    if not (exp / "experiment.toml").exists():
        synth.write_experiment(exp, seed=seed, preset="crawling", **OVERRIDES)
    return exp


def analyse(exp: Path) -> Path:
    out = exp.parent / "results"
    if not (out / "summary.csv").exists():
        code = main(["run", str(exp), "--out", str(out), "-q"])
        if code not in (0, 1):
            raise SystemExit(f"pipeline run {exp}: exit code {code}")
    return out


def rows(exp: Path, out: Path, seed: int) -> list[dict]:
    truth = json.loads((synth.truth_dir(exp) / "truth.json").read_text())
    # wall times of each sequence and of its fit (run.json; the report has none)
    times = {(t["condition"], t["sequence"]): t for t in json.loads((out / "run.json").read_text())["sequences"]}
    result = []
    for report in sorted((out / "reports").glob("*.csv")):
        for _, r in pd.read_csv(report).iterrows():
            t = truth["conditions"][report.stem]["sequences"][r["sequence"]]
            c = t["crawling"]
            sign = math.copysign(1.0, r["cell_speed_um_per_s"]) * math.copysign(1.0, c["speed_um_per_s"])
            xi_t = t["xi_pa_s_per_m"]
            result.append(
                {
                    "seed": seed,
                    "condition": report.stem,
                    "sequence": r["sequence"],
                    "status": r["status"],
                    "young_modulus_kpa": t["young_modulus_kpa"],
                    "model": r.get("model"),
                    "motile_model": r.get("motile_model"),
                    "identifiability": r.get("xi_identifiability"),
                    "true_xi": xi_t,
                    "xi": r.get("xi_pa_s_per_m"),
                    "xi_low": r.get("xi_low_pa_s_per_m"),
                    "xi_high": r.get("xi_high_pa_s_per_m"),
                    "xi_static": r.get("xi_static_pa_s_per_m"),
                    "coupling_number": abs(c["coupling_number"]),
                    "w": abs(c["w"]),
                    "tip_layer_um": c["tip_layer_um"],
                    "true_speed_um_per_s": abs(c["speed_um_per_s"]),
                    "measured_speed_um_per_s": abs(r["cell_speed_um_per_s"]),
                    # positive when it has the measured speed's sign (the axis sign is the pipeline's own)
                    "predicted_speed_um_per_s": math.copysign(1.0, r["cell_speed_um_per_s"])
                    * r.get("predicted_speed_um_per_s", np.nan),
                    "true_alpha": c["alpha"],
                    "alpha": r.get("alpha"),
                    "true_eta_h": c["eta_h_pa_s_m"],
                    "eta_h": r.get("eta_h_pa_s_m"),
                    "true_gamma": c["gamma"],
                    "gamma": r.get("gamma"),
                    "true_delta_v_um_per_s": abs(c["delta_v_um_per_s"]),
                    "delta_v_um_per_s": sign
                    * math.copysign(1.0, c["delta_v_um_per_s"])
                    * r.get("delta_v_um_per_s", np.nan),
                    "true_vm_um_per_s": abs(c["vm_um_per_s"]),
                    "vm_um_per_s": sign * math.copysign(1.0, c["vm_um_per_s"]) * r.get("vm_um_per_s", np.nan),
                    "seconds": times.get((report.stem, r["sequence"]), {}).get("seconds"),
                    "fit_seconds": times.get((report.stem, r["sequence"]), {}).get("timings", {}).get("fit"),
                }
            )
    return result


def summary(table: pd.DataFrame) -> str:
    ok = table[table["status"] == "ok"]
    det = ok[ok["identifiability"] == "determined"]
    err = (det["xi"] / det["true_xi"] - 1).abs()
    width = det["xi_high"] - det["xi_low"]
    outside = np.maximum(det["xi_low"] - det["true_xi"], det["true_xi"] - det["xi_high"]).clip(lower=0)
    covered = (det["xi_low"] <= det["true_xi"]) & (det["true_xi"] <= det["xi_high"])
    speed = (ok["predicted_speed_um_per_s"] / ok["measured_speed_um_per_s"] - 1).abs()
    static = (ok["xi_static"] / ok["true_xi"] - 1).abs()
    lines = [
        "# Crawling cells: motile fit of xi against the truth (workflows/benchmark_motile.py)",
        "",
        f"{len(table)} sequences ({table['seed'].nunique()} seeds x {len(table) // max(table['seed'].nunique(), 1)}), "
        f"{len(ok)} ok; E = {', '.join(f'{e:g}' for e in sorted(table['young_modulus_kpa'].unique()))} kPa; "
        f"coupling 3 xi V/(2E) "
        f"{table['coupling_number'].min():.2f}-{table['coupling_number'].max():.2f}; tip layers "
        f"{table['tip_layer_um'].min():.1f}-{table['tip_layer_um'].max():.1f} um.",
        "",
        "| figure | value | issue's target |",
        "|---|---|---|",
        f"| motile model used (crawling / measured flow) | {int((ok['motile_model'] == 'crawling').sum())} / "
        f"{int((ok['motile_model'] == 'measured flow').sum())} | |",
        f"| flagged undetermined (not 'determined') | {len(ok) - len(det)} of {len(ok)} | <= 1 in 6 |",
        f"| max abs xi error, determined fits | {err.max():.3f} | < 0.10 |",
        f"| median abs xi error, determined fits | {err.median():.3f} | < 0.05 |",
        f"| intervals covering the truth | {int(covered.sum())} of {len(det)} | |",
        f"| max (distance of the truth outside / width) | {(outside / width).max():.2f} | <= 1 |",
        f"| max abs (predicted speed / measured - 1) | {speed.max():.4f} | < 0.05 |",
        f"| median abs static closed-form xi error (for comparison) | {static.median():.3f} | |",
        f"| median seconds per sequence (of them the fit) | {ok['seconds'].median():.0f} "
        f"({ok.get('fit_seconds', ok['seconds']).median():.0f}) | |",
        "",
    ]
    return "\n".join(lines)


def array_rows(seed: int) -> list[dict]:
    """The fit alone on the synthetic truth (no images): beads at random rest
    positions under the cell displaced by the generator's Boussinesq-Cerruti
    field of the wave's traction (their transverse offsets included), with a
    per-bead localisation error (30 nm, shared by its frames) and a per-frame
    one (10 nm); PIV vectors = the wave's flow averaged over a 5.12 um window
    (32 px at 0.16 um), placed as pipeline.piv places them, with 5 nm/s noise."""
    from pipeline.model.friction import fit_friction

    rng = np.random.default_rng([seed, 12])
    out = []
    for cname, seqs in synth.experiment_plan(seed=seed, preset="crawling").items():
        for name, p in seqs.items():
            p = synth.with_crawling_speed(p)
            cw = synth.crawling_wave(p)
            L, D, E = p.cell_length_um * 1e-6, p.track_width_um * 1e-6, p.young_modulus_kpa * 1e3
            n_beads, n_frames = int(0.5 * p.cell_length_um * p.track_width_um), 8
            xb, yb = rng.uniform(-1, 1, n_beads), rng.uniform(-0.5, 0.5, n_beads) * D
            ua, _ = synth.strip_displacement(
                xb * L / 2, yb, lambda s: cw.traction(2 * s / L), L, D, E, rule=synth._TWO_SIDED_RULE
            )
            x = np.tile(xb, n_frames)
            u = np.tile(ua, n_frames) + np.tile(rng.normal(0, 30e-9, n_beads), n_frames) + rng.normal(0, 10e-9, x.size)
            h = 5.12e-6 / L
            fx = rng.uniform(-1, 1, 3000)
            lo, hi = np.maximum(fx - h, -1), np.minimum(fx + h, 1)
            g, gw = np.polynomial.legendre.leggauss(16)
            flow = lambda t: synth.flow_profile_um_per_s(t, p) * 1e-6  # noqa: E731
            fv = np.sum(flow(0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * g) * gw / 2, axis=1)
            fv += rng.normal(0, 5e-9, fv.size)
            fx = 0.5 * (lo + hi)
            t0 = time.perf_counter()
            fit = fit_friction(
                x,
                u,
                np.polyfit(fx, fv, 1)[0],
                L,
                D,
                E,
                flow_x=fx,
                flow_v=fv,
                flow_groups=np.arange(fx.size) % (n_frames - 1),
                cell_speed=cw.speed,
                groups=np.tile(np.arange(n_beads), n_frames),
                group_name="beads",
                flow_window_m=5.12e-6,
            )
            c = synth.crawling_truth(p)
            out.append(
                {
                    "seed": seed,
                    "condition": cname,
                    "sequence": name,
                    "status": "ok",
                    "young_modulus_kpa": p.young_modulus_kpa,
                    "model": fit.model,
                    "motile_model": fit.motile_model,
                    "identifiability": fit.identifiability,
                    "true_xi": p.xi_pa_s_per_m,
                    "xi": fit.xi,
                    "xi_low": fit.xi_low,
                    "xi_high": fit.xi_high,
                    "xi_static": fit.xi_static,
                    "coupling_number": abs(c["coupling_number"]),
                    "w": abs(c["w"]),
                    "tip_layer_um": c["tip_layer_um"],
                    "true_speed_um_per_s": abs(c["speed_um_per_s"]),
                    "measured_speed_um_per_s": abs(cw.speed) * 1e6,
                    # same convention as the image benchmark: positive when it has the measured speed's sign
                    "predicted_speed_um_per_s": math.copysign(1.0, cw.speed) * fit.crawling.predicted_speed * 1e6,
                    "true_alpha": c["alpha"],
                    "alpha": fit.crawling.alpha,
                    "true_eta_h": c["eta_h_pa_s_m"],
                    "eta_h": fit.crawling.eta_h,
                    "true_gamma": c["gamma"],
                    "gamma": fit.crawling.gamma,
                    "true_delta_v_um_per_s": abs(c["delta_v_um_per_s"]),
                    "delta_v_um_per_s": math.copysign(1.0, c["delta_v_um_per_s"]) * fit.crawling.delta_v * 1e6,
                    "true_vm_um_per_s": abs(c["vm_um_per_s"]),
                    "vm_um_per_s": math.copysign(1.0, c["vm_um_per_s"]) * fit.crawling.vm * 1e6,
                    "seconds": time.perf_counter() - t0,
                }
            )
            print(
                f"  {cname}/{name}: xi/true {fit.xi / p.xi_pa_s_per_m:.3f} ({fit.motile_model}, {fit.identifiability})",
                flush=True,
            )
    return out


def main_(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--work", type=Path, default=ROOT / ".benchmark-motile")
    parser.add_argument(
        "--arrays",
        action="store_true",
        help="the fit alone on the synthetic truth (no images, minutes instead of hours)",
    )
    args = parser.parse_args(argv)
    table = []
    for seed in args.seeds:
        t0 = time.perf_counter()
        if args.arrays:
            table += array_rows(seed)
        else:
            exp = experiment(args.work, seed)
            out = analyse(exp)
            table += rows(exp, out, seed)
        print(f"seed {seed}: {time.perf_counter() - t0:.0f} s", flush=True)
    df = pd.DataFrame(table)
    OUT.mkdir(parents=True, exist_ok=True)
    stem = "motile_fit" if args.arrays else "motile"
    df.to_csv(OUT / f"{stem}_results.csv", index=False, float_format="%.6g")
    text = summary(df)
    if args.arrays:
        text = text.replace("# Crawling cells:", "# Crawling cells (fit alone, no images):", 1)
    (OUT / f"{stem}_summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main_())
