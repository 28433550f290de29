"""The elastic solver's V - Vm at the default tolerance against stored high-resolution references.

References: tests/data/crawling_reference.json, made by
workflows/make_crawling_reference.py (the Galerkin solver at N + 16 and
N + 32 modes, N the count tol = 1e-13 selects; ``spread`` = their difference).
Grid: gamma 1e-8, 1e-2, 1e4, inf x alpha 1e-3, 0.1, 1e3 x eps 0.2, 1e3
(corners included; eps = 1e-3 is not converged, see docs/crawling.md).
"""

import json
import math
from pathlib import Path

import pytest

from pipeline import crawling as cr

POINTS = json.loads((Path(__file__).parent / "data" / "crawling_reference.json").read_text())["points"]


def _id(pt):
    return f"eps={pt['epsilon']:g},alpha={pt['alpha']:g},gamma={pt['gamma']}"


def _params(pt):
    g = math.inf if pt["gamma"] == "inf" else pt["gamma"]
    return cr.CrawlingParameters(epsilon=pt["epsilon"], alpha=pt["alpha"], gamma=g, delta_v=pt["delta_v"], vm=pt["vm"])


def _marks(pt):
    return [pytest.mark.slow] if pt["alpha"] < 0.01 else []  # ~150 modes: seconds per solve


@pytest.mark.parametrize("pt", [pytest.param(p, id=_id(p), marks=_marks(p)) for p in POINTS])
def test_departure_matches_the_reference_at_the_default_tolerance(pt):
    ref, spread = pt["departure"], pt["spread"]
    s = cr.crawling_speed(_params(pt))
    rel = abs(s.departure - ref) / abs(ref)
    if spread <= 1e-11 * abs(ref):
        # the reference resolves V - Vm to 1e-11: the 1e-10 holds here
        assert rel < 1e-10
        assert s.error < 1e-10 * abs(ref) * 10  # the estimate is of the right size (it bounds the coarser root)
    else:
        # tiny gamma at small alpha: the round-off of the O(gamma) mean of an O(1/alpha^2)
        # solution (~1e-16 of it) dominates both; documented limit (docs/crawling.md)
        assert rel < 10 * spread / abs(ref) + 1e-10
