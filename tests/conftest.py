"""Shared test helpers: a minimal experiment folder in the input contract."""

import os

# Threaded BLAS on a shared 2-core machine slows the spectral solves 5-15x;
# set before numpy is first imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import tifffile  # noqa: E402

TOML = """pixel_size_um = 0.2
frame_interval_s = 5.0
track_width_um = 10.0
[conditions.soft]
young_modulus_kpa = 5.0
"""


def make_experiment(root: Path, toml: str = TOML, frames: int = 3, shape=(32, 40)) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "experiment.toml").write_text(toml)
    seq = root / "soft" / "cell1"
    seq.mkdir(parents=True)
    rng = np.random.default_rng(0)
    for name in ("actin.tif", "beads.tif"):
        tifffile.imwrite(seq / name, rng.integers(0, 1000, (frames, *shape), dtype=np.uint16), photometric="minisblack")
    tifffile.imwrite(seq / "beads_rest.tif", rng.integers(0, 1000, shape, dtype=np.uint16))
    return root
