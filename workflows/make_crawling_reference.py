"""Independent reference values of V - Vm for tests/test_crawling_reference.py (run offline, ~30 min).

Usage: ``python workflows/make_crawling_reference.py [OUT.json]`` (default
tests/data/crawling_reference.json).

Each point is solved by the graded-mesh Nystrom method of
``workflows/crawling_nystrom.py`` (nothing shared with the package's
Petrov-Galerkin solver: no Jacobi basis, no edge weight in the trial space, no
Tricomi identity) on two different meshes (ratio 0.35 / 24 nodes per panel /
graded to 1e-16, and ratio 0.25 / 28 nodes / graded to 1e-20 with the top
level split in two). The stored ``departure`` is the second; ``spread`` is
the difference between the two, an estimate of the reference's own error
(it includes the rounding noise of the secant on V). Where
``gamma V / alpha^2`` is small (theta < 0.1) the departure form phi = f - w f0
is solved (the O(gamma) V - Vm would otherwise be the mean of an O(1/alpha^2)
traction), elsewhere f itself.

Grid: gamma 1e-8, 1e-2, 1e4, inf x alpha 1e-3, 0.1, 1e3 x eps 1e-3, 0.2, 1e3
(at gamma = inf alpha drops out), dV = 1, Vm = 1.5.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "2")

sys.path.insert(0, str(Path(__file__).resolve().parent))

import crawling_nystrom as cn  # noqa: E402

GAMMAS = (1e-8, 1e-2, 1e4, math.inf)
ALPHAS = (1e-3, 0.1, 1e3)
EPSILONS = (0.2, 1e3, 1e-3)
MESHES = (cn.Mesh(sigma=0.35, p=24, h=1e-16), cn.Mesh(sigma=0.25, p=28, h=1e-20, top=2))
DELTA_V, VM = 1.0, 1.5
#: below this edge exponent the departure form is solved (see the module docstring)
SMALL_THETA = 0.1


def _theta(alpha: float, gamma: float) -> float:
    return 0.5 if math.isinf(gamma) else math.atan2(math.pi * gamma * VM, alpha**2) / math.pi


def main(argv: list[str]) -> int:
    path = (
        Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parents[1] / "tests/data/crawling_reference.json"
    )
    points = [(e, a, g) for e in EPSILONS for g in GAMMAS for a in (ALPHAS if not math.isinf(g) else (1.0,))]
    values: dict = {}
    for mesh in MESHES:
        for e in EPSILONS:
            ops = cn.NystromOperators(e, mesh)
            for e_, a, g in points:
                if e_ != e:
                    continue
                t = time.time()
                form = _theta(a, g) < SMALL_THETA
                d = cn.departure(ops, a, g, DELTA_V, VM, departure_form=form)
                values.setdefault((e, a, g), []).append(d)
                print(f"{mesh} eps={e:g} alpha={a:g} gamma={g:g}: {d!r} ({time.time() - t:.0f} s)", flush=True)
    rows = []
    for (e, a, g), (d1, d2) in values.items():
        rows.append(
            {
                "epsilon": e,
                "alpha": a,
                "gamma": "inf" if math.isinf(g) else g,
                "delta_v": DELTA_V,
                "vm": VM,
                "departure": d2,
                "spread": abs(d2 - d1),
                "form": "departure" if _theta(a, g) < SMALL_THETA else "direct",
            }
        )
    meta = {
        "generator": "workflows/make_crawling_reference.py (graded-mesh Nystrom, workflows/crawling_nystrom.py)",
        "meshes": [str(m) for m in MESHES],
        "points": rows,
    }
    path.write_text(json.dumps(meta, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
