"""Spontaneous motility: traveling waves with V != 0 when Vm = 0."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import optimize

from .collocation import _Problem, _scale
from .parameters import CrawlingParameters

@dataclass(frozen=True)
class BranchSearch:
    """Traveling waves with V > 0 when Vm = 0 (mirror waves have -V).

    Attributes
    ----------
    params : CrawlingParameters
        Parameters (``gamma`` and ``vm`` are ignored: vm = 0, gamma scanned).
    gamma : ndarray
        Scanned substrate softness.
    slope_at_rest : ndarray
        d(int f)/dV at V = 0 for each gamma: where it changes sign the static
        wave loses uniqueness (pitchfork bifurcation).
    bifurcations : tuple of float
        gamma at the sign changes of ``slope_at_rest``.
    roots : tuple of ndarray
        Positive speeds V of the motile waves found at each gamma.
    """

    params: CrawlingParameters
    gamma: np.ndarray
    slope_at_rest: np.ndarray
    bifurcations: tuple
    roots: tuple


def find_motile_branches(p: CrawlingParameters, gammas: Sequence[float], *, v_max: float | None = None,
                         n_v: int = 60, n_modes: int | None = 40) -> BranchSearch:
    """Search motile waves of a cell with symmetric turnover (Vm = 0).

    With Vm = 0 the problem is symmetric under x -> -x, V -> -V, so V = 0
    (the static wave f0) is always a solution and int f(V) is odd in V. For
    each gamma the positive roots of the pole-free constraint are bracketed on
    a grid of ``n_v`` speeds up to ``v_max`` (default dV) and refined;
    the bifurcation points are the zeros of d(int f)/dV at V = 0.
    """
    gammas = np.asarray(gammas, dtype=float)
    v_max = abs(p.delta_v) if v_max is None else v_max
    if v_max <= 0:
        raise ValueError("v_max must be positive (dV = 0 has no motile branch)")
    base = p.replace(vm=0.0)
    vs = v_max * np.linspace(0.0, 1.0, n_v + 1)[1:]
    slopes, roots = [], []
    for g in gammas:
        prob = _Problem(base.replace(gamma=float(g)), n_modes, None)
        d = 1e-7 * _scale(base)
        slopes.append((prob.constraint(d)[0] - prob.constraint(-d)[0]) / (2 * d))
        G = np.array([prob.pole_free(v) for v in vs])
        found = []
        for i in np.nonzero(np.sign(G[:-1]) * np.sign(G[1:]) < 0)[0]:
            found.append(optimize.brentq(prob.pole_free, vs[i], vs[i + 1], xtol=1e-12))
        roots.append(np.array(found))
    slopes = np.array(slopes)
    bif = []
    for i in np.nonzero(np.sign(slopes[:-1]) * np.sign(slopes[1:]) < 0)[0]:
        def s_of(g: float) -> float:
            prob = _Problem(base.replace(gamma=g), n_modes, None)
            d = 1e-7 * _scale(base)
            return (prob.constraint(d)[0] - prob.constraint(-d)[0]) / (2 * d)
        bif.append(optimize.brentq(s_of, gammas[i], gammas[i + 1], xtol=1e-10, rtol=1e-10))
    return BranchSearch(base, gammas, slopes, tuple(bif), tuple(roots))

