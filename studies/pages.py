"""Self-contained HTML results pages: Plotly figures and a filterable, sortable table of rows.

A :class:`Page` collects sections (a heading, text, Plotly figures, tables)
and renders one HTML file that loads nothing from the network: Plotly's
JavaScript is embedded once in the page's head, every figure after it is
its JSON and a call to ``Plotly.newPlot``. The table of rows is its data as
JSON and a few lines of JavaScript: a drop-down filter per chosen column,
sorting by a click on any column's heading, and a link per row where the row
has one (e.g. a run's replay). Used by the campaign's ``index.html``
(:mod:`redres_studies.campaign.page`) and the paper studies' one
(:mod:`redres_studies.paper.page`).
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import pandas as pd

from redres.atomic import write_text

__all__ = ["Page", "table_data"]

_STYLE = """
body{font:14px/1.4 system-ui,sans-serif;margin:0 auto;max-width:1300px;padding:0 16px 40px;color:#222}
h1{font-size:22px}h2{font-size:18px;margin-top:32px;border-bottom:1px solid #ccc}h3{font-size:15px}
.figs{display:grid;grid-template-columns:repeat(auto-fill,minmax(560px,1fr));gap:8px}.fig{min-width:0}
table.runs{border-collapse:collapse;font-size:12px;width:100%}
table.runs th{cursor:pointer;background:#eee;position:sticky;top:0;text-align:left;padding:3px 6px}
table.runs td{padding:2px 6px;border-top:1px solid #eee}
.filters{display:flex;flex-wrap:wrap;gap:12px;margin:8px 0}.filters label{font-size:12px}
.note{color:#555;font-size:13px}
"""

_TABLE_JS = """
function redresTable(id) {
  const data = JSON.parse(document.getElementById(id + "-data").textContent);
  const root = document.getElementById(id), body = root.querySelector("tbody"), count = root.querySelector(".count");
  const filters = {}; let sortColumn = -1, ascending = true;
  root.querySelectorAll("select").forEach(s => s.addEventListener("change", () => {
    filters[+s.dataset.column] = s.value; draw(); }));
  root.querySelectorAll("th").forEach((th, i) => th.addEventListener("click", () => {
    ascending = sortColumn === i ? !ascending : true; sortColumn = i; draw(); }));
  const cell = v => v === null ? "—" : typeof v === "number" ? (Number.isInteger(v) ? String(v) : v.toPrecision(3)) : v;
  function draw() {
    let rows = data.rows.map((r, i) => i).filter(i =>
      Object.entries(filters).every(([c, v]) => v === "" || String(data.rows[i][c]) === v));
    if (sortColumn >= 0) rows.sort((a, b) => {
      const x = data.rows[a][sortColumn], y = data.rows[b][sortColumn];
      const o = x === null ? 1 : y === null ? -1 : x < y ? -1 : x > y ? 1 : 0;
      return ascending || x === null || y === null ? o : -o; });
    body.innerHTML = rows.map(i => "<tr>" + data.rows[i].map((v, c) => {
      const link = data.links[i] && c === data.columns.length - 1;
      const text = String(cell(v)).replace(/&/g, "&amp;").replace(/</g, "&lt;");
      return "<td>" + (link ? '<a href="' + data.links[i] + '">' + text + "</a>" : text) + "</td>"; }).join("")
      + "</tr>").join("");
    count.textContent = rows.length + " of " + data.rows.length + " rows";
  }
  draw();
}
"""


def _plain(value):
    """A JSON cell: None for NaN/NA, Python scalars otherwise."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return None
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return "inf" if value > 0 else "-inf"
    return value


def table_data(frame: pd.DataFrame, links: list[str | None] | None = None) -> dict:
    """A table's JSON: its columns, rows (NaN as null) and a link per row (or null)."""
    rows = [[_plain(v) for v in rec] for rec in frame.itertuples(index=False)]
    return {"columns": [str(c) for c in frame.columns], "rows": rows,
            "links": list(links) if links is not None else [None] * len(rows)}


class Page:
    """An HTML page built section by section (see the module docstring)."""

    def __init__(self, title: str):
        self.title = title
        self.parts: list[str] = []
        self._figures = 0
        self._tables = 0

    def heading(self, text: str, level: int = 2) -> None:
        self.parts.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def text(self, text: str, css: str = "note") -> None:
        """A paragraph (escaped)."""
        self.parts.append(f'<p class="{css}">{html.escape(text)}</p>')

    def raw(self, markup: str) -> None:
        """Markup the caller has built (and escaped) itself."""
        self.parts.append(markup)

    def figures(self, figures: list) -> None:
        """Plotly figures side by side (a wrapping row), each as its JSON and a ``Plotly.newPlot`` call."""
        divs = []
        for fig in figures:
            self._figures += 1
            divs.append('<div class="fig">' + fig.to_html(
                full_html=False, include_plotlyjs=False, div_id=f"figure-{self._figures}",
                config={"displaylogo": False, "responsive": True}) + "</div>")
        self.parts.append('<div class="figs">' + "".join(divs) + "</div>")

    def table(self, frame: pd.DataFrame, filters: list[str], links: list[str | None] | None = None) -> None:
        """A table of ``frame``'s rows: a drop-down per column of ``filters``, sorted by a click on a
        heading; ``links[i]`` (a relative URL or None) links row i's last cell."""
        self._tables += 1
        ident = f"table-{self._tables}"
        data = table_data(frame, links)
        selects = []
        for name in filters:
            c = data["columns"].index(name)
            values = sorted({str(r[c]) for r in data["rows"]})
            options = "".join(f'<option value="{html.escape(v)}">{html.escape(v)}</option>' for v in values)
            selects.append(f'<label>{html.escape(name)} <select data-column="{c}"><option value="">all</option>'
                           f"{options}</select></label>")
        head = "".join(f"<th>{html.escape(c)}</th>" for c in data["columns"])
        blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
        self.parts.append(
            f'<div id="{ident}"><div class="filters">{"".join(selects)}<span class="count note"></span></div>'
            f'<table class="runs"><thead><tr>{head}</tr></thead><tbody></tbody></table></div>'
            f'<script type="application/json" id="{ident}-data">{blob}</script>'
            f'<script>redresTable("{ident}");</script>')

    def render(self) -> str:
        """The whole page: Plotly's JavaScript once, then every section."""
        from plotly.offline import get_plotlyjs

        return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                f"<title>{html.escape(self.title)}</title><style>{_STYLE}</style>"
                f'<script type="text/javascript">{get_plotlyjs()}</script>'
                f"<script>{_TABLE_JS}</script></head><body><h1>{html.escape(self.title)}</h1>\n"
                + "\n".join(self.parts) + "\n</body></html>\n")

    def write(self, path: str | Path) -> Path:
        """Write the page (atomically) and return its path."""
        return write_text(path, self.render())
