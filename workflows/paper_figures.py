"""Regenerate the paper's model figures from the crawling solver and test its claims.

Usage: ``python workflows/paper_figures.py [OUT_DIR]`` (default
``workflows/figures/``). Writes one PNG per figure and ``claims.md``, a table
of the paper's qualitative claims with the numbers that confirm or refute
them. Runs in about a minute.
"""

from __future__ import annotations

import os

# small dense matrices: multi-threaded BLAS only adds contention on a shared
# machine (measured: 5-15x slower solves at 120-200 modes under load)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import logging
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.model import crawling as cr  # noqa: E402

FIG = cr.CrawlingParameters(epsilon=0.2, alpha=0.1, gamma=0.02, delta_v=1.0, vm=1.5)


def local_extrema(x: np.ndarray, y: np.ndarray) -> tuple[list[float], list[float]]:
    """Interior local maxima and minima of y(x) (grid points)."""
    i = np.arange(1, len(y) - 1)
    mx = i[(y[i] > y[i - 1]) & (y[i] > y[i + 1])]
    mn = i[(y[i] < y[i - 1]) & (y[i] < y[i + 1])]
    return [float(x[k]) for k in mx], [float(x[k]) for k in mn]


def fig_kernels(out: Path) -> None:
    x = np.logspace(-3, 2, 400)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    c = 3 / (2 * np.pi)  # E_s = 1
    ax.loglog(x, c * cr.phi(x), label=r"$\phi$")
    ax.loglog(x, c * np.abs(cr.phi_plane_strain(x)), "--", label=r"$|\phi_0|$ (plane strain)")
    ax.loglog(x, c * cr.phi_plane_stress(x), ":", label=r"$\phi_\infty$ (plane stress)")
    ax.set(xlabel="x", ylabel="kernel", title="thin-track kernel, $E_s = 1$")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "kernels.png", dpi=120)
    plt.close(fig)


def fig_static(out: Path) -> None:
    p = FIG.replace(vm=0.0, gamma=1.0)  # u = gamma u0: gamma = 1 shows u0
    w = cr.solve_traveling_wave(p)
    x = np.linspace(-2.5, 2.5, 401)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(x, w.displacement(x))
    for e in (-1, 1):
        ax.axvline(e, ls="--", c="k", lw=0.6)
    ax.set(xlabel="x", ylabel=r"$u_0$", title=r"static displacement, $\epsilon = 0.2$, $\alpha = 0.1$")
    fig.tight_layout()
    fig.savefig(out / "static_displacement.png", dpi=120)
    plt.close(fig)


def fig_slope(out: Path) -> dict:
    a = np.logspace(-2, 2, 120)
    s = np.array([cr.small_gamma_slope(FIG.epsilon, x, FIG.delta_v) for x in a])
    asym = np.array([cr.small_gamma_slope_asymptotes(FIG.epsilon, x, FIG.delta_v) for x in a])
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    ax[0].semilogx(a, s)
    ax[0].set(xlabel=r"$\alpha$", ylabel=r"$V_1/V_m$")
    ax[1].loglog(a, s, label="formula (e:slope)")
    ax[1].loglog(a, asym[:, 0], "--", label=r"$\alpha\to 0$")
    ax[1].loglog(a, asym[:, 1], ":", label=r"$\alpha\to\infty$")
    ax[1].set(xlabel=r"$\alpha$")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(out / "small_gamma_slope.png", dpi=120)
    plt.close(fig)
    mx, mn = local_extrema(a, s)
    return {"slope positive": bool(np.all(s > 0)), "slope local max alpha": mx, "slope local min alpha": mn}


def fig_gamma_infinity(out: Path) -> dict:
    eps = np.logspace(-2, 3, 40)
    V = np.array([cr.solve_gamma_infinity(e, FIG.delta_v, FIG.vm, profiles=False).V for e in eps])
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.5))
    ax[0].semilogx(eps, V)
    ax[0].axhline(FIG.vm + FIG.delta_v / 4, ls="--", c="k", lw=0.7)
    ax[0].set(xlabel=r"$\epsilon$", ylabel=r"$V$ ($\gamma\to\infty$)")
    for e in (0.05, 0.2, 1.0, 10.0):
        w = cr.solve_gamma_infinity(e, FIG.delta_v, FIG.vm)
        ax[1].plot(w.x, w.f, label=rf"$\epsilon$={e:g}")
        ax[2].plot(w.x, w.u)
    ax[1].set(xlabel="x", ylabel=r"$\gamma f$", ylim=(-3, 3))
    ax[1].legend()
    ax[2].set(xlabel="x", ylabel="u")
    fig.tight_layout()
    fig.savefig(out / "gamma_infinity.png", dpi=120)
    plt.close(fig)
    return {"V(gamma=inf) at eps=0.2": float(V[np.argmin(abs(eps - 0.2))]), "V(gamma=inf) at eps=1e3": float(V[-1])}


def fig_v_gamma(out: Path) -> dict:
    g = np.logspace(-3, 1, 200)
    c = cr.velocity_curve(FIG, "gamma", g, work=True)
    slope = cr.small_gamma_slope(FIG.epsilon, FIG.alpha, FIG.delta_v) * FIG.vm
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.5))
    ax[0].loglog(g, c.V - FIG.vm)  # V > Vm here: log axes show the biphasic bump
    ax[0].loglog(g[g < 0.02], slope * g[g < 0.02], "--", label=r"$\gamma V_1$")
    ax[0].set(xlabel=r"$\gamma$", ylabel=r"$V - V_m$")
    ax[0].legend()
    for gg in (0.005, 0.01, 0.015, 0.02, 0.05):
        w = cr.solve_traveling_wave(FIG.replace(gamma=gg))
        ax[1].plot(w.x, w.f, label=rf"$\gamma$={gg:g}")
        xs = np.concatenate((w.x_out[w.x_out < -1], w.x, w.x_out[w.x_out > 1]))
        us = np.concatenate((w.u_out[w.x_out < -1], w.u, w.u_out[w.x_out > 1]))
        ax[2].plot(xs, us)
    ax[1].set(xlabel="x", ylabel="f", ylim=(-60, 60))
    ax[1].legend()
    ax[2].set(xlabel="x", ylabel="u")
    fig.tight_layout()
    fig.savefig(out / "V_gamma.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.semilogx(g, c.I / c.I.max(), label="I / max I")
    ax.semilogx(g, c.W / np.nanmax(c.W), label="W / max W")
    ax.set(xlabel=r"$\gamma$")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "I_W_gamma.png", dpi=120)
    plt.close(fig)
    mx, mn = local_extrema(g, c.V)
    wmx, _ = local_extrema(g, c.W)
    return {
        "V(gamma) local maxima": mx,
        "V(gamma) local minima": mn,
        "I decreasing in gamma": bool(np.all(np.diff(c.I) < 0)),
        "W(gamma) local maxima": wmx,
        "V(gamma=10) - Vm": float(c.V[-1] - FIG.vm),
    }


def fig_v_alpha(out: Path) -> dict:
    a = np.logspace(-2.5, 1.5, 120)
    c = cr.velocity_curve(FIG, "alpha", a[::-1], work=True)  # from large alpha (V ~ Vm) down
    V, I, W = c.V[::-1], c.I[::-1], c.W[::-1]
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.5))
    ax[0].semilogx(a, V - FIG.vm)
    ax[0].set(xlabel=r"$\alpha$", ylabel=r"$V - V_m$", title=r"$\gamma = 0.02$")
    for aa in (0.05, 0.1, 0.3, 1.0):
        w = cr.solve_traveling_wave(FIG.replace(alpha=aa))
        ax[1].plot(w.x, w.f, label=rf"$\alpha$={aa:g}")
        ax[2].plot(w.x, w.u)
    ax[1].set(xlabel="x", ylabel="f", ylim=(-60, 60))
    ax[1].legend()
    ax[2].set(xlabel="x", ylabel="u")
    fig.tight_layout()
    fig.savefig(out / "V_alpha.png", dpi=120)
    plt.close(fig)
    mx, mn = local_extrema(a, V)
    return {
        "V(alpha) local maxima": mx,
        "V(alpha) local minima": mn,
        "I decreasing in alpha": bool(np.all(np.diff(I) < 0)),
        "W decreasing in alpha": bool(np.all(np.diff(W) < 0)),
    }


def fig_exponential(out: Path) -> dict:
    g = np.logspace(-3, 1, 60)
    a = np.logspace(-2, 1, 50)
    res = {}
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    ce = cr.exponential_velocity_curve(FIG, "gamma", g)
    cl = cr.velocity_curve(FIG, "gamma", g)
    ax[0].semilogx(g, ce.V, label="exponential")
    ax[0].semilogx(g, cl.V, label="elastic")
    ax[0].set(xlabel=r"$\gamma$", ylabel="V", title=r"$\alpha = 0.1$")
    ax[0].legend()
    ae = cr.exponential_velocity_curve(FIG, "alpha", a[::-1])
    al = cr.velocity_curve(FIG, "alpha", a[::-1])
    ax[1].semilogx(a, ae.V[::-1], label="exponential")
    ax[1].semilogx(a, al.V[::-1], label="elastic")
    ax[1].set(xlabel=r"$\alpha$", title=r"$\gamma = 0.02$")
    fig.tight_layout()
    fig.savefig(out / "exponential_vs_elastic.png", dpi=120)
    plt.close(fig)
    res["exp V(alpha) local maxima"] = local_extrema(a, ae.V[::-1])[0]
    # monotonicity of V(gamma) over a range of alpha, both kernels
    rows = []
    g = np.logspace(-3, 1, 40)
    for alpha in (0.05, 0.1, 0.2, 0.5, 1.0):
        q = FIG.replace(alpha=alpha)
        ve = cr.exponential_velocity_curve(q, "gamma", g).V
        vl = cr.velocity_curve(q, "gamma", g).V
        rows.append(
            (
                alpha,
                bool(np.all(np.diff(ve) > 0)),
                float(ve.min() - q.vm),
                bool(np.all(np.diff(vl) > 0)),
                float(vl.min() - q.vm),
            )
        )
    res["monotone V(gamma) by alpha (alpha, exp monotone, exp min V-Vm, elastic monotone, elastic min V-Vm)"] = rows
    return res


def main(argv: list[str]) -> int:
    logging.basicConfig(level=logging.ERROR)
    out = Path(argv[1]) if len(argv) > 1 else Path(__file__).parent / "figures"
    out.mkdir(parents=True, exist_ok=True)
    claims = {}
    fig_kernels(out)
    fig_static(out)
    claims.update(fig_slope(out))
    claims.update(fig_gamma_infinity(out))
    claims.update(fig_v_gamma(out))
    claims.update(fig_v_alpha(out))
    claims.update(fig_exponential(out))
    lines = [
        "# The paper's claims, checked by workflows/paper_figures.py",
        "",
        f"Parameters: eps = {FIG.epsilon}, alpha = {FIG.alpha}, dV = {FIG.delta_v}, Vm = {FIG.vm} "
        f"(gamma = {FIG.gamma} for the alpha scans).",
        "",
        "| quantity | value |",
        "|---|---|",
    ]
    for k, v in claims.items():
        lines.append(f"| {k} | {v} |")
    (out / "claims.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
