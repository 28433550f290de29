"""Report tables: one CSV per condition and the per-condition summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

from ..io import write_csv

#: Columns summarised per condition over its ok sequences (median and quartiles).
SUMMARISED = ["xi_pa_s_per_m", "xi_m0_pa_s_per_m", "v1_um_per_s", "cell_length_um"]


def summarise(rows: list[dict[str, Any]], empty_conditions: Sequence[str] = ()) -> pd.DataFrame:
    """One row per condition: counts, median and IQR of xi, v1 and L over the ok sequences.

    ``n_failed`` counts every sequence that is not ok (failed, missing or
    stale); ``empty_conditions`` (declared, without any sequence) get a row
    with n = 0.
    """
    table = pd.DataFrame(rows)
    out = [_summary_entry(condition, group) for condition, group in table.groupby("condition")] if len(table) else []
    out += [{"condition": c, "young_modulus_kpa": np.nan, "n": 0, "n_ok": 0, "n_failed": 0} for c in empty_conditions]
    return pd.DataFrame(out).sort_values("condition", ignore_index=True)


def _summary_entry(condition: str, group: pd.DataFrame) -> dict[str, Any]:
    ok = group[group["status"] == "ok"]
    entry: dict[str, Any] = {
        "condition": condition,
        "young_modulus_kpa": group["young_modulus_kpa"].iloc[0],
        "n": len(group),
        "n_ok": len(ok),
        "n_failed": len(group) - len(ok),
    }
    for name in SUMMARISED:
        values = pd.to_numeric(ok[name], errors="coerce").dropna() if name in ok else pd.Series(dtype=float)
        q1, med, q3 = values.quantile([0.25, 0.5, 0.75]).tolist() if len(values) else [np.nan] * 3
        entry.update({f"{name}_median": med, f"{name}_q1": q1, f"{name}_q3": q3})
    return entry


def write_tables(
    rows: list[dict[str, Any]],
    conditions: Sequence[str],
    columns: Sequence[str],
    out_dir: Path,
    empty_conditions: Sequence[str] = (),
) -> None:
    """``reports/<condition>.csv`` (``columns``, one row per sequence) and ``summary.csv``.

    Each value is written as it is in its row: a column is not converted to
    one type, so a row's text never depends on the other rows (a missing
    sequence, whose numbers are empty, would otherwise turn 98 into 98.0 in
    every row of its table).
    """
    for condition in conditions:
        part = pd.DataFrame([r for r in rows if r["condition"] == condition], dtype=object)
        write_csv(part.reindex(columns=list(columns)), out_dir / "reports" / f"{condition}.csv")
    write_csv(summarise(rows, empty_conditions), out_dir / "summary.csv")
