"""Speed and accuracy of the crawling solver (markdown table on stdout).

Usage: ``python workflows/benchmark_crawling.py [OUT.md]``. Medians over
repeats; the machine is shared, so the continuation curve is also reported as
a ratio against independent solves run in the same process. The reference for
the accuracy table is the matched-weight solution with 260 modes at the
paper's point (eps 0.2, alpha 0.1, gamma 0.02, dV 1, Vm 1.5).
"""

from __future__ import annotations

import os

# small dense matrices: multi-threaded BLAS only adds contention on a shared
# machine (measured: 5-15x slower solves at 120-200 modes under load)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import logging
import statistics
import sys
import time

import numpy as np

from pipeline.model import crawling as cr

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
    lines = ["# Crawling solver benchmark", ""]
    ref = cr.solve_traveling_wave(P, profiles=False, n_modes=260).V - P.vm
    lines += [f"Reference V - Vm = {ref:.15e} (260 matched modes).", "",
              "## Accuracy against the number of modes", "",
              "| modes | matched weight: rel. error of V - Vm | time per solve (ms) "
              "| fixed sqrt weight (paper): rel. error | time (ms) |", "|---|---|---|---|---|"]
    for n in (10, 20, 40, 80, 120, 160, 200):
        row = [str(n)]
        for weight in ("matched", "sqrt"):
            t, w = timed(lambda: cr.solve_traveling_wave(P, profiles=False, n_modes=n, weight=weight), 3)
            row += [f"{abs(w.V - P.vm - ref) / abs(ref):.2e}", f"{1e3 * t:.1f}"]
        lines.append("| " + " | ".join(row) + " |")

    t_one, w = timed(lambda: cr.solve_traveling_wave(P, profiles=False), 5)
    t_prof, _ = timed(lambda: cr.solve_traveling_wave(P, profiles=True), 3)
    lines += ["", "## Timings (median)", "",
              "| task | time |", "|---|---|",
              f"| one solve, automatic modes ({len(w.coefficients)}), V and I only | {1e3 * t_one:.1f} ms |",
              f"| one solve with profiles u (on/off cell) and W | {1e3 * t_prof:.0f} ms |"]
    g = np.logspace(-3, 1, 200)
    for n in (40, None):
        t_curve, c = timed(lambda: cr.velocity_curve(P, "gamma", g, n_modes=n), 3)
        lines.append(f"| 200-point V(gamma) curve, {'auto' if n is None else n} modes, continuation "
                     f"| {t_curve:.2f} s ({c.evaluations / len(g):.1f} assemblies per point) |")
    t_ind, _ = timed(lambda: [cr.solve_traveling_wave(P.replace(gamma=float(x)), profiles=False, n_modes=40)
                              for x in g], 1)
    t_c40, _ = timed(lambda: cr.velocity_curve(P, "gamma", g, n_modes=40), 1)
    lines.append(f"| same 200 points as independent solves (40 modes) | {t_ind:.2f} s "
                 f"(continuation is {t_ind / t_c40:.1f}x faster) |")
    t_exp, _ = timed(lambda: cr.solve_exponential_kernel(P), 3)
    lines.append(f"| exponential-kernel BVP (solve_bvp + continuation in gamma) | {1e3 * t_exp:.0f} ms |")
    text = "\n".join(lines) + "\n"
    print(text)
    if len(argv) > 1:
        with open(argv[1], "w") as fh:
            fh.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
