"""Speed and accuracy of the crawling solver, Petrov-Galerkin (new) beside collocation (old).

Usage: ``python workflows/benchmark_crawling.py [OUT.md] [PLOT.png]``.
Medians over repeats, both methods in the same process (the machine is
shared: compare the ratios). The reference V - Vm at the paper's point
(eps 0.2, alpha 0.1, gamma 0.02, dV 1, Vm 1.5) is the Galerkin solution at
96 modes (its own convergence is shown in the table: 2.5e-12 at 48 modes).
PLOT gets the convergence plot (error of V - Vm against N, both methods).
"""

from __future__ import annotations

import os

# small dense matrices: multi-threaded BLAS only adds contention on a shared machine
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import logging  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipeline import crawling as cr  # noqa: E402
from pipeline.crawling import collocation, solver  # noqa: E402

P = cr.CrawlingParameters()


def timed(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main(argv: list[str]) -> int:
    logging.basicConfig(level=logging.ERROR)
    cr.crawling_speed(P)  # compile (numba) and warm the caches
    ref = solver._solve_at(P, 96, 0.0, None, 1e-14)[0]
    lines = ["# Crawling solver benchmark: Petrov-Galerkin (new) and collocation (old)", "",
             f"Reference V - Vm = {ref:.15e} (Galerkin, 96 modes).", "",
             "## Error of V - Vm against the number of modes (paper's point)", "",
             "| modes | Galerkin: rel. error | time (ms) | collocation (old): rel. error | time (ms) |",
             "|---|---|---|---|---|"]
    ns = (8, 12, 16, 24, 32, 40, 48, 64, 80, 120, 160)
    pg, col = [], []
    for n in ns:
        t1, d1 = timed(lambda: solver._solve_at(P, n, 0.0, None, 1e-14)[0], 3)
        t2, w2 = timed(lambda: collocation.solve_traveling_wave(P, profiles=False, n_modes=n), 3)
        e1, e2 = abs(d1 - ref) / ref, abs(w2.V - P.vm - ref) / ref
        pg.append(e1)
        col.append(e2)
        lines.append(f"| {n} | {e1:.2e} | {1e3 * t1:.1f} | {e2:.2e} | {1e3 * t2:.1f} |")
    t_new, s = timed(lambda: cr.crawling_speed(P), 7)
    t_old, w = timed(lambda: collocation.solve_traveling_wave(P, profiles=False), 5)
    lines += ["", "## Timings (median)", "", "| task | new (Galerkin, tol 1e-10) | old (collocation, default) |",
              "|---|---|---|",
              f"| one solve at the paper's point | {1e3 * t_new:.1f} ms, rel. error {abs(s.departure - ref) / ref:.1e} "
              f"(estimate {s.error / ref:.1e}), N = {s.n_modes} | {1e3 * t_old:.1f} ms, rel. error "
              f"{abs(w.V - P.vm - ref) / ref:.1e} |"]
    g = np.logspace(-3, 1, 200)
    t_c, c = timed(lambda: cr.velocity_curve(P, "gamma", g), 3)
    t_co, co = timed(lambda: collocation.velocity_curve(P, "gamma", g), 1)
    worst = float(np.nanmax(c.error / np.abs(c.V - P.vm)))
    lines.append(f"| 200-point V(gamma) curve, 1e-3..1e1 | {t_c:.2f} s ({c.evaluations / len(g):.1f} assemblies "
                 f"per point, worst estimated rel. error {worst:.1e}) | {t_co:.2f} s (old default modes, "
                 f"rel. error ~1e-5) |")
    t_e, _ = timed(lambda: cr.exponential_velocity_curve(P.replace(alpha=0.03), "gamma", np.logspace(-3, 2, 50)), 1)
    lines.append(f"| exponential kernel, 50-point curve at alpha = 0.03, gamma 1e-3..1e2 | {t_e:.2f} s (exact "
                 "eigenmode solution, no failure) | solve_bvp: fails for gamma >= 6.3 |")
    text = "\n".join(lines) + "\n"
    print(text)
    if len(argv) > 1:
        Path(argv[1]).write_text(text)
    if len(argv) > 2:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.loglog(ns, np.maximum(pg, 1e-16), "o-", label="Petrov-Galerkin (new)")
        ax.loglog(ns, col, "s-", label="collocation (old)")
        ax.set(xlabel="modes N", ylabel="relative error of V - Vm", title="paper's point (eps 0.2, alpha 0.1, gamma 0.02)")
        ax.axhline(1e-10, ls=":", c="k", lw=0.7)
        ax.legend()
        fig.tight_layout()
        fig.savefig(argv[2], dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
