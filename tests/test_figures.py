"""QC figures: readable on images with hot pixels; no global matplotlib state."""

from types import SimpleNamespace

import numpy as np
import pandas as pd

from pipeline.report import figures


def test_grey_levels_from_percentiles_not_from_the_brightest_pixel():
    rng = np.random.default_rng(0)
    image = rng.normal(100.0, 5.0, (64, 80))
    image[10:30, 20:60] += 200.0  # the cell
    image[5, 5] = image[50, 70] = 60000.0  # two hot pixels
    cell = SimpleNamespace(contour_xy=np.array([[20, 10], [60, 10], [60, 30], [20, 30], [20, 10]], float))
    fig = figures.overlay_figure(image, cell, pd.DataFrame(columns=["x_px", "y_px", "vx_um_per_s", "vy_um_per_s"]))
    lo, hi = fig.axes[0].images[0].get_clim()
    # white at the cell's level (~300), not at the hot pixels' 60000
    assert 250.0 < hi < 400.0 and 80.0 < lo < 100.0


def test_importing_the_figures_leaves_the_users_matplotlib_backend_alone():
    import subprocess
    import sys

    code = (
        "import matplotlib, sys; matplotlib.use('template'); import pipeline.report.figures; "
        "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["template", "False"]
