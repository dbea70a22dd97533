"""A campaign's results page, ``DIR/index.html``: one self-contained HTML file (Plotly embedded once).

Per (family, robot): each method's success rate and deployable rate with
their 95 % Wilson intervals, the success rate against the success tolerance
(``tolerance.csv``'s sweep), the IAE of the successful runs and the max.
violation of the accepted runs (box plots with every run's point, log axis),
and the paired comparison as a matrix (cell A, B: the seeds on which A
succeeded and B did not). Then every run in one table, filtered by family,
robot, method and outcome and sorted by any column; a lost or fragile run
links to its replay where ``--replay-worst`` wrote one
(``replays/<method>/<family>_<robot>_<seed>.html``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from redres.tolerance import TolerancePolicy

from ..pages import Page
from .stats import NOT_JUDGED, judged, outcome
from .worker import run_log_path

__all__ = ["write_page", "replay_links", "run_table", "rate_figure", "tolerance_figure", "distribution_figure",
           "pair_figure"]

#: Values at or below these are drawn at them on the log axes (an IAE or a violation of 0).
FLOORS = {"iae": 1e-9, "max_violation": 1e-12}


def replay_links(out: Path, runs: pd.DataFrame) -> list[str | None]:
    """Per run, the relative URL of its replay under ``out`` where one was written, else None."""
    links: list[str | None] = []
    for rec in runs[["family", "robot", "seed", "method", "plant", "plant_params"]].itertuples(index=False):
        key = (rec.family, rec.robot, int(rec.seed), rec.method, rec.plant, rec.plant_params)
        path = out / "replays" / run_log_path(out, key).stem / f"{rec.family}_{rec.robot}_{int(rec.seed)}.html"
        links.append(path.relative_to(out).as_posix() if path.is_file() else None)
    return links


def run_table(runs: pd.DataFrame, links: list[str | None]) -> tuple[pd.DataFrame, list[str | None]]:
    """Every run as a row (outcome "… (fragile)" where its verdict flips); links kept for lost or fragile runs."""
    result = outcome(runs)
    fragile = runs["fragile"].fillna(False).astype(bool) if "fragile" in runs else pd.Series(False, index=runs.index)
    columns = {"family": runs["family"], "robot": runs["robot"], "method": runs["method"], "seed": runs["seed"],
               "outcome": result.where(~fragile, result + " (fragile)"), "IAE [m·s]": runs["iae"],
               "max. violation": runs["max_violation"]}
    if judged(runs):
        columns["deployable"] = runs["deployable"].map({True: "yes", False: "no"})
    for name, label in (("max_error", "max. error"), ("n_steps", "steps"), ("us_per_step_median", "µs/step")):
        if name in runs:
            columns[label] = runs[name]
    lost = ~result.eq("success") | fragile
    kept = [link if bad else None for link, bad in zip(links, lost, strict=True)]
    table = pd.DataFrame(columns).reset_index(drop=True)
    table["replay"] = ["replay" if link else None for link in kept]
    return table, kept


def _go():
    import plotly.graph_objects as go

    return go


def _layout(fig, title: str, rows: int):
    fig.update_layout(title=title, height=max(260, 60 + 26 * rows), margin={"l": 10, "r": 10, "t": 40, "b": 40},
                      template="plotly_white", legend={"orientation": "h", "y": -0.2})
    return fig


def rate_figure(summary: pd.DataFrame, order: list[str], title: str):
    """Success (and deployable) rate per method with the 95 % Wilson interval as error bars."""
    go = _go()
    sub = summary.set_index("method").reindex([m for m in order if m in set(summary["method"])])
    fig = go.Figure()
    kinds = [("success", "success")] + ([("deployable", "deployable")] if sub["deployable_rate"].notna().any()
                                        else [])
    for kind, name in kinds:
        rate, low, high = (sub[f"{kind}_rate"], sub[f"{kind}_ci_low"], sub[f"{kind}_ci_high"])
        fig.add_trace(go.Scatter(x=rate, y=sub.index, mode="markers", name=name, error_x={
            "type": "data", "symmetric": False, "array": np.clip(high - rate, 0, None),
            "arrayminus": np.clip(rate - low, 0, None)}))
    fig.update_xaxes(range=[-0.03, 1.03], title="rate (95 % Wilson interval)")
    fig.update_yaxes(autorange="reversed")
    return _layout(fig, title, len(sub))


def tolerance_figure(by_tolerance: pd.DataFrame, tolerances, title: str, used: float):
    """Success rate against the success tolerance, one line per method; dashed: the tolerance used."""
    go = _go()
    fig = go.Figure()
    xs = [float(t) for t in tolerances]
    for rec in by_tolerance.to_dict("records"):
        fig.add_trace(go.Scatter(x=xs, y=[rec[f"{t:g}"] for t in tolerances], mode="lines+markers",
                                 name=rec["method"]))
    fig.add_vline(x=used, line_dash="dash", line_color="#444")
    fig.update_xaxes(type="log", title="success tolerance (every unit)")
    fig.update_yaxes(range=[-0.03, 1.03], title="success rate")
    return _layout(fig, title, 12).update_layout(legend={"orientation": "v", "x": 1.02, "y": 1})


def distribution_figure(runs: pd.DataFrame, column: str, order: list[str], title: str, label: str,
                        mark: float | None = None):
    """Box plots of ``column`` per method with every run's point (log axis; ≤ the floor drawn at it)."""
    go = _go()
    fig = go.Figure()
    floor = FLOORS.get(column, 1e-12)
    for m in order:
        values = runs.loc[runs["method"] == m, column].to_numpy(dtype=float)
        values = np.maximum(values[np.isfinite(values)], floor)
        fig.add_trace(go.Box(x=values, name=m, boxpoints="all", jitter=0.4, pointpos=0, marker={"size": 4},
                             orientation="h", showlegend=False))
    if mark is not None:
        fig.add_vline(x=mark, line_dash="dash", line_color="#444")
    fig.update_xaxes(type="log", title=f"{label} (≤ {floor:g} drawn at {floor:g})")
    fig.update_yaxes(autorange="reversed", categoryorder="array", categoryarray=order)
    return _layout(fig, title, len(order))


def pair_figure(paired: pd.DataFrame, order: list[str], title: str):
    """The paired comparison as a heatmap: cell (A, B) counts the seeds A succeeded on and B did not."""
    go = _go()
    present = [m for m in order if m in set(paired["method_a"]) | set(paired["method_b"])]
    z = pd.DataFrame(np.nan, index=present, columns=present)
    for rec in paired.to_dict("records"):
        z.loc[rec["method_a"], rec["method_b"]] = rec["a_only"]
        z.loc[rec["method_b"], rec["method_a"]] = rec["b_only"]
    text = z.map(lambda v: "" if np.isnan(v) else f"{int(v)}")
    fig = go.Figure(go.Heatmap(z=z.to_numpy(), x=present, y=present, text=text.to_numpy(), texttemplate="%{text}",
                               colorscale="Blues", hovertemplate="A %{y} kept, B %{x} lost: %{z} seeds<extra></extra>",
                               colorbar={"title": "seeds"}))
    fig.update_xaxes(title="B", tickangle=-40)
    fig.update_yaxes(title="A", autorange="reversed")
    fig.update_layout(height=max(320, 120 + 28 * len(present)))
    return _layout(fig, title, len(present))


def _in_group(frame: pd.DataFrame, family: str, robot: str) -> pd.DataFrame:
    """The rows of a report table for one (family, robot); an empty table (no columns) stays empty."""
    if frame.empty or "family" not in frame:
        return frame.iloc[0:0]
    return frame[(frame["family"] == family) & (frame["robot"] == robot)]


def write_page(out: Path, runs: pd.DataFrame, summary: pd.DataFrame, paired: pd.DataFrame,
               by_tolerance: pd.DataFrame, order: list[str], tolerance: TolerancePolicy, links: list[str | None],
               tolerances) -> Path:
    """Write ``out/index.html`` (see the module docstring) from a report's tables; return its path.

    ``runs``: the report's rows (methods already labelled per plant); ``links``: :func:`replay_links` of them.
    """
    page = Page(f"Campaign {out.resolve().name}: results")
    page.text(f"{len(runs)} runs of {len(order)} methods ({', '.join(order)}) on "
              f"{runs[['family', 'robot']].drop_duplicates().shape[0]} family / robot pairs. Success: completed "
              f"with every constraint kept within the success tolerance ({tolerance.describe()}). Rates over the "
              "runs a method accepted, with 95 % Wilson intervals. Generated from runs.parquet by redres campaign; "
              "the tables behind it are in this directory (summary.csv, tolerance.csv, paired.csv).")
    result = outcome(runs)
    for (family, robot), sub in runs.groupby(["family", "robot"], sort=True):
        methods = [m for m in order if m in set(sub["method"])]
        where = f"{family} / {robot}"
        page.heading(where)
        accepted = sub[~result.loc[sub.index].isin(NOT_JUDGED)]
        pairs = _in_group(paired, family, robot)  # none with a single method
        page.figures([
            rate_figure(_in_group(summary, family, robot), methods, f"{where}: success and deployable rates"),
            tolerance_figure(_in_group(by_tolerance, family, robot), tolerances,
                             f"{where}: success rate against the tolerance", tolerance.default),
            distribution_figure(sub[result.loc[sub.index].eq("success")], "iae", methods,
                                f"{where}: IAE of the successful runs", "IAE [m·s]"),
            distribution_figure(accepted, "max_violation", methods, f"{where}: max. violation of the accepted runs",
                                "max. violation", mark=tolerance.default),
            *([pair_figure(pairs, methods, f"{where}: paired comparison (A kept, B lost; seeds)")]
              if len(pairs) else []),
        ])
    page.heading("Every run")
    page.text("Filter by family, robot, method and outcome; click a heading to sort. A lost or fragile run links "
              "to its replay where one was written (redres campaign --replay-worst K).")
    table, kept = run_table(runs, links)
    page.table(table, ["family", "robot", "method", "outcome"], kept)
    return page.write(out / "index.html")
