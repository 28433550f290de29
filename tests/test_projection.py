"""Projection on the cell axis, the boxplot profile and the flow slope v1."""

import numpy as np
import pandas as pd
import pytest
from matplotlib import cbook

from pipeline.errors import AnalysisError
from pipeline.stages.mask import CellMask
from pipeline.stages.projection import (
    PROFILE_COLUMNS,
    bin_profile,
    bxp_stats,
    flow_slope,
    project_on_axis,
    project_table,
)


def make_cell(centre=(100.0, 60.0), angle_deg=30.0, length=120.0, sign=1.0):
    axis = sign * np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))])
    return CellMask(
        mask=np.zeros((1, 1), bool),
        contour_xy=np.zeros((0, 2)),
        centre_xy=np.asarray(centre),
        centroid_xy=np.asarray(centre),
        axis_xy=axis,
        length_px=length,
        width_px=20.0,
        area_px=0,
        threshold=0.0,
    )


def test_projection_gives_the_normalised_position_and_the_axial_component():
    cell = make_cell()
    rng = np.random.default_rng(0)
    s = rng.uniform(-60, 60, 50)
    t = rng.uniform(-10, 10, 50)
    normal = np.array([-cell.axis_xy[1], cell.axis_xy[0]])
    pts = cell.centre_xy + s[:, None] * cell.axis_xy + t[:, None] * normal
    along, across = rng.normal(size=50), rng.normal(size=50)
    vec = along[:, None] * cell.axis_xy + across[:, None] * normal
    x, axial = project_on_axis(pts, vec, cell)
    np.testing.assert_allclose(x, 2 * s / 120.0, atol=1e-12)
    np.testing.assert_allclose(axial, along, atol=1e-12)


def test_flipping_the_axis_flips_x_and_the_component_but_not_v1():
    rng = np.random.default_rng(1)
    pts = rng.uniform(40, 160, (200, 2))
    vec = rng.normal(size=(200, 2))
    frame = np.repeat([0, 1], 100)
    x1, a1 = project_on_axis(pts, vec, make_cell(sign=1.0))
    x2, a2 = project_on_axis(pts, vec, make_cell(sign=-1.0))
    np.testing.assert_allclose(x2, -x1, atol=1e-12)
    np.testing.assert_allclose(a2, -a1, atol=1e-12)
    assert flow_slope(x1, a1, frame).v1 == pytest.approx(flow_slope(x2, a2, frame).v1, rel=1e-12)


def test_bin_profile_matches_matplotlib_boxplot_statistics_bin_by_bin():
    rng = np.random.default_rng(2)
    x = rng.uniform(-1.1, 1.1, 4000)
    values = 0.3 * x + rng.standard_t(3, x.size) * 0.1  # heavy tails: whiskers matter
    x[:3] = [1.0, -1.0, 0.0]  # the ends belong to the first and last bins
    table = bin_profile(x, values, n_bins=40)
    assert list(table.columns) == list(PROFILE_COLUMNS) and len(table) == 40
    edges = np.linspace(-1, 1, 41)
    np.testing.assert_allclose(table["x_lo"], edges[:-1])
    np.testing.assert_allclose(table["x_hi"], edges[1:])
    inside = (x >= -1) & (x <= 1)
    assert table["n"].sum() == inside.sum()  # every point in [-1, 1] exactly once
    for row in table.itertuples():
        last = row.bin == 39
        sel = (x >= row.x_lo) & ((x <= row.x_hi) if last else (x < row.x_hi))
        ref = cbook.boxplot_stats(values[sel], whis=1.5)[0]
        assert row.n == sel.sum()
        # Exact up to rounding: the same order statistics.
        for ours, theirs in [
            ("q1", "q1"),
            ("median", "med"),
            ("q3", "q3"),
            ("whisker_lo", "whislo"),
            ("whisker_hi", "whishi"),
            ("mean", "mean"),
        ]:
            assert getattr(row, ours) == pytest.approx(ref[theirs], rel=1e-12, abs=1e-15)


def test_empty_bins_are_nan_and_bxp_skips_them():
    table = bin_profile(np.array([-0.99, -0.98, 0.99]), np.array([1.0, 2.0, 3.0]), n_bins=4)
    assert table["n"].tolist() == [2, 0, 0, 1]
    assert table.loc[1, ["q1", "median", "q3", "mean"]].isna().all()
    stats = bxp_stats(table)
    assert len(stats) == 2 and stats[0]["med"] == pytest.approx(1.5)


def test_flow_slope_averages_per_frame_fits_through_the_origin():
    rng = np.random.default_rng(3)
    true = np.array([0.08, 0.10, 0.07, 0.09, 0.11])
    xs, vs, fs = [], [], []
    for f, k in enumerate(true):
        x = rng.uniform(-1, 1, 300)
        xs.append(x)
        vs.append(k * x + 0.01 * rng.normal(size=x.size))
        fs.append(np.full(x.size, f))
    x, v, frame = map(np.concatenate, (xs, vs, fs))
    res = flow_slope(x, v, frame)
    # Direct per-frame least squares through the origin.
    direct = np.array([np.linalg.lstsq(xs[f][:, None], vs[f], rcond=None)[0][0] for f in range(5)])
    np.testing.assert_allclose(res.per_frame["v1"], direct, rtol=1e-10)
    assert res.v1 == pytest.approx(direct.mean(), rel=1e-12)
    assert res.v1_std == pytest.approx(np.std(direct, ddof=1), rel=1e-10)
    assert res.v1_sem == pytest.approx(np.std(direct, ddof=1) / np.sqrt(5), rel=1e-10)
    assert res.n_frames == 5
    # The noise (0.01 on 300 points) leaves each slope within ~0.002 of truth.
    np.testing.assert_allclose(direct, true, atol=0.003)


def test_flow_slope_ignores_points_beyond_the_ends_and_needs_data():
    x = np.array([-0.5, 0.5, 3.0])
    v = np.array([-1.0, 1.0, 100.0])
    assert flow_slope(x, v, np.zeros(3)).v1 == pytest.approx(2.0)
    with pytest.raises(AnalysisError, match="v = v1 x"):
        flow_slope(np.array([0.0]), np.array([1.0]), np.array([0]))


def test_flow_slope_accepts_pandas_columns():
    df = pd.DataFrame({"x": [-1.0, 1.0, -0.5, 0.5], "v": [-2.0, 2.0, -1.0, 1.0], "frame": [0, 0, 1, 1]})
    res = flow_slope(df["x"], df["v"], df["frame"])
    assert res.v1 == pytest.approx(2.0) and res.v1_std == pytest.approx(0.0, abs=1e-15)


def test_project_table_uses_each_frames_own_cell():
    cells = [make_cell(centre=(100.0, 60.0)), make_cell(centre=(110.0, 60.0), angle_deg=0.0)]
    table = pd.DataFrame(
        {
            "frame": [0, 1, 1],
            "x_px": [100.0, 110.0, 170.0],
            "y_px": [60.0, 60.0, 60.0],
            "vx_um_per_s": [1.0, 1.0, 2.0],
            "vy_um_per_s": [0.0, 0.0, 0.0],
        }
    )
    out = project_table(table, cells)
    np.testing.assert_allclose(out["x"], [0.0, 0.0, 1.0], atol=1e-12)  # frame 1: centre 110, L 120
    np.testing.assert_allclose(out["axial"], [np.cos(np.radians(30.0)), 1.0, 2.0], atol=1e-12)
    with pytest.raises(ValueError, match="no cell"):
        project_table(table.assign(frame=[0, 1, 2]), cells)


def test_midway_cells_put_a_pair_on_the_cell_of_its_mid_time():
    from pipeline.stages.projection import midway_cells

    cells = [make_cell(centre=(100.0 + 6 * k, 60.0), length=120.0 + k, angle_deg=30.0 + k) for k in range(4)]
    cells[2] = make_cell(centre=(112.0, 60.0), length=122.0, angle_deg=32.0, sign=-1.0)  # a flipped axis
    mid = midway_cells(cells, gap=1)
    np.testing.assert_allclose(mid[0].centre_xy, (103.0, 60.0))
    assert mid[0].length_px == 120.5
    ang = np.degrees(np.arctan2(mid[1].axis_xy[1], mid[1].axis_xy[0]))
    assert ang == pytest.approx(31.5, abs=1e-3) or ang == pytest.approx(31.5 - 180, abs=1e-3)
    assert mid[-1] is cells[-1]  # no later frame: its own cell
    # a static cell: the same cell
    still = midway_cells([make_cell()] * 3)
    np.testing.assert_allclose(still[0].centre_xy, make_cell().centre_xy)


def test_axial_support_is_half_the_window_inside_and_what_the_texture_fills_at_an_end():
    from pipeline.stages.projection import axial_support

    cell = make_cell(angle_deg=0.0, length=200.0)
    box = (32**2 - 1) / 12
    cut = (12**2 - 1) / 12  # 12 of the 32 columns carry texture
    table = pd.DataFrame(
        {"frame": [0, 0], "support_sxx_px2": [box, cut], "support_sxy_px2": [0.0, 0.0], "support_syy_px2": [box, box]}
    )
    np.testing.assert_allclose(axial_support(table, [cell]), [16 / 100, 6 / 100])  # (n/2) / (L/2)
    assert np.isnan(axial_support(table.drop(columns="support_sxx_px2"), [cell])).all()
