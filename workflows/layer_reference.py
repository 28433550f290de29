"""Offline mpmath references for the finite-thickness strip kernel (tests/data/layer_kernel_reference.csv).

Independent of pipeline.model.layer in every step:

* the layer's surface compliances are obtained by solving the boundary-value
  problem of the incompressible layer numerically at each wavenumber (a 4x4
  linear system for the biharmonic stream function, a 2x2 one for the
  anti-plane shear), not from the closed forms;
* the strip kernel is assembled in real space: Hankel transforms (J0, J2) of
  the compliance deficits give the point-force correction tensor, which is then
  averaged over the track width with the weight (delta - |t|), instead of the
  estimator's 1-D Fourier (cosine) transform of a width-averaged spectrum.

Run:  python workflows/layer_reference.py  [--quick]   (about 15 min on one core)
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import time

import mpmath as mp

OUT = pathlib.Path(__file__).resolve().parents[1] / "tests" / "data" / "layer_kernel_reference.csv"
EPS = (0.05, 0.3, 2.0)
RATIOS = (0.2, 2.0, 20.0)
XS = (0.01, 0.5, 2.0)


def _gauss(level):
    """Gauss-Legendre nodes and weights on [-1, 1] (3 * 2**(level-1) points) at the working precision."""
    return mp.calculus.quadrature.GaussLegendre(mp.mp).calc_nodes(level, mp.mp.prec)


def _layer_deficits(q):
    """(1 - 2 mu k C_par, 1 - mu k C_perp) at q = k H, by solving the layer's BVP (k = 1, H = q, mu = 1)."""
    z = -mp.mpf(q)
    ch, sh = mp.cosh(z), mp.sinh(z)
    # in-plane mode, stream-function form: W = (A + B z) cosh z + (C + D z) sinh z,
    # U = i W', pressure p = W^(3) - W^(1); rows: U(-H) = 0, W(-H) = 0,
    # shear stress i (W^(2) + W)(0) = i (2A + 2D) = 1, normal stress (-p + 2 W^(1))(0) = 2C = 0
    rows = [
        [sh, ch + z * sh, ch, sh + z * ch],
        [ch, z * ch, sh, z * sh],
        [2, 0, 0, 2],
        [0, 0, 2, 0],
    ]
    a, b, c, d = mp.lu_solve(mp.matrix(rows), mp.matrix([0, 0, -1j, 0]))
    d_par = 1 - 2 * mp.re(1j * (b + c))  # surface U(0) = i W^(1)(0); half-space 1/(2 mu k) = 1/2
    # anti-plane shear: u = P cosh z + Q sinh z, u(-H) = 0, mu u^(1)(0) = 1 -> surface u(0) = P
    pq = mp.lu_solve(mp.matrix([[ch, sh], [0, 1]]), mp.matrix([0, 1]))
    return d_par, 1 - pq[0]  # half-space 1/(mu k) = 1


def _hankel_pair(h, radii, kmax, panel, level):
    """A0(r) = int (d_par/2 + d_perp)/2 J0(k r) dk, A2(r) = int (d_par/2 - d_perp)/2 J2(k r) dk (composite Gauss)."""
    base = _gauss(level)
    ks, ws = [], []
    lo = mp.mpf(0)
    while lo < kmax:
        hi = min(lo + panel, kmax)
        for x, w in base:
            ks.append((lo + hi) / 2 + (hi - lo) / 2 * x)
            ws.append((hi - lo) / 2 * w)
        lo = hi
    f0, f2 = [], []
    for kk in ks:
        dp, dq = _layer_deficits(kk * h)
        f0.append(dp / 4 + dq / 2)
        f2.append(dp / 4 - dq / 2)
    return [
        (
            mp.fsum(w * f * mp.besselj(0, kk * r) for kk, w, f in zip(ks, ws, f0)),
            mp.fsum(w * f * mp.besselj(2, kk * r) for kk, w, f in zip(ks, ws, f2)),
        )
        for r in radii
    ]


def correction(eps, ratio, X, refine=0):
    """r(X) in units of 3/(2 pi E): width average (weight 1 - |t|, track-width units) of the
    point-force correction G_xx = A0(r) - cos(2 phi) A2(r) at s = X/eps, h = H/delta.

    Gauss levels: k panels of at most 1/h and half an oscillation of J(k s), 12
    nodes each; t nodes by the analyticity of G in t (|Im t| < 2h). ``refine``
    doubles both (the error estimate).
    """
    h = mp.mpf(2 * ratio) / eps
    s = mp.mpf(X) / eps
    t_level = (2 if h >= 2 else 3 if h >= 0.5 else 5) + refine
    tg = _gauss(t_level)
    ts = [(1 + x) / 2 for x, _ in tg]
    wt = [w / 2 for _, w in tg]
    radii = [mp.sqrt(s * s + t * t) for t in ts]
    panel = min(1 / h, mp.pi / max(s, 1))
    hk = _hankel_pair(h, radii, mp.mpf(34) / h, panel, 3 + refine)  # d ~ e^(-68) beyond k = 34/h
    total = 0
    for t, w, r, (a0, a2) in zip(ts, wt, radii, hk):
        total += w * (1 - t) * (a0 - (s * s - t * t) / (r * r) * a2)
    return 2 * total


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="one point, two levels (timing check)")
    args = ap.parse_args()
    mp.mp.dps = 25
    rows = []
    grid = [(0.05, 0.2, 2.0), (2.0, 0.2, 0.5)] if args.quick else [(e, r, x) for e in EPS for r in RATIOS for x in XS]
    for eps, ratio, X in grid:
        t0 = time.time()
        lo = correction(eps, ratio, X)
        hi = correction(eps, ratio, X, refine=1)
        kern = mp.asinh(mp.mpf(eps) / X) - hi
        rows.append(
            dict(
                eps=eps,
                thickness_ratio=ratio,
                x=X,
                kernel=mp.nstr(kern, 20),
                correction=mp.nstr(hi, 20),
                ref_error=mp.nstr(abs(hi - lo), 3),
            )
        )
        print(rows[-1], f"{time.time() - t0:.1f} s", flush=True)
    if not args.quick:
        OUT.parent.mkdir(parents=True, exist_ok=True)
        with open(OUT, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
