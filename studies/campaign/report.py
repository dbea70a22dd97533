"""A campaign's report: summary tables, paired comparisons, unsolved scenarios, figures, CAMPAIGN.md.

Everything is generated from ``runs.parquet`` and ``campaign.json`` (never
edited by hand). Files under ``DIR``: ``summary.csv`` / ``.md`` / ``.tex``,
``paired.csv``, ``unsolved.csv``, ``tolerance.csv`` (success rate against the
tolerance), ``fragile.csv``, ``figures/success_rate.png``,
``figures/iae.png``, ``figures/max_violation.png``, ``CAMPAIGN.md``, and where
the runs carry a deployable verdict (their robot has a limit profile)
``figures/<ratio>.png`` for each ratio of :data:`redres.deployability.RATIOS` and
``deployability.md`` (which methods' motions the robot accepts, quoted by the README),
``headline.md`` (its claims with their scope: :mod:`.headline`, quoted by the README), and
``index.html``, the results page (:mod:`.page`).

A campaign under several plants (``--plant``) reports each (method, plant)
as its own row, ``METHOD @ PLANT``, and adds ``plants.csv`` (each method's
outcome under the first plant against each other one, seed by seed) and the
ranking of the methods under each plant side by side.
Every report states its success tolerance (``campaign.json["tolerance"]``;
the defaults for a campaign that recorded none), the code versions its rows
come from, and whether they are this code's.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from redres.atomic import atomic_path, write_text
from redres.errors import InputError
from redres.latex import latex_table, required_packages
from redres.resolver import get_resolver_class
from redres.study import versions
from redres.tolerance import TOLERANCE_SWEEP, TolerancePolicy

from ..machine import hardware_line
from . import report_sections as sections
from .cells import fmt, md, pair_matrix, rate_cell, seed_ranges
from .figures import campaign_figures, groups
from .page import replay_links, write_page
from .replays import worst_runs
from .report_sections import plant_labels
from .stats import (
    code_versions,
    fragile_runs,
    outcome,
    paired_comparison,
    plant_comparison,
    plant_ranking,
    success_by_tolerance,
    summarize,
    unsolved_scenarios,
)
from .tuned import TUNED
from .tuned_report import TUNING_DIR, tuned_section

__all__ = ["write_report", "check_report_input", "REPORT_COLUMNS", "seed_ranges",
           "display_table", "summary_latex",
           "CSV_FORMAT", "worst_runs", "plant_labels", "declared_tolerance"]

CSV_FORMAT = "%.6g"


def declared_tolerance(resolver: str) -> str:
    """A method's own declared tolerance (``constraint_tolerance`` of a method that enforces
    constraints), shown beside its verdict and never used for it; "—" otherwise."""
    try:
        cls = get_resolver_class(resolver)
    except Exception:  # a plugin no longer installed: nothing to show  # noqa: BLE001
        return "—"
    return f"{cls.constraint_tolerance:g}" if getattr(cls, "enforces_constraints", False) else "—"


def _fragile_cell(rec: dict) -> str:
    n = rec.get("n_fragile", np.nan)
    return "not checked" if n is None or (isinstance(n, float) and np.isnan(n)) else str(int(n))


def display_table(summary: pd.DataFrame, resolvers: dict[str, str] | None = None) -> pd.DataFrame:
    """The summary as text cells, one row per method (for Markdown and LaTeX).

    ``resolvers``: method → resolver, for the column of the declared tolerances.
    """
    rows = []
    # the orientation IAE only where a family has pose tasks (position-only campaigns keep their columns)
    orientation = "iae_orientation_median" in summary and bool(summary["iae_orientation_median"].notna().any())
    # the deployable rate only where a robot has a limit profile (other campaigns keep their columns)
    deploy = "deployable_rate" in summary and bool(summary["deployable_rate"].notna().any())
    for rec in summary.to_dict("records"):
        rows.append({
            "family": rec["family"], "robot": rec["robot"], "method": rec["method"],
            "n": rec["n"],
            "success [95 % CI]": "unsupported" if rec["n_unsupported"] == rec["n"] else
            "not judged" if rec["n_unsupported"] + rec.get("n_not_judged", 0) == rec["n"] else
            rate_cell(rec["success_rate"], rec["success_ci_low"], rec["success_ci_high"]),
            **({"deployable [95 % CI]": rate_cell(rec["deployable_rate"], rec["deployable_ci_low"],
                                              rec["deployable_ci_high"])} if deploy else {}),
            "violation": fmt(rec["violation_rate"]),
            "failure": fmt(rec["failure_rate"]),
            "success, solvable [95 % CI]": rate_cell(rec["solvable_success_rate"], rec["solvable_ci_low"],
                                                 rec["solvable_ci_high"]),
            "IAE median [m·s]": fmt(rec["iae_median"]),
            "IAE p90 [m·s]": fmt(rec["iae_p90"]),
            **({"IAE orient. median [rad·s]": fmt(rec["iae_orientation_median"])} if orientation else {}),
            "max viol. p95": fmt(rec["max_violation_p95"]),
            "fragile": _fragile_cell(rec),
            "declared tol.": declared_tolerance((resolvers or {}).get(rec["method"], rec["method"])),
            "µs/step": fmt(rec["us_per_step_median"], 3),
        })
    return pd.DataFrame(rows)


#: summary.tex's columns: display_table's column → (heading, sub-heading).
LATEX_COLUMNS = {
    "n": ("", "n"),
    "success [95 % CI]": ("Success rate [95 % CI]", "all"),
    "success, solvable [95 % CI]": ("Success rate [95 % CI]", "solvable"),
    "deployable [95 % CI]": ("Deployable [95 % CI]", "all"),
    "violation": ("Rate", "violation"),
    "failure": ("Rate", "failure"),
    "IAE median [m·s]": ("IAE [m·s]", "median"),
    "IAE p90 [m·s]": ("IAE [m·s]", "p90"),
    "IAE orient. median [rad·s]": ("IAE orient. [rad·s]", "median"),
    "max viol. p95": ("Max. viol.", "p95"),
    "µs/step": ("Cost", "µs/step"),
}


#: More method rows than this do not fit one page: summary.tex then has one float per family.
LATEX_ROWS_PER_PAGE = 44


def summary_latex(summary: pd.DataFrame, tolerance: TolerancePolicy | None = None) -> str:
    """``summary.tex``: a ``table*`` of :func:`display_table`'s cells (the Markdown digits),
    one group of rows per (family, robot), one row per method.

    A summary longer than :data:`LATEX_ROWS_PER_PAGE` rows becomes one float per
    family (labels ``tab:campaign`` for the first, ``tab:campaign-<family>`` after).
    """
    tolerance = tolerance or TolerancePolicy()
    table = display_table(summary)
    if table.empty:
        return latex_table(pd.DataFrame({"": ["no runs"]}, index=[""]), caption="Campaign summary",
                           label="tab:campaign", wide=True)
    # a method under a plant (`M @ PLANT`) or tuned (`M@tuned`): one float per variant, methods by their own id,
    # so that the labels fit the page's width
    variant = table["method"].map(lambda m: m.split(" @ ", 1)[1] if " @ " in m else "tuned" if m.endswith(TUNED)
                                  else "")
    table = table.assign(method=table["method"].map(lambda m: m.split(" @ ", 1)[0].removesuffix(TUNED)))
    if len(table) <= LATEX_ROWS_PER_PAGE and variant.nunique() == 1:
        return _summary_float(table, "tab:campaign", "", tolerance)
    parts = [(v, family) for v in dict.fromkeys(variant) for family in dict.fromkeys(table.loc[variant == v, "family"])]
    floats = [_summary_float(table[(variant == v) & (table["family"] == family)],
                             "tab:campaign" if i == 0 else re.sub(r"[^A-Za-z0-9-]+", "-", "tab:campaign-" + "-".join(
                                 x for x in (family, v) if x)).strip("-").replace("tab-campaign", "tab:campaign"),
                             f" ({', '.join(x for x in (family, v) if x)})", tolerance)
              for i, (v, family) in enumerate(parts)]
    # one header for the file: the packages any of its floats needs (a later family may use ∅ where the first does not)
    bodies = ["\n".join(f.splitlines()[1 + len(required_packages(f)):]) for f in floats]
    text = "\n".join(bodies)
    return "\n".join(["% Generated by redres; do not edit. Needs, in the preamble:",
                      *(rf"% \usepackage{{{pkg}}}" for pkg in required_packages(text)), text]) + "\n"


#: Columns of the summary table that only some families have.
_OPTIONAL_LATEX = ("deployable [95 % CI]", "IAE orient. median [rad·s]")


def _summary_float(table: pd.DataFrame, label: str, what: str, tolerance: TolerancePolicy) -> str:
    """One ``table*`` of display cells (see :func:`summary_latex`)."""
    index = pd.MultiIndex.from_arrays([table["family"] + " / " + table["robot"], table["method"]])
    # a float leaves out an optional column none of its rows has (e.g. no robot of this family has a limit profile)
    columns = [c for c in LATEX_COLUMNS if c in table.columns
               and not (c in _OPTIONAL_LATEX and (table[c] == "—").all())]
    body = table[columns].set_axis(index).set_axis(
        pd.MultiIndex.from_tuples([LATEX_COLUMNS[c] for c in columns]), axis=1)
    notes = [f"Success: completed with every constraint kept (margin ≥ −tol; success tolerance "
             f"{tolerance.describe()}); rates over "
             "the runs a method accepted, with 95 % Wilson intervals; “solvable”: over the scenarios at "
             "least one method succeeded on. IAE over successful runs; max. violation: 95th percentile "
             "over accepted runs; cost: median time of one resolver step."]
    # the deployable or the orientation IAE column makes the table wider than the page at the default spacing;
    # both: wider even at 1pt, so two sizes smaller
    both = all(c in columns for c in _OPTIONAL_LATEX)
    sep = "1pt" if "deployable [95 % CI]" in columns else "1.5pt" if "IAE orient. median [rad·s]" in columns else None
    return latex_table(body, caption=f"Campaign summary{what}: how often each method succeeds",
                       label=label, wide=True, stub="Method", notes=notes,
                       legend={"unsupported": "the method accepted none of these scenarios",
                               "inf": "a margin that could not be evaluated"},
                       tabcolsep=sep, size="tiny" if both else "footnotesize")


def _versions() -> dict[str, str]:
    out = versions()
    for dist in ("dask", "distributed", "pyarrow", "tqdm"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:  # pragma: no cover - dependencies
            out[dist] = "not installed"
    return out


def _replay_lines(replays: list[tuple[dict, Path]], out: Path) -> list[str]:
    if not replays:
        return []
    lines = ["## Worst runs, replayed", "",
             "Each method's worst runs (largest max. violation, then largest IAE), re-run in-process "
             "and written as self-contained 3D replays (open offline in a browser; play button, time slider, "
             "verdict and worst moment along the bottom; joints turn red near a limit). The results page "
             "`index.html` links them from its table of runs.", ""]
    for rec, path in replays:
        lines.append(f"- `{rec['method']}`: {rec['family']} / {rec['robot']} / seed {rec['seed']} "
                     f"(max. violation {fmt(rec['max_violation'])}, IAE {fmt(rec['iae'])}): "
                     f"[{path.name}]({path.relative_to(out).as_posix()})")
    return lines + [""]


def _campaign_md(runs, summary, paired, unsolved, settings, order, figures, replays=(), out=None,
                 plant_lines=(), current_code=None, tuned_lines=()) -> str:
    tolerance = TolerancePolicy.from_json(settings.get("tolerance"))
    from .deploy_report import deploy_lines

    result = outcome(runs)
    counts = pd.crosstab(runs["method"], result).reindex(order).fillna(0).astype(int)
    first = [c for c in ("success", "violation", "failed", "diverged", "error", "unsupported", "invalid", "unknown")
             if c in counts]
    counts = counts[first + sorted(c for c in counts.columns if c not in first)]
    sessions = settings.get("sessions", [])
    # the commands of the sessions that computed runs, in order, each once
    # (a session killed before its end recorded no count: it may have computed some)
    commands = list(dict.fromkeys(s["command"] for s in sessions if s.get("command") and s.get("computed", 1)))
    lines = ["# Campaign report", "",
             "Generated by `redres campaign` from `runs.parquet`; do not edit.", "",
             f"Success tolerance: {tolerance.describe()} (a margin below −tol is a violation).", ""]
    if commands:
        lines += [("Regenerate" if len(commands) == 1 else "Regenerate with the commands of the sessions that "
                   "computed runs, in order") + " (each resumes: only missing runs are computed):", "",
                  *(f"    {c}" for c in commands), ""]
    resolvers = {m: spec.get("resolver", m) for m, spec in settings.get("methods", {}).items()}
    lines += [f"{len(runs)} runs: {runs.groupby(['family', 'robot', 'seed']).ngroups} scenarios × "
              f"{runs['method'].nunique()} methods.", "", *plant_lines]
    lines += sections.code_lines(runs, sessions, current_code)
    lines += ["## Outcomes per method", "", counts.rename_axis("method").reset_index().to_markdown(index=False), "",
              "## Summary", "",
              f"Success = completed with every constraint kept (margin ≥ −tol, success tolerance "
              f"{tolerance.describe()}). Rates are over the runs a method accepted (not `unsupported`, `invalid` "
              "or `unknown`); "
              "'solvable' restricts them to the scenarios at least one method succeeded on. "
              "IAE over successful runs; max. violation p95 over accepted runs (inf: a margin "
              "that could not be evaluated). `fragile`: runs whose verdict a 1e-9 rad change of the start "
              "flips; `declared tol.`: the method's own declared constraint tolerance, shown beside its "
              "verdict, never used for it.", "", md(display_table(summary, resolvers)), ""]
    lines += sections.tolerance_lines(runs, order, tolerance)
    lines += sections.fragile_lines(runs)
    lines += ["## Paired comparison (same seeds)", "",
              "Cell (A, B): seeds on which A succeeded and B did not. Counts, McNemar p-values and "
              "the IAE of both on the seeds both succeeded are in `paired.csv`.", ""]
    for family, robot in groups(runs):
        sub = paired[(paired["family"] == family) & (paired["robot"] == robot)] if len(paired) else paired
        if len(sub):
            lines += [f"### {family} / {robot}", "", md(pair_matrix(sub, order)), ""]
    lines += deploy_lines(runs, summary, paired, order)
    lines += list(tuned_lines)
    lines += ["## Scenarios no method solved", "",
              f"{len(unsolved)} scenario(s), listed in `unsolved.csv` (not held against any method "
              "in the 'solvable' columns).", ""]
    if len(unsolved):
        shown = unsolved.head(30)
        lines += [md(shown), "" if len(unsolved) <= 30 else f"\n… and {len(unsolved) - 30} more.", ""]
    lines += ["## Figures", ""] + [f"- [{name}]({path.relative_to(path.parents[1]).as_posix()})"
                                   for name, path in figures.items()] + [""]
    lines += _replay_lines(list(replays), out)
    lines += ["## Scenario families", ""]
    for name, fam in sorted(settings.get("families", {}).items()):
        lines += [f"### `{name}`: {fam.get('description', '')}", "",
                  f"Robots: {', '.join(fam.get('robots', []))}.", ""]
        lines += [f"- {key}: {text}" for key, text in fam.get("ranges", {}).items()] + [""]
    lines += ["## Seeds", ""]
    for (family, robot), group in runs.groupby(["family", "robot"]):
        lines.append(f"- {family} / {robot}: {group['seed'].nunique()} seeds ({seed_ranges(group['seed'])})")
    duration = settings.get("duration")
    lines += ["", "Each scenario is drawn from numpy's `default_rng(SeedSequence(seed))` alone.",
              f"Simulated time: {'each scenario its own duration' if duration is None else f'{duration} s'}.",
              "", "## Methods", "",
              md(pd.DataFrame([{"method": m, **spec} for m, spec in settings.get("methods", {}).items()
                                if m in order or any(o.startswith(f"{m} @ ") for o in order)]).fillna("")), "",
              "## Machine and versions", "", "This report was rendered on: " + hardware_line(), "",
              ", ".join(f"{k} {v}" for k, v in _versions().items()), "", "Sessions (each computing call, "
              "in order; campaign.json has each one's versions, CPU, BLAS and command line):", ""]
    lines += [sections.session_line(s) for s in sessions] + ["", sections.throughput_line(runs, sessions), ""]
    return "\n".join(lines)


#: The columns of runs.parquet a report reads.
REPORT_COLUMNS = ("family", "robot", "seed", "method", "status", "satisfied", "iae", "max_violation",
                  "us_per_step_median")


def check_report_input(runs) -> None:
    """Raise :class:`InputError` (before any file is written) unless ``runs`` is a non-empty table of runs."""
    if not isinstance(runs, pd.DataFrame):
        raise InputError(f"a campaign report needs a pandas DataFrame of runs, got {type(runs).__name__}")
    missing = [c for c in REPORT_COLUMNS if c not in runs.columns]
    if missing:
        raise InputError(f"the runs table lacks the columns {missing} (expected the rows of a campaign's "
                         "runs.parquet); no report written")
    if runs.empty:
        raise InputError("the runs table is empty: there is nothing to report (no file written)")


def write_report(out: str | Path, runs: pd.DataFrame, settings: dict,
                 replays: Sequence[tuple[dict, Path]] = ()) -> tuple[pd.DataFrame, dict]:
    """Write every report file of a campaign into ``out``; return (summary, paths).

    ``replays``: (run row, HTML path) of the replayed worst runs, linked from CAMPAIGN.md.
    The files are stamped with the sources that compute them (:mod:`redres_studies.freshness`).
    """
    from ..freshness import write_stamp
    from ..provenance import code_hash

    check_report_input(runs)
    out = Path(out)
    tolerance = TolerancePolicy.from_json(settings.get("tolerance"))
    resolvers = {m: spec.get("resolver", m) for m, spec in settings.get("methods", {}).items()}
    runs = plant_labels(runs)
    links = replay_links(out, runs)  # before a method is labelled per plant: the replays' paths need it
    known = settings.get("method_order", [])
    order = [m for m in known if m in set(runs["method"])] + sorted(set(runs["method"]) - set(known))
    known_plants = settings.get("plant_order", [])
    present = set(runs["plant_label"])
    plants = [p for p in known_plants if p in present] + sorted(present - set(known_plants))
    comparison, ranking = plant_comparison(runs, plants, order), plant_ranking(runs, plants, order)
    lines = sections.plant_lines(plants, comparison, ranking)
    tuned_lines, tuned_tables = tuned_section(out, runs)  # default vs tuned, before the plant labels
    by_plant, method_order = runs, order  # the headline compares plants method by method
    if len(plants) > 1:  # each (method, plant) its own row in everything below
        runs = runs.assign(method=runs["method"] + " @ " + runs["plant_label"])
        order = [f"{m} @ {p}" for p in plants for m in order]
        order = [m for m in order if m in set(runs["method"])]
    summary = summarize(runs, order)
    paired = paired_comparison(runs, order)
    unsolved = unsolved_scenarios(runs, order)
    by_tolerance = success_by_tolerance(runs, TOLERANCE_SWEEP, order, by=["family", "robot"])
    paths = {name: out / name for name in ("summary.csv", "summary.md", "summary.tex", "paired.csv",
                                             "unsolved.csv", "tolerance.csv", "fragile.csv", "CAMPAIGN.md")}
    tables = [("summary.csv", summary), ("paired.csv", paired), ("unsolved.csv", unsolved),
              ("tolerance.csv", by_tolerance), ("fragile.csv", fragile_runs(runs))]
    if len(plants) > 1:
        paths["plants.csv"] = out / "plants.csv"
        tables.append(("plants.csv", comparison))
    paths.update({name: out / name for name in tuned_tables})
    tables += list(tuned_tables.items())
    for name, frame in tables:
        with atomic_path(paths[name]) as tmp:
            frame.to_csv(tmp, index=False, float_format=CSV_FORMAT)
    table = display_table(summary, resolvers)
    write_text(paths["summary.md"], "# Campaign summary\n\n"
               f"Success tolerance: {tolerance.describe()}.\n\n" + md(table) + "\n")
    write_text(paths["summary.tex"], summary_latex(summary, tolerance))
    figures = campaign_figures(runs, summary, order, tolerance, out / "figures")
    paths.update({f"figure: {k}": v for k, v in figures.items()})
    paths["index.html"] = write_page(out, runs, summary, paired, by_tolerance, order, tolerance, links,
                                     TOLERANCE_SWEEP)
    write_text(paths["CAMPAIGN.md"], _campaign_md(runs, summary, paired, unsolved, settings, order, figures,
                                                  replays, out, lines, current_code=code_hash(),
                                                  tuned_lines=tuned_lines))
    from .deploy_report import deployability_table, deployability_text
    from .headline import write_headline

    codes = sections.row_codes(runs, settings.get("sessions", []))  # the code of the rows stored
    paths["headline.md"] = write_headline(  # the README quotes it
        out, *((by_plant, method_order) if len(plants) > 1 else (runs, order)), codes, tolerance.describe(),
        settings.get("families", {}), plants)
    deploy = deployability_table(runs, summary, order)
    if not deploy.empty:  # the README quotes it
        paths["deployability.md"] = out / "deployability.md"
        write_text(paths["deployability.md"], deployability_text(deploy, ", ".join(codes) or None))
    recorded = sorted(str(c) for c in code_versions(runs).index if c != "not recorded")
    rows_code = recorded or [s.get("code_hash") or s.get("code") or "" for s in settings.get("sessions", [])
                             if s.get("computed", 1)]  # the rows' own code, else (older rows) the sessions'
    tuning = sorted((out / TUNING_DIR).glob("*")) if (out / TUNING_DIR).is_dir() else []  # the tune it ran with
    paths["stamp"] = write_stamp(out, "campaign", [*paths.values(), out / "runs.parquet", out / "campaign.json",
                                                   *tuning], rows_code=rows_code)
    return summary, paths
