"""Small synthetic bead scenes with a known answer, shared by the substrate tests.

A bead field at rest, a known smooth displacement field under an elliptic
"cell", a known camera drift per frame and for the rest image, rendered as
pixel-integrated Gaussian spots (pipeline.beads.render_spots) with Poisson
photon noise, Gaussian read noise and a camera offset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.stages.beads import render_spots

OFFSET_ADU = 100.0


@dataclass
class Scene:
    rest: np.ndarray  # (H, W) rest image
    stack: np.ndarray  # (T, H, W) bead frames
    cell: np.ndarray  # (H, W) bool cell mask (frame-0 coordinates)
    drift_xy: np.ndarray  # (T, 2) true drift of the frames, row 0 = 0
    rest_xy: np.ndarray  # (2,) true drift of the rest image
    beads_xy: np.ndarray  # (N, 2) true rest positions, frame-0 coordinates
    disp_xy: np.ndarray  # (N, 2) true displacement from rest (same every frame)
    sigma: float
    amplitude: float
    background: float
    read_noise: float


def cell_field(xy, centre, half_axes, peak_px, angle=0.0, patch_px=(0.0, 0.0)):
    """Displacement (px) of a contracting cell: the gel is pulled towards the
    centre along the major axis, peak ``peak_px`` near the tips, decaying
    smoothly (Gaussian) outside the ellipse; plus ``patch_px`` (dx, dy), a
    uniform displacement of the region under the cell with a flat-top
    envelope (a net shift, which biases a whole-frame registration)."""
    c, s = np.cos(angle), np.sin(angle)
    rel = np.asarray(xy, float) - centre
    u = (rel[:, 0] * c + rel[:, 1] * s) / half_axes[0]
    v = (-rel[:, 0] * s + rel[:, 1] * c) / half_axes[1]
    # u * exp(-(u^2 - 1)/2)... peaks at |u| = 1 with value 1.
    along = -peak_px * u * np.exp(0.5 * (1 - u**2)) * np.exp(-0.5 * v**2 * 2)
    flat = np.exp(-0.5 * (u**2 + v**2) ** 4)
    return np.stack([along * c + patch_px[0] * flat, along * s + patch_px[1] * flat], axis=1)


def steep_field(xy, centre, half_axes, peak_px, decay_px=8.0):
    """Displacement (px) of a soft gel under a cell on a narrow track: pulled
    towards the centre along x, growing linearly to ``peak_px`` at the tips
    (|x| = half length) and decaying over ``decay_px`` beyond them (a kink at
    the tips), flat across the track and dropping over ~a quarter of its
    half width at its edges (steep: ~``peak_px`` / (half width / 2) px/px).
    The gradient reaches ~1 px/px, as on a 5 kPa gel under a crawling cell."""
    rel = np.asarray(xy, float) - centre
    s = rel[:, 0] / half_axes[0]
    a = np.abs(s)
    along = np.where(a <= 1, -peak_px * s, -peak_px * np.sign(s) * np.exp(-(a - 1) * half_axes[0] / decay_px))
    across = 1.0 / (1.0 + (rel[:, 1] / half_axes[1]) ** 6)
    return np.stack([along * across, np.zeros(len(s))], axis=1)


def make_scene(
    shape=(256, 256),
    n_frames=4,
    density=0.004,
    sigma=1.5,
    amplitude=2000.0,
    background=100.0,
    read_noise=3.0,
    peak_px=3.0,
    half_axes=(60.0, 18.0),
    drift_sd=1.5,
    rest_xy=(13.4, -9.7),
    patch_px=(0.0, 0.0),
    dipole_px=0.0,
    centre_xy=None,
    field="smooth",
    seed=0,
):
    rng = np.random.default_rng(seed)
    H, W = shape
    pad = 40
    n = rng.poisson(density * (H + 2 * pad) * (W + 2 * pad))
    q = rng.uniform([-pad, -pad], [W + pad, H + pad], size=(n, 2))
    centre = np.array([W / 2.0, H / 2.0]) if centre_xy is None else np.asarray(centre_xy, float)
    if field == "steep":
        disp = steep_field(q, centre, np.array(half_axes), peak_px)
    else:
        disp = cell_field(q, centre, np.array(half_axes), peak_px, patch_px=patch_px)
    if dipole_px:
        # Long-range contraction towards the centre, decaying as 1/r^2 (the
        # far field of a force dipole): odd under point reflection.
        rel = q - centre
        R = half_axes[0]
        disp = disp - dipole_px * rel * R**2 / (np.sum(rel**2, axis=1, keepdims=True) + R**2) ** 1.5
    drift = np.vstack([[0.0, 0.0], rng.normal(0, drift_sd, (n_frames - 1, 2))])
    rest_xy = np.asarray(rest_xy, float)

    def camera(xy):
        mu = render_spots(shape, xy, amplitude, sigma, background)
        return rng.poisson(mu) + rng.normal(0, read_noise, shape) + OFFSET_ADU

    stack = np.stack([camera(q + disp + d) for d in drift])
    rest = camera(q + rest_xy)
    yy, xx = np.mgrid[:H, :W]
    cell = ((xx - centre[0]) / half_axes[0]) ** 2 + ((yy - centre[1]) / half_axes[1]) ** 2 <= 1
    inside = (q[:, 0] >= 0) & (q[:, 0] <= W - 1) & (q[:, 1] >= 0) & (q[:, 1] <= H - 1)
    return Scene(rest, stack, cell, drift, rest_xy, q[inside], disp[inside], sigma, amplitude, background, read_noise)


def score_displacements(scene: Scene, table, *, wrong_px=1.0, margin_px=6.0, isolation_px=None):
    """Compare a bead_displacements table with the truth.

    Returns a dict: ``wrong`` fraction of rows whose displacement is off by more
    than ``wrong_px`` (a wrong link or a spurious bead), ``rms`` per-axis RMS
    error of the other rows, ``rms_under`` the same under the cell,
    ``completeness`` the fraction of *trackable* true beads (inside every frame
    by ``margin_px`` and with no other bead within ``isolation_px``, default
    3 PSF sigma, at rest or displaced) present with a correct link in every
    frame.
    """
    from scipy.spatial import cKDTree

    H, W = scene.cell.shape
    T = len(scene.drift_xy)
    tree = cKDTree(scene.beads_xy)
    rows_xy = table[["x_px", "y_px"]].to_numpy()
    dist, j = tree.query(rows_xy)
    err = table[["dx_px", "dy_px"]].to_numpy() - scene.disp_xy[j]
    # A row is wrong if its displacement is off (a wrong link) or its rest
    # position is not a bead (spurious, or two merged beads).
    mislinked = np.linalg.norm(err, axis=1) > wrong_px
    spurious = dist > wrong_px
    wrong = mislinked | spurious
    xi = np.clip(np.rint(rows_xy[:, 0]).astype(int), 0, W - 1)
    yi = np.clip(np.rint(rows_xy[:, 1]).astype(int), 0, H - 1)
    under = scene.cell[yi, xi]
    iso = 3 * scene.sigma if isolation_px is None else isolation_px
    q, moved = scene.beads_xy, scene.beads_xy + scene.disp_xy
    nn_rest = tree.query(q, k=2)[0][:, 1]
    nn_moved = cKDTree(moved).query(moved, k=2)[0][:, 1]
    inside = np.ones(len(q), bool)
    for d in scene.drift_xy:
        p = moved + d
        inside &= (
            (p[:, 0] >= margin_px)
            & (p[:, 0] <= W - 1 - margin_px)
            & (p[:, 1] >= margin_px)
            & (p[:, 1] <= H - 1 - margin_px)
        )
    p = q + scene.rest_xy
    inside &= (
        (p[:, 0] >= margin_px)
        & (p[:, 0] <= W - 1 - margin_px)
        & (p[:, 1] >= margin_px)
        & (p[:, 1] <= H - 1 - margin_px)
    )
    trackable = inside & (nn_rest >= iso) & (nn_moved >= iso)
    good_rows = ~wrong
    counts = np.bincount(j[good_rows], minlength=len(q))
    complete = counts >= T
    return {
        "wrong": float(wrong.mean()) if len(wrong) else 0.0,
        "mislinked": float(mislinked.mean()) if len(wrong) else 0.0,
        "spurious": float(spurious.mean()) if len(wrong) else 0.0,
        "rms": float(np.sqrt(np.mean(err[~wrong] ** 2))),
        "rms_under": float(np.sqrt(np.mean(err[~wrong & under] ** 2))) if np.any(~wrong & under) else np.nan,
        "n_under": int(np.sum(~wrong & under)),
        "completeness": float(complete[trackable].mean()),
        "n_trackable": int(trackable.sum()),
    }
