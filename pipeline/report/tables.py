"""Report tables: one CSV per condition and the per-condition summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

from ..io import write_csv

#: Columns summarised per condition over its ok sequences (median and quartiles).
SUMMARISED = ["xi_pa_s_per_m", "xi_m0_pa_s_per_m", "v1_um_per_s", "cell_length_um"]


def summarise(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """One row per condition: counts, median and IQR of xi, v1 and L over the ok sequences.

    ``n_failed`` counts every sequence that is not ok (failed, missing or stale).
    """
    table = pd.DataFrame(rows)
    out = []
    for condition, group in table.groupby("condition", sort=True):
        ok = group[group["status"] == "ok"]
        entry: dict[str, Any] = {"condition": condition, "young_modulus_kpa": group["young_modulus_kpa"].iloc[0],
                                 "n": len(group), "n_ok": len(ok), "n_failed": len(group) - len(ok)}
        for col in SUMMARISED:
            values = pd.to_numeric(ok[col], errors="coerce").dropna() if col in ok else pd.Series(dtype=float)
            q1, med, q3 = (values.quantile([0.25, 0.5, 0.75]).tolist() if len(values) else [np.nan] * 3)
            entry.update({f"{col}_median": med, f"{col}_q1": q1, f"{col}_q3": q3})
        out.append(entry)
    return pd.DataFrame(out)


def write_tables(rows: list[dict[str, Any]], conditions: Sequence[str], columns: Sequence[str],
                 out_dir: Path) -> None:
    """``reports/<condition>.csv`` (``columns``, one row per sequence) and ``summary.csv``.

    Each value is written as it is in its row: a column is not converted to
    one type, so a row's text never depends on the other rows (a missing
    sequence, whose numbers are empty, would otherwise turn 98 into 98.0 in
    every row of its table).
    """
    for condition in conditions:
        part = pd.DataFrame([r for r in rows if r["condition"] == condition], dtype=object)
        write_csv(part.reindex(columns=list(columns)), out_dir / "reports" / f"{condition}.csv")
    write_csv(summarise(rows), out_dir / "summary.csv")
