"""Speed and accuracy of the crawling solver, Petrov-Galerkin (new) beside collocation (old).

Usage: ``python workflows/benchmark_crawling.py [OUT.md] [PLOT.png]``.
Medians over repeats, all methods in the same process (the machine is
shared: compare the ratios; the load average is printed beside them).
Methods: the Petrov-Galerkin solver as shipped (matrices interpolated in
theta once they pay, coarse resolution from the leading block), the same
with the reuse switched off (every matrix assembled directly, as in the
previous version), and the collocation (the original method). The reference V - Vm at the paper's point
(eps 0.2, alpha 0.1, gamma 0.02, dV 1, Vm 1.5) is the independent Nystrom
solution (``NYSTROM_REF``).
PLOT gets the convergence plot (error of V - Vm against N, both methods).
"""

from __future__ import annotations

import os

# small dense matrices: multi-threaded BLAS only adds contention on a shared machine
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import contextlib  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from unittest import mock  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline import crawling as cr  # noqa: E402
from pipeline import numerics  # noqa: E402
from pipeline.crawling import collocation, galerkin, solver  # noqa: E402

P = cr.CrawlingParameters()
#: V - Vm at the paper's point by the graded-mesh Nystrom reference (workflows/crawling_nystrom.py,
#: meshes graded to 1e-14 and 1e-20 from the edges: 4e-16 apart; docs/crawling.md)
NYSTROM_REF = 1.85205827394835e-3


def timed(fn, repeats: int) -> tuple[float, object]:
    """Median wall time over ``repeats`` calls, and the last result."""
    return timed_both(fn, repeats)[0::2]


def timed_both(fn, repeats: int) -> tuple[float, float, object]:
    """Median wall and median CPU time of this process (less sensitive to the load of others)."""
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), out


def fresh_caches() -> None:
    """Forget every V-independent matrix and interpolant (a cold start, numba already compiled)."""
    galerkin.discretisation.cache_clear()
    galerkin._shared_tables.cache_clear()


@contextlib.contextmanager
def no_reuse():
    """Every Galerkin matrix assembled directly (no theta interpolant): the previous version's cost."""
    saved = galerkin.MAX_INTERPOLATED_MODES
    galerkin.MAX_INTERPOLATED_MODES = 0
    fresh_caches()
    try:
        yield
    finally:
        galerkin.MAX_INTERPOLATED_MODES = saved
        fresh_caches()


def cold(fn):
    def run():
        fresh_caches()
        return fn()

    return run


def moments_by_table(n: int, a: float, b: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The composite R1 rule's inner sums as before session 6: the Jacobi table stored, then contracted."""
    P = numerics.jacobi_table(n, a, b, x.ravel()).reshape(n, *x.shape)
    return np.einsum("kij,ij->ik", P, v)


def small_eps_rows() -> list[str]:
    """eps = 1e-3: one composite R1 assembly (inner sums by jacobi_moments and by the stored table), and
    one solve at the default tol against the Nystrom reference (tests/data/crawling_reference.json)."""
    rows = []
    galerkin.Discretisation(1e-3, 0.1, 8)._r1_composite(0.3)  # compile jacobi_moments (numba)
    for n in (128, 266):
        disc = galerkin.Discretisation(1e-3, 0.1, n)
        t_new, c_new, k_new = timed_both(lambda: disc._r1_composite(0.3), 1)
        with mock.patch.object(galerkin, "jacobi_moments", moments_by_table):
            t_old, c_old, k_old = timed_both(lambda: disc._r1_composite(0.3), 1)
        diff = float(np.max(np.abs(k_new - k_old)) / np.max(np.abs(k_old)))
        rows.append(
            f"| one R1 assembly, eps = 1e-3, N = {n}, wall (CPU) | {t_new:.2f} ({c_new:.2f}) s | | "
            f"{t_old:.2f} ({c_old:.2f}) s (inner sums by the stored table, as before; entries "
            f"{diff:.0e} apart) |"
        )
    ref = json.loads((ROOT / "tests" / "data" / "crawling_reference.json").read_text())["points"]
    pt = next(p for p in ref if (p["epsilon"], p["alpha"], p["gamma"]) == (1e-3, 0.1, 1e-2))
    q = P.replace(epsilon=1e-3, gamma=1e-2)
    t_s, c_s, s = timed_both(lambda: cr.crawling_speed(q), 1)
    rel = abs(s.departure - pt["departure"]) / abs(pt["departure"])
    rows.append(
        f"| one solve at eps = 1e-3, alpha = 0.1, gamma = 1e-2 (tol 1e-10), wall (CPU) | {t_s:.1f} ({c_s:.1f}) s, "
        f"N = {s.n_modes}, estimate {s.error / abs(s.departure):.1e}, {rel:.1e} from the reference (its spread "
        f"{pt['spread'] / abs(pt['departure']):.1e}) | | session 5: at most 96 modes, 2.3e-6 |"
    )
    return rows


def load() -> str:
    return "load average %.1f %.1f %.1f" % os.getloadavg()


def main(argv: list[str]) -> int:
    logging.basicConfig(level=logging.ERROR)
    cr.crawling_speed(P)  # compile (numba) and warm the caches
    ref = NYSTROM_REF
    g96 = solver._solve_at(P, 96, 0.0, None, 1e-14)[0]
    lines = [
        "# Crawling solver benchmark: Petrov-Galerkin (new) and collocation (old)",
        "",
        f"Reference V - Vm = {ref:.15e} (independent Nystrom solution, workflows/crawling_nystrom.py; "
        f"the Galerkin solution at 96 modes: {g96:.15e}, {abs(g96 - ref) / ref:.1e} from it).",
        "",
        "## Error of V - Vm against the number of modes (paper's point)",
        "",
        "| modes | Galerkin: rel. error | time (ms) | collocation (old): rel. error | time (ms) |",
        "|---|---|---|---|---|",
    ]
    ns = (8, 12, 16, 24, 32, 40, 48, 64, 80, 120, 160)
    pg, col = [], []
    for n in ns:
        t1, d1 = timed(lambda: solver._solve_at(P, n, 0.0, None, 1e-14)[0], 3)
        t2, w2 = timed(lambda: collocation.solve_traveling_wave(P, profiles=False, n_modes=n), 3)
        e1, e2 = abs(d1 - ref) / ref, abs(w2.V - P.vm - ref) / ref
        pg.append(e1)
        col.append(e2)
        lines.append(f"| {n} | {e1:.2e} | {1e3 * t1:.1f} | {e2:.2e} | {1e3 * t2:.1f} |")
    lines += [
        "",
        f"## Timings (median; {load()} on 2 cores at the start)",
        "",
        "| task | new (as shipped, tol 1e-10) | new without reuse (direct assembly) | old (collocation) |",
        "|---|---|---|---|",
    ]
    t_cold, c_cold, s = timed_both(cold(lambda: cr.crawling_speed(P)), 5)
    # a fit's calls: nearby but distinct parameters (an identical repeat would reuse its last matrices)
    for k in range(1, 4):
        cr.crawling_speed(P.replace(gamma=P.gamma * (1 + 0.01 * k)))  # pays for the interpolant
    nearby = iter(P.replace(gamma=P.gamma * (1 - 1e-3 * k)) for k in range(1, 10))
    t_warm, c_warm, _ = timed_both(lambda: cr.crawling_speed(next(nearby)), 9)
    s = cr.crawling_speed(P)
    with no_reuse():
        t_direct, c_direct, sd = timed_both(lambda: cr.crawling_speed(P), 5)
    t_old, c_old, w = timed_both(lambda: collocation.solve_traveling_wave(P, profiles=False), 5)
    rel = lambda d: abs(d - ref) / ref  # noqa: E731
    lines.append(
        f"| one solve at the paper's point, wall (CPU) | cold {1e3 * t_cold:.1f} ({1e3 * c_cold:.1f}) ms, "
        f"warm {1e3 * t_warm:.2f} ({1e3 * c_warm:.2f}) ms (rel. error {rel(s.departure):.1e}, estimate "
        f"{s.error / ref:.1e}, N = {s.n_modes}) | {1e3 * t_direct:.1f} ({1e3 * c_direct:.1f}) ms (rel. error "
        f"{rel(sd.departure):.1e}) | {1e3 * t_old:.1f} ({1e3 * c_old:.1f}) ms (rel. error "
        f"{rel(w.V - P.vm):.1e}) |"
    )
    lines.append(
        f"| ratio to the new, wall: cold / warm | 1 / 1 | {t_direct / t_cold:.1f} / {t_direct / t_warm:.0f} | "
        f"{t_old / t_cold:.1f} / {t_old / t_warm:.0f} |"
    )
    g = np.logspace(-3, 1, 200)
    t_c, c_c, c = timed_both(cold(lambda: cr.velocity_curve(P, "gamma", g)), 3)
    with no_reuse():
        t_cd, c_cd, cd = timed_both(lambda: cr.velocity_curve(P, "gamma", g), 1)
    t_co, c_co, co = timed_both(lambda: collocation.velocity_curve(P, "gamma", g), 1)
    worst = float(np.nanmax(c.error / np.abs(c.V - P.vm)))
    diff = float(np.nanmax(np.abs(c.V - cd.V) / np.abs(cd.V - P.vm)))
    lines.append(
        f"| 200-point V(gamma) curve, 1e-3..1e1 (cold caches), wall (CPU) | {t_c:.2f} ({c_c:.2f}) s "
        f"({c.evaluations / len(g):.1f} evaluations per point, worst estimated rel. error {worst:.1e}) | "
        f"{t_cd:.2f} ({c_cd:.2f}) s (max rel. difference of V - Vm from the new {diff:.1e}) | "
        f"{t_co:.2f} ({c_co:.2f}) s (default modes, rel. error ~1e-5) |"
    )
    lines.append(
        f"| ratio to the new, wall (CPU) | 1 | {t_cd / t_c:.1f} ({c_cd / c_c:.1f}) | "
        f"{t_co / t_c:.1f} ({c_co / c_c:.1f}) |"
    )
    lines += small_eps_rows()
    lines.append(f"| | | | {load()} at the end |")
    t_e, _ = timed(lambda: cr.exponential_velocity_curve(P.replace(alpha=0.03), "gamma", np.logspace(-3, 2, 50)), 1)
    lines.append(
        f"| exponential kernel, 50-point curve at alpha = 0.03, gamma 1e-3..1e2 | {t_e:.2f} s (exact "
        "eigenmode solution, no failure) | | solve_bvp (older): fails for gamma >= 6.3 |"
    )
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
        ax.set(
            xlabel="modes N", ylabel="relative error of V - Vm", title="paper's point (eps 0.2, alpha 0.1, gamma 0.02)"
        )
        ax.axhline(1e-10, ls=":", c="k", lw=0.7)
        ax.legend()
        fig.tight_layout()
        fig.savefig(argv[2], dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
