"""Figures of a whole run: xi against the gel's rigidity."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import NullLocator

from ..io import save_figure

#: Horizontal offset (factor on E) of the M0-form points beside the exact ones, on the log axis.
M0_OFFSET = 1.12


def xi_rigidity_figure(rows: list[dict[str, Any]]) -> Figure | None:
    """xi of every ok cell against E (log-log), with the median per condition; the M0 form beside.

    Returns None when no sequence is ok (nothing to draw).
    """
    table = pd.DataFrame([r for r in rows if r["status"] == "ok"])
    if table.empty:
        return None
    cols = ["young_modulus_kpa", "xi_pa_s_per_m", "xi_low_pa_s_per_m", "xi_high_pa_s_per_m", "xi_m0_pa_s_per_m"]
    table = table.reindex(columns=["condition", *cols])
    table[cols] = table[cols].apply(pd.to_numeric, errors="coerce")
    fig = Figure(figsize=(7.5, 4.5))
    ax = fig.add_subplot()
    e = table["young_modulus_kpa"].to_numpy(float)
    xi = table["xi_pa_s_per_m"].to_numpy(float)
    err = np.abs(np.vstack([xi - table["xi_low_pa_s_per_m"], table["xi_high_pa_s_per_m"] - xi]))
    ax.errorbar(
        e,
        xi,
        yerr=np.nan_to_num(err),
        fmt="o",
        color="tab:blue",
        ms=5,
        capsize=2,
        alpha=0.8,
        label="xi, one point per cell (bar: interval)",
    )
    ax.plot(
        e * M0_OFFSET,
        table["xi_m0_pa_s_per_m"],
        "o",
        mfc="none",
        color="tab:gray",
        ms=5,
        label="paper's M0 closed form",
    )
    med = table.groupby("young_modulus_kpa")[["xi_pa_s_per_m", "xi_m0_pa_s_per_m"]].median()
    ax.plot(med.index, med["xi_pa_s_per_m"], "-", color="tab:blue", lw=1.5, label="median per condition")
    ax.plot(med.index * M0_OFFSET, med["xi_m0_pa_s_per_m"], "--", color="tab:gray", lw=1)
    for x, y in zip(med.index, med["xi_pa_s_per_m"]):
        ax.plot([x / 1.06, x * 1.06], [y, y], color="tab:blue", lw=3)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(med.index, [f"{x:g}" for x in med.index])
    ax.xaxis.set_minor_locator(NullLocator())  # the conditions' moduli are the only ticks of interest
    ax.set_xlabel("gel Young modulus E (kPa)")
    ax.set_ylabel("friction coefficient xi (Pa s/m)")
    ax.legend(fontsize=8, loc="best")
    ax.grid(True, which="both", alpha=0.25)
    fig.tight_layout()
    return fig


def write_overview(rows: list[dict[str, Any]], path: Path) -> Path | None:
    """Write the xi-rigidity figure to ``path``; None (and no file) when nothing is ok."""
    fig = xi_rigidity_figure(rows)
    if fig is None:
        path.unlink(missing_ok=True)
        return None
    save_figure(fig, path)
    return path
