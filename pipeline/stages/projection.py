"""Projection on the cell's major axis, boxplot profiles along it, and the flow slope v1.

The paper projects the actin velocity and the bead displacement on the major
axis of the cell, origin at the cell centre, summarises each as 40 boxplots
along the normalised axis x in [-1, 1] ("each boxplot is computed considering
all the data points in 1/40 of the cell", pooling the frames of a sequence),
and fits v = v1 x to the flow of every frame, averaging v1 over the frames.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pandas as pd

from ..errors import AnalysisError
from .mask import CellMask, axial_coordinate

#: Columns of :func:`bin_profile`'s table.
PROFILE_COLUMNS = (
    "bin",
    "x_lo",
    "x_hi",
    "x_mid",
    "n",
    "q1",
    "median",
    "q3",
    "whisker_lo",
    "whisker_hi",
    "mean",
)


def project_on_axis(points_xy: np.ndarray, vectors_xy: np.ndarray, cell: CellMask) -> tuple[np.ndarray, np.ndarray]:
    """Normalised position and axial component of vectors.

    Parameters
    ----------
    points_xy : array_like, shape (N, 2)
        Positions (x, y) in px.
    vectors_xy : array_like, shape (N, 2)
        Vectors (x, y) at those points, any unit (the result has the same).
    cell : CellMask
        Axis, centre and length.

    Returns
    -------
    x_norm : ndarray, shape (N,)
        ``2 (s - c) / L`` (dimensionless).
    axial : ndarray, shape (N,)
        Component along ``cell.axis_xy``.  Flipping the axis flips both
        ``x_norm`` and ``axial``, so a fit ``axial = v1 x_norm`` does not
        depend on the axis' sign.
    """
    vec = np.asarray(vectors_xy, dtype=float).reshape(-1, 2)
    x = axial_coordinate(points_xy, cell)
    if len(x) != len(vec):
        raise ValueError(f"{len(x)} points but {len(vec)} vectors")
    return x, vec @ cell.axis_xy


def project_table(
    table: pd.DataFrame,
    cells: Sequence[CellMask],
    *,
    position: tuple[str, str] = ("x_px", "y_px"),
    vector: tuple[str, str] = ("vx_um_per_s", "vy_um_per_s"),
    frame: str = "frame",
) -> pd.DataFrame:
    """Project a per-frame table of vectors on the axis of each frame's cell.

    Parameters
    ----------
    table : pandas.DataFrame
        One row per vector, with a frame index column and the position (px)
        and vector columns named below; e.g. :func:`pipeline.piv.actin_flow`'s
        table, or bead displacements.
    cells : sequence of CellMask
        ``cells[k]`` is the cell of frame k.
    position, vector, frame : column names

    Returns
    -------
    pandas.DataFrame
        Columns ``frame, x`` (normalised axial position) and ``axial`` (the
        vector's component along the axis, unit of the vector columns), in
        the table's row order.
    """
    frames = table[frame].to_numpy()
    x = np.full(len(table), np.nan)
    axial = np.full(len(table), np.nan)
    pts = table[list(position)].to_numpy(dtype=float)
    vec = table[list(vector)].to_numpy(dtype=float)
    for k in np.unique(frames):
        if not 0 <= int(k) < len(cells):
            raise ValueError(f"frame {k} of the table has no cell (only {len(cells)} cells)")
        sel = frames == k
        x[sel], axial[sel] = project_on_axis(pts[sel], vec[sel], cells[int(k)])
    return pd.DataFrame({"frame": frames, "x": x, "axial": axial})


def midway_cells(cells: Sequence[CellMask], gap: int = 1) -> list[CellMask]:
    """The cell half-way between frames k and k + ``gap``, for every k.

    A PIV vector of the pair (k, k + gap) is the displacement of the texture
    between the two frames, centred in time between them (symmetric window
    deformation): on a crawling cell, whose ends move ``V * gap * dt``
    between the frames, it belongs at the position it has relative to the
    cell at that mid-time.  Centre, axis and length are averaged (the mask
    is frame k's); the last ``gap`` frames keep their own cell.
    """
    out = list(cells)
    for k in range(len(cells) - gap):
        a, b = cells[k], cells[k + gap]
        axis = np.asarray(a.axis_xy, float) + np.asarray(b.axis_xy, float) * np.sign(a.axis_xy @ b.axis_xy)
        out[k] = dataclasses.replace(
            a,
            centre_xy=0.5 * (np.asarray(a.centre_xy, float) + np.asarray(b.centre_xy, float)),
            axis_xy=axis / np.linalg.norm(axis),
            length_px=0.5 * (a.length_px + b.length_px),
        )
    return out


def axial_support(table: pd.DataFrame, cells: Sequence[CellMask], frame: str = "frame") -> np.ndarray:
    """Half-length (normalised like ``x``) along each frame's cell axis of the
    texture each PIV vector averages, from the window-weight moments of
    :func:`pipeline.stages.piv.actin_flow` (NaN where the table has none).

    The weight's axial variance ``e^T S e`` is matched by a box of
    ``sqrt(12 var + 1)`` pixels (a box of n pixels has variance ``(n^2 - 1)/12``):
    a whole window gives half its size; one cut by a cell end, the part of it
    that the texture fills.
    """
    cols = ("support_sxx_px2", "support_sxy_px2", "support_syy_px2")
    out = np.full(len(table), np.nan)
    if not all(c in table for c in cols):
        return out
    sxx, sxy, syy = (table[c].to_numpy(float) for c in cols)
    frames = table[frame].to_numpy()
    for k in np.unique(frames):
        sel = frames == k
        ex, ey = cells[int(k)].axis_xy
        var = sxx[sel] * ex * ex + 2.0 * sxy[sel] * ex * ey + syy[sel] * ey * ey
        out[sel] = np.sqrt(12.0 * np.maximum(var, 0.0) + 1.0) / cells[int(k)].length_px  # (n/2) / (L/2)
    return out


def bin_profile(
    x: np.ndarray,
    values: np.ndarray,
    n_bins: int = 40,
    *,
    whis: float = 1.5,
) -> pd.DataFrame:
    """Boxplot statistics of values in equal bins of x along [-1, 1].

    Parameters
    ----------
    x : array_like, shape (N,)
        Normalised axial positions; points outside [-1, 1] or non-finite are
        dropped; x = 1 falls in the last bin.
    values : array_like, shape (N,)
        Values at those positions (any unit).
    n_bins : int
        Number of bins (the paper: 40).
    whis : float
        Whisker reach in IQRs (Tukey's 1.5, matplotlib's default).

    Returns
    -------
    pandas.DataFrame
        One row per bin: ``bin, x_lo, x_hi, x_mid, n, q1, median, q3,
        whisker_lo, whisker_hi, mean``; statistics NaN in empty bins.

    Examples
    --------
    >>> x = np.linspace(-1, 1, 401)
    >>> p = bin_profile(x, -0.05 * x, n_bins=4)
    >>> p["x_mid"].tolist(), p["n"].tolist()
    ([-0.75, -0.25, 0.25, 0.75], [100, 100, 100, 101])
    >>> round(float(p["median"].iloc[0]), 3)  # v = -0.05 x at x ~ -0.75
    0.038
    """
    x = np.asarray(x, dtype=float).ravel()
    values = np.asarray(values, dtype=float).ravel()
    if x.shape != values.shape:
        raise ValueError(f"{x.size} positions but {values.size} values")
    keep = np.isfinite(x) & np.isfinite(values) & (x >= -1.0) & (x <= 1.0)
    x, values = x[keep], values[keep]
    edges = np.linspace(-1.0, 1.0, n_bins + 1)
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, n_bins - 1)
    rows = []
    for k in range(n_bins):
        v = values[idx == k]
        if v.size:
            # Quartiles by linear interpolation, whiskers at the furthest data
            # within whis IQR of the box: matplotlib's boxplot_stats convention.
            q1, med, q3 = np.percentile(v, [25, 50, 75])
            iqr = q3 - q1
            within_hi = v[v <= q3 + whis * iqr]
            within_lo = v[v >= q1 - whis * iqr]
            stats = (q1, med, q3, within_lo.min(), within_hi.max(), v.mean())
        else:
            stats = (np.nan,) * 6
        rows.append((k, edges[k], edges[k + 1], 0.5 * (edges[k] + edges[k + 1]), v.size) + stats)
    table = pd.DataFrame(rows, columns=list(PROFILE_COLUMNS))
    table["n"] = table["n"].astype(int)
    return table


def bxp_stats(profile: pd.DataFrame) -> list[dict]:
    """The non-empty bins of a :func:`bin_profile` table as the dicts
    ``matplotlib.axes.Axes.bxp`` draws (positions: ``profile.x_mid``)."""
    out = []
    for row in profile.itertuples():
        if row.n == 0:
            continue
        out.append(
            {
                "label": f"{row.x_mid:.3f}",
                "q1": row.q1,
                "med": row.median,
                "q3": row.q3,
                "whislo": row.whisker_lo,
                "whishi": row.whisker_hi,
                "mean": row.mean,
                "fliers": [],
            }
        )
    return out


@dataclass(frozen=True)
class FlowSlope:
    """The flow slope v1 of ``v = v1 x``, fitted per frame and averaged.

    Attributes
    ----------
    v1 : float
        Mean over frames of the per-frame slopes (unit of v).
    v1_std : float
        Standard deviation of the per-frame slopes (ddof=1; 0 for one frame).
    v1_sem : float
        ``v1_std / sqrt(n_frames)``.
    n_frames : int
    per_frame : pandas.DataFrame
        Columns ``frame, v1, v1_se, n``: slope, its least-squares standard
        error and the number of points of every frame.
    pooled_v1 : float
        The slope of one fit through all frames' points (a check: close to
        ``v1`` when the frames have similar numbers of points).
    """

    v1: float
    v1_std: float
    v1_sem: float
    n_frames: int
    per_frame: pd.DataFrame
    pooled_v1: float


def _slope_through_origin(x: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    sxx = np.dot(x, x)
    k = np.dot(x, v) / sxx
    dof = x.size - 1
    se = np.sqrt(np.sum((v - k * x) ** 2) / dof / sxx) if dof > 0 else np.nan
    return float(k), float(se)


def flow_slope(x: np.ndarray, v: np.ndarray, frame: np.ndarray) -> FlowSlope:
    """Fit ``v = v1 x`` (through the origin, as the paper) per frame and average.

    Parameters
    ----------
    x : array_like, shape (N,)
        Normalised axial positions (points with ``|x| > 1`` or NaN dropped).
    v : array_like, shape (N,)
        Axial velocity at those points (any unit; v1 has the same).
    frame : array_like, shape (N,)
        Frame label of every point.

    Returns
    -------
    FlowSlope

    Raises
    ------
    AnalysisError
        When no frame has two points off the centre to fit.

    Examples
    --------
    >>> x = np.tile(np.linspace(-1, 1, 21), 2)
    >>> frame = np.repeat([0, 1], 21)
    >>> s = flow_slope(x, np.where(frame == 0, -0.04, -0.06) * x, frame)
    >>> round(s.v1, 6), s.n_frames, round(s.v1_std, 6)
    (-0.05, 2, 0.014142)
    """
    x = np.asarray(x, dtype=float).ravel()
    v = np.asarray(v, dtype=float).ravel()
    frame = np.asarray(frame).ravel()
    keep = np.isfinite(x) & np.isfinite(v) & (np.abs(x) <= 1.0)
    x, v, frame = x[keep], v[keep], frame[keep]
    rows = []
    for f in np.unique(frame):
        sel = frame == f
        if sel.sum() < 2 or np.dot(x[sel], x[sel]) == 0:
            continue
        k, se = _slope_through_origin(x[sel], v[sel])
        rows.append((f, k, se, int(sel.sum())))
    if not rows:
        raise AnalysisError("no frame has enough actin flow vectors in the cell to fit v = v1 x")
    per_frame = pd.DataFrame(rows, columns=["frame", "v1", "v1_se", "n"])
    slopes = per_frame["v1"].to_numpy()
    std = float(np.std(slopes, ddof=1)) if len(slopes) > 1 else 0.0
    return FlowSlope(
        v1=float(slopes.mean()),
        v1_std=std,
        v1_sem=std / np.sqrt(len(slopes)),
        n_frames=len(slopes),
        per_frame=per_frame,
        pooled_v1=_slope_through_origin(x, v)[0],
    )
