"""Writing a study's results: CSV (deterministic), Markdown and LaTeX tables.

Markdown tables have the methods as columns and the IAE and constraint rows
(:func:`method_layout`); the LaTeX table (:func:`study_latex`, written by
:mod:`redres.latex`) has the methods as rows, to fit one column of a
two-column page. An application passes its own layout and LaTeX tables
(e.g. with reference values beside the results) to :func:`write_study`. Everything is
generated from the results table (never edited by hand), and every file is
written to a temporary name and renamed (:mod:`redres.atomic`).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .atomic import atomic_path, write_text
from .columns import heading
from .errors import InputError
from .latex import latex_table, split_table_title
from .run_files import check_format
from .run_record import write_record
from .study import StudyResult
from .tolerance import SUCCESS_TOLERANCE

__all__ = ["write_study", "method_layout", "study_latex", "column_label", "format_number", "verdict_mark",
           "FLOAT_FORMAT"]

FLOAT_FORMAT = "%.9g"


def verdict_mark(value: Any) -> str:
    """✓ / × for a constraint verdict, — when there is none."""
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return "—"
    return "✓" if bool(value) else "×"


def format_number(value: Any) -> str:
    """Two significant digits, positional like the paper's (0.0017), scientific below 1e-4."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "—"
    if value == 0:
        return "0"
    if abs(value) < 1e-4:
        return f"{value:.1e}"
    return np.format_float_positional(value, precision=2, unique=False, fractional=False, trim="-")


def method_layout(table: pd.DataFrame) -> pd.DataFrame:
    """Methods as columns (their labels); rows: IAE [m·s], constraints kept, max. violation.

    Parameters
    ----------
    table : a study's results table (:attr:`StudyResult.table`).

    Returns
    -------
    A DataFrame of display strings; a method that did not complete shows its status.
    """
    body = {}
    for rec in table.to_dict("records"):
        ok = rec["status"] == "completed"
        cells = {heading("iae"): format_number(rec["iae"]) if ok else rec["status"]}
        if "iae_orientation" in table.columns:  # a task with orientation rows: its IAE apart, in rad·s
            cells[heading("iae_orientation")] = format_number(rec["iae_orientation"]) if ok else rec["status"]
        cells[heading("satisfied")] = verdict_mark(rec["satisfied"]) if ok else rec["status"]
        cells[heading("max_violation")] = format_number(rec["max_violation"]) if ok else "—"
        body[column_label(rec)] = cells
    return pd.DataFrame(body)


def column_label(rec: dict) -> str:
    """A results row's column heading: its label, or its method id when it has none."""
    label = rec.get("label")
    return label if isinstance(label, str) and label else str(rec["method"])


def study_latex(result: StudyResult) -> dict[str, str]:
    """The generic LaTeX of a study: ``{"": text}``, one single-column table, methods as rows.

    The columns are :func:`method_layout`'s rows (the Markdown cells, typeset
    by :func:`redres.latex.latex_table`); the caption is the study's title
    without a leading "Table N." and the label ``tab:<study>``.
    """
    shown = method_layout(result.table).T
    return {"": latex_table(shown, caption=split_table_title(result.study.title)[1],
                            label=f"tab:{result.study.name}", stub="Method")}


def _notes(result: StudyResult) -> list[str]:
    lines = []
    for rec in result.table.to_dict("records"):
        name = f"`{rec['method']}`"
        if rec["status"] != "completed":
            lines.append(f"- {name}: **{rec['status']}**: {rec['error']}")
        elif rec.get("violated"):
            lines.append(f"- {name} violates: {rec['violated'].replace(' ', ', ')}")
    return lines


def write_study(result: StudyResult, out: str | Path, *,
                layout: Callable[[pd.DataFrame], pd.DataFrame] = method_layout,
                latex: Callable[[StudyResult], Mapping[str, str]] = study_latex,
                run_format: str | None = None) -> dict[str, Path]:
    """Write ``<study>.csv``, ``.md``, ``.tex``, ``.timing.csv``, ``.json`` and the runs.

    Parameters
    ----------
    result : the study's results.
    out : the output directory (created if missing).
    layout : turns the results table into the displayed table of the
        Markdown file (default :func:`method_layout`).
    latex : the LaTeX tables, as {file suffix: text}; suffix "" is
        ``<study>.tex``, "-full" ``<study>-full.tex`` (default
        :func:`study_latex`).
    run_format : the run logs' format, "parquet" (None: the default) or "csv".

    Returns
    -------
    The paths written, by kind ("csv", "md", "tex", "tex-full" and so on
    per LaTeX suffix, "timing", "json").

    Raises
    ------
    InputError
        A LaTeX suffix that is not "" or "-" followed by letters, digits, "-",
        or an unknown ``run_format``.

    Each run log ``runs/<study>/<method>.parquet`` (``.csv``) gets its record
    ``<method>.json`` (:mod:`redres.run_record`). ``<study>.csv`` and the run logs are deterministic;
    the timing file and the JSON (versions, settings) are not.
    """
    out = Path(out)
    name = result.study.name
    runs = out / "runs" / name
    paths = {
        "csv": out / f"{name}.csv",
        "md": out / f"{name}.md",
        "timing": out / f"{name}.timing.csv",
        "json": out / f"{name}.json",
    }
    run_format = check_format(run_format)
    tex = dict(latex(result))  # before writing anything: a bad suffix leaves no partial set
    for suffix in tex:
        if not re.fullmatch(r"(-[A-Za-z0-9-]+)?", suffix):
            raise InputError(f"LaTeX file suffix {suffix!r}: expected '' or '-' and letters, digits, '-'")
        paths[f"tex{suffix}"] = out / f"{name}{suffix}.tex"
    runs.mkdir(parents=True, exist_ok=True)
    for method, log in result.logs.items():
        log.write(runs / f"{method}.{run_format}")
        if log.run:  # the sidecar a replay rebuilds the scene from (redres.run_record)
            write_record(runs / f"{method}.json", log.run)
    with atomic_path(paths["timing"]) as tmp:
        result.timing.to_csv(tmp, index=False, float_format="%.1f")
    shown = layout(result.table)
    timing = result.timing.set_index("method")[["us_per_step_median", "us_per_step_p95"]]
    md = [
        f"# {result.study.title}",
        "",
        f"Scenario: {result.study.scenario.description}.",
        "",
        shown.to_markdown(),
        "",
        f"Success tolerance: {SUCCESS_TOLERANCE.describe()} (a margin below −tol is a violation; "
        "`redres.tolerance`).",
        "",
        *(_notes(result) or ["- no failures and no violations beyond the table"]),
        "",
        "Per-step compute time of the resolver call [µs] (this machine, this run"
        + (f", {workers} runs at a time" if (workers := result.metadata.get("workers", 1)) > 1 else "")
        + "; `redres bench` measures costs properly):",
        "",
        timing.to_markdown(floatfmt=".1f"),
        "",
        "Generated by `redres reproduce`; do not edit.",
        "",
    ]
    write_text(paths["md"], "\n".join(md))
    for suffix, text in tex.items():
        write_text(paths[f"tex{suffix}"], text)
    write_text(paths["json"], json.dumps(result.metadata, indent=2, sort_keys=True, default=str) + "\n")
    with atomic_path(paths["csv"]) as tmp:  # last: the table stands for a complete set of files
        result.table.to_csv(tmp, index=False, float_format=FLOAT_FORMAT)
    return paths
