"""What each preset setting buys: accuracy against the truth and CPU time of preset variants (issue 16).

Run from the repository root (not part of the test suite)::

    python workflows/preset_variants.py                    # the benchmark grid, seed 0
    python workflows/preset_variants.py --seeds 0,1 --scenes 4

Every variant is a preset with a few settings changed; each is run once on
every scene of ``workflows/benchmark.py``'s grid (the same synthetic
scenes, written there if missing), in this one process, and compared with
the truth (xi and v1 relative errors). Time is the CPU time of the process
(``time.process_time``) for :func:`pipeline.run.analyse_sequence`. Writes
``workflows/benchmark/preset_variants.csv`` (every run, rewritten after
each) and ``preset_variants.md`` (the table per scene and the medians).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "workflows"))

import benchmark  # noqa: E402

from pipeline.config import apply_overrides, preset  # noqa: E402
from pipeline.errors import PipelineError  # noqa: E402
from pipeline.io import load_experiment, load_sequence  # noqa: E402
from pipeline.run import Timer, analyse_sequence  # noqa: E402

#: name: (preset, overrides). Each preset as it is, and the one setting whose worth is in question.
VARIANTS = {
    "fast": ("fast", {}),
    "fast-farneback": ("fast", {"piv": {"method": "farneback"}}),
    "fast-openpiv-1final": ("fast", {"piv": {"final_passes": 1}}),
    "fast-mask0.4": ("fast", {"mask": {"working_pixel_um": 0.4}}),
    "fast-6frames": ("fast", {"sequence": {"max_frames": 6}}),
    "fast-centroid": ("fast", {"beads": {"refine": "centroid"}}),
    "fast-4frames": ("fast", {"sequence": {"max_frames": 4}}),
    "fast-centroid-1final": ("fast", {"beads": {"refine": "centroid"}, "piv": {"final_passes": 1}}),
    "fast-centroid-1final-4frames": (
        "fast",
        {"beads": {"refine": "centroid"}, "piv": {"final_passes": 1}, "sequence": {"max_frames": 4}},
    ),
    "fast-up1": ("fast", {"registration": {"upsample_factor": 1}}),
    "fast-2final": ("fast", {"piv": {"final_passes": 2}}),
    "fast-link3": ("fast", {"beads": {"link_iterations": 3}}),
    "balanced-up1": ("balanced", {"registration": {"upsample_factor": 1}}),
    "balanced-up10": ("balanced", {"registration": {"upsample_factor": 10}}),
    "balanced-fit4": ("balanced", {"beads": {"fit_iterations": 4}}),
    "balanced": ("balanced", {}),
    "balanced-2final": ("balanced", {"piv": {"final_passes": 2}}),
    "accurate": ("accurate", {}),
    "accurate-ov50": ("accurate", {"piv": {"overlap": 0.5}}),
}


def run(scenes: list[dict], variants: dict, out: Path) -> pd.DataFrame:
    """Every variant on every scene, once: errors against the truth and CPU seconds."""
    rows = []
    for scene in scenes:
        (info,) = load_experiment(scene["path"]).sequences
        data = load_sequence(info)
        truth, true_beads, profile = benchmark.truth_of(scene["path"])
        for name, (base, overrides) in variants.items():
            settings = apply_overrides(preset(base), overrides, where=name)
            timer = Timer()
            cpu = time.process_time()
            try:
                errors = benchmark.errors(
                    analyse_sequence(data, info.acquisition, settings, timer), truth, true_beads, profile
                )
            except PipelineError as exc:
                errors = {"failure": str(exc)}
            rows.append(
                {
                    **{k: v for k, v in scene.items() if k != "path"},
                    "variant": name,
                    "cpu_s": time.process_time() - cpu,
                    "load_1min": os.getloadavg()[0],
                    **{f"t_{k}": v for k, v in timer.seconds.items()},
                    **errors,
                }
            )
            pd.DataFrame(rows).to_csv(out, index=False)
            logging.info(
                "%s %s: %.1f s CPU, xi %+.4f",
                scene["path"].name,
                name,
                rows[-1]["cpu_s"],
                errors.get("xi_rel_err", float("nan")),
            )
    return pd.DataFrame(rows)


def summary(results: pd.DataFrame) -> str:
    """Markdown: xi and v1 errors (%) per scene and variant, then medians of |error| and CPU time."""
    df = results.assign(scene=[f"{r.noise}/{r.displacement}/eps {r.eps}/s{r.seed}" for r in results.itertuples()])
    parts = []
    for col, label in (("xi_rel_err", "xi error (%)"), ("v1_rel_err", "v1 error (%)")):
        table = (100 * df.pivot_table(index="scene", columns="variant", values=col)).round(2)
        parts.append(f"**{label}** per scene:\n\n" + benchmark.markdown(table.reset_index()))
    med = df.assign(abs_xi=100 * df["xi_rel_err"].abs(), abs_v1=100 * df["v1_rel_err"].abs()).groupby("variant")
    table = pd.DataFrame(
        {
            "median abs xi err %": med["abs_xi"].median(),
            "median abs v1 err %": med["abs_v1"].median(),
            "median CPU s": med["cpu_s"].median(),
            "scenes": med["abs_xi"].count(),
        }
    ).round(2)
    parts.append("**Medians** over the scenes:\n\n" + benchmark.markdown(table.reset_index()))
    return "\n\n".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--scenes", type=int, default=None, help="only the first N grid scenes (half-fraction order)")
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--from-csv", type=Path, help="summarise this CSV instead of running")
    parser.add_argument("--note", default="", help="a sentence added to the summary's header")
    parser.add_argument("--data", type=Path, default=Path("/tmp/pipeline-benchmark"))
    parser.add_argument("--out", type=Path, default=ROOT / "workflows" / "benchmark")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    logging.getLogger("pipeline").setLevel(logging.WARNING)
    if args.from_csv:
        results = pd.read_csv(args.from_csv, dtype={"eps": str})
    else:
        scenes = benchmark.make_scenes(args.data / "grid", benchmark.GRID, [int(s) for s in args.seeds.split(",")])
        variants = {k: VARIANTS[k] for k in args.variants.split(",")}
        results = run(scenes[: args.scenes], variants, args.out / "preset_variants.csv")
    text = summary(results)
    (args.out / "preset_variants.md").write_text(
        "Preset variants on the synthetic benchmark grid (`python workflows/preset_variants.py`): each run once, "
        f"CPU time of the process; load average {results['load_1min'].min():.1f}-{results['load_1min'].max():.1f}."
        f"{' ' + args.note if args.note else ''}\n\n{text}\n"
    )
    print(text)


if __name__ == "__main__":
    main()
