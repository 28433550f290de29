"""The HTML report's content, from report rows (no analysis; the page in a real browser: test_map_reduce.py)."""

from __future__ import annotations

import re
from html.parser import HTMLParser

from pipeline.report.html import QC_FIGURES, THUMBS, write_report


class Page(HTMLParser):
    """Collects the tags, attributes and text of a page."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.text: list[str] = []
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)

    def all(self, tag: str) -> list[dict]:
        return [a for t, a in self.tags if t == tag]


def ok_row(condition, sequence, e_kpa, xi):
    return {
        "condition": condition,
        "sequence": sequence,
        "status": "ok",
        "young_modulus_kpa": e_kpa,
        "xi_pa_s_per_m": xi,
        "xi_low_pa_s_per_m": 0.9 * xi,
        "xi_high_pa_s_per_m": 1.1 * xi,
        "xi_m0_pa_s_per_m": 0.6 * xi,
        "v1_um_per_s": -0.06,
        "cell_length_um": 45.0,
        "epsilon": 0.44,
        "model": "motile",
        "model_reason": "the cell crawls",
        "translating": True,
        "warnings": "young_modulus_kpa = 5000 is outside the plausible range",
    }


def rows_and_folder(tmp_path):
    out = tmp_path / "out"
    rows = [
        ok_row("5kPa", "seq<1>", 5.0, 1e10),
        ok_row("28kPa", "a", 28.0, 2e10),
        {
            "condition": "28kPa",
            "sequence": "b",
            "status": "failed: actin.tif: truncated TIFF",
            "young_modulus_kpa": 28.0,
            "traceback": "Traceback (most recent call last): ...",
        },
        {"condition": "28kPa", "sequence": "c", "status": "missing: not analysed", "young_modulus_kpa": 28.0},
    ]
    for r in rows[:2]:
        folder = out / "sequences" / r["condition"] / r["sequence"]
        (folder / THUMBS).mkdir(parents=True)
        for name in QC_FIGURES:
            (folder / name).write_bytes(b"png")
            (folder / THUMBS / name).write_bytes(b"png")
    return rows, out


def test_every_sequence_is_listed_with_its_status_and_the_failures_with_their_reasons(tmp_path):
    rows, out = rows_and_folder(tmp_path)
    run = {"experiment": "/data/exp", "versions": {"pipeline": "0.1.0"}, "settings": {"piv": {"method": "openpiv"}}}
    page = Page(write_report(rows, run, out, empty_conditions=("50kPa",)).read_text())
    listed = {(a["data-sequence"], a["data-status"]) for a in page.all("tr") if "data-sequence" in a}
    assert listed == {("5kPa/seq<1>", "ok"), ("28kPa/a", "ok"), ("28kPa/b", "failed"), ("28kPa/c", "missing")}
    text = " ".join(page.text)
    assert "actin.tif: truncated TIFF" in text and "missing: not analysed" in text
    assert "Traceback (most recent call last)" in text  # under a <details>
    assert "crawling cell" in text and "outside the plausible range" in text  # flags
    assert "Declared, but its folder holds no sequence" in text  # the empty condition
    assert '"method": "openpiv"' in text and "0.1.0" in text  # settings and versions


def test_thumbnails_link_to_the_full_figures_by_relative_urls_and_nothing_loads_from_the_network(tmp_path):
    rows, out = rows_and_folder(tmp_path)
    html = write_report(rows, {"experiment": "/data/exp"}, out).read_text()
    page = Page(html)
    images = [a["src"] for a in page.all("img")]
    assert "report_files/xi_rigidity.png" in images and (out / "report_files" / "xi_rigidity.png").stat().st_size
    thumbs = [src for src in images if "/thumbs/" in src]
    assert len(thumbs) == 2 * len(QC_FIGURES)  # the two ok sequences; none for the failed or missing one
    assert "sequences/5kPa/seq%3C1%3E/thumbs/profile.png" in thumbs  # a name that needs quoting
    full = {a["href"] for a in page.all("a")}
    assert all(src.replace("/thumbs/", "/") in full for src in thumbs)
    assert not page.all("script") and not page.all("link")
    assert not re.search(r"(src|href)=['\"](https?:)?//", html)


def test_a_run_where_nothing_succeeded_has_no_figure_but_still_a_page(tmp_path):
    rows = [{"condition": "x", "sequence": "s", "status": "failed: no cell", "young_modulus_kpa": 5.0}]
    page = Page(write_report(rows, {}, tmp_path).read_text())
    assert not page.all("img") and not (tmp_path / "report_files" / "xi_rigidity.png").exists()
    assert "failed: no cell" in " ".join(page.text)
