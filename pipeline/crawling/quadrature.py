"""Quadrature pieces specific to the crawling solver: Jacobi sums and norms for
the matched basis, and the end-weighted composite rule.

The general rules (polished Gauss-Jacobi, graded composite Gauss-Legendre,
the compiled Jacobi recurrence) live in :mod:`pipeline.numerics` and are
re-exported here; ``scipy.special.roots_jacobi`` alone is not accurate enough
(its weights are off by ~3e-11 at 125 nodes and ~2e-9 at 400).
"""

from __future__ import annotations

import math

import numpy as np

from ..numerics import gauss_jacobi, gauss_legendre, graded_rule, graded_rule_offsets, jacobi_moments, jacobi_table

__all__ = [
    "gauss_jacobi",
    "graded_rule",
    "graded_rule_offsets",
    "jacobi_moments",
    "jacobi_table",
    "jacobi_sum",
    "jacobi_norms",
]


def leggauss(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [-1, 1] (the shared cached rule of :mod:`pipeline.numerics`)."""
    return gauss_legendre(int(order))


def jacobi_sum(coef: np.ndarray, a: float, b: float, x: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """sum_k coef[k] P_k^(a, b)(x) (compiled recurrence, in chunks of ``chunk`` points: bounded memory)."""
    x = np.asarray(x, dtype=float)
    coef = np.asarray(coef, dtype=float)
    flat = x.ravel()
    out = np.zeros(flat.size)
    if coef.size:
        for s in range(0, flat.size, chunk):
            out[s : s + chunk] = coef @ jacobi_table(coef.size, a, b, flat[s : s + chunk])
    return out.reshape(x.shape)


def jacobi_norms(n: int, theta: float) -> np.ndarray:
    """h_k = int (1-x)^theta (1+x)^-theta (P_k^(theta,-theta))^2 dx for k < n.

    Also the norms of P_k^(-theta,theta) with the mirrored weight.
    """
    # Gamma(k+1+theta) Gamma(k+1-theta) / k!^2 = (pi theta / sin(pi theta)) prod_{j<=k} (1 - theta^2/j^2):
    # a few ulps (the log-gamma form carried ~k log k ulps), and ~10x cheaper at small n
    k = np.arange(n, dtype=float)
    c = math.pi * theta / math.sin(math.pi * theta) if theta != 0.0 else 1.0
    prod = np.cumprod(np.concatenate(([c], 1.0 - (theta / k[1:]) ** 2)))
    return 2.0 / (2 * k + 1) * prod


def end_weighted_rule(
    a: float,
    b: float,
    *,
    sigma: float = 0.3,
    levels: int = 15,
    order: int = 12,
    middle: int = 24,
    warm: dict | None = None,
) -> tuple[np.ndarray, ...]:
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
    br = np.concatenate((sigma ** np.arange(levels, 0, -1), [0.5]))  # distances from the end
    lo, hi = br[:-1], br[1:]
    half = (hi - lo)[:, None] / 2
    d = (lo[:, None] + half * (g + 1)).ravel()
    wd = (half * gw).ravel()
    gm, gmw = leggauss(middle)
    xm, wm = gm / 2, gmw / 2  # [-0.5, 0.5]
    e = br[0]
    warm = {} if warm is None else warm
    tj, wj = gauss_jacobi(order, 0.0, b, warm.get("left"))  # weight (1+t)^b on [-1, 1]
    warm["left"] = tj
    dl = e * (1 + tj) / 2  # distance from -1
    wl = wj * (e / 2) ** (1 + b)
    tj, wjr = gauss_jacobi(order, a, 0.0, warm.get("right"))  # weight (1-t)^a
    warm["right"] = tj
    dr = e * (1 - tj) / 2  # distance from +1
    wr = wjr * (e / 2) ** (1 + a)
    onep = np.concatenate((dl, d, 1 + xm, 2 - d[::-1], 2 - dr))
    onem = np.concatenate((2 - dl, 2 - d, 1 - xm, d[::-1], dr))
    x = onep - 1
    wfun = onem**a * onep**b
    w = np.concatenate(
        (
            wl * (2 - dl) ** a,
            wd * wfun[dl.size : dl.size + d.size],
            wm * wfun[dl.size + d.size : dl.size + d.size + xm.size],
            wd[::-1] * wfun[-dr.size - d.size : -dr.size],
            wr * (2 - dr) ** b,
        )
    )
    return x, w, onep, onem
