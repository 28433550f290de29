"""The elastic solver's V - Vm at the default tolerance against an independent high-precision reference.

References: tests/data/crawling_reference.json, made by
workflows/make_crawling_reference.py with the graded-mesh Nystrom method of
workflows/crawling_nystrom.py (nothing shared with the Galerkin solver; its
operators are checked against closed forms in tests/test_crawling_nystrom.py),
each point on two meshes (``spread`` = their difference, the reference's own
error estimate). Grid: gamma 1e-8, 1e-2, 1e4, inf x alpha 1e-3, 0.1, 1e3 x
eps 1e-3, 0.2, 1e3 (the issue's box, corners included).

Points where the solver does not meet 1e-10 are marked ``xfail(strict=True)``
with the measured error (docs/crawling.md, Known limits): they are the open
part of issue 13, and the strict mark makes a fix visible.
"""

import json
import math
from pathlib import Path

import pytest

from pipeline import crawling as cr

_DATA = json.loads((Path(__file__).parent / "data" / "crawling_reference.json").read_text())
POINTS = _DATA["points"]

_TINY = "small alpha at tiny gamma: the f0 layer (width alpha) is not resolved in the theta basis"
_EPS = "eps = 1e-3: the trial space does not resolve the edge structure of width eps (96 modes max)"
#: (eps, alpha, gamma) -> why the solver misses 1e-10 there, with its measured relative error of V - Vm
KNOWN_MISSES = {
    (0.2, 1e-3, 1e-8): _TINY + " (5.7e-7; the reference's spread is 6.3e-8)",
    (1e3, 1e-3, 1e-8): _TINY + " (2.4e-8; spread 1.1e-8)",
    (1e-3, 1e-3, 1e-8): _TINY + " and " + _EPS + " (wrong sign; the error estimate says so: 7e3)",
    (1e-3, 1e-3, 1e-2): _EPS + " (4.9e-6)",
    (1e-3, 0.1, 1e-2): _EPS + " (2.3e-6)",
    (1e-3, 1e-3, 1e4): _EPS + " (1.3e-9)",
    (1e-3, 0.1, 1e4): _EPS + " (1.3e-9)",
    (1e-3, 1e3, 1e4): _EPS + " (2.6e-9)",
    (1e-3, 1.0, "inf"): _EPS + " (1.3e-9)",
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
        marks.append(pytest.mark.slow)  # ~100-400 modes or the composite R1 rule: seconds per solve
    if _key(pt) in KNOWN_MISSES:
        marks.append(pytest.mark.xfail(strict=True, reason=KNOWN_MISSES[_key(pt)]))
    return marks


@pytest.mark.parametrize("pt", [pytest.param(p, id=_id(p), marks=_marks(p)) for p in POINTS])
def test_departure_matches_the_independent_reference_at_the_default_tolerance(pt):
    ref, spread = pt["departure"], pt["spread"]
    s = cr.crawling_speed(_params(pt))
    rel = abs(s.departure - ref) / abs(ref)
    # the issue's 1e-10 relative, plus the reference's own uncertainty (its two meshes' difference:
    # <= 4e-11 relative at eps >= 0.2 except the alpha = 1e-3, gamma = 1e-8 corners; up to 1.7e-9 at eps = 1e-3)
    assert rel < 1e-10 + 2 * spread / abs(ref)
