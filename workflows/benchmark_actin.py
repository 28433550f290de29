"""Benchmark of the actin flow: accuracy and cost of the PIV settings.

Two synthetic scenes with a known flow v = v1 x along the cell axis:

* ``synth``: :func:`pipeline.synth.make_sequence` (the project's generator:
  fading, turning-over speckles on diffuse actin, ~0.5 texture SNR per pixel,
  camera noise), 0.16 um/px, a 50 x 13 um cell, tip speed 0.05 um/s = 1.6
  px per frame;
* ``texture``: a band-limited random texture (SNR ~6) in a static capsule,
  advected by the same kind of field (2 px per frame at the tips): the
  algorithmic floor.

For every setting (multi-pass window deformation with several window/pass
choices, OpenCV Farneback and DIS, and a single-pass correlation as the
baseline, all run in this process) it reports the median time per frame pair,
the RMS vector error (px, axial and across the axis, against the true field
at the vector position), and v1 from the per-frame fits through the origin
(as the paper) as a ratio to the truth, with its frame-to-frame standard error.

Run: ``python workflows/benchmark_actin.py [--pairs N]`` (a few minutes).
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np
import pandas as pd
from scipy import ndimage as ndi
from scipy.special import erfc

from pipeline import synth
from pipeline.config import PIVSettings
from pipeline.stages.mask import segment_stack
from pipeline.stages.piv import piv_pair
from pipeline.stages.projection import flow_slope

SETTINGS = {
    "single pass 32 (baseline)": PIVSettings(windows=(32,)),
    "windef 64-32": PIVSettings(windows=(64, 32)),
    "windef 64-32-32-32 (default)": PIVSettings(),
    "windef 64-32-32-32 overlap 75%": PIVSettings(overlap=0.75),
    "windef 64-64-64": PIVSettings(windows=(64, 64, 64)),
    "windef 64-32-16-16-16": PIVSettings(windows=(64, 32, 16, 16, 16)),
    "windef default, no taper": PIVSettings(edge_margin_px=0.0),
    "farneback 31": PIVSettings(method="farneback"),
    "farneback 31 overlap 75%": PIVSettings(method="farneback", overlap=0.75),
    "dis medium": PIVSettings(method="dis"),
}


def synth_scene(n_frames: int, seed: int):
    p = synth.SceneParams(n_frames=n_frames, drift_step_px=0.0)  # registered stack
    seq = synth.make_sequence(p, np.random.default_rng(seed))
    axis = np.array([np.cos(np.radians(p.angle_deg)), np.sin(np.radians(p.angle_deg))])
    centre = np.asarray(p.centre0_xy_px)
    length = p.cell_length_um / p.pixel_size_um
    v1_px = p.v1_um_per_s * p.frame_interval_s / p.pixel_size_um
    cells = segment_stack(seq.actin, blank=seq.blank, pixel_size_um=p.pixel_size_um)
    masks = [c.mask for c in cells]
    return seq.actin.astype(float), masks, centre, axis, length, v1_px


def texture_scene(n_frames: int, seed: int):
    shape, centre, angle, length, width, v1_px = (240, 400), (200.3, 120.6), -25.0, 300.0, 60.0, 2.0
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[: shape[0], : shape[1]].astype(float)
    axis = np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle))])
    s = (xx - centre[0]) * axis[0] + (yy - centre[1]) * axis[1]
    t = -(xx - centre[0]) * axis[1] + (yy - centre[1]) * axis[0]
    h, r = (length - width) / 2, width / 2
    env = 0.5 * erfc((np.hypot(s - np.clip(s, -h, h), t) - r) / (np.sqrt(2) * 1.5))
    d = v1_px * 2 * s / length
    pad = 40
    tex = ndi.gaussian_filter(rng.standard_normal((shape[0] + 2 * pad, shape[1] + 2 * pad)), 1.5)
    tex /= tex.std()
    frames = []
    for k in range(n_frames):
        tk = k - (n_frames - 1) / 2
        sample = ndi.map_coordinates(tex, (yy - tk * d * axis[1] + pad, xx - tk * d * axis[0] + pad), order=3)
        frames.append(rng.poisson(300 * (0.2 + env * (1 + 0.4 * sample).clip(0))).astype(float))
    return np.stack(frames), [env > 0.5] * n_frames, np.asarray(centre), axis, length, v1_px


def evaluate(stack, masks, centre, axis, length, v1_px, settings):
    times, ax_err, perp_err, xs, vs, fs = [], [], [], [], [], []
    normal = np.array([-axis[1], axis[0]])
    for k in range(len(stack) - 1):
        m = masks[k] & masks[k + 1]
        t0 = time.perf_counter()
        f = piv_pair(stack[k], stack[k + 1], settings=settings, mask=m)
        times.append(time.perf_counter() - t0)
        ins = f.inside
        px, py = f.x[ins], f.y[ins]
        x = 2 * ((px - centre[0]) * axis[0] + (py - centre[1]) * axis[1]) / length
        vec = np.column_stack([f.u[ins], f.v[ins]])
        axial = vec @ axis
        keep = np.abs(x) <= 1
        ax_err.append(axial[keep] - v1_px * x[keep])
        perp_err.append((vec @ normal)[keep])
        xs.append(x[keep])
        vs.append(axial[keep])
        fs.append(np.full(keep.sum(), k))
    slope = flow_slope(np.concatenate(xs), np.concatenate(vs), np.concatenate(fs))
    ax_err, perp_err = np.concatenate(ax_err), np.concatenate(perp_err)
    return {
        "time_s": float(np.median(times)),
        "vectors": int(len(ax_err) / (len(stack) - 1)),
        "rms_axial_px": float(np.sqrt(np.mean(ax_err**2))),
        "rms_perp_px": float(np.sqrt(np.mean(perp_err**2))),
        "v1_ratio": slope.v1 / v1_px,
        "v1_ratio_sem": slope.v1_sem / abs(v1_px),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=6, help="frame pairs per scene (default 6)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    scenes = {
        "synth": synth_scene(args.pairs + 1, args.seed),
        "texture": texture_scene(args.pairs + 1, args.seed),
    }
    rows = []
    for scene, data in scenes.items():
        # Warm-up (imports, FFT plans) outside the timings.
        piv_pair(data[0][0], data[0][1], mask=data[1][0])
        for name, settings in SETTINGS.items():
            res = evaluate(*data, settings)
            rows.append({"scene": scene, "setting": name, **res})
    table = pd.DataFrame(rows)
    base = table[table.setting.str.contains("baseline")].set_index("scene")["time_s"]
    table["time_vs_baseline"] = table["time_s"] / table["scene"].map(base)
    pd.set_option("display.width", 200)
    pd.set_option("display.max_columns", 20)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))


if __name__ == "__main__":
    main()
