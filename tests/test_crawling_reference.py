"""The elastic solver's V - Vm at the default tolerance against an independent high-precision reference.

References: tests/data/crawling_reference.json, made by
workflows/make_crawling_reference.py with the graded-mesh Nystrom method of
workflows/crawling_nystrom.py (nothing shared with the Galerkin solver; its
operators are checked against closed forms in tests/test_crawling_nystrom.py),
each point on two meshes (``spread`` = their difference, the reference's own
error estimate). Grid: gamma 1e-8, 1e-2, 1e4, inf x alpha 1e-3, 0.1, 1e3 x
eps 1e-3, 0.2, 1e3 (the issue's box, corners included).

Points where the solver does not meet 1e-10 (``KNOWN_MISSES``, the open part
of issue 13; docs/crawling.md, Known limits) are held to a regression bound a
few times their measured error instead (a strict xfail flipped at two of
them: their error moves with the solve's history, see ``_HIST``), and the
solver's error estimate must flag each of them (above 1e-10 of V - Vm).
"""

import json
import math
from pathlib import Path

import pytest

from pipeline import crawling as cr

_DATA = json.loads((Path(__file__).parent / "data" / "crawling_reference.json").read_text())
POINTS = _DATA["points"]

_TINY = "small alpha at tiny gamma: the f0 layer (width alpha) is not resolved in the theta basis"
_EPS = "eps = 1e-3 at tiny gamma: the edge structure of width eps on top of the tiny-gamma cancellation"
_HIST = "; the value depends at this level on whether the matrices came from the theta interpolant"
#: (eps, alpha, gamma) -> (regression bound on the relative error, why the issue's 1e-10 is missed there,
#: with the measured error)
KNOWN_MISSES = {
    (0.2, 1e-3, 1e-8): (2e-6, _TINY + " (2.6e-7..5.7e-7" + _HIST + "; reference spread 6.3e-8)"),
    (1e3, 1e-3, 1e-8): (1e-7, _TINY + " (2.4e-8..2.7e-8; spread 1.1e-8)"),
    # before session 6 (96 modes): the wrong sign
    (1e-3, 1e-3, 1e-8): (1e-4, _TINY + " and " + _EPS + " (1.7e-5 at 400 modes, spread 8e-6; estimate 2.5e-2)"),
    (1e-3, 0.1, 1e-8): (5e-8, _EPS + " (5e-9..2e-8" + _HIST + "; spread 5.5e-9)"),
}


def _key(pt):
    return (pt["epsilon"], pt["alpha"], pt["gamma"])


def _id(pt):
    return f"eps={pt['epsilon']:g},alpha={pt['alpha']:g},gamma={pt['gamma']}"


def _params(pt):
    g = math.inf if pt["gamma"] == "inf" else pt["gamma"]
    return cr.CrawlingParameters(epsilon=pt["epsilon"], alpha=pt["alpha"], gamma=g, delta_v=pt["delta_v"], vm=pt["vm"])


def _marks(pt):
    marks = []
    if pt["alpha"] < 0.01 or pt["epsilon"] < 0.01:
        marks.append(pytest.mark.slow)  # ~100-400 modes or the composite R1 rule: 1-12 s per solve
    return marks


@pytest.mark.parametrize("pt", [pytest.param(p, id=_id(p), marks=_marks(p)) for p in POINTS])
def test_departure_matches_the_independent_reference_at_the_default_tolerance(pt):
    ref, spread = pt["departure"], pt["spread"]
    s = cr.crawling_speed(_params(pt))
    rel = abs(s.departure - ref) / abs(ref)
    if _key(pt) in KNOWN_MISSES:  # the 1e-10 is not met here (docs/crawling.md): no regression
        bound, why = KNOWN_MISSES[_key(pt)]
        # the error estimate flags the miss (a first-order figure, not a bound: measured 9x below the
        # error at eps 1e-3, alpha 0.1, gamma 1e-8, up to 3e3x above it at alpha 1e-3, gamma 1e-8)
        assert s.error > 1e-10 * abs(s.departure), "the estimate must flag the miss: " + why
        assert rel < bound, why
        return
    # the issue's 1e-10 relative, plus the reference's own uncertainty (its two meshes' difference:
    # <= 4e-11 relative at eps >= 0.2 except the alpha = 1e-3, gamma = 1e-8 corners; up to 1.7e-9 at eps = 1e-3,
    # where alpha = 1e-3, gamma = 1e-2 is checked only to that level: 1.9e-9, the estimate 1.2e-9 flags it)
    assert rel < 1e-10 + 2 * spread / abs(ref)
