"""QC figures of one sequence (matplotlib figures, written atomically).

- ``profile.png``: the paper's figure: blue boxplots of the actin flow along the
  cell with the fitted line v = v1 x, red boxplots of the bead displacement
  under the cell with the fitted model curve.
- ``overlay.png``: the mask contour and the PIV vectors over an actin frame.
- ``beads.png``: bead displacement arrows over the rest image, with the contour.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

# Figure objects, not pyplot: no global figure registry and no backend to switch (savefig renders
# with Agg by the file's format), so importing this module leaves a user's matplotlib as it was.
from matplotlib.figure import Figure

from ..io import save_figure
from ..stages.projection import bxp_stats

#: Grey levels of the image figures: black and white at these percentiles.
CONTRAST_PERCENTILES = (0.5, 99.8)


def _boxplots(ax, bins: pd.DataFrame, color: str) -> None:
    stats = bxp_stats(bins)
    if not stats:
        return
    bins = bins[bins["n"] > 0]
    width = 0.8 * float(np.median(bins["x_hi"] - bins["x_lo"]))
    ax.bxp(
        stats,
        positions=bins["x_mid"].to_numpy(),
        widths=width,
        manage_ticks=False,
        patch_artist=True,
        boxprops={"facecolor": color, "alpha": 0.35, "edgecolor": color},
        medianprops={"color": color},
        whiskerprops={"color": color},
        capprops={"color": color},
    )


def profile_figure(profile: pd.DataFrame, v1_um_per_s: float, fit, title: str = ""):
    """The paper's boxplot figure for one sequence.

    Parameters
    ----------
    profile : DataFrame
        Bin statistics with a ``quantity`` column (``flow_um_per_s``,
        ``displacement_um``), as written to ``profile.csv``.
    v1_um_per_s : float
        Mean flow slope (um/s).
    fit : FrictionFit
        The fit of xi; ``fit.curve(x)`` gives the model displacement (m).
    """
    fig = Figure(figsize=(7, 4.2))
    ax_v = fig.subplots()
    x = np.linspace(-1, 1, 201)
    _boxplots(ax_v, profile[profile["quantity"] == "flow_um_per_s"], "tab:blue")
    ax_v.plot(x, v1_um_per_s * x, color="tab:blue", lw=2, label=f"v = v1 x, v1 = {v1_um_per_s:.3g} um/s")
    ax_v.set_xlabel("normalised position along the cell x = 2(s - c)/L")
    ax_v.set_ylabel("actin velocity (um/s)", color="tab:blue")
    ax_u = ax_v.twinx()
    _boxplots(ax_u, profile[profile["quantity"] == "displacement_um"], "tab:red")
    ax_u.plot(
        x, np.asarray(fit.curve(x)) * 1e6, color="tab:red", lw=2, label=f"model ({fit.model}), xi = {fit.xi:.3g} Pa s/m"
    )
    ax_u.set_ylabel("bead displacement (um)", color="tab:red")
    # Share the zero of both axes so the two profiles read against one baseline.
    for ax in (ax_v, ax_u):
        lim = np.max(np.abs(ax.get_ylim()))
        ax.set_ylim(-lim, lim)
    ax_v.set_xlim(-1.05, 1.05)
    lines = ax_v.get_legend_handles_labels(), ax_u.get_legend_handles_labels()
    ax_v.legend(lines[0][0] + lines[1][0], lines[0][1] + lines[1][1], loc="upper center", fontsize=8)
    ax_v.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def _image_with_contour(image: np.ndarray, cell, title: str):
    """Figure of a grey image with the cell contour; the caller adds the arrows."""
    fig = Figure(figsize=(6, 6 * image.shape[0] / image.shape[1] + 0.4))
    ax = fig.subplots()
    # Contrast from percentiles: a few hot pixels or a bright piece of debris
    # would otherwise set the white level and leave the cell black.
    lo, hi = np.percentile(np.asarray(image, float), CONTRAST_PERCENTILES)
    ax.imshow(image, cmap="gray", interpolation="nearest", vmin=lo, vmax=hi if hi > lo else lo + 1)
    contour = np.asarray(cell.contour_xy)
    ax.plot(contour[:, 0], contour[:, 1], color="yellow", lw=1)
    ax.set_axis_off()
    ax.set_title(title, fontsize=10)
    return fig, ax


def overlay_figure(image: np.ndarray, cell, vectors: pd.DataFrame, title: str = ""):
    """Actin frame with the mask contour and the PIV vectors (um/s) of that frame."""
    fig, ax = _image_with_contour(image, cell, title)
    if len(vectors):
        speed = np.hypot(vectors["vx_um_per_s"], vectors["vy_um_per_s"])
        ref = float(np.percentile(speed, 95)) or 1.0
        # the fastest vectors span ~4% of the field, so neighbours do not overlap
        scale = ref / (0.04 * image.shape[1])
        q = ax.quiver(
            vectors["x_px"],
            vectors["y_px"],
            vectors["vx_um_per_s"],
            vectors["vy_um_per_s"],
            color="cyan",
            angles="xy",
            scale_units="xy",
            scale=scale,
            pivot="mid",
            width=0.003,
        )
        ax.quiverkey(
            q, 0.75, 0.04, ref, f"{ref:.2g} um/s", labelpos="E", color="cyan", labelcolor="cyan", coordinates="axes"
        )
    ax.set_axis_off()
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def beads_figure(rest: np.ndarray, beads: pd.DataFrame, cell, pixel_size_um: float, title: str = ""):
    """Mean displacement of every bead from rest, as arrows over the (registered) rest image."""
    mean = beads.groupby("bead")[["x_px", "y_px", "dx_um", "dy_um"]].mean()
    fig, ax = _image_with_contour(rest, cell, title)
    if len(mean):
        size = np.hypot(mean["dx_um"], mean["dy_um"])
        scale = 10.0 / max(float(np.percentile(size, 99)) / pixel_size_um, 1e-9)  # longest arrows ~10 px
        ax.quiver(
            mean["x_px"],
            mean["y_px"],
            mean["dx_um"] / pixel_size_um * scale,
            mean["dy_um"] / pixel_size_um * scale,
            color="red",
            angles="xy",
            scale_units="xy",
            scale=1,
            pivot="tail",
            width=0.003,
        )
        ax.text(0.01, 0.99, f"arrows x{scale:.3g}", transform=ax.transAxes, va="top", color="red", fontsize=8)
    fig.tight_layout()
    return fig


def write_sequence_figures(analysis, acq, out: Path) -> None:
    """The three QC figures of one sequence into ``out``.

    Parameters
    ----------
    analysis : SequenceAnalysis
        What :func:`pipeline.run.analyse_sequence` computed, images registered.
    acq : Acquisition
        Gel modulus (kPa) for the title, pixel size (um) for the arrows.
    out : Path
        The sequence's output folder.
    """
    title = (
        f"E = {acq.young_modulus_kpa:g} kPa, L = {analysis.row['cell_length_um']:.1f} um, "
        f"xi = {analysis.fit.xi:.3g} Pa s/m (M0 form {analysis.fit.xi_m0:.3g})"
    )
    figs = {
        "profile.png": profile_figure(analysis.profile, analysis.slope.v1, analysis.fit, title),
        "overlay.png": overlay_figure(
            analysis.actin0,
            analysis.cells[0],
            analysis.piv[analysis.piv["frame"] == 0],
            "actin frame 0 (registered), PIV 0 -> 1",
        ),
        "beads.png": beads_figure(
            analysis.rest,
            analysis.beads,
            analysis.cells[0],
            acq.pixel_size_um,
            "bead displacement from rest (mean over frames)",
        ),
    }
    for name, fig in figs.items():
        save_figure(fig, Path(out) / name)
