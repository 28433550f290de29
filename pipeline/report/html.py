"""The HTML report of a run: ``DIR/report.html``, one static page.

No script and no network resource: the page and the images it links (relative
paths inside ``DIR``) open from a file:// URL, and the folder can be copied or
zipped as it is. Per condition a table of the sequences and their QC figures as
thumbnails that open full size; xi against the gel's rigidity; failures with
their reasons; the settings and versions of the run.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any, Iterable
from urllib.parse import quote

import pandas as pd

from ..io import atomic_path

REPORT_FILE = "report.html"
#: Figures of the whole run, beside the page.
ASSETS = "report_files"
#: QC figures of a sequence shown in the report, in this order, with their captions.
QC_FIGURES = {
    "profile.png": "flow and displacement profiles",
    "overlay.png": "mask and PIV vectors",
    "beads.png": "bead displacements",
}
#: Folder of the thumbnails inside a sequence's folder.
THUMBS = "thumbs"

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;margin:1.5rem auto;max-width:78rem;padding:0 1rem;
color:#1b1b1b;line-height:1.4}
h1{font-size:1.5rem;margin-bottom:.2rem}h2{font-size:1.2rem;margin-top:2rem;border-bottom:1px solid #ccc}
.meta{color:#555;margin:.1rem 0}nav a{margin-right:1rem}
table{border-collapse:collapse;margin:.6rem 0;font-size:.9rem}
th,td{border:1px solid #ddd;padding:.25rem .5rem;text-align:right;vertical-align:top}
th{background:#f3f3f3}td.text,th.text{text-align:left}
tr.failed td,tr.missing td,tr.stale td{background:#fff3f0}
.status-ok{color:#17631e}.status-bad{color:#a11}
.qc{display:flex;flex-wrap:wrap;gap:1rem}.qc figure{margin:0;border:1px solid #ddd;padding:.4rem}
.qc figcaption{font-weight:600;margin-bottom:.3rem}.qc img{height:110px;margin-right:.3rem;border:1px solid #eee}
.overview img{max-width:100%;height:auto}pre{background:#f6f6f6;padding:.6rem;overflow:auto;font-size:.8rem}
details{margin:.2rem 0 .6rem 0}
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _url(path: Path, root: Path) -> str:
    return quote(path.relative_to(root).as_posix())


def _num(value: Any, fmt: str = ".3g") -> str:
    try:
        x = float(value)
    except (TypeError, ValueError):
        return ""
    return "" if math.isnan(x) else format(x, fmt)


def _interval(row: dict[str, Any]) -> str:
    xi, lo, hi = (_num(row.get(k)) for k in ("xi_pa_s_per_m", "xi_low_pa_s_per_m", "xi_high_pa_s_per_m"))
    return f"{xi} [{lo}, {hi}]" if xi and lo and hi else xi


def _kind(status: str) -> str:
    return "ok" if status == "ok" else status.split(":", 1)[0]


def _flags(row: dict[str, Any]) -> str:
    """Short notes that bear on how far to trust a row (crawling cell, warnings of the stages)."""
    notes = []
    if row.get("translating") is True:
        notes.append("crawling cell")
    for key in ("flags", "warnings"):
        value = row.get(key)
        if isinstance(value, str) and value.strip():
            notes.append(value.strip())
        elif isinstance(value, (list, tuple)):
            notes.extend(str(v) for v in value if v)
    return "; ".join(notes)


def _row_html(row: dict[str, Any]) -> str:
    status = row["status"]
    kind = _kind(status)
    cls = "status-ok" if kind == "ok" else "status-bad"
    cells = [
        f'<td class="text"><a href="#qc-{_e(row["condition"])}-{_e(row["sequence"])}">{_e(row["sequence"])}</a></td>'
        if kind == "ok"
        else f'<td class="text">{_e(row["sequence"])}</td>',
        f'<td class="text {cls}">{_e(status)}</td>',
        f"<td>{_e(_interval(row))}</td>",
        f"<td>{_e(_num(row.get('xi_m0_pa_s_per_m')))}</td>",
        f"<td>{_e(_num(row.get('v1_um_per_s')))}</td>",
        f"<td>{_e(_num(row.get('cell_length_um'), '.1f'))}</td>",
        f"<td>{_e(_num(row.get('epsilon'), '.2f'))}</td>",
        f'<td class="text" title="{_e(row.get("model_reason") or "")}">{_e(row.get("model") or "")}</td>',
        f'<td class="text">{_e(_flags(row))}</td>',
    ]
    return (
        f'<tr class="{_e(kind)}" data-sequence="{_e(row["condition"])}/{_e(row["sequence"])}" '
        f'data-status="{_e(kind)}">' + "".join(cells) + "</tr>"
    )


_HEAD = (
    "<tr>"
    + "".join(
        f'<th class="{c}">{h}</th>'
        for c, h in [
            ("text", "sequence"),
            ("text", "status"),
            ("", "&xi; (Pa&middot;s/m) [interval]"),
            ("", "&xi; M0 form"),
            ("", "v1 (&micro;m/s)"),
            ("", "L (&micro;m)"),
            ("", "&epsilon;"),
            ("text", "model"),
            ("text", "flags"),
        ]
    )
    + "</tr>"
)


def _qc_html(rows: Iterable[dict[str, Any]], out_dir: Path) -> str:
    parts = []
    for row in rows:
        folder = out_dir / "sequences" / row["condition"] / row["sequence"]
        links = []
        for name, caption in QC_FIGURES.items():
            full = folder / name
            if not full.exists():
                continue
            thumb = folder / THUMBS / name
            src = thumb if thumb.exists() else full
            links.append(
                f'<a href="{_url(full, out_dir)}"><img src="{_url(src, out_dir)}" '
                f'alt="{_e(row["sequence"])}: {_e(caption)}" title="{_e(caption)} (click: full size)"></a>'
            )
        if links:
            parts.append(
                f'<figure id="qc-{_e(row["condition"])}-{_e(row["sequence"])}">'
                f"<figcaption>{_e(row['sequence'])}</figcaption>{''.join(links)}</figure>"
            )
    return f'<div class="qc">{"".join(parts)}</div>' if parts else ""


def _summary_html(rows: list[dict[str, Any]]) -> str:
    from .tables import summarise

    out = [
        "<table><tr><th class='text'>condition</th><th>E (kPa)</th><th>ok / n</th>"
        "<th>median &xi; [IQR] (Pa&middot;s/m)</th><th>median &xi; M0 form</th><th>median v1 (&micro;m/s)</th>"
        "<th>median L (&micro;m)</th></tr>"
    ]
    for _, s in summarise(rows).iterrows():
        xi = (
            f"{_num(s['xi_pa_s_per_m_median'])} [{_num(s['xi_pa_s_per_m_q1'])}, {_num(s['xi_pa_s_per_m_q3'])}]"
            if s["n_ok"]
            else ""
        )
        out.append(
            f"<tr><td class='text'><a href='#condition-{_e(s['condition'])}'>{_e(s['condition'])}</a></td>"
            f"<td>{_num(s['young_modulus_kpa'])}</td><td>{int(s['n_ok'])} / {int(s['n'])}</td>"
            f"<td>{_e(xi)}</td><td>{_num(s['xi_m0_pa_s_per_m_median'])}</td>"
            f"<td>{_num(s['v1_um_per_s_median'])}</td><td>{_num(s['cell_length_um_median'], '.1f')}</td></tr>"
        )
    return "".join(out) + "</table>"


def _failures_html(rows: list[dict[str, Any]]) -> str:
    bad = [r for r in rows if r["status"] != "ok"]
    if not bad:
        return "<p>Every sequence was analysed.</p>"
    items = []
    for r in bad:
        trace = (
            f"<details><summary>traceback</summary><pre>{_e(r['traceback'])}</pre></details>"
            if r.get("traceback")
            else ""
        )
        items.append(
            f'<li data-sequence="{_e(r["condition"])}/{_e(r["sequence"])}"><b>{_e(r["condition"])}/'
            f"{_e(r['sequence'])}</b>: {_e(r['status'])}{trace}</li>"
        )
    return f"<ul>{''.join(items)}</ul>"


def _settings_html(run: dict[str, Any]) -> str:
    versions = "".join(
        f"<tr><td class='text'>{_e(k)}</td><td class='text'>{_e(v)}</td></tr>"
        for k, v in run.get("versions", {}).items()
    )
    meta = "".join(
        f"<tr><td class='text'>{_e(k)}</td><td class='text'>{_e(run.get(k))}</td></tr>"
        for k in ("experiment", "preset", "jobs", "started", "finished")
    )
    settings = json.dumps(run.get("settings", {}), indent=2, default=str)
    return f"<table>{meta}</table><h3>Versions</h3><table>{versions}</table><h3>Settings</h3><pre>{_e(settings)}</pre>"


def render(
    rows: list[dict[str, Any]],
    run: dict[str, Any],
    out_dir: Path,
    overview: Path | None,
    empty_conditions: Iterable[str] = (),
) -> str:
    """The page's HTML for these report rows (``run``: the content of run.json)."""
    name = Path(run.get("experiment", "experiment")).name
    counts = pd.Series([_kind(r["status"]) for r in rows]).value_counts().to_dict()
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    nav = "".join(f'<a href="#condition-{_e(c)}">{_e(c)}</a>' for c in [*conditions, *empty_conditions])
    body = [
        f"<header><h1>Cell&ndash;substrate friction: {_e(name)}</h1>",
        f"<p class='meta'>{_e(run.get('experiment', ''))} &middot; finished {_e(run.get('finished', ''))} "
        f"&middot; preset {_e(run.get('preset', ''))} &middot; pipeline "
        f"{_e(run.get('versions', {}).get('pipeline', ''))}</p>",
        f"<p class='meta'>{len(rows)} sequences: "
        + ", ".join(f"{n} {_e(k)}" for k, n in sorted(counts.items()))
        + "</p>",
        f"<nav>{nav}<a href='#failures'>failures</a><a href='#settings'>settings</a></nav></header>",
        "<section class='overview' id='overview'><h2>&xi; against gel rigidity</h2>",
    ]
    if overview is not None:
        body.append(
            f"<figure><a href='{_url(overview, out_dir)}'><img src='{_url(overview, out_dir)}' "
            "alt='xi against the gel Young modulus' width='900'></a><figcaption>One point per cell "
            "(bar: its interval), the condition's median as a line; the paper's M0 closed form beside "
            "(open markers).</figcaption></figure>"
        )
    body.append(_summary_html(rows) + "</section>")
    for c in conditions:
        part = [r for r in rows if r["condition"] == c]
        e_kpa = _num(part[0].get("young_modulus_kpa"))
        body.append(
            f"<section id='condition-{_e(c)}'><h2>{_e(c)} (E = {e_kpa} kPa)</h2>"
            f"<table>{_HEAD}{''.join(_row_html(r) for r in part)}</table>"
            f"{_qc_html([r for r in part if r['status'] == 'ok'], out_dir)}</section>"
        )
    for c in empty_conditions:
        body.append(
            f"<section id='condition-{_e(c)}'><h2>{_e(c)}</h2><p>Declared, but its folder holds no "
            "sequence.</p></section>"
        )
    body.append(f"<section id='failures'><h2>Failures</h2>{_failures_html(rows)}</section>")
    body.append(f"<section id='settings'><h2>Settings and versions</h2>{_settings_html(run)}</section>")
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>Friction report: {_e(name)}</title><style>{_CSS}</style></head><body>"
        + "\n".join(body)
        + "</body></html>\n"
    )


def write_thumbnails(folder: Path, width_px: int = 360) -> None:
    """Small copies of a sequence's QC figures in ``folder/thumbs/`` (the page loads these, not the originals).

    Written in place: ``folder`` is the new output folder of a sequence, which
    replaces the old one whole only once complete.
    """
    from PIL import Image  # matplotlib's own dependency

    for name in QC_FIGURES:
        full = folder / name
        if full.exists():
            (folder / THUMBS).mkdir(exist_ok=True)
            with Image.open(full) as image:
                image.thumbnail((width_px, width_px * 4))  # keeps the aspect ratio; never enlarges
                image.save(folder / THUMBS / name)


def write_report(
    rows: list[dict[str, Any]], run: dict[str, Any], out_dir: Path, empty_conditions: Iterable[str] = ()
) -> Path:
    """Write ``out_dir/report.html`` and its overview figure; returns the page's path."""
    from .overview import write_overview

    overview = write_overview(rows, out_dir / ASSETS / "xi_rigidity.png")
    path = out_dir / REPORT_FILE
    with atomic_path(path) as tmp:
        tmp.write_text(render(rows, run, out_dir, overview, empty_conditions), encoding="utf-8")
    return path
