"""The report section of a tuned campaign: default vs tuned on held-out seeds, sensitivity, budget.

A campaign run with ``--params TUNE/params.json`` holds, beside each method
``M``, its tuned variant ``M@tuned`` (:mod:`.tuned`), and a copy of the tune's
``params.json`` and ``trials.parquet`` in ``DIR/tuning/``. This section
compares them seed by seed (:func:`~.stats.variant_comparison`: McNemar's
exact test on the seeds one side kept and the other lost, each side's success
rate with its 95 % Wilson interval, the median IAE of both on the seeds both
succeeded on; ``tuned.csv``), and shows, from the trials, how much each
method's objective moved over its parameters (``sensitivity.csv``) and the
budget each method got.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from .cells import fmt, md, rate_cell
from .stats import variant_comparison
from .tuned import PARAMS_FILE, TRIALS_FILE, TUNE_FILE, TUNED

__all__ = ["TUNING_DIR", "tuned_section", "sensitivity"]

#: The campaign's copy of the tune it ran with.
TUNING_DIR = "tuning"


def sensitivity(trials: pd.DataFrame) -> pd.DataFrame:
    """Per (method, family): the trials, and the spread of the objective, success rate and median IAE over them."""
    rows = []
    for (method, family), g in trials.groupby(["method", "family"], sort=True):
        rows.append({"method": method, "family": family, "trials": len(g),
                     "objective_best": g["objective"].min(), "objective_median": g["objective"].median(),
                     "objective_worst": g["objective"].max(),
                     "success_rate_min": g["success_rate"].min(), "success_rate_max": g["success_rate"].max(),
                     "iae_median_min": g["iae_median"].min(), "iae_median_max": g["iae_median"].max()})
    return pd.DataFrame(rows)


def _budget_lines(doc: dict, trials: pd.DataFrame) -> list[str]:
    counts = trials.groupby("method")["trial"].nunique() if len(trials) else pd.Series(dtype=int)
    families = sorted(trials["family"].unique()) if len(trials) else []
    same = counts.nunique() <= 1
    seeds = doc.get("training_seeds", [])
    duration = doc.get("duration")
    return [f"Budget: {doc.get('trials')} trials per method and family ({', '.join(families)}), drawn by "
            f"Optuna's {doc.get('sampler', {}).get('name')} (seed {doc.get('sampler', {}).get('seed')}) in "
            f"batches of {doc.get('batch')}; each trial ran on the {len(seeds)} training seeds "
            f"{min(seeds)}…{max(seeds)}" + ("" if duration is None else f" for {duration} s") + ". "
            + ("Every method got the same number of trials." if same else
               "The methods did NOT get the same number of trials: "
               + ", ".join(f"{m} {n}" for m, n in counts.items()) + "."),
            "", f"Objective: {doc.get('objective', '')}", ""]


def tuned_section(out: Path, runs: pd.DataFrame) -> tuple[list[str], dict[str, pd.DataFrame]]:
    """The markdown lines of the section and its tables (``tuned.csv``, ``sensitivity.csv``); nothing
    when the campaign has no tuned variant."""
    variants = {m[: -len(TUNED)]: m for m in runs["method"].unique() if m.endswith(TUNED)}
    if not variants:
        return [], {}
    folder = Path(out) / TUNING_DIR
    doc = json.loads((folder / PARAMS_FILE).read_text(encoding="utf-8")) if (folder / PARAMS_FILE).exists() else {}
    trials = pd.read_parquet(folder / TRIALS_FILE) if (folder / TRIALS_FILE).exists() else pd.DataFrame()
    by = ["family", "robot", "plant_label"] if "plant_label" in runs else ["family", "robot"]
    table = variant_comparison(runs, variants, by=by)
    lines = ["## Default vs tuned (held-out seeds)", "",
             "Each method with its default parameters (A) and with those `redres tune` chose on the training "
             "seeds (B, `M@tuned`), on the campaign's seeds, none of which is a training seed (checked when the "
             "campaign started). Success rates over the seeds both accepted, with 95 % Wilson intervals; "
             "A only / B only: seeds one kept and the other lost (McNemar's exact p); IAE: medians over the "
             "seeds both succeeded on. Rows in `tuned.csv`.", ""]
    if doc:
        lines += _budget_lines(doc, trials)
    if (folder / TUNE_FILE).exists():  # the commands of the tune's sessions, each once
        sessions = json.loads((folder / TUNE_FILE).read_text(encoding="utf-8")).get("sessions", [])
        commands = list(dict.fromkeys(s["command"] for s in sessions if s.get("command")))
        if commands:
            lines += ["Tuned with (resumable; `tuning/` holds its params.json, trials and tune.json):", "",
                      *(f"    {c}" for c in commands), ""]
    if len(table):
        shown = pd.DataFrame({
            **{c: table[c] for c in by if c != "plant_label" or table[c].nunique() > 1},
            "method": table["method_a"], "seeds": table["n_pairs"],
            "default": [rate_cell(*v) for v in zip(table["success_a"], table["ci_a_low"], table["ci_a_high"],
                                                   strict=True)],
            "tuned": [rate_cell(*v) for v in zip(table["success_b"], table["ci_b_low"], table["ci_b_high"],
                                                 strict=True)],
            "default only": table["a_only"], "tuned only": table["b_only"], "McNemar p": table["mcnemar_p"].map(fmt),
            "IAE default": table["iae_median_a"].map(fmt), "IAE tuned": table["iae_median_b"].map(fmt)})
        lines += [md(shown), ""]
    tables = {"tuned.csv": table}
    if len(trials):
        sens = sensitivity(trials)
        tables["sensitivity.csv"] = sens
        tuned_params = doc.get("params", {})
        lines += ["### Sensitivity to the parameters (training trials)", "",
                  "The spread of the objective over each method's trials: a method whose success rate moves "
                  "much with its parameters is fragile to tuning. Chosen parameters in `tuning/params.json`; "
                  "rows in `sensitivity.csv`.", "",
                  md(pd.DataFrame({
                      "method": sens["method"], "family": sens["family"], "trials": sens["trials"],
                      "success rate (min…max)": [f"{fmt(a)}…{fmt(b)}" for a, b in
                                                 zip(sens["success_rate_min"], sens["success_rate_max"], strict=True)],
                      "median IAE (min…max)": [f"{fmt(a)}…{fmt(b)}" for a, b in
                                               zip(sens["iae_median_min"], sens["iae_median_max"], strict=True)],
                      "objective (best / median / worst)": [
                          f"{fmt(a)} / {fmt(b)} / {fmt(c)}" for a, b, c in
                          zip(sens["objective_best"], sens["objective_median"], sens["objective_worst"], strict=True)],
                      "tuned parameters": [json.dumps(tuned_params.get(m, {}).get(f, {}), sort_keys=True)
                                           for m, f in zip(sens["method"], sens["family"], strict=True)]})), ""]
    return lines, tables
