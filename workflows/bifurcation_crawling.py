"""Bifurcation diagram of the symmetric cell (Vm = 0): motile speeds V against gamma.

Usage: ``python workflows/bifurcation_crawling.py [OUT.png] [--alpha A] [--epsilon E]``.
Traces the branch by pseudo-arclength continuation (pipeline.crawling.branches),
marks the folds and the pitchfork, and prints them. The static wave V = 0
exists at every gamma; mirror waves have -V. Stability is not computed.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipeline import crawling as cr  # noqa: E402


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", nargs="?", default="docs/crawling_bifurcation.png")
    ap.add_argument("--alpha", type=float, default=0.1)
    ap.add_argument("--epsilon", type=float, default=0.2)
    args = ap.parse_args(argv[1:])
    p = cr.CrawlingParameters(epsilon=args.epsilon, alpha=args.alpha, vm=0.0)
    res = cr.find_motile_branches(p, np.logspace(-1, 2, 13))
    for g, v in res.folds:
        print(f"fold at gamma = {g:.6g}, V = {v:.6g}")
    for g in res.bifurcations:
        print(f"pitchfork at gamma = {g:.6g}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    ax.loglog(res.path_gamma, res.path_V, "-", c="C0", label="motile waves (+V; mirror -V)")
    ax.plot([g for g, _ in res.folds], [v for _, v in res.folds], "o", c="C3", label="folds")
    ax.axhline(1e-4, c="0.6", lw=0.5)
    for g in res.bifurcations:
        ax.axvline(g, ls="--", c="C2", lw=0.8, label=f"pitchfork gamma = {g:.4g}")
    ax.set(xlabel="gamma", ylabel="V", title=f"Vm = 0, eps = {args.epsilon:g}, alpha = {args.alpha:g}; V = 0 always")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
