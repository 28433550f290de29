"""Regenerate the committed ``sample_data/`` with the synthetic "sample" preset.

    python workflows/make_sample_data.py [--seed N]

Writes ``sample_data/demo/`` (an experiment in the input contract) and its
ground truth beside it, ``sample_data/demo.truth/``. Deterministic: the same
seed and code give byte-identical files (checked by tests/test_synth.py).
"""

from __future__ import annotations

import argparse
import json
import logging
import pathlib
import shutil

from pipeline import synth

ROOT = pathlib.Path(__file__).resolve().parents[1] / "sample_data"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    out = ROOT / "demo"
    for d in (out, synth.truth_dir(out)):
        if d.exists():
            shutil.rmtree(d)  # stale sequences of an older preset must not survive
    synth.write_experiment(out, seed=args.seed, preset="sample")
    truth = json.loads((synth.truth_dir(out) / "truth.json").read_text())
    size = sum(f.stat().st_size for f in ROOT.rglob("*") if f.is_file())
    print(f"wrote {out} and {synth.truth_dir(out)} ({size / 1e6:.1f} MB)")
    for cname, cond in truth["conditions"].items():
        for sname, t in cond["sequences"].items():
            d = t["bead_displacement_under_cell_um"]
            px = t["params"]["pixel_size_um"]
            print(
                f"  {cname}/{sname}: xi = {t['xi_pa_s_per_m']:.3g} Pa s/m, v1 = {t['v1_um_per_s']:.3f} um/s, "
                f"L = {t['cell_length_um']:.1f} um, eps = {t['epsilon']:.2f}, "
                f"|u| under cell median {d['median'] / px:.2f} px, max {d['max'] / px:.2f} px"
            )


if __name__ == "__main__":
    main()
