"""Reference values of V - Vm for tests/test_crawling_reference.py (run offline, minutes).

Usage: ``python workflows/make_crawling_reference.py [OUT.json]`` (default
tests/data/crawling_reference.json).

For each grid point the departure V - Vm is computed by the Petrov-Galerkin
solver at fixed, much finer resolutions than the default tolerance selects
(N_default + 16 and N_default + 32 modes, N_default from tol = 1e-13). The stored
value is the finer one; ``spread`` is the difference between the two, an
estimate of the reference's own error. NOTE: this is the same Galerkin
formulation at higher resolution, not an independent discretisation; the
independent checks (brute force, integral-equation residual) are in
tests/test_crawling.py.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipeline import crawling as cr  # noqa: E402
from pipeline.crawling import solver  # noqa: E402

GAMMAS = (1e-8, 1e-2, 1e4, math.inf)
ALPHAS = (1e-3, 0.1, 1e3)
EPSILONS = (0.2, 1e3)  # eps = 1e-3 is not in the stored grid (see docs/crawling.md)


def reference(p: cr.CrawlingParameters) -> dict:
    n0 = solver._initial_modes(p, 1e-13)
    out = []
    for n in (min(n0 + 16, 400), min(n0 + 32, 400)):
        d0 = p.delta_v / 4 if math.isinf(p.gamma) else 0.0
        dep = solver._solve_at(p, n, d0, None, 1e-14)[0]
        out.append((n, dep))
    return {
        "epsilon": p.epsilon,
        "alpha": p.alpha,
        "gamma": "inf" if math.isinf(p.gamma) else p.gamma,
        "delta_v": p.delta_v,
        "vm": p.vm,
        "departure": out[-1][1],
        "n_modes": out[-1][0],
        "spread": abs(out[-1][1] - out[0][1]),
    }


def main(argv: list[str]) -> int:
    path = (
        Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parents[1] / "tests/data/crawling_reference.json"
    )
    rows = []
    for a in (0.1, 1e3, 1e-3):  # the slow (many-mode) alpha last
        for e in EPSILONS:
            for g in GAMMAS:
                p = cr.CrawlingParameters(epsilon=e, alpha=a, gamma=g, delta_v=1.0, vm=1.5)
                rows.append(reference(p))
                print(rows[-1], flush=True)
    path.write_text(json.dumps({"generator": "workflows/make_crawling_reference.py", "points": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
