"""How wrong is the half-space fit on a gel of finite thickness? (issue 19)

Figure ``workflows/benchmark/layer_correction.png``: the static (exact-form) xi
that the paper's semi-infinite kernel reads on a gel of thickness ``H`` bonded
to glass, over the true xi, against ``L/H``, for the paper's track widths
(8-14 um) and cells of 30-60 um, with the paper's own case (L 50 um, H 70 um)
marked.  Beads are spread evenly under the cell (width-averaged kernel).

The bias of a least-squares fit of ``u = xi b_half(x)`` to data ``xi b_layer(x)``
is ``xi_half / xi = <b_half, b_layer> / <b_half, b_half>``; both bases come from
:mod:`pipeline.model.layer` (checked against the generator's independent field
by ``workflows/benchmark_layer.py``).

Run:  python workflows/layer_correction.py      (~1 min)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.model import contact, layer  # noqa: E402

OUT = ROOT / "workflows" / "benchmark" / "layer_correction.png"
#: The paper's stamps: line widths 8, 11, 12 and 14 um (appendix, PDMS cross-sections).
WIDTHS_UM = (8.0, 11.0, 14.0)
LENGTHS_UM = (30.0, 50.0, 60.0)


def half_space_bias(length_um, width_um, thickness_um, n=2000):
    """``xi_half / xi_true`` for beads spread evenly under the cell."""
    x = -1.0 + (np.arange(n) + 0.5) * 2.0 / n
    eps = 2.0 * width_um / length_um
    b_half = contact.first_moment(x, eps)
    b_layer = b_half - layer.static_correction(x, eps, thickness_um / length_um)
    return float(b_half @ b_layer / (b_half @ b_half))


def main():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    l_over_h = np.geomspace(0.1, 6.0, 25)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for length in LENGTHS_UM:
        for width, style in zip(WIDTHS_UM, ("-", "--", ":")):
            bias = [half_space_bias(length, width, length / r) - 1 for r in l_over_h]
            ax.plot(
                l_over_h,
                -100 * np.array(bias),
                style,
                color={30.0: "C0", 50.0: "C1", 60.0: "C2"}[length],
                label=f"L {length:g} um, delta {width:g} um",
            )
    paper = [half_space_bias(50.0, w, 70.0) - 1 for w in (10.0, 13.0)]
    ax.plot([50 / 70] * 2, [-100 * b for b in paper], "ko", ms=5, label="paper: L 50, H 70, delta 10-13 um")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("L / H (cell length over gel thickness)")
    ax.set_ylabel("half-space fit reads xi low by (%)")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.text(0.11, 1.1, "default threshold 1 %: the layer kernel is used above", fontsize=7, color="0.4")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=6.5, ncol=1, loc="lower right")
    ax.set_title("Static xi on a bonded gel fitted with the semi-infinite kernel", fontsize=9)
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=130)
    for w, b in zip((10.0, 13.0), paper):
        print(f"paper's case L 50 um, H 70 um, delta {w:g} um: half-space xi {100 * b:+.2f} %")
    for h in (12.0, 25.0, 40.0, 200.0):
        print(f"L 50 um, delta 10 um, H {h:g} um: {100 * (half_space_bias(50.0, 10.0, h) - 1):+.2f} %")
    print(f"figure: {OUT}")


if __name__ == "__main__":
    main()
