"""Realistic static-cell experiments from a generator that shares nothing with ``pipeline``.

Run from the repository root (not part of the test suite)::

    python workflows/independent_scenes.py OUT --sequences 2 --seed 0         # write OUT/ and OUT.truth.json
    python workflows/independent_scenes.py OUT --sequences 2 --seed 0 --run   # and analyse it, compare with the truth

``pipeline synth`` and the estimators were written by the same team, so a
shared misconception would pass every test. This generator is a second,
independent implementation of the forward problem and of the images, written
from the paper only (section 2 and section 6), with other choices wherever a
choice is free:

- the gel: the paper's Boussinesq-Cerruti kernel of an incompressible
  half-space, integrated over the traction strip with the lateral integral in
  closed form and the axial one by adaptive quadrature (``scipy.integrate.quad``
  with the log singularity as a break point); beads below the surface get the
  field at their own depth;
- the traction: ``xi * v1 * x / (L / 2)`` on the strip ``|y| < delta / 2`` between
  the cell's extreme points along the track (the paper's static law);
- actin: speckles born uniformly in the cell, advected by the flow
  ``v1 * x / (L / 2)`` along the track (positions ``x0 exp(v1 t / (L/2))``), with
  a finite lifetime, splatted at 2x oversampling, blurred, binned to camera
  pixels; a smooth cytoplasm under them; bleaching;
- beads: a Moffat PSF (not a Gaussian), integrated over each pixel, most of
  them in a surface layer, some deeper (wider, dimmer);
- the cell: an irregular outline (a fan-shaped front, a tapered tail, wavy
  edges) wider than the track; a neighbour off the track in some sequences;
- the camera: Poisson photons, read noise, a fixed offset per column, hot
  pixels in every image of both channels, off-centre vignetting; stage drift
  between frames and a larger shift of the rest and blank images;
- frames not square, a track at an angle, 12 frame pairs 4 s apart.

Nothing here imports ``pipeline``; ``--run`` calls the ``pipeline`` command as a
user would (``python -m pipeline run``) and reads its CSV reports.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import tifffile
from scipy import ndimage

ROOT = Path(__file__).resolve().parents[1]

PIXEL_UM = 0.18
FRAME_YX = (500, 640)
FRAME_INTERVAL_S = 4.0
N_FRAMES = 12
TRACK_UM = 10.0
CONDITIONS_KPA = {"soft": 5.0, "medium": 8.0, "stiff": 28.0}


@dataclass(frozen=True)
class Scene:
    """One static cell: everything the images are made from (lengths in um, speeds in um/s)."""

    young_modulus_pa: float
    xi_pa_s_per_m: float
    v1_um_per_s: float  # flow at the front tip x = +L/2 (negative: retrograde)
    half_length_um: float
    angle_deg: float
    centre_xy_um: tuple[float, float]
    lateral_offset_um: float  # the cell's midline relative to the track's centre line
    half_width_um: float  # at the cell's middle, > TRACK_UM / 2
    neighbour: bool
    neighbour_gain: float  # its brightness over the cell's
    seed: int


def _axes(angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    t = math.radians(angle_deg)
    return np.array([math.cos(t), math.sin(t)]), np.array([-math.sin(t), math.cos(t)])


def _track_coords(points_xy_um: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    e, n = _axes(scene.angle_deg)
    d = points_xy_um - np.asarray(scene.centre_xy_um)
    return d @ e, d @ n


# --- the gel -------------------------------------------------------------------------------------


def _lateral_integrals(a: np.ndarray, Y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Integrals over the strip's width (y' in [-delta/2, delta/2]) of the kernel's xx and yx
    entries times 4 pi E / 3, for the axial separations ``a = X - x'`` (um): dimensionless.

    With b = Y - y' and rho^2 = a^2 + z^2, the primitives in b of (2a^2 + b^2 + z^2) / r^3 and
    a b / r^3 are (2a^2 + z^2) b / (rho^2 r) + asinh(b / rho) - b / r and -a / r.
    """
    rho2 = a * a + z * z
    rho = np.sqrt(rho2)
    out_x, out_y = np.zeros_like(a), np.zeros_like(a)
    for b, sign in ((Y + TRACK_UM / 2, 1.0), (Y - TRACK_UM / 2, -1.0)):
        r = np.sqrt(rho2 + b * b)
        with np.errstate(divide="ignore", invalid="ignore"):
            px = (2 * a * a + z * z) * b / (rho2 * r) + np.arcsinh(b / rho) - b / r
        out_x += sign * px
        out_y += sign * (-a / r)
    return out_x, out_y


def _graded_rule(centre: np.ndarray, lo: float, hi: float, ratio: float = 0.2, levels: int = 14, order: int = 10):
    """Nodes and weights on [lo, hi] for every ``centre`` (a log-singular point; clipped to the
    interval): Gauss-Legendre panels shrinking geometrically toward it on each side, so that
    the integral of a log singularity converges exponentially. Shapes (n, m)."""
    gx, gw = np.polynomial.legendre.leggauss(order)
    c = np.clip(centre, lo, hi)[:, None]
    edges = np.concatenate([[0.0], ratio ** np.arange(levels, -1, -1)])  # 0, r^levels, ..., 1
    nodes, weights = [], []
    for side, length in ((1.0, hi - c), (-1.0, c - lo)):
        for a, b in zip(edges[:-1], edges[1:]):
            h = (b - a) / 2 * length
            nodes.append(c + side * ((a + b) / 2 * length + gx * h))
            weights.append(gw * h)
    return np.concatenate(nodes, axis=1), np.concatenate(weights, axis=1)


def bead_displacements_um(X: np.ndarray, Y: np.ndarray, z: np.ndarray, scene: Scene) -> np.ndarray:
    """Displacements (um, along and across the track; shape (n, 2)) of gel points at track
    coordinates X, Y and depths z (um) under the cell's traction, by quadrature of the
    half-space kernel over the strip (the lateral integral in closed form)."""
    A = scene.half_length_um
    t0 = scene.xi_pa_s_per_m * scene.v1_um_per_s * 1e-6  # traction at the tip x = A, Pa
    scale = 3.0 / (4.0 * math.pi * scene.young_modulus_pa)
    xp, w = _graded_rule(X, -A, A)
    ix, iy = _lateral_integrals(X[:, None] - xp, Y[:, None], z[:, None])
    traction = t0 * xp / A
    return scale * np.column_stack([(ix * traction * w).sum(axis=1), (iy * traction * w).sum(axis=1)])


# --- the cell ------------------------------------------------------------------------------------


def _outline_half_widths(s: np.ndarray, scene: Scene, rng_phases: np.ndarray) -> np.ndarray:
    """Half-width (um) of the cell across the track at axial positions s (um; 0 outside)."""
    A = scene.half_length_um
    u = np.clip(s / A, -1, 1)
    taper = np.clip(1 - u * u, 0, None) ** np.where(u > 0, 0.25, 0.6)  # blunt fan front, tapered tail
    fan = 1 + 0.35 * np.clip(u, 0, None) ** 2
    wave = 1 + 0.07 * np.sin(2 * np.pi * 3 * u + rng_phases[0]) + 0.04 * np.sin(2 * np.pi * 7 * u + rng_phases[1])
    return np.where(np.abs(s) < A, scene.half_width_um * taper * fan * wave, 0.0)


def cell_inside(points_xy_um: np.ndarray, scene: Scene, phases: np.ndarray) -> np.ndarray:
    s, y = _track_coords(points_xy_um, scene)
    return np.abs(y - scene.lateral_offset_um) < _outline_half_widths(s, scene, phases)


def _grid_um(shape_yx: tuple[int, int], step_um: float) -> np.ndarray:
    yy, xx = np.mgrid[0 : shape_yx[0], 0 : shape_yx[1]]
    return np.stack([(xx + 0.5) * step_um, (yy + 0.5) * step_um], axis=-1)


def _speckles(scene: Scene, phases: np.ndarray, rng: np.random.Generator, times: np.ndarray):
    """Birth time, lifetime, birth position (track coords) and brightness of every actin speckle."""
    A = scene.half_length_um
    density = 0.9  # per um^2 alive at any time
    lifetime_s = 25.0
    span = times[-1] - times[0] + 2 * lifetime_s
    area = 4 * A * scene.half_width_um * 1.4
    n = rng.poisson(density * area * span / lifetime_s)
    s = rng.uniform(-A, A, n)
    y = rng.uniform(-1.4, 1.4, n) * scene.half_width_um + scene.lateral_offset_um
    keep = np.abs(y - scene.lateral_offset_um) < _outline_half_widths(s, scene, phases)
    n = int(keep.sum())
    born = rng.uniform(times[0] - 2 * lifetime_s, times[-1], n)
    life = rng.exponential(lifetime_s, n)
    return born, life, s[keep], y[keep], rng.lognormal(0.0, 0.4, n)


def _splat(points_xy_px: np.ndarray, weights: np.ndarray, shape_yx: tuple[int, int]) -> np.ndarray:
    """Bilinear deposit of point weights on a grid (pixel centres at integers): first moments exact."""
    img = np.zeros(shape_yx)
    x, y = points_xy_px[:, 0], points_xy_px[:, 1]
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    for dx, dy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        xi, yi = x0 + dx, y0 + dy
        ok = (xi >= 0) & (yi >= 0) & (xi < shape_yx[1]) & (yi < shape_yx[0])
        np.add.at(img, (yi[ok], xi[ok]), (weights * w)[ok])
    return img


def actin_frame(scene, phases, speck, t, shift_px, neighbour_img, with_cell=True) -> np.ndarray:
    """Expected actin photons (before vignetting and noise) at time t, the sample shifted by shift_px."""
    over = 2
    shape = (FRAME_YX[0] * over, FRAME_YX[1] * over)
    grid = _grid_um(FRAME_YX, PIXEL_UM) - shift_px * PIXEL_UM
    out = np.full(FRAME_YX, 150.0)  # diffuse medium fluorescence, photons
    if with_cell:
        born, life, s0, y0, bright = speck
        alive = (born <= t) & (t < born + life)
        s = s0[alive] * np.exp(scene.v1_um_per_s * (t - born[alive]) / scene.half_length_um)
        e, n = _axes(scene.angle_deg)
        xy = np.asarray(scene.centre_xy_um) + s[:, None] * e + y0[alive][:, None] * n
        xy_px = (xy / PIXEL_UM + shift_px) * over - 0.5
        # a speckle of 4000 photons peaks ~170 photons above the cytoplasm (SD 0.35 um)
        dense = ndimage.gaussian_filter(_splat(xy_px, 4000.0 * bright[alive], shape), 0.35 / PIXEL_UM * over)
        speckle = dense.reshape(FRAME_YX[0], over, FRAME_YX[1], over).sum(axis=(1, 3))
        # the cytoplasm's edge blurred by the objective's PSF (SD ~0.25 um)
        body = ndimage.gaussian_filter(cell_inside(grid, scene, phases).astype(float), 0.25 / PIXEL_UM)
        out = out + 120.0 * body + speckle
    if neighbour_img is not None:
        out = out + ndimage.shift(neighbour_img, shift_px[::-1], order=1, mode="nearest")
    return out


def neighbour_image(scene: Scene, rng: np.random.Generator) -> np.ndarray | None:
    """A round neighbour cell off the track (static texture), absent from the blank."""
    if not scene.neighbour:
        return None
    e, n = _axes(scene.angle_deg)
    side = rng.choice([-1.0, 1.0])
    c = np.asarray(scene.centre_xy_um) + rng.uniform(-0.3, 0.3) * scene.half_length_um * e + side * 24.0 * n
    grid = _grid_um(FRAME_YX, PIXEL_UM)
    r = np.hypot(*(grid - c).transpose(2, 0, 1))
    body = ndimage.gaussian_filter((r < 9.0).astype(float), 0.25 / PIXEL_UM)
    texture = ndimage.gaussian_filter(rng.exponential(1.0, FRAME_YX), 0.35 / PIXEL_UM)
    texture = (texture - texture.mean()) / texture.std()
    # as bright as the cell on the track times its gain (expression levels differ from cell to cell)
    return body * scene.neighbour_gain * np.clip(250.0 + 100.0 * texture, 0, None)


# --- the beads -----------------------------------------------------------------------------------


def _moffat_pixels(centres_px: np.ndarray, fwhm_px: np.ndarray, flux: np.ndarray, beta: float = 3.0) -> np.ndarray:
    """Photons of Moffat spots integrated over each pixel (3 x 3 sub-samples), summed on one frame."""
    img = np.zeros(FRAME_YX)
    alpha = fwhm_px / (2 * np.sqrt(2 ** (1 / beta) - 1))
    sub = (np.arange(3) - 1) / 3.0
    order = np.argsort(fwhm_px)  # chunks of similar width share a patch size
    for chunk in np.array_split(order, max(1, len(order) // 300)):
        # 3 FWHM: the Moffat (beta 3) is 1e-3 of its peak there
        offs = np.arange(-int(np.ceil(3 * fwhm_px[chunk].max())), int(np.ceil(3 * fwhm_px[chunk].max())) + 1)
        cx, cy = centres_px[chunk, 0], centres_px[chunk, 1]
        ix, iy = np.round(cx).astype(int), np.round(cy).astype(int)
        px = ix[:, None, None] + offs[None, None, :]
        py = iy[:, None, None] + offs[None, :, None]
        acc = np.zeros((len(chunk), len(offs), len(offs)))
        a2 = (alpha[chunk] ** 2)[:, None, None]
        norm = ((beta - 1) / (np.pi * a2)) / 9.0
        for sx in sub:
            for sy in sub:
                r2 = (px + sx - cx[:, None, None]) ** 2 + (py + sy - cy[:, None, None]) ** 2
                acc += norm * (1 + r2 / a2) ** (-beta)
        acc *= flux[chunk, None, None]
        pxb, pyb = np.broadcast_arrays(px, py)
        ok = (pxb >= 0) & (pxb < FRAME_YX[1]) & (pyb >= 0) & (pyb < FRAME_YX[0])
        np.add.at(img, (pyb[ok], pxb[ok]), acc[ok])
    return img


def bead_field(scene: Scene, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Rest positions (um), depths (um), displacements (um, image axes), widths and fluxes."""
    h, w = FRAME_YX[0] * PIXEL_UM, FRAME_YX[1] * PIXEL_UM
    n = rng.poisson(0.35 * h * w)
    xy = np.column_stack([rng.uniform(0, w, n), rng.uniform(0, h, n)])
    deep = rng.random(n) < 0.2
    z = np.where(deep, rng.uniform(0.5, 3.0, n), rng.uniform(0.0, 0.15, n))
    X, Y = _track_coords(xy, scene)
    e, nrm = _axes(scene.angle_deg)
    near = (np.abs(X) < 4 * scene.half_length_um) & (np.abs(Y) < 6 * TRACK_UM)
    u = np.zeros((n, 2))
    for part in np.array_split(np.flatnonzero(near), max(1, int(near.sum()) // 500)):
        uxy = bead_displacements_um(X[part], Y[part], z[part], scene)
        u[part] = uxy[:, :1] * e + uxy[:, 1:] * nrm
    fwhm_um = 0.5 * np.sqrt(1 + (z / 0.7) ** 2)
    flux = rng.lognormal(math.log(2500.0), 0.25, n) * (0.5 / fwhm_um) ** 1.0
    return dict(xy=xy, z=z, u=u, fwhm_px=fwhm_um / PIXEL_UM, flux=flux, track_x=X, track_y=Y)


def bead_frame(beads: dict[str, np.ndarray], displaced: bool, shift_px: np.ndarray) -> np.ndarray:
    xy = beads["xy"] + (beads["u"] if displaced else 0.0)
    return 80.0 + _moffat_pixels(xy / PIXEL_UM - 0.5 + shift_px, beads["fwhm_px"], beads["flux"])


# --- the camera ----------------------------------------------------------------------------------


@dataclass
class Camera:
    offset: np.ndarray  # ADU, per pixel (column pattern)
    hot: np.ndarray  # ADU added at hot pixels
    vignetting: np.ndarray  # multiplicative, per channel key

    @classmethod
    def make(cls, rng: np.random.Generator) -> "Camera":
        cols = 100.0 + rng.normal(0, 2.0, FRAME_YX[1])
        offset = np.broadcast_to(cols, FRAME_YX).copy()
        hot = np.zeros(FRAME_YX)
        k = rng.random(FRAME_YX) < 1e-3
        hot[k] = rng.uniform(300, 4000, int(k.sum()))
        yy, xx = np.mgrid[0 : FRAME_YX[0], 0 : FRAME_YX[1]]
        cy, cx = FRAME_YX[0] * rng.uniform(0.35, 0.65), FRAME_YX[1] * rng.uniform(0.35, 0.65)
        r2 = ((yy - cy) ** 2 + (xx - cx) ** 2) / (0.5 * max(FRAME_YX)) ** 2
        vignetting = np.clip(1 - 0.35 * r2, 0.3, 1) * (1 + 0.1 * (xx / FRAME_YX[1] - 0.5))
        return cls(offset, hot, vignetting)

    def expose(self, photons: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        electrons = rng.poisson(np.clip(photons * self.vignetting, 0, None)).astype(float)
        adu = electrons / 1.2 + self.offset + self.hot + rng.normal(0, 1.5, FRAME_YX)
        return np.clip(np.round(adu), 0, 65535).astype(np.uint16)


# --- one sequence, one experiment ----------------------------------------------------------------


def draw_scene(young_modulus_pa: float, rng: np.random.Generator, seed: int) -> Scene:
    h, w = FRAME_YX[0] * PIXEL_UM, FRAME_YX[1] * PIXEL_UM
    return Scene(
        young_modulus_pa=young_modulus_pa,
        xi_pa_s_per_m=float(np.exp(rng.uniform(np.log(6e9), np.log(3e10)))),
        v1_um_per_s=-float(rng.uniform(0.03, 0.07)),
        half_length_um=float(rng.uniform(19.0, 26.0)),
        angle_deg=float(rng.uniform(-25, 25)),
        centre_xy_um=(float(w / 2 + rng.uniform(-4, 4)), float(h / 2 + rng.uniform(-3, 3))),
        lateral_offset_um=float(rng.uniform(-1.0, 1.0)),
        half_width_um=float(rng.uniform(6.5, 8.5)),
        neighbour=bool(rng.random() < 0.5),
        neighbour_gain=float(np.exp(rng.uniform(np.log(0.5), np.log(4.0)))),
        seed=seed,
    )


def write_sequence(folder: Path, scene: Scene) -> dict:
    rng = np.random.default_rng(scene.seed)
    phases = rng.uniform(0, 2 * np.pi, 2)
    times = np.arange(N_FRAMES) * FRAME_INTERVAL_S
    camera = Camera.make(rng)
    speck = _speckles(scene, phases, rng, times)
    neighbour = neighbour_image(scene, rng)
    beads = bead_field(scene, rng)
    drift = np.cumsum(rng.normal(0, 0.25, (N_FRAMES, 2)), axis=0)
    rest_shift = rng.uniform(-3, 3, 2)
    bleach = np.exp(-times / 150.0)
    actin = [
        camera.expose(actin_frame(scene, phases, speck, t, d, neighbour) * b, rng)
        for t, d, b in zip(times, drift, bleach)
    ]
    bead_imgs = [camera.expose(bead_frame(beads, True, d) * (0.7 + 0.3 * b), rng) for d, b in zip(drift, bleach)]
    rest = camera.expose(bead_frame(beads, False, rest_shift), rng)
    blank = camera.expose(actin_frame(scene, phases, speck, 0.0, rest_shift, None, with_cell=False), rng)
    folder.mkdir(parents=True, exist_ok=True)
    tifffile.imwrite(folder / "actin.tif", np.stack(actin))
    tifffile.imwrite(folder / "beads.tif", np.stack(bead_imgs))
    tifffile.imwrite(folder / "beads_rest.tif", rest)
    tifffile.imwrite(folder / "actin_blank.tif", blank)
    under = (np.abs(beads["track_x"]) < scene.half_length_um) & (np.abs(beads["track_y"]) < TRACK_UM / 2)
    surface = under & (beads["z"] < 0.2)
    return dict(
        asdict(scene),
        cell_length_um=2 * scene.half_length_um,
        n_beads=int(len(beads["z"])),
        n_beads_on_strip=int(under.sum()),
        median_surface_displacement_um=float(np.median(np.hypot(*beads["u"][surface].T))) if surface.any() else None,
    )


def write_experiment(out: Path, sequences: int, seed: int) -> dict:
    if out.exists() and any(out.iterdir()):
        raise SystemExit(f"{out} exists and is not empty")
    rng = np.random.default_rng(seed)
    lines = [
        "# written by workflows/independent_scenes.py (not by pipeline synth)",
        f"pixel_size_um = {PIXEL_UM}",
        f"frame_interval_s = {FRAME_INTERVAL_S}",
        f"track_width_um = {TRACK_UM}",
    ]
    truth: dict = {}
    for cond, e_kpa in CONDITIONS_KPA.items():
        lines += ["", f"[conditions.{cond}]", f"young_modulus_kpa = {e_kpa}"]
        for k in range(sequences):
            scene = draw_scene(e_kpa * 1e3, rng, seed=int(rng.integers(2**31)))
            truth[f"{cond}/cell{k + 1:02d}"] = write_sequence(out / cond / f"cell{k + 1:02d}", scene)
    (out / "experiment.toml").write_text("\n".join(lines) + "\n")
    Path(str(out) + ".truth.json").write_text(json.dumps(truth, indent=1))
    return truth


def compare(out: Path, results: Path, truth: dict) -> pd.DataFrame:
    rows = []
    for cond in CONDITIONS_KPA:
        rep = pd.read_csv(results / "reports" / f"{cond}.csv")
        for _, r in rep.iterrows():
            t = truth[f"{cond}/{r['sequence']}"]
            row = dict(sequence=f"{cond}/{r['sequence']}", status=r["status"])
            if r["status"] == "ok":
                xi = r["xi_pa_s_per_m"]
                row.update(
                    xi_err_pct=100 * (xi / t["xi_pa_s_per_m"] - 1),
                    v1_err_pct=100 * (r["v1_um_per_s"] / t["v1_um_per_s"] - 1),
                    L_err_pct=100 * (r["cell_length_um"] / t["cell_length_um"] - 1),
                    covered=bool(r["xi_low_pa_s_per_m"] <= t["xi_pa_s_per_m"] <= r["xi_high_pa_s_per_m"]),
                    identifiability=r["xi_identifiability"],
                    n_beads=r["n_beads"],
                )
            rows.append(row)
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--sequences", type=int, default=2, help="per condition (3 conditions)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--run", action="store_true", help="analyse with `pipeline run` and compare with the truth")
    ap.add_argument("--preset", default="balanced")
    args = ap.parse_args(argv)
    truth = write_experiment(args.out, args.sequences, args.seed)
    if not args.run:
        return 0
    results = Path(str(args.out) + f".results-{args.preset}")
    cmd = [sys.executable, "-m", "pipeline", "run", str(args.out), "--out", str(results), "--preset", args.preset]
    subprocess.run(cmd, check=True, cwd=ROOT)
    table = compare(args.out, results, truth)
    table.to_csv(Path(str(args.out) + f".comparison-{args.preset}.csv"), index=False)
    print(table.to_string(index=False, float_format=lambda v: f"{v:+.2f}"))
    ok = table[table["status"] == "ok"]
    if len(ok):
        print(
            f"median xi {ok['xi_err_pct'].median():+.2f} %, median |xi| {ok['xi_err_pct'].abs().median():.2f} %, "
            f"worst |xi| {ok['xi_err_pct'].abs().max():.2f} %, median v1 {ok['v1_err_pct'].median():+.2f} %, "
            f"covered {int(ok['covered'].sum())}/{len(ok)}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
