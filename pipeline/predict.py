"""``pipeline predict``: crawling speed and profiles of a motile cell.

Either the non-dimensional parameters (``--epsilon --alpha --gamma --delta-v
--vm``; defaults: the paper's figures, 0.2, 0.1, 0.02, 1, 1.5) or dimensional
ones (``--eta-kpa-s`` ... ``--track-width-um``, or ``--dimensional`` for the
paper's Table 1 as it stands) are given. Prints V (and, with ``--json``, a JSON
object), writes the profiles with ``--out``, scans a parameter with
``--scan name=start:stop:num`` (CSV + PNG), searches spontaneous motile
branches with ``--branch``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import logging
import math
import sys
from pathlib import Path

import numpy as np

from .errors import InputError, PipelineError
from .io import atomic_path, prepare_output_dir, save_figure, write_json

from . import crawling as cr

logger = logging.getLogger(__name__)

_DIM_OPTIONS = {
    "eta_kpa_s": "cytoskeleton viscosity eta (kPa s)",
    "contractility_kpa": "contractility chi c0 (kPa)",
    "xi_kpa_s_per_um": "friction coefficient xi (kPa s/um)",
    "height_um": "lamellipod height h (um)",
    "length_um": "cell length L (um)",
    "v_plus_um_per_s": "polymerisation velocity v+ at the front (um/s)",
    "v_minus_um_per_s": "depolymerisation velocity v- at the back (um/s)",
    "young_modulus_kpa": "substrate Young modulus E_s (kPa)",
    "track_width_um": "track width delta (um)",
}


def _gamma(text: str) -> float:
    if text.strip().lower() in ("inf", "infinity"):
        return math.inf
    return float(text)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pipeline predict``."""
    nd = parser.add_argument_group("non-dimensional parameters (default: the paper's figures)")
    nd.add_argument("--epsilon", type=float, default=None, help="track aspect ratio 2 delta/L (0.2)")
    nd.add_argument("--alpha", type=float, default=None, help="hydrodynamic length / L (0.1)")
    nd.add_argument("--gamma", type=_gamma, default=None, help="substrate softness; 'inf' for the limit (0.02)")
    nd.add_argument("--delta-v", type=float, default=None, help="turnover asymmetry dV (1)")
    nd.add_argument("--vm", type=float, default=None, help="mean turnover Vm (1.5)")
    dim = parser.add_argument_group("dimensional parameters (default: the paper's Table 1)")
    dim.add_argument(
        "--dimensional", action="store_true", help="use dimensional parameters (implied by any of the options below)"
    )
    defaults = cr.DimensionalParameters()
    for name, help_ in _DIM_OPTIONS.items():
        dim.add_argument(
            "--" + name.replace("_", "-"), type=float, default=None, help=f"{help_} [{getattr(defaults, name):g}]"
        )
    parser.add_argument(
        "--kernel",
        choices=("elastic", "exponential"),
        default="elastic",
        help="substrate kernel: elastic thin track (paper) or exponential (appendix A)",
    )
    dim.add_argument(
        "--xi-pa-s-per-m",
        type=float,
        default=None,
        help="friction coefficient xi in SI (Pa s/m, the unit of 'pipeline run' reports); "
        "alternative to --xi-kpa-s-per-um (1 kPa s/um = 1e9 Pa s/m)",
    )
    parser.add_argument(
        "--modes",
        type=int,
        default=None,
        help=f"fixed number of Jacobi modes, 2..{cr.MAX_MODES} (default: automatic from --tol)",
    )
    parser.add_argument(
        "--tol",
        type=float,
        default=cr.DEFAULT_TOL,
        help="target relative error of V - Vm (default 1e-10); the estimate is reported",
    )
    parser.add_argument("--json", action="store_true", help="print a JSON object (V, I, W, parameters)")
    parser.add_argument(
        "--scan",
        metavar="NAME=START:STOP:NUM",
        help="scan a parameter (gamma, alpha, epsilon, delta_v, vm); log spacing when "
        "START, STOP > 0, append ':lin' for linear; writes scan_NAME.csv/png to --out",
    )
    parser.add_argument(
        "--branch",
        action="store_true",
        help="with Vm = 0: search motile waves bifurcating from V = 0 over gamma "
        "(range from --scan gamma=..., default 1e-2:1e2:41)",
    )
    parser.add_argument("--out", type=Path, default=None, help="folder for profiles, scans and plots")
    parser.add_argument(
        "--force", action="store_true", help="write into an existing non-empty --out folder that pipeline did not make"
    )


_MAX_SCAN_POINTS = 5000


def _check_limits(args: argparse.Namespace) -> None:
    """Refuse resource-hungry or meaningless requests before anything is allocated."""
    if args.modes is not None and not (2 <= args.modes <= cr.MAX_MODES):
        raise InputError(
            f"--modes must be between 2 and {cr.MAX_MODES} (memory and time grow like "
            f"modes^2 x quadrature nodes), got {args.modes}"
        )
    if not (1e-14 <= args.tol <= 1e-2):
        raise InputError(f"--tol must be between 1e-14 (double precision) and 1e-2, got {args.tol:g}")
    if args.kernel == "exponential" and args.modes is not None:
        raise InputError("--modes applies to the elastic kernel only (the exponential kernel is solved exactly)")


def _parameters(args: argparse.Namespace) -> tuple[cr.CrawlingParameters, cr.DimensionalParameters | None]:
    dim_given = {k: getattr(args, k) for k in _DIM_OPTIONS if getattr(args, k, None) is not None}
    if getattr(args, "xi_pa_s_per_m", None) is not None:
        if "xi_kpa_s_per_um" in dim_given:
            raise InputError("give --xi-pa-s-per-m or --xi-kpa-s-per-um, not both")
        dim_given["xi_kpa_s_per_um"] = args.xi_pa_s_per_m / 1e9
    nd_given = {
        k: getattr(args, k)
        for k in ("epsilon", "alpha", "gamma", "delta_v", "vm")
        if getattr(args, k, None) is not None
    }
    if dim_given or args.dimensional:
        if nd_given:
            raise InputError(
                "give either non-dimensional (--epsilon ...) or dimensional (--eta-kpa-s ...) "
                f"parameters, not both (got {sorted(nd_given)} and dimensional ones)"
            )
        dim = cr.DimensionalParameters(**dim_given)
        return dim.to_dimensionless(), dim
    base = cr.CrawlingParameters()
    return dataclasses.replace(base, **nd_given), None


def _parse_scan(text: str) -> tuple[str, np.ndarray]:
    try:
        name, rng = text.split("=", 1)
        parts = rng.split(":")
        start, stop, num = float(parts[0]), float(parts[1]), int(parts[2])
        mode = parts[3] if len(parts) > 3 else ("log" if start > 0 and stop > 0 else "lin")
    except (ValueError, IndexError) as exc:
        raise InputError(f"--scan must read NAME=START:STOP:NUM[:log|lin], got {text!r}") from exc
    name = name.strip().replace("-", "_")
    if name not in ("gamma", "alpha", "epsilon", "delta_v", "vm"):
        raise InputError(f"--scan: unknown parameter {name!r} (gamma, alpha, epsilon, delta_v, vm)")
    if num < 2:
        raise InputError(f"--scan needs at least 2 points, got {num}")
    if num > _MAX_SCAN_POINTS:
        raise InputError(f"--scan: at most {_MAX_SCAN_POINTS} points, got {num}")
    if mode == "log":
        if start <= 0 or stop <= 0:
            raise InputError("--scan with log spacing needs positive START and STOP")
        return name, np.logspace(math.log10(start), math.log10(stop), num)
    if mode != "lin":
        raise InputError(f"--scan spacing must be 'log' or 'lin', got {mode!r}")
    return name, np.linspace(start, stop, num)


def _solve(p: cr.CrawlingParameters, args: argparse.Namespace) -> cr.TravelingWave:
    if args.kernel == "exponential":
        return cr.solve_exponential_kernel(p, tol=max(args.tol, 1e-13))
    return cr.solve_traveling_wave(p, n_modes=args.modes, tol=args.tol)


def _trivial_note(p: cr.CrawlingParameters) -> str | None:
    """Why an answer is trivial, when it is."""
    if p.delta_v == 0:
        return "dV = 0 (v+ = v-): pure treadmilling, no actin flow: f = u = 0, I = W = 0 and V = Vm exactly"
    if p.gamma == 0:
        return "gamma = 0: rigid substrate: V = Vm, f = f0 (static traction), u = 0 and W = 0 exactly"
    return None


def _si(w: cr.TravelingWave, dim: cr.DimensionalParameters) -> dict:
    """SI values (units in the key names, as in 'pipeline run' reports)."""
    vs = dim.velocity_scale_um_per_s * 1e-6
    return {
        "V_m_per_s": w.V * vs,
        "V_minus_Vm_m_per_s": w.departure * vs,
        "V_error_m_per_s": w.error * vs if math.isfinite(w.error) else None,
        "eta_pa_s": dim.eta_kpa_s * 1e3,
        "contractility_pa": dim.contractility_kpa * 1e3,
        "xi_pa_s_per_m": dim.xi_kpa_s_per_um * 1e9,
        "height_m": dim.height_um * 1e-6,
        "length_m": dim.length_um * 1e-6,
        "v_plus_m_per_s": dim.v_plus_um_per_s * 1e-6,
        "v_minus_m_per_s": dim.v_minus_um_per_s * 1e-6,
        "young_modulus_pa": dim.young_modulus_kpa * 1e3,
        "track_width_m": dim.track_width_um * 1e-6,
        "traction_scale_pa": dim.traction_scale_kpa * 1e3,
        # int |T| dx and int T u dx (T = traction_scale f, x = (L/2) x~, u = (L/2) u~)
        "traction_magnitude_pa_m": w.I * dim.traction_scale_kpa * 1e3 * dim.length_scale_um * 1e-6,
        "work_pa_m2": w.W * dim.traction_scale_kpa * 1e3 * (dim.length_scale_um * 1e-6) ** 2,
    }


def _write_profiles(w: cr.TravelingWave, out: Path, dim: cr.DimensionalParameters | None) -> list[Path]:
    path = out / "profiles.csv"
    x_all = np.concatenate((w.x_out[w.x_out < -1], w.x, w.x_out[w.x_out > 1]))
    f_all = np.concatenate((np.zeros(np.sum(w.x_out < -1)), w.f, np.zeros(np.sum(w.x_out > 1))))
    u_all = np.concatenate((w.u_out[w.x_out < -1], w.u, w.u_out[w.x_out > 1]))
    nan = np.full(np.sum(w.x_out < -1), np.nan)
    v_all = np.concatenate((nan, w.v, np.full(np.sum(w.x_out > 1), np.nan)))
    header = ["x", "traction_f", "displacement_u", "actin_flow_v"]
    cols = [x_all, f_all, u_all, v_all]
    if dim is not None:
        header += ["x_um", "traction_kpa", "displacement_um", "actin_flow_um_per_s"]
        cols += [
            x_all * dim.length_scale_um,
            f_all * dim.traction_scale_kpa,
            u_all * dim.length_scale_um,
            v_all * dim.velocity_scale_um_per_s,
        ]
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(header)
        for row in zip(*cols):
            wr.writerow([f"{v:.12g}" for v in row])
    png = out / "profiles.png"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    ax[0].plot(w.x, w.f)
    ax[0].set(xlabel="x", ylabel="traction f", title=f"V = {w.V:.6g}")
    ax[1].plot(x_all, u_all)
    ax[1].axvline(-1, ls="--", c="k", lw=0.5)
    ax[1].axvline(1, ls="--", c="k", lw=0.5)
    ax[1].set(xlabel="x", ylabel="displacement u")
    fig.tight_layout()
    save_figure(fig, png)
    plt.close(fig)
    return [path, png]


def _scan(
    p: cr.CrawlingParameters, name: str, values: np.ndarray, args: argparse.Namespace, out: Path
) -> tuple[list[Path], cr.VelocityCurve]:
    if args.kernel == "exponential":
        curve = cr.exponential_velocity_curve(p, name, values, tol=max(args.tol, 1e-13))
    else:
        curve = cr.velocity_curve(p, name, values, n_modes=args.modes, work=True, tol=args.tol)
    path = out / f"scan_{name}.csv"
    failed = curve.failed if curve.failed is not None else np.zeros(len(values), dtype=bool)
    err = curve.error if curve.error is not None else np.full(len(values), np.nan)
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow([name, "V", "V_minus_Vm", "V_error", "I", "W", "status"])
        dep = curve.V - (p.vm if name != "vm" else curve.values)
        for row, bad in zip(zip(curve.values, curve.V, dep, err, curve.I, curve.W), failed):
            wr.writerow([f"{v:.15g}" for v in row] + ["failed" if bad else "ok"])
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(curve.values, curve.V)
    if values.min() > 0 and values.max() / values.min() > 20:
        ax.set_xscale("log")
    ax.set(xlabel=name, ylabel="V", title=f"{args.kernel} kernel")
    fig.tight_layout()
    png = out / f"scan_{name}.png"
    save_figure(fig, png)
    plt.close(fig)
    return [path, png], curve


def _branch(p: cr.CrawlingParameters, args: argparse.Namespace, out: Path | None) -> int:
    if args.kernel != "elastic":
        raise InputError("--branch is implemented for the elastic kernel only")
    if getattr(args, "gamma", None) is not None:
        raise InputError("--branch scans gamma: give the range with --scan gamma=START:STOP:NUM, not --gamma")
    vm_given = getattr(args, "vm", None) is not None or dim_given(args)
    if vm_given and p.vm != 0:
        raise InputError(
            f"--branch solves the symmetric cell Vm = 0 (v+ = -v-); got Vm = {p.vm:g}: "
            "drop --vm (or give --vm 0, or v+ = -v-)"
        )
    p = p.replace(vm=0.0)  # the default Vm (1.5) does not apply: the search is at Vm = 0
    name, values = ("gamma", np.logspace(-2, 2, 41))
    if args.scan:
        name, values = _parse_scan(args.scan)
        if name != "gamma":
            raise InputError("--branch scans gamma: use --scan gamma=START:STOP:NUM")
    res = cr.find_motile_branches(p, values, n_modes=args.modes, tol=args.tol)
    payload = {
        "params": dataclasses.asdict(res.params),
        "gamma": res.gamma.tolist(),
        "V": [r.tolist() for r in res.roots],
        "pitchfork_gamma": list(res.bifurcations),
        "bifurcations_gamma": list(res.bifurcations),
        "folds": [{"gamma": g, "V": v} for g, v in res.folds],
        "static_wave": "V = 0 (f = f0) is a solution at every gamma; mirror waves have -V",
        "stability": "not computed",
    }
    if args.json:
        print(json.dumps(payload))
    else:
        print(
            f"pitchfork (static wave V = 0 loses uniqueness) at gamma = "
            f"{', '.join(f'{g:.6g}' for g in res.bifurcations) or 'none in range'}"
        )
        for g, v in res.folds:
            print(f"fold (saddle-node) at gamma = {g:.6g}, V = {v:.6g}")
        for g, r in zip(res.gamma, res.roots):
            speeds = ", ".join(f"+-{v:.6g}" for v in r)
            print(f"gamma = {g:.6g}: V = 0" + (f", {speeds}" if r.size else " only"))
        print("linear stability of the branches: not computed")
    if out is not None:
        write_json(payload, out / "branches.json")
    return 0


def dim_given(args: argparse.Namespace) -> bool:
    """Whether any dimensional option was given."""
    return bool(
        args.dimensional
        or getattr(args, "xi_pa_s_per_m", None) is not None
        or any(getattr(args, k, None) is not None for k in _DIM_OPTIONS)
    )


def _refuse_scan_conflicts(name: str, args: argparse.Namespace) -> None:
    if getattr(args, name, None) is not None:
        raise InputError(f"--scan {name}=... and --{name.replace('_', '-')} both given: the scan sets {name}")


def main(args: argparse.Namespace) -> int:
    """Run ``pipeline predict``; returns the exit code."""
    try:
        _check_limits(args)
        p, dim = _parameters(args)
        if args.kernel == "exponential" and math.isinf(p.gamma):
            raise InputError("--gamma inf is only available with the elastic kernel")
        out = None if args.out is None else prepare_output_dir(args.out, force=args.force)
        if args.branch:
            return _branch(p, args, out)
        if args.scan:
            name, values = _parse_scan(args.scan)
            _refuse_scan_conflicts(name, args)
            files, curve = _scan(p, name, values, args, out if out is not None else Path("."))
            if args.json:
                nan_none = lambda a: [None if not np.isfinite(v) else float(v) for v in a]  # noqa: E731
                print(
                    json.dumps(
                        {
                            "name": name,
                            "values": curve.values.tolist(),
                            "V": nan_none(curve.V),
                            "V_error": nan_none(curve.error) if curve.error is not None else None,
                            "I": nan_none(curve.I),
                            "W": nan_none(curve.W),
                            "failed": [bool(b) for b in curve.failed] if curve.failed is not None else None,
                            "tol": args.tol,
                            "files": [str(f) for f in files],
                        }
                    )
                )
            else:
                n_bad = int(np.sum(curve.failed)) if curve.failed is not None else 0
                print(
                    f"scanned {name} over {len(values)} points: V in [{np.nanmin(curve.V):.6g}, "
                    f"{np.nanmax(curve.V):.6g}]"
                    + (f"; {n_bad} points failed (status 'failed' in the CSV)" if n_bad else "")
                )
                for f in files:
                    print(f"wrote {f}")
            return 0
        w = _solve(p, args)
        result = w.to_dict()
        result["tol"] = args.tol
        note = _trivial_note(p)
        if note:
            result["trivial"] = note
        if math.isinf(p.gamma):
            result["gamma"] = "inf"
            result["note"] = "gamma = inf: f and W are gamma*f and gamma*W"
        if dim is not None:
            result.update(
                V_um_per_s=w.V * dim.velocity_scale_um_per_s, dimensional=dataclasses.asdict(dim), si=_si(w, dim)
            )
        files = _write_profiles(w, out, dim) if out is not None else []
        if args.json:
            result["files"] = [str(f) for f in files]
            print(json.dumps(result))
        else:
            if note:
                print(note)
            print(f"V = {w.V:.12g}   (V - Vm = {w.departure:.10g} +- {w.error:.1g})")
            if dim is not None:
                print(f"V = {w.V * dim.velocity_scale_um_per_s:.6g} um/s")
            print(f"I = int|f| = {w.I:.8g}   W = int f u = {w.W:.8g}   trailing-edge exponent {w.theta:.6g}")
            print("parameters: " + ", ".join(f"{k}={v:g}" for k, v in dataclasses.asdict(p).items()))
            for f in files:
                print(f"wrote {f}")
        return 0
    except (PipelineError, ValueError, cr.NoTravelingWave) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
