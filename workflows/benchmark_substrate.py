"""Benchmark of the substrate channel: drift registration and bead displacements.

Synthetic 384 x 384 scenes with a known answer (tests/_bead_scenes.py): beads
rendered as pixel-integrated Gaussians (PSF SD 1.5 px) with Poisson + read
noise and a camera offset, 4 frames with a known drift, a rest image drifted
by (13.4, -9.7) px, a cell (ellipse 40 x 10.4 um at 0.2 um/px) whose gel is
pulled towards its centre (3 px at the tips) and displaced by 3 px as a whole
(the net shift that biases a whole-frame registration).

Conditions: "realistic" (0.006 beads/px^2, 2000 photons per bead on 100 per
px, peak 14 noise SDs), "crowded" (0.015 beads/px^2 = 0.37 /um^2, tips at 4 px), "poor" (600
photons per bead: peak 4 noise SDs).

For every user-selectable setting it reports, as medians over seeds, the time
per image and the accuracy, with ratios against baselines run in the same
process: whole-frame registration for the drift, and trackpy defaults
(``locate(image, 11)``, ``link`` with a 5 px search range, rest image as frame
0) for the bead displacements.

Run: ``python workflows/benchmark_substrate.py [--seeds N] [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from _bead_scenes import make_scene, score_displacements  # noqa: E402

from pipeline.stages.beads import bead_displacements, localization_crlb, locate_beads  # noqa: E402
from pipeline.config import BeadSettings, RegistrationSettings  # noqa: E402
from pipeline.stages.registration import estimate_drift  # noqa: E402

PX_UM = 0.2
# Columns of the bead table: locate_s / link_s time per image; loc_vs_crb RMS
# localisation error of isolated beads / Cramer-Rao bound; disp_rms_px RMS
# displacement error of the correctly linked rows (all beads), disp_vs_crb the
# same / (sqrt(2) x bound); *_under_* under the cell only (few beads: noisy);
# completeness: fraction of the trackable beads (isolated by 3 sigma, inside
# every frame) followed correctly in every frame; mislinked: fraction of rows
# off by > 1 px.
SHAPE = (384, 384)
N_FRAMES = 4
CONDITIONS = {
    "realistic": dict(density=0.006),
    "crowded": dict(density=0.015, peak_px=4.0),
    "poor": dict(density=0.006, amplitude=600.0),
}
REG = RegistrationSettings(cell_margin_um=3.0)


def scene(condition: str, seed: int):
    return make_scene(
        shape=SHAPE,
        n_frames=N_FRAMES,
        half_axes=(100.0, 26.0),
        patch_px=(3.0, 0.0),
        seed=seed,
        **CONDITIONS[condition],
    )


# ------------------------------------------------------------------ registration
REG_CONFIGS = {
    "whole-frame (baseline)": RegistrationSettings(method="whole-frame"),
    "far-field, correlation only, upsample 10": dataclasses.replace(REG, refine_with_beads=False, upsample_factor=10),
    "far-field, correlation only, upsample 50": dataclasses.replace(REG, refine_with_beads=False, upsample_factor=50),
    "far-field, correlation only, upsample 100": dataclasses.replace(REG, refine_with_beads=False, upsample_factor=100),
    "far-field + beads (default)": REG,
}


def bench_registration(seeds):
    rows = []
    for cond in CONDITIONS:
        for seed in seeds:
            sc = scene(cond, seed)
            for name, st in REG_CONFIGS.items():
                t0 = time.perf_counter()
                d = estimate_drift(sc.stack, sc.rest, sc.cell, pixel_size_um=PX_UM, settings=st)
                dt = time.perf_counter() - t0
                err = np.vstack([d.frames_xy[1:] - sc.drift_xy[1:], (d.rest_xy - sc.rest_xy)[None]])
                rows.append(
                    dict(
                        condition=cond,
                        seed=seed,
                        config=name,
                        time_per_image_s=dt / (N_FRAMES),
                        rms_px=float(np.sqrt(np.mean(err**2))),
                        rest_err_px=float(np.hypot(*(d.rest_xy - sc.rest_xy))),
                    )
                )
    df = pd.DataFrame(rows)
    med = df.groupby(["condition", "config"], sort=False)[["time_per_image_s", "rms_px", "rest_err_px"]].median()
    base = med.xs("whole-frame (baseline)", level="config")
    med["rms_vs_whole"] = med["rms_px"] / base["rms_px"].reindex(med.index.get_level_values(0)).to_numpy()
    med["time_vs_whole"] = (
        med["time_per_image_s"] / base["time_per_image_s"].reindex(med.index.get_level_values(0)).to_numpy()
    )
    return med


# ------------------------------------------------------------------ beads
BEAD_CONFIGS = {
    "gaussian (default)": BeadSettings(),
    "gaussian, 3 fit iterations": BeadSettings(fit_iterations=3),
    "centroid, diameter 6 sigma": BeadSettings(refine="centroid"),
    "centroid, 1 trackpy iteration": BeadSettings(refine="centroid", max_iterations=1),
    "centroid, diameter 4 sigma (7 px)": BeadSettings(refine="centroid", diameter_px=7),
    "centroid, diameter 8 sigma (13 px)": BeadSettings(refine="centroid", diameter_px=13),
    "gaussian, diameter 13 px": BeadSettings(diameter_px=13),
}


def trackpy_defaults_table(sc, drift, max_disp_px=5.0):
    """Baseline: trackpy defaults (locate(image, 11), link with rest first)."""
    import trackpy

    frames = []
    images = [sc.rest] + list(sc.stack)
    shifts = [drift.rest_xy] + list(drift.frames_xy)
    for i, (im, s) in enumerate(zip(images, shifts)):
        f = trackpy.locate(im, 11)[["x", "y"]].copy()
        f["x"] -= s[0]
        f["y"] -= s[1]
        f["frame"] = i
        frames.append(f)
    linked = trackpy.link(pd.concat(frames, ignore_index=True), max_disp_px, memory=0)
    rest = linked[linked["frame"] == 0].set_index("particle")[["x", "y"]]
    later = linked[linked["frame"] > 0]
    later = later[later["particle"].isin(rest.index)]
    full = later.groupby("particle")["frame"].nunique() == N_FRAMES
    later = later[later["particle"].isin(full[full].index)]
    r = rest.loc[later["particle"]].to_numpy()
    return pd.DataFrame(
        {
            "bead": later["particle"].to_numpy(),
            "frame": later["frame"].to_numpy() - 1,
            "x_px": r[:, 0],
            "y_px": r[:, 1],
            "dx_px": later["x"].to_numpy() - r[:, 0],
            "dy_px": later["y"].to_numpy() - r[:, 1],
        }
    )


def isolated_localisation(sc, found, frame=0):
    """Per-axis RMS error of isolated beads (no other within 4 sigma) in a frame."""
    from scipy.spatial import cKDTree

    true = sc.beads_xy + sc.disp_xy + sc.drift_xy[frame]
    iso = cKDTree(true).query(true, k=2)[0][:, 1] > 4 * sc.sigma
    inside = np.all((true > 8) & (true < np.array(SHAPE[::-1]) - 9), axis=1)
    d, j = cKDTree(found[["x", "y"]].to_numpy()).query(true[iso & inside])
    ok = d < 1
    err = found[["x", "y"]].to_numpy()[j[ok]] - true[iso & inside][ok]
    return float(np.sqrt(np.mean(err**2)))


def bench_beads(seeds):
    import trackpy  # noqa: F401  (import outside the timings)

    rows = []
    for cond in CONDITIONS:
        for seed in seeds:
            sc = scene(cond, seed)
            drift = estimate_drift(sc.stack, sc.rest, sc.cell, pixel_size_um=PX_UM, settings=REG)
            crb = localization_crlb(sc.amplitude, sc.sigma, sc.background, sc.read_noise)
            for name, bs in BEAD_CONFIGS.items():
                t0 = time.perf_counter()
                found = [locate_beads(im, settings=bs) for im in [*sc.stack, sc.rest]]
                t1 = time.perf_counter()
                try:
                    tab = bead_displacements(
                        sc.rest,
                        sc.stack,
                        drift,
                        pixel_size_um=PX_UM,
                        settings=bs,
                        rest_beads=found[-1],
                        frame_beads=found[:-1],
                    )
                    s = score_displacements(sc, tab)
                except Exception as e:  # a setting may fail outright on a condition: report it
                    logging.warning("%s / %s: %s", cond, name, e)
                    s = dict(rms=np.nan, rms_under=np.nan, completeness=0.0, mislinked=np.nan)
                t2 = time.perf_counter()
                rows.append(
                    dict(
                        condition=cond,
                        seed=seed,
                        config=name,
                        locate_s=(t1 - t0) / (N_FRAMES + 1),
                        link_s=(t2 - t1) / N_FRAMES,
                        loc_vs_crb=isolated_localisation(sc, found[0]) / crb,
                        disp_rms_px=s["rms"],
                        disp_vs_crb=s["rms"] / (np.sqrt(2) * crb),
                        disp_rms_under_px=s["rms_under"],
                        n_under=s.get("n_under", 0),
                        completeness=s["completeness"],
                        mislinked=s["mislinked"],
                    )
                )
            # Baseline: trackpy defaults.
            t0 = time.perf_counter()
            tab = trackpy_defaults_table(sc, drift)
            t2 = time.perf_counter()
            s = score_displacements(sc, tab)
            import trackpy as tp

            f0 = tp.locate(sc.stack[0], 11)
            rows.append(
                dict(
                    condition=cond,
                    seed=seed,
                    config="trackpy defaults (baseline)",
                    locate_s=(t2 - t0) / (N_FRAMES + 1),
                    link_s=0.0,
                    loc_vs_crb=isolated_localisation(sc, f0) / crb,
                    disp_rms_px=s["rms"],
                    disp_vs_crb=s["rms"] / (np.sqrt(2) * crb),
                    disp_rms_under_px=s["rms_under"],
                    n_under=s["n_under"],
                    completeness=s["completeness"],
                    mislinked=s["mislinked"],
                )
            )
    df = pd.DataFrame(rows)
    cols = [
        "locate_s",
        "link_s",
        "loc_vs_crb",
        "disp_rms_px",
        "disp_vs_crb",
        "disp_rms_under_px",
        "n_under",
        "completeness",
        "mislinked",
    ]
    med = df.groupby(["condition", "config"], sort=False)[cols].median()
    base = med.xs("trackpy defaults (baseline)", level="config")
    lvl = med.index.get_level_values(0)
    med["time_vs_trackpy"] = (med["locate_s"] + med["link_s"]) / (base["locate_s"] + base["link_s"]).reindex(
        lvl
    ).to_numpy()
    med["disp_rms_vs_trackpy"] = med["disp_rms_px"] / base["disp_rms_px"].reindex(lvl).to_numpy()
    med["completeness_vs_trackpy"] = med["completeness"] / base["completeness"].reindex(lvl).to_numpy()
    return med


# ------------------------------------------------------------------ pipeline.synth
SYNTH_CASES = {
    "synth default (xi 1e10, E 5 kPa, 0.5 beads/um^2)": dict(),
    "synth large displacement (xi 3e10, 0.3 beads/um^2)": dict(bead_density_per_um2=0.3, xi_pa_s_per_m=3e10),
}


def bench_synth(seed=1):
    """One pipeline.synth sequence per case (Boussinesq-Cerruti strip field,
    512^2 px at 0.16 um, 15 frames): drift and displacements under the cell."""
    from scipy.spatial import cKDTree

    from pipeline import synth

    rows = []
    for name, kw in SYNTH_CASES.items():
        P = synth.SceneParams(**kw)
        seq = synth.make_sequence(P, np.random.default_rng(seed))
        p = P.pixel_size_um
        masks = [
            synth.cell_mask(
                P.shape_yx,
                tuple(c),
                seq.axis_angle_deg,
                seq.cell_length_um[i] / p,
                P.track_width_um / p,
                P.cell_edge_um / p,
                P.cell_corner_radius_um / p,
            )
            > 0.5
            for i, c in enumerate(seq.centre_xy_px)
        ]
        exclude = np.logical_or.reduce(masks)
        for reg_name, reg in (
            ("whole-frame", RegistrationSettings(method="whole-frame")),
            ("far-field", RegistrationSettings()),
        ):
            d = estimate_drift(seq.beads, seq.rest, exclude, pixel_size_um=p, settings=reg)
            err = np.vstack([d.frames_xy - seq.shift_xy, (d.rest_xy - seq.rest_shift_xy)[None]])
            rows.append(
                dict(case=name, setting=f"registration {reg_name}", drift_rms_px=float(np.sqrt(np.mean(err**2))))
            )
        for bname, bs in (
            ("beads default", BeadSettings()),
            ("beads outlier_floor_px=2", BeadSettings(outlier_floor_px=2.0)),
        ):
            t0 = time.perf_counter()
            tab = bead_displacements(seq.rest, seq.beads, d, pixel_size_um=p, settings=bs)
            dt = time.perf_counter() - t0
            first = tab.groupby("bead")[["x_px", "y_px"]].first()
            dist, j = cKDTree(seq.bead_rest_xy).query(first.to_numpy())
            jj = j[tab["bead"].to_numpy()]
            e = (tab[["dx_um", "dy_um"]].to_numpy() - seq.bead_disp_um[tab["frame"].to_numpy(), jj]) / p
            en = np.hypot(e[:, 0], e[:, 1])
            H, W = P.shape_yx
            yi = np.clip(np.rint(tab["y_px"]).astype(int), 0, H - 1)
            xi = np.clip(np.rint(tab["x_px"]).astype(int), 0, W - 1)
            under = exclude[yi, xi]
            q = seq.bead_rest_xy
            qi = np.all((q >= 5) & (q <= np.array([W, H]) - 6), axis=1)
            true_under = (
                qi
                & exclude[
                    np.clip(np.rint(q[:, 1]).astype(int), 0, H - 1), np.clip(np.rint(q[:, 0]).astype(int), 0, W - 1)
                ]
            )
            found = np.zeros(len(q), bool)
            found[j[dist < 1]] = True
            rows.append(
                dict(
                    case=name,
                    setting=bname,
                    time_per_frame_s=dt / P.n_frames,
                    max_true_disp_px=float(np.abs(seq.bead_disp_um).max() / p),
                    disp_rms_under_px=float(np.sqrt(np.mean(e[under & (en < 1)] ** 2))),
                    mislinked_under=float(np.mean(en[under] > 1)),
                    beads_under_found=float(np.mean(found[true_under])),
                )
            )
    return pd.DataFrame(rows).set_index(["case", "setting"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="repeats (different scenes) per condition")
    ap.add_argument("--quick", action="store_true", help="1 seed, for a smoke run")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    logging.getLogger("trackpy").setLevel(logging.WARNING)
    import trackpy

    trackpy.quiet()  # trackpy.link logs every frame at INFO
    warnings.filterwarnings("ignore")
    seeds = list(range(1 if args.quick else args.seeds))
    pd.set_option("display.width", 200)
    pd.set_option("display.max_columns", 20)
    print(f"# Substrate benchmark: {SHAPE[0]}x{SHAPE[1]} px, {N_FRAMES} frames, medians over {len(seeds)} seeds\n")
    t = time.perf_counter()
    print("## Drift registration (errors in px over frames 1.. and the rest image)\n")
    print(bench_registration(seeds).round(4).to_string())
    print("\n## Bead localisation and displacements (times in s per image)\n")
    print(bench_beads(seeds).round(3).to_string())
    print("\n## pipeline.synth sequences (one seed; drift over all frames and the rest image)\n")
    print(bench_synth().round(4).to_string())
    print(f"\n(total {time.perf_counter() - t:.0f} s)")


if __name__ == "__main__":
    main()
