"""Gauss-Jacobi and graded composite Gauss-Legendre rules, Jacobi polynomials.

``scipy.special.roots_jacobi`` loses accuracy with the node count (its weights
are off by ~3e-11 at 125 nodes and ~2e-9 at 400); here its nodes are polished
by Newton steps on the three-term recurrence and the weights recomputed from
the derivative formula, which gives nodes and weights to a few ulps (tested
against mpmath in tests/test_crawling_quadrature.py up to the node counts the
solver uses).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy import special

from ..numerics import gauss_legendre

__all__ = ["gauss_jacobi", "graded_rule", "graded_rule_offsets", "jacobi_table", "jacobi_sum", "jacobi_norms"]


@numba.njit(cache=True)
def _jacobi_table_nb(n, a, b, x):  # pragma: no cover - compiled
    m = x.size
    P = np.empty((n, m))
    for j in range(m):
        p0 = 1.0
        p1 = (a + 1) + (a + b + 2) * (x[j] - 1) / 2
        if n > 0:
            P[0, j] = p0
        if n > 1:
            P[1, j] = p1
        for k in range(2, n):
            c = 2 * k + a + b
            p2 = ((c - 1) * (c * (c - 2) * x[j] + a * a - b * b) * p1
                  - 2 * (k + a - 1) * (k + b - 1) * c * p0) / (2 * k * (k + a + b) * (c - 2))
            P[k, j] = p2
            p0, p1 = p1, p2
    return P


@numba.njit(cache=True)
def _jacobi_pair_nb(n, a, b, x):  # pragma: no cover - compiled
    m = x.size
    pn = np.empty(m)
    pm = np.empty(m)
    for j in range(m):
        p0 = 1.0
        p1 = (a + 1) + (a + b + 2) * (x[j] - 1) / 2
        if n == 0:
            pn[j], pm[j] = 1.0, 0.0
            continue
        for k in range(2, n + 1):
            c = 2 * k + a + b
            p2 = ((c - 1) * (c * (c - 2) * x[j] + a * a - b * b) * p1
                  - 2 * (k + a - 1) * (k + b - 1) * c * p0) / (2 * k * (k + a + b) * (c - 2))
            p0, p1 = p1, p2
        pn[j], pm[j] = p1, p0
    return pn, pm


def leggauss(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [-1, 1] (the shared cached rule of :mod:`pipeline.numerics`)."""
    return gauss_legendre(int(order))


def jacobi_table(n: int, a: float, b: float, x: np.ndarray) -> np.ndarray:
    """P_k^(a, b)(x) for k < n, shape (n, x.size), by the three-term recurrence.

    Compiled (numba): the recurrence is sequential in k, and numpy's per-call
    overhead dominated the assembly at the solver's sizes.
    """
    x = np.ascontiguousarray(np.asarray(x, dtype=float).ravel())
    return _jacobi_table_nb(int(n), float(a), float(b), x)


def jacobi_sum(coef: np.ndarray, a: float, b: float, x: np.ndarray) -> np.ndarray:
    """sum_k coef[k] P_k^(a, b)(x) with O(x.size) memory."""
    x = np.asarray(x, dtype=float)
    out = np.zeros_like(x)
    n = len(coef)
    if n == 0:
        return out
    p0 = np.ones_like(x)
    out += coef[0] * p0
    if n == 1:
        return out
    p1 = (a + 1) + (a + b + 2) * (x - 1) / 2
    out += coef[1] * p1
    for k in range(2, n):
        c = 2 * k + a + b
        p0, p1 = p1, ((c - 1) * (c * (c - 2) * x + a * a - b * b) * p1
                      - 2 * (k + a - 1) * (k + b - 1) * c * p0) / (2 * k * (k + a + b) * (c - 2))
        out += coef[k] * p1
    return out


def jacobi_norms(n: int, theta: float) -> np.ndarray:
    """h_k = int (1-x)^theta (1+x)^-theta (P_k^(theta,-theta))^2 dx for k < n.

    Also the norms of P_k^(-theta,theta) with the mirrored weight.
    """
    k = np.arange(n, dtype=float)
    lg = special.gammaln(k + 1 + theta) + special.gammaln(k + 1 - theta) - 2 * special.gammaln(k + 1)
    return 2.0 / (2 * k + 1) * np.exp(lg)


def _jacobi_pair(n: int, a: float, b: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P_n^(a,b)(x) and P_{n-1}^(a,b)(x) by the recurrence."""
    return _jacobi_pair_nb(int(n), float(a), float(b), np.ascontiguousarray(x, dtype=float))


def _jacobi_derivative(n: int, a: float, b: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P_n^(a,b)(x) and its derivative (from P_n, P_{n-1} and the standard identity)."""
    pn, pm = _jacobi_pair(n, a, b, x)
    c = 2 * n + a + b
    # (2n+a+b)(1-x^2) P_n' = n (a - b - c x) P_n + 2 (n+a)(n+b) P_{n-1}
    dp = (n * (a - b - c * x) * pn + 2 * (n + a) * (n + b) * pm) / (c * (1 - x) * (1 + x))
    return pn, dp


def gauss_jacobi(n: int, a: float, b: float, x0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """n-point Gauss rule for int (1-x)^a (1+x)^b g(x) dx (a, b > -1).

    Nodes from ``scipy.special.roots_jacobi`` (or from ``x0``, the nodes of a
    nearby rule, e.g. the previous iterate's theta) polished by Newton steps;
    weights proportional to 1 / ((1 - x_i^2) P_n'(x_i)^2), scaled to the
    exact zeroth moment 2^(a+b+1) B(a+1, b+1).
    Returns nodes in increasing order and weights.
    """
    if n < 1:
        raise ValueError(f"a Gauss rule needs n >= 1 nodes, got {n}")
    steps = 1
    if x0 is None or len(x0) != n:
        x = np.sort(np.asarray(special.roots_jacobi(n, a, b)[0], dtype=float))
    else:
        x, steps = np.array(x0, dtype=float), 3
    for _ in range(steps + 1):
        pn, dp = _jacobi_derivative(n, a, b, x)
        step = pn / dp
        if np.max(np.abs(step)) < 4e-16:
            break
        x = x - step
    else:
        pn, dp = _jacobi_derivative(n, a, b, x)
        if np.max(np.abs(pn / dp)) > 1e-14 or np.any(np.diff(x) <= 0) or x[0] <= -1 or x[-1] >= 1:
            if x0 is None:
                raise ArithmeticError(f"Gauss-Jacobi nodes did not converge (n={n}, a={a}, b={b})")
            return gauss_jacobi(n, a, b)
    w = 1.0 / ((1 - x) * (1 + x) * dp**2)
    # the classical constant from log-gammas of size ~n log n carries their
    # rounding (4e-13 at n = 400); the weights are positive, so scaling them
    # to the exact zeroth moment fixes it to a few ulps
    mu0 = 2.0 ** (a + b + 1) * math.exp(special.gammaln(a + 1) + special.gammaln(b + 1)
                                        - special.gammaln(a + b + 2))
    return x, w * (mu0 / math.fsum(w))


def graded_rule(a: float, b: float, *, sigma: float = 0.3, levels: int = 30,
                order: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre rule on [a, b] graded geometrically toward both ends.

    Exponentially convergent (in ``levels``) for integrands with algebraic or
    logarithmic end-point singularities.
    """
    x, w, _, _ = graded_rule_offsets(a, b, sigma=sigma, levels=levels, order=order)
    return x, w


def graded_rule_offsets(a: float, b: float, *, sigma: float = 0.3, levels: int = 30,
                        order: int = 12) -> tuple[np.ndarray, ...]:
    """:func:`graded_rule` plus the exact distances ``x - a`` and ``b - x`` of its nodes.

    Near a singular end the integrand must be evaluated from the distance,
    not from ``x - a`` of a rounded node.
    """
    h = (b - a) / 2
    r = sigma ** np.arange(levels, 0, -1)
    br = np.concatenate(([0.0], h * r, [h]))           # offsets of the left half from a
    lo, hi = br[:-1], br[1:]
    g, gw = leggauss(order)
    half = (hi - lo)[:, None] / 2
    off = (lo[:, None] + half * (g + 1)).ravel()        # distance from the nearer end
    wt = (half * gw).ravel()
    da = np.concatenate((off, 2 * h - off[::-1]))       # x - a
    db = np.concatenate((2 * h - off, off[::-1]))       # b - x
    x = np.concatenate((a + off, b - off[::-1]))
    return x, np.concatenate((wt, wt[::-1])), da, db


def end_weighted_rule(a: float, b: float, *, sigma: float = 0.3, levels: int = 15,
                      order: int = 12, middle: int = 24, warm: dict | None = None) -> tuple[np.ndarray, ...]:
    """Rule for int_-1^1 (1-x)^a (1+x)^b g(x) dx with g smooth or with weaker end singularities.

    Panels graded geometrically toward both ends (ratio ``sigma``); the two end
    panels (width sigma^levels) carry the algebraic weight exactly
    (Gauss-Jacobi), so the rule needs no extra levels for a strong
    singularity such as (1-x)^-0.5; the graded Gauss-Legendre panels resolve
    the remaining (weaker, e.g. (1-x)^(1+a)) end behaviour of g. Returns
    nodes, weights *including* the weight function, and the exact 1 + x, 1 - x.
    ``warm`` (a dict kept by the caller) starts the end rules' Newton
    iterations from the previous call's nodes.
    """
    g, gw = leggauss(order)
    br = np.concatenate((sigma ** np.arange(levels, 0, -1), [0.5]))   # distances from the end
    lo, hi = br[:-1], br[1:]
    half = (hi - lo)[:, None] / 2
    d = (lo[:, None] + half * (g + 1)).ravel()
    wd = (half * gw).ravel()
    gm, gmw = leggauss(middle)
    xm, wm = gm / 2, gmw / 2                                          # [-0.5, 0.5]
    e = br[0]
    warm = {} if warm is None else warm
    tj, wj = gauss_jacobi(order, 0.0, b, warm.get("left"))            # weight (1+t)^b on [-1, 1]
    warm["left"] = tj
    dl = e * (1 + tj) / 2                                             # distance from -1
    wl = wj * (e / 2) ** (1 + b)
    tj, wjr = gauss_jacobi(order, a, 0.0, warm.get("right"))          # weight (1-t)^a
    warm["right"] = tj
    dr = e * (1 - tj) / 2                                             # distance from +1
    wr = wjr * (e / 2) ** (1 + a)
    onep = np.concatenate((dl, d, 1 + xm, 2 - d[::-1], 2 - dr))
    onem = np.concatenate((2 - dl, 2 - d, 1 - xm, d[::-1], dr))
    x = onep - 1
    wfun = onem**a * onep**b
    w = np.concatenate((wl * (2 - dl) ** a, wd * wfun[dl.size:dl.size + d.size], wm * wfun[dl.size + d.size:
                        dl.size + d.size + xm.size], wd[::-1] * wfun[-dr.size - d.size:-dr.size],
                        wr * (2 - dr) ** b))
    return x, w, onep, onem
