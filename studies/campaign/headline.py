"""``headline.md``: a campaign's headline claims, generated with their scope (the README quotes it).

Every number a reader quotes from a campaign comes from here, never typed:

- the scope: the code that computed the rows, the success tolerance, and per
  family its robots, seeds and the ranges its scenarios are drawn from (a
  claim holds on those ranges, not beyond them);
- per method, the runs completed with every constraint kept over the runs it
  accepted, pooled over the families, and the families it did not accept;
- for each pair of :data:`HEADLINE_PAIRS` present, the paired comparison per
  (family, robot) over the seeds where both succeeded: each one's median IAE,
  how many seeds each had the lower IAE, and the two-sided sign test on those
  wins (exact binomial, p = ½, ties left out). Two medians alone would hide
  that one method can win most seeds and lose the median, or the reverse.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from redres.atomic import write_text

from .cells import fmt, md, seed_ranges
from .stats import NOT_JUDGED, mcnemar_exact, outcome
from .tuned import TUNED

__all__ = ["HEADLINE_PAIRS", "scope_line", "family_lines", "kept_table", "paired_iae", "headline_text",
           "write_headline"]

#: The comparisons a headline reports, (A, B), when both methods are in the campaign.
HEADLINE_PAIRS = (("vjwln-robust", "sns"),)


def scope_line(runs: pd.DataFrame, codes: list[str], tolerance: str) -> str:
    """One line: the rows' code, the success tolerance, and each family's robots and seeds."""
    parts = []
    for family, group in runs.groupby("family", sort=True):
        robots = ", ".join(sorted(group["robot"].astype(str).unique()))
        seeds = group["seed"].unique()
        parts.append(f"`{family}` ({robots}; {len(seeds)} seeds: {seed_ranges(seeds)})")
    code = f"code {', '.join(codes)}" if codes else "code not recorded in its rows (older than provenance)"
    return (f"Computed by {code}; success tolerance {tolerance}; {len(runs)} runs on "
            + "; ".join(parts) + ".")


def family_lines(runs: pd.DataFrame, families: dict) -> list[str]:
    """One bullet per family of ``runs``: its description and ranges (``families``: campaign.json's
    ``{name: {"description", "ranges"}}``); a family the settings do not describe says so."""
    lines = []
    for family in sorted(runs["family"].unique()):
        info = families.get(family) or {}
        ranges = "; ".join(f"{key}: {text}" for key, text in info.get("ranges", {}).items())
        about = " — ".join(part for part in (info.get("description", ""), ranges) if part)
        lines.append(f"- `{family}` — {about or 'ranges not recorded in campaign.json'}.")
    return lines


def kept_table(runs: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """Per method: ``kept / accepted`` over every family it accepted, and the (family, robot) it did not."""
    result = outcome(runs)
    rows = []
    for method in order:
        mine = runs["method"] == method
        if not mine.any():
            continue
        accepted = mine & ~result.isin(NOT_JUDGED)
        refused = []
        for (family, robot), group in runs[mine].groupby(["family", "robot"], sort=True):
            if result.loc[group.index].isin(NOT_JUDGED).all():
                refused.append(f"{family} ({robot})")
        kept = int((accepted & result.eq("success")).sum())
        rows.append({"method": f"`{method}`", "kept / accepted": f"{kept} / {int(accepted.sum())}",
                     "not accepted": ", ".join(refused)})
    return pd.DataFrame(rows)


def paired_iae(runs: pd.DataFrame, a: str, b: str) -> pd.DataFrame:
    """Per (family, robot): A against B over the seeds where both succeeded (module docstring)."""
    frame = runs.assign(_outcome=outcome(runs))
    rows = []
    for (family, robot), group in frame.groupby(["family", "robot"], sort=True):
        ga = group[(group["method"] == a) & (group["_outcome"] == "success")].set_index("seed")["iae"]
        gb = group[(group["method"] == b) & (group["_outcome"] == "success")].set_index("seed")["iae"]
        both = ga.index.intersection(gb.index)
        if any(group.loc[group["method"] == m, "_outcome"].isin(NOT_JUDGED).all() for m in (a, b)):
            continue  # a method absent here or not accepting the family: nothing to pair
        ia, ib = ga.loc[both].astype(float), gb.loc[both].astype(float)
        a_wins, b_wins = int((ia < ib).sum()), int((ib < ia).sum())
        rows.append({"family": family, "robot": robot, "seeds both succeeded": len(both),
                     f"{a} median IAE [m·s]": fmt(float(ia.median()) if len(both) else float("nan")),
                     f"{b} median IAE [m·s]": fmt(float(ib.median()) if len(both) else float("nan")),
                     f"{a} lower IAE": a_wins, f"{b} lower IAE": b_wins,
                     "sign test p": fmt(mcnemar_exact(a_wins, b_wins)) if a_wins + b_wins else "—"})
    return pd.DataFrame(rows)


def headline_text(runs: pd.DataFrame, order: list[str], codes: list[str], tolerance: str,
                  families: dict | None = None, plants: list[str] | None = None) -> str:
    """The whole ``headline.md`` (generated; quoted unedited by the README); ``families`` as in
    :func:`family_lines` (None: no ranges listed); ``plants``: the plants of a campaign under
    several, the first the reference (``runs`` then have a ``plant_label`` column and methods unlabelled):
    the kept counts per plant and which of the reference's conclusions survive (:mod:`.plant_headline`)."""
    lines = [scope_line(runs, codes, tolerance), ""]
    if families is not None:
        lines += ["Scenarios drawn from (the claims below hold on these ranges):", "",
                  *family_lines(runs, families), ""]
    if plants is not None and len(plants) > 1:
        from .plant_headline import SIGNIFICANT, kept_by_plant, surviving_claims

        return "\n".join(lines + [
            "Per method and plant (families pooled): runs kept, the median IAE of the kept runs (m·s) and "
            "the median max. violation of the completed runs that violated a limit (the unit of the worst row):",
            "",
            md(kept_by_plant(runs, plants, order)), "",
            f"The conclusions under `{plants[0]}` checked on the same seeds under every other plant (the "
            f"lower IAE: more seeds won, sign test p < {SIGNIFICANT:g}, ties left out):", "",
            md(surviving_claims(runs, plants, order, HEADLINE_PAIRS)), ""])
    lines += [md(kept_table(runs, order)), ""]
    if runs["method"].astype(str).str.endswith(TUNED).any():  # a tuned campaign: does the ranking survive?
        from .tuned_headline import ranking_lines

        lines += ranking_lines(runs, order)
    for a, b in [*HEADLINE_PAIRS, *((a + TUNED, b + TUNED) for a, b in HEADLINE_PAIRS)]:
        if {a, b} <= set(runs["method"]):
            lines += [f"`{a}` against `{b}`, seed by seed where both succeeded (IAE in m·s; sign test on the "
                      "wins, ties left out):", "", md(paired_iae(runs, a, b)), ""]
    return "\n".join(lines)


def write_headline(out: Path, runs: pd.DataFrame, order: list[str], codes: list[str], tolerance: str,
                   families: dict | None = None, plants: list[str] | None = None) -> Path:
    """Write ``out/headline.md`` (arguments of :func:`headline_text`); returns its path."""
    path = Path(out) / "headline.md"
    write_text(path, headline_text(runs, order, codes, tolerance, families, plants))
    return path
