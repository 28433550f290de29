"""Speed-accuracy trade of the contact models (plain ``python workflows/benchmark_contact.py``).

On synthetic data with a known answer, per sequence (15 frames x 100 beads
= 1500 displacements, eps = 0.2 unless said):

1. static displacement of a linear flow: the closed form
   (:func:`first_moment`) against the adaptive-quadrature baseline
   (``scipy.integrate.quad`` per point, split at the log singularity) and the
   panelled Gauss quadrature of :func:`flow_integral`; accuracy against
   mpmath (50 digits);
2. the motile (traveling-wave) solve: cost of building the operators and of
   one solve for 24..384 elements, accuracy against 800 elements, and a
   cross-check against the independent traction formulation of
   :func:`pipeline.synth.solve_traveling_wave_traction`;
3. the whole fit of xi (with 200 bootstrap resamples), static and motile:
   time and error on xi.

Timings are medians over repeats and are also given as ratios to the
closed form run in the same process (the machine is shared and noisy).
Runs in about a minute.
"""

from __future__ import annotations

import time

import mpmath as mp
import numpy as np
from scipy.integrate import quad

from pipeline.model.contact import (
    flow_integral,
    first_moment,
    motile_displacement,
    MotileProblem,
    prefactor,
    static_displacement,
)
from pipeline.model.friction import fit_friction

N_POINTS = 1500


def median_time(fn, repeats=7):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def mp_first_moment(x, eps):
    with mp.workdps(50):
        x, eps = mp.mpf(x), mp.mpf(eps)

        def H(a):
            return (a * mp.asinh(eps / abs(a)) if a != 0 else 0) + eps * mp.asinh(a / eps)

        def F(a):
            return (a * a / 2 * mp.asinh(eps / abs(a)) if a != 0 else 0) + eps / 2 * (mp.sqrt(eps**2 + a * a) - eps)

        return x * (H(1 - x) + H(1 + x)) + F(abs(1 - x)) - F(abs(1 + x))


def quad_first_moment(x, eps):
    pts = [x] if -1 < x < 1 else None
    return quad(
        lambda t: t * np.arcsinh(eps / abs(t - x)) if t != x else 0.0,
        -1,
        1,
        points=pts,
        limit=200,
        epsabs=0,
        epsrel=1e-12,
    )[0]


def section_static(rng):
    print("\n1. static displacement of v = v1 x, %d points" % N_POINTS)
    x = rng.uniform(-1, 1, N_POINTS)
    x_ref = x[:100]
    for eps in (1e-3, 0.2, 1e3):
        ref = np.array([float(mp_first_moment(v, eps)) for v in x_ref])
        t_cf = median_time(lambda: first_moment(x, eps))
        err_cf = np.max(np.abs(first_moment(x_ref, eps) - ref) / np.abs(ref))
        n_q = 60  # the baseline is slow: time it on a subset and scale
        t_q = median_time(lambda: [quad_first_moment(v, eps) for v in x[:n_q]], repeats=3) * N_POINTS / n_q
        err_q = np.max(np.abs(np.array([quad_first_moment(v, eps) for v in x_ref]) - ref) / np.abs(ref))
        print(f"  eps={eps:g}: closed form {t_cf * 1e3:8.3f} ms  max rel err {err_cf:.1e}")
        print(f"           scipy quad  {t_q * 1e3:8.1f} ms  ({t_q / t_cf:7.0f} x)  max rel err {err_q:.1e}")
        for n in (4, 8, 20):
            t_g = median_time(lambda: flow_integral(x, lambda t: t, eps, n), repeats=3)
            err_g = np.max(np.abs(flow_integral(x_ref, lambda t: t, eps, n) - ref) / np.abs(ref))
            print(
                f"           panel Gauss n={n:2d} {t_g * 1e3:6.1f} ms  ({t_g / t_cf:7.0f} x)  max rel err {err_g:.1e}"
            )


L, DELTA, E, XI = 40e-6, 8e-6, 5e3, 2e10


def flow(t):
    return -0.1e-6 - 0.05e-6 * t


def section_motile(rng):
    from pipeline import synth  # the synthetic-data module's independent solver

    print("\n2. motile solve (eps = 0.4, E = 5 kPa, xi = 2e10 Pa s/m), %d points" % N_POINTS)
    x = rng.uniform(-1, 1, N_POINTS)
    t_cf = median_time(lambda: first_moment(x, 0.4))
    for V in (0.03e-6, 0.3e-6, 1.0e-6, 50e-6):
        ref = motile_displacement(x, flow, V, XI, L, DELTA, E, n_modes=160)
        scale = np.abs(ref).max()
        w = 3 * XI * V / (2 * np.pi * E)
        static = static_displacement(x, -0.05e-6, XI, L, DELTA, E)
        print(
            f"  V = {V * 1e6:.2f} um/s (w = {w:.2f}); static closed form error {np.abs(static - ref).max() / scale:.2f} of peak"
        )
        for n in (8, 16, 24, 32, 48):
            t_b = median_time(lambda: MotileProblem.build(x, flow, V, L, DELTA, E, n), repeats=3)
            prob = MotileProblem.build(x, flow, V, L, DELTA, E, n)
            t_s = median_time(lambda: prob.displacement(XI))
            err = np.abs(prob.displacement(XI) - ref).max() / scale
            print(
                f"    modes={n:3d}: build {t_b * 1e3:7.1f} ms, solve {t_s * 1e3:6.2f} ms ({t_s / t_cf:5.0f} x closed form)"
                f", max err {err:.1e} of peak"
            )
        T = synth.solve_traveling_wave_traction(flow, XI, V, 2 * DELTA / L, E, n_cells=800)
        u_synth = prefactor(L, E) * flow_integral(x, T, 2 * DELTA / L)
        print(
            f"    vs synth.solve_traveling_wave_traction (800 cells): max diff {np.abs(u_synth - ref).max() / scale:.1e} of peak"
        )


def section_fit(rng):
    print("\n3. whole fit of xi per sequence (15 frames x 100 beads, 200 bootstrap resamples)")
    g = np.repeat(np.arange(15), 100)
    # static cell: paper-like, eps = 0.2, 5 % noise
    x = rng.uniform(-1, 1, N_POINTS)
    u = static_displacement(x, -0.05e-6, 1e10, 50e-6, 5e-6, 8e3)
    u += rng.normal(0, 0.05 * np.abs(u).max(), u.shape)
    t = median_time(lambda: fit_friction(x, u, -0.05e-6, 50e-6, 5e-6, 8e3, groups=g))
    f = fit_friction(x, u, -0.05e-6, 50e-6, 5e-6, 8e3, groups=g)
    print(
        f"  static: {t * 1e3:7.1f} ms; xi/true = {f.xi / 1e10:.4f} [{f.xi_low / 1e10:.4f}, {f.xi_high / 1e10:.4f}],"
        f" paper's M0 form {f.xi_m0 / 1e10:.3f}"
    )
    # motile cell, truth from 800 elements, 3 % noise
    for V in (0.03e-6, 0.3e-6):
        u = motile_displacement(x, flow, V, XI, L, DELTA, E)
        u += rng.normal(0, 0.03 * np.abs(u).max(), u.shape)
        fx = rng.uniform(-1, 1, 600)
        fv = flow(fx) + rng.normal(0, 0.03e-6, fx.shape)
        v1 = np.polyfit(fx, fv, 1)[0]
        kw = dict(flow_x=fx, flow_v=fv, cell_speed=V, groups=g)
        t = median_time(lambda: fit_friction(x, u, v1, L, DELTA, E, **kw), repeats=3)
        f = fit_friction(x, u, v1, L, DELTA, E, **kw)
        print(
            f"  motile V = {V * 1e6:.2f} um/s: {t * 1e3:7.1f} ms; model {f.model}, xi/true = {f.xi / XI:.4f}"
            f" [{f.xi_low / XI:.4f}, {f.xi_high / XI:.4f}]; static closed form {f.xi_static / XI:+.3f}"
        )


def main():
    rng = np.random.default_rng(0)
    section_static(rng)
    section_motile(rng)
    section_fit(rng)


if __name__ == "__main__":
    main()
