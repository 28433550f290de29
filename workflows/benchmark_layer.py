"""xi on gels of finite thickness, with and without the thickness given (issue 19).

Run from the repository root (not part of the test suite)::

    python workflows/benchmark_layer.py            # both parts (~30 min on the shared machine)
    python workflows/benchmark_layer.py --physics  # exact displacements only (~3 min)
    python workflows/benchmark_layer.py --images   # full pipeline on rendered scenes only
    python workflows/benchmark_layer.py --summary  # rewrite layer_summary.md from the CSVs

1. ``physics``: bead displacements straight from the generator's bonded-layer
   field (``pipeline.synth.LayerCorrection``: real-space Hankel transforms of
   the layer's compliance, 2-D Gauss over the strip, independent of the
   estimator's 1-D Fourier route), beads spread over the track, no noise:
   gels of 10-200 um under cells of 30-60 um on 10 and 13 um tracks, static
   and crawling cells.  xi fitted with the thickness given (substrate "auto"),
   and with the half-space kernel (the thickness not given).
2. ``images``: clean rendered scenes (``high-snr`` photons) of static cells
   on such gels through the whole pipeline (``accurate`` preset) with the
   thickness in ``experiment.toml``; the half-space xi of the same beads is
   the static xi over the reported ``thickness_effect``.

Writes ``workflows/benchmark/layer_physics.csv``, ``layer_images.csv`` and
``layer_summary.md``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline import synth  # noqa: E402
from pipeline.config import FitSettings, preset  # noqa: E402
from pipeline.io import load_experiment, load_sequence  # noqa: E402
from pipeline.model.friction import fit_friction  # noqa: E402
from pipeline.run import analyse_sequence  # noqa: E402

log = logging.getLogger("benchmark_layer")
OUT = ROOT / "workflows" / "benchmark"
THICKNESSES_UM = (10.0, 15.0, 25.0, 40.0, 70.0, 120.0, 200.0)
LENGTHS_UM = (30.0, 45.0, 60.0)
WIDTHS_UM = (10.0, 13.0)
E_PA, XI, V1 = 8e3, 1.5e10, -0.05e-6


def physics_case(length_um, width_um, thickness_um, speed_um_s, seed, n=800):
    """Fit exact generator displacements with and without the thickness."""
    params = synth.SceneParams(
        cell_length_um=length_um,
        track_width_um=width_um,
        gel_thickness_um=thickness_um,
        young_modulus_kpa=E_PA / 1e3,
        xi_pa_s_per_m=XI,
        v1_um_per_s=V1 * 1e6,
        cell_speed_um_per_s=speed_um_s,
    )
    rng = np.random.default_rng(seed)
    Lm, dm = length_um * 1e-6, width_um * 1e-6
    a, b = rng.uniform(-Lm / 2, Lm / 2, n), rng.uniform(-dm / 2, dm / 2, n)
    t0 = time.perf_counter()
    gel = synth._layer_for(params, 2 * Lm)
    traction = synth._traction_fn(params, gel)
    ua, _ = synth.strip_displacement(a, b, lambda s: traction(2 * s / Lm), Lm, dm, E_PA)
    ca, _ = gel.strip(a, b, lambda s: traction(2 * s / Lm), Lm, dm)
    t_gen = time.perf_counter() - t0
    x, u = 2 * a / Lm, ua - ca
    fx = np.linspace(-1, 1, 101)
    kw = dict(y=b, cell_speed=speed_um_s * 1e-6, flow_x=fx, flow_v=V1 * fx, settings=FitSettings(n_bootstrap=20))
    if speed_um_s:
        kw.pop("y")  # the motile model is width-averaged
    t0 = time.perf_counter()
    fit = fit_friction(x, u, V1, Lm, dm, E_PA, gel_thickness_m=thickness_um * 1e-6, **kw)
    t_fit = time.perf_counter() - t0
    half = fit_friction(x, u, V1, Lm, dm, E_PA, **kw)
    return {
        "length_um": length_um,
        "track_width_um": width_um,
        "gel_thickness_um": thickness_um,
        "l_over_h": length_um / thickness_um,
        "cell_speed_um_per_s": speed_um_s,
        "model": fit.model,
        "substrate": fit.substrate.model,
        "thickness_effect": fit.substrate.thickness_effect,
        "xi_rel_err_given": fit.xi / XI - 1,
        "xi_rel_err_half_space": half.xi / XI - 1,
        "seconds_generator": t_gen,
        "seconds_fit": t_fit,
    }


def run_physics():
    rows = []
    for k, (L, d, H) in enumerate((L, d, H) for L in LENGTHS_UM for d in WIDTHS_UM for H in THICKNESSES_UM):
        rows.append(physics_case(L, d, H, 0.0, seed=k))
        log.info("static %s", rows[-1])
    for k, H in enumerate((10.0, 25.0, 70.0)):
        rows.append(physics_case(45.0, 10.0, H, 0.04, seed=100 + k, n=500))
        log.info("motile %s", rows[-1])
    df = pd.DataFrame(rows)
    df.to_csv(OUT / "layer_physics.csv", index=False, float_format="%.6g")
    return df


IMAGE_SCENE = dict(
    pixel_size_um=0.2,
    shape_yx=(320, 448),
    n_frames=10,
    bead_photons=20000.0,
    read_noise_e=1.0,
    actin_diffuse_photons=1000.0,
    speckle_photons=12000.0,
    young_modulus_kpa=8.0,
    xi_pa_s_per_m=2e10,
    v1_um_per_s=-0.05,
    track_width_um=10.0,
    angle_deg=15.0,
)


def run_images(folder: Path, seeds=(0,)):
    rows = []
    settings = preset("accurate")
    for L in (30.0, 60.0):
        for H in (10.0, 25.0, 70.0, 200.0):
            for seed in seeds:
                exp = folder / f"L{L:g}_H{H:g}_s{seed}"
                if not (exp / "experiment.toml").exists():
                    synth.write_experiment(
                        exp,
                        seed=seed,
                        preset="default",
                        conditions={"E8kPa": 8.0},
                        n_sequences=1,
                        cell_length_um=L,
                        gel_thickness_um=H,
                        **IMAGE_SCENE,
                    )
                (info,) = load_experiment(exp).sequences
                truth = json.loads((synth.truth_dir(exp) / "truth.json").read_text())
                t = next(iter(next(iter(truth["conditions"].values()))["sequences"].values()))
                t0 = time.perf_counter()
                row = analyse_sequence(load_sequence(info), info.acquisition, settings).row
                effect = row["thickness_effect"]
                rows.append(
                    {
                        "length_um": L,
                        "gel_thickness_um": H,
                        "l_over_h": L / H,
                        "seed": seed,
                        "substrate": row["substrate"],
                        "thickness_effect": effect,
                        "model": row["model"],
                        "xi_rel_err_given": row["xi_pa_s_per_m"] / t["xi_pa_s_per_m"] - 1,
                        "xi_rel_err_half_space": row["xi_static_pa_s_per_m"] / effect / t["xi_pa_s_per_m"] - 1
                        if row["substrate"] == "layer"
                        else row["xi_static_pa_s_per_m"] / t["xi_pa_s_per_m"] - 1,
                        "xi_in_interval": row["xi_low_pa_s_per_m"] <= t["xi_pa_s_per_m"] <= row["xi_high_pa_s_per_m"],
                        "seconds": time.perf_counter() - t0,
                    }
                )
                log.info("images %s", rows[-1])
    df = pd.DataFrame(rows)
    df.to_csv(OUT / "layer_images.csv", index=False, float_format="%.6g")
    return df


def _md(df, cols):
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df[cols].iterrows():
        lines.append("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in r) + " |")
    return "\n".join(lines)


def summarise(phys, imgs):
    parts = ["# xi on gels of finite thickness (workflows/benchmark_layer.py)", ""]
    if phys is not None:
        st = phys[phys["cell_speed_um_per_s"] == 0]
        parts += [
            "## Exact displacements from the generator's layer field (no noise)",
            "",
            f"Static cells, {len(st)} scenes (L 30-60 um, delta 10/13 um, H 10-200 um): "
            f"|xi error| with the thickness given: max {st['xi_rel_err_given'].abs().max():.2g} "
            f"(layer kernel chosen: max {st.loc[st['substrate'] == 'layer', 'xi_rel_err_given'].abs().max():.2g}; "
            "half-space kept below the 1 % threshold otherwise); "
            f"half-space fit: from {100 * st['xi_rel_err_half_space'].max():+.2f} % to "
            f"{100 * st['xi_rel_err_half_space'].min():+.2f} %.",
            "",
            _md(
                phys.sort_values(["cell_speed_um_per_s", "l_over_h"]),
                [
                    "length_um",
                    "track_width_um",
                    "gel_thickness_um",
                    "cell_speed_um_per_s",
                    "model",
                    "substrate",
                    "xi_rel_err_given",
                    "xi_rel_err_half_space",
                ],
            ),
            "",
        ]
    if imgs is not None:
        parts += [
            "## Whole pipeline on clean rendered scenes (high-snr photons, accurate preset)",
            "",
            f"{len(imgs)} sequences: |xi error| with the thickness given: median "
            f"{imgs['xi_rel_err_given'].abs().median():.2g}, max {imgs['xi_rel_err_given'].abs().max():.2g}; "
            f"half-space fit of the same beads: median {imgs['xi_rel_err_half_space'].median():+.3f}, "
            f"worst {imgs['xi_rel_err_half_space'].min():+.3f}.",
            "",
            _md(
                imgs.sort_values(["l_over_h", "seed"]),
                [
                    "length_um",
                    "gel_thickness_um",
                    "seed",
                    "substrate",
                    "thickness_effect",
                    "xi_rel_err_given",
                    "xi_rel_err_half_space",
                    "xi_in_interval",
                ],
            ),
            "",
        ]
    (OUT / "layer_summary.md").write_text("\n".join(parts))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--physics", action="store_true")
    ap.add_argument("--images", action="store_true")
    ap.add_argument("--summary", action="store_true", help="only rewrite layer_summary.md from the CSVs")
    ap.add_argument("--work", default="/tmp/benchmark_layer", help="folder of the rendered scenes")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    both = not (args.physics or args.images or args.summary)
    OUT.mkdir(parents=True, exist_ok=True)
    phys = (
        run_physics()
        if (both or args.physics)
        else (pd.read_csv(OUT / "layer_physics.csv") if (OUT / "layer_physics.csv").exists() else None)
    )
    imgs = (
        run_images(Path(args.work))
        if (both or args.images)
        else (pd.read_csv(OUT / "layer_images.csv") if (OUT / "layer_images.csv").exists() else None)
    )
    summarise(phys, imgs)


if __name__ == "__main__":
    main()
