"""Writing a study's results: CSV (deterministic), Markdown and LaTeX tables.

Tables have the methods as columns and the IAE and constraint rows
(:func:`method_layout`); an application passes its own layout (e.g. with
reference values beside the results) to :func:`write_study`. Everything is
generated from the results table (never edited by hand), and every file is
written to a temporary name and renamed (:mod:`redres.atomic`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .atomic import atomic_path, write_text
from .replay.record import write_record
from .study import StudyResult

__all__ = ["write_study", "method_layout", "column_label", "format_number", "verdict_mark"]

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
    """Methods as columns (their labels); rows: IAE [m], constraints kept, max. violation.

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
        body[column_label(rec)] = {
            "IAE [m]": format_number(rec["iae"]) if ok else rec["status"],
            "Constraints": verdict_mark(rec["satisfied"]) if ok else rec["status"],
            "Max. violation": format_number(rec["max_violation"]) if ok else "—",
        }
    return pd.DataFrame(body)


def column_label(rec: dict) -> str:
    """A results row's column heading: its label, or its method id when it has none."""
    label = rec.get("label")
    return label if isinstance(label, str) and label else str(rec["method"])


def _latex(layout: pd.DataFrame, caption: str, label: str) -> str:
    replace = {"†": r"$^\dagger$", "‡": r"$^\ddagger$", "✓": r"\checkmark", "×": r"$\times$",
               "—": "--"}

    def tex(text: str) -> str:
        for a, b in replace.items():
            text = text.replace(a, b)
        return text

    frame = layout.rename(columns=tex, index=tex).map(tex)
    return frame.style.to_latex(hrules=True, caption=caption, label=label,
                                column_format="l" + "c" * frame.shape[1], position="t")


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
                layout: Callable[[pd.DataFrame], pd.DataFrame] = method_layout) -> dict[str, Path]:
    """Write ``<study>.csv``, ``.md``, ``.tex``, ``.timing.csv``, ``.json`` and the runs.

    Parameters
    ----------
    result : the study's results.
    out : the output directory (created if missing).
    layout : turns the results table into the displayed table of the
        Markdown and LaTeX files (default :func:`method_layout`).

    Returns
    -------
    The paths written, by kind ("csv", "md", "tex", "timing", "json").

    Each run log ``runs/<study>/<method>.csv`` gets its record ``<method>.json``
    (:mod:`redres.replay.record`). ``<study>.csv`` and the run logs are deterministic;
    the timing file and the JSON (versions, settings) are not.
    """
    out = Path(out)
    name = result.study.name
    runs = out / "runs" / name
    runs.mkdir(parents=True, exist_ok=True)
    paths = {
        "csv": out / f"{name}.csv",
        "md": out / f"{name}.md",
        "tex": out / f"{name}.tex",
        "timing": out / f"{name}.timing.csv",
        "json": out / f"{name}.json",
    }
    for method, log in result.logs.items():
        frame = log.to_frame(timing=False)  # numpy's writer: 4× faster than DataFrame.to_csv here
        with atomic_path(runs / f"{method}.csv") as tmp:
            np.savetxt(tmp, frame.to_numpy(), delimiter=",", fmt=FLOAT_FORMAT,
                       header=",".join(frame.columns), comments="")
        if log.run:  # the sidecar a replay rebuilds the scene from (redres.replay.record)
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
        *(_notes(result) or ["- no failures and no violations beyond the table"]),
        "",
        "Per-step compute time of the resolver call [µs] (this machine, this run"
        + (f", {result.metadata['jobs']} studies in parallel" if result.metadata.get("jobs", 1) > 1 else "")
        + "; `redres bench` measures costs properly):",
        "",
        timing.to_markdown(floatfmt=".1f"),
        "",
        "Generated by `redres reproduce`; do not edit.",
        "",
    ]
    write_text(paths["md"], "\n".join(md))
    write_text(paths["tex"], _latex(shown, result.study.title, f"tab:{name}"))
    write_text(paths["json"], json.dumps(result.metadata, indent=2, sort_keys=True, default=str) + "\n")
    with atomic_path(paths["csv"]) as tmp:  # last: the table stands for a complete set of files
        result.table.to_csv(tmp, index=False, float_format=FLOAT_FORMAT)
    return paths
