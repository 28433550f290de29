"""Exponential substrate kernel (paper appendix A): a fourth-order BVP with V a free parameter."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy import integrate

from .errors import NoTravelingWave
from .parameters import CrawlingParameters, static_traction
from .profiles import TravelingWave
from .profiles import VelocityCurve

def exponential_kernel_amplitude(epsilon: float) -> float:
    """A(eps) with int_{-1}^1 Phi(x/eps) dx = int_{-1}^1 A exp(-|x|/eps) dx."""
    e = epsilon
    num = math.asinh(e) + e * math.log((math.sqrt(e * e + 1) + 1) / e)
    return num / (e * -math.expm1(-1 / e))


def _exp_rhs(p: CrawlingParameters):
    a2, e = p.alpha**2, p.epsilon

    def fun(x, y, par):
        V = par[0]
        v, dv, u, du = y
        d2v = (v + V * du) / a2
        c = 2 * e * exponential_kernel_amplitude(e) * p.gamma
        d2u = (u - c * d2v) / e**2
        return np.vstack((dv, d2v, du, d2u))

    def bc(ya, yb, par):
        V = par[0]
        return np.array([
            ya[1] - yb[1],                       # equal stresses at both edges
            yb[0] - ya[0] + p.delta_v,           # v(1) - v(-1) = -dV
            e * ya[3] - ya[2],                   # u = C e^{(x+1)/eps} for x < -1
            e * yb[3] + yb[2],                   # u = C e^{-(x-1)/eps} for x > 1 (paper: u(-1), a typo)
            V - p.vm - (ya[0] + yb[0]) / 2,      # front law
        ])

    return fun, bc


def _exp_bvp(p: CrawlingParameters, x: np.ndarray, y: np.ndarray, V: float, tol: float):
    fun, bc = _exp_rhs(p)
    sol = integrate.solve_bvp(fun, bc, x, y, p=[V], tol=tol, max_nodes=200000)
    if not sol.success:
        raise NoTravelingWave(f"exponential-kernel BVP failed for {p}: {sol.message}")
    return sol


def _exp_static_guess(p: CrawlingParameters, n: int = 401):
    x = np.linspace(-1, 1, n)
    # odd flow of the rigid substrate, exp form (no overflow for small alpha)
    v = static_traction(x, p.alpha, p.delta_v) * p.alpha**2
    e1 = np.exp((np.abs(x) - 1) / p.alpha)
    dv = -p.delta_v * e1 * (1 + np.exp(-2 * np.abs(x) / p.alpha)) / (1 - math.exp(-2 / p.alpha)) / (2 * p.alpha)
    y = np.vstack((v, dv, np.zeros_like(x), np.zeros_like(x)))
    return x, y


def _exp_wave(p: CrawlingParameters, sol, n_profile: int) -> TravelingWave:
    V = float(sol.p[0])
    eps = p.epsilon

    def traction(x):
        x = np.asarray(x, dtype=float)
        y = sol.sol(np.clip(x, -1, 1))
        f = (y[0] + V * y[3]) / p.alpha**2
        return np.where(np.abs(x) <= 1, f, 0.0)

    def disp(x):
        x = np.asarray(x, dtype=float)
        y = sol.sol(np.clip(x, -1, 1))
        u = y[2]
        return np.where(x > 1, u * np.exp(-(x - 1) / eps), np.where(x < -1, u * np.exp((x + 1) / eps), u))

    k = np.arange(n_profile)
    x = -np.cos(np.pi * (k + 0.5) / n_profile)
    xf = np.linspace(-1, 1, 8001)
    ff = traction(xf)
    I = float(integrate.simpson(np.abs(ff), x=xf))
    W = float(integrate.simpson(ff * disp(xf), x=xf))
    x_out = np.concatenate((np.linspace(-3.0, -1.0 - 1e-6, 40), np.linspace(1.0 + 1e-6, 3.0, 40)))
    return TravelingWave(V=V, params=p, x=x, f=traction(x), u=disp(x), v=sol.sol(x)[0],
                         x_out=x_out, u_out=disp(x_out), I=I, W=W, theta=0.0,
                         coefficients=np.empty(0), kernel="exponential",
                         _eval_u=disp, _eval_f=traction)


def _exp_continuation(p: CrawlingParameters, steps: int, tol: float):
    """solve_bvp from the rigid-substrate wave, gamma raised geometrically."""
    x, y = _exp_static_guess(p)
    V = p.vm
    gams = p.gamma * np.logspace(-4, 0, steps) if p.gamma > 1e-4 else [p.gamma]
    sol = None
    for g in gams:
        sol = _exp_bvp(p.replace(gamma=float(g)), x, y, V, tol)
        x, y, V = sol.x, sol.y, float(sol.p[0])
    return sol


def solve_exponential_kernel(p: CrawlingParameters, *, steps: int = 12, tol: float = 1e-8,
                             n_profile: int = 201) -> TravelingWave:
    """Traveling wave with Phi_exp = A exp(-|x|): the 4th-order BVP of appendix A.

    Solved with ``scipy.integrate.solve_bvp`` (V a free parameter), by
    continuation in gamma from the rigid substrate (V = Vm, u = 0) in
    geometrically growing steps. The Robin condition at x = 1 is
    eps u'(1) + u(1) = 0 (the paper's "u(-1)" there is a typo: outside the cell
    u = u(1) exp(-(x - 1)/eps)).
    """
    if math.isinf(p.gamma):
        raise ValueError("the exponential kernel has no gamma = inf limit implemented")
    return _exp_wave(p, _exp_continuation(p, steps, tol), n_profile)


def exponential_velocity_curve(p: CrawlingParameters, name: str, values: Sequence[float], *,
                               tol: float = 1e-8) -> VelocityCurve:
    """V, I, W of the exponential kernel along ``values`` of ``name``.

    Natural continuation: each BVP starts from the previous solution (and
    falls back to the continuation in gamma if that fails).
    """
    values = np.asarray(values, dtype=float)
    Vs, Is, Ws = [], [], []
    sol = None
    for val in values:
        q = p.replace(**{name: float(val)})
        if sol is not None:
            try:
                sol = _exp_bvp(q, sol.x, sol.y, float(sol.p[0]), tol)
            except NoTravelingWave:
                sol = None
        if sol is None:
            sol = _exp_continuation(q, 12, tol)
        w = _exp_wave(q, sol, 21)
        Vs.append(w.V)
        Is.append(w.I)
        Ws.append(w.W)
    n = len(values)
    return VelocityCurve(name, values, np.array(Vs), np.array(Is), np.array(Ws), np.zeros(n), 0)


