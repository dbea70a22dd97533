"""The reproduction report of Tables 3–5 and its figures, generated from results.

Every number in ``REPRODUCTION.md`` is computed by this run; the prose states
the choices made where the paper is silent and explains each difference
from the paper. Regenerate with ``redres reproduce``; never edit the output.
"""

from __future__ import annotations

import datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from redres.atomic import write_text
from redres.metrics import iae
from redres.report import verdict_mark
from redres.resolver import make_resolver
from redres.simulate import simulate
from redres.study import StudyResult, versions

from . import case3
from . import scenarios as paper
from .figures import DETAIL_METHODS
from .report_text import DIFFERENCE_NOTES, NOTATION, choices, method_notes

__all__ = ["write_reproduction_report", "sensitivity_run", "sensitivity_runs", "SENSITIVITY_RUNS"]


def _cell_table(results: list[StudyResult]) -> pd.DataFrame:
    rows = []
    for res in results:
        for rec in res.table.to_dict("records"):
            rows.append({
                "table": res.study.name,
                "method": rec["method"],
                "column": rec["label"],
                "paper IAE [m]": rec["paper_iae"],
                "our IAE [m]": rec["iae"] if rec["status"] == "completed" else np.nan,
                "paper ✓": verdict_mark(rec["paper_satisfied"]),
                "our ✓": verdict_mark(rec["satisfied"]) if rec["status"] == "completed" else rec["status"],
                "max violation": rec["max_violation"],
                "violated rows": rec.get("violated") or "",
            })
    return pd.DataFrame(rows)


#: The report's extra runs, all on Table 3's scenario:
#: key → (resolver, parameters, integrator, dt [s]).
SENSITIVITY_RUNS: dict[str, tuple[str, dict[str, Any], str, float]] = {
    "ln-euler": ("ln", {}, "euler", 1e-3),
    "ln-euler-half": ("ln", {}, "euler", 5e-4),
    "vjwln-euler": ("vjwln", {}, "euler", 1e-3),
    "vjwln-euler-half": ("vjwln", {}, "euler", 5e-4),
    "hqp-rho-0.001": ("hqp", {"priority": "task-first", "rho2": 0.001}, "zoh", 1e-3),
    "sns-3": ("sns", {"max_acceleration": 3.0}, "zoh", 1e-3),
}


def sensitivity_run(key: str) -> dict:
    """One run of :data:`SENSITIVITY_RUNS`: its IAE [m] and the steps where the task was scaled."""
    resolver, params, integrator, dt = SENSITIVITY_RUNS[key]
    inst = paper.case_one()
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver(resolver, **params), inst.q0,
                   constraints=inst.constraints, dt=dt, integrator=integrator)
    scale = log.diagnostics.get("scale")
    scaled = int(np.sum(scale[:-1] < 0.999)) if scale is not None else 0
    return {"iae": iae(log), "scaled_steps": scaled}


def sensitivity_runs() -> dict[str, dict]:
    """Every run of :data:`SENSITIVITY_RUNS`, by key (see :func:`sensitivity_run`)."""
    return {key: sensitivity_run(key) for key in SENSITIVITY_RUNS}


def _table3_iae(results: list[StudyResult], method: str) -> float | None:
    """Our Table 3 IAE of ``method`` from this run's results, if it ran."""
    for res in results:
        if res.study.name == "table3" and method in res.logs:
            return iae(res.logs[method])
    return None


def _discretization_sensitivity(results: list[StudyResult], sens: dict) -> pd.DataFrame:
    """IAE of ln and vjwln on Table 3 under both integrators (and half the step)."""
    rows = []
    for method in ("ln", "vjwln"):
        for integrator, dt, key in (("zoh", 1e-3, None), ("euler", 1e-3, f"{method}-euler"),
                                    ("euler", 5e-4, f"{method}-euler-half")):
            value = _table3_iae(results, method) if key is None else sens[key]["iae"]
            rows.append({"method": method, "integrator": integrator, "dt [s]": dt, "IAE [m]": value,
                         "paper IAE [m]": paper.PAPER["table3"][method][0]})
    return pd.DataFrame(rows)


def _summary(cells: pd.DataFrame) -> list[str]:
    """The headline facts, each computed from the cells."""
    def verdicts(method):
        sub = cells[cells["method"] == method]
        return {rec["table"]: rec["our ✓"] for rec in sub.to_dict("records")}

    lines = []
    proposed, ln = verdicts("vjwln"), verdicts("ln")
    lines.append(f"- The proposed scheme keeps every constraint in "
                 f"{sum(v == '✓' for v in proposed.values())} of {len(proposed)} tables "
                 f"({', '.join(f'{t}: {v}' for t, v in proposed.items())}).")
    lines.append(f"- LN violates them in {sum(v == '×' for v in ln.values())} of {len(ln)} tables.")
    t3 = cells[(cells["table"] == "table3") & (cells["method"] == "ln")]
    if len(t3):
        lines.append(f"- In Table 3, LN exceeds the limits of: {t3['violated rows'].iloc[0] or 'nothing'} "
                     "(the paper: q4, q5 and q6).")
    with_paper = cells[cells["paper ✓"] != "—"]
    same = int((with_paper["paper ✓"] == with_paper["our ✓"]).sum())
    lines.append(f"- {same} of the {len(with_paper)} constraint verdicts the paper states are reproduced; "
                 "the IAE values are not (see below: they measure the discretization).")
    return lines


def _sensitivity_text(sens: pd.DataFrame) -> str:
    def value(method, integrator, dt):
        sel = sens[(sens.method == method) & (sens.integrator == integrator) & (sens["dt [s]"] == dt)]
        return float(sel["IAE [m]"].iloc[0])

    parts = []
    for method in ("ln", "vjwln"):
        zoh, euler, half = value(method, "zoh", 1e-3), value(method, "euler", 1e-3), value(method, "euler", 5e-4)
        paper_value = paper.PAPER["table3"][method][0]
        parts.append(
            f"for `{method}` the exact hold gives {zoh:.2g} m (the paper: {paper_value:.2g} m, "
            f"{paper_value / zoh:.0f}× ours), explicit Euler {euler:.2g} m ({euler / zoh:.1f}× the hold), "
            f"and explicit Euler at half the step {half:.2g} m ({euler / half:.1f}× smaller than at 1 ms)"
        )
    return (
        "On Table 3, " + "; ".join(parts) + ". The IAE scales with the step and the integrator, as a "
        "discretization error does: the paper's IAE column measures its Simulink discretization (the "
        "solver is not named) at least as much as the methods, so differences between columns of "
        "that size are not evidence for or against a method. We keep the exact hold, which is the "
        "plant the paper describes (a double integrator chain), for every method alike."
    )


def write_reproduction_report(results: list[StudyResult], out: Path, sens: dict | None = None) -> Path:
    """Write ``out/REPRODUCTION.md`` from the three studies' results and the extra
    runs ``sens`` (:func:`sensitivity_runs`, run here when not given)."""
    sens = sensitivity_runs() if sens is None else sens
    extra = case3.report_section(results)  # the studies of ours, after the paper's
    results = [r for r in results if r.study.name in paper.STUDIES]
    cells = _cell_table(results)
    with_paper = cells[cells["paper ✓"] != "—"]
    agree = with_paper[with_paper["paper ✓"] == with_paper["our ✓"]]
    differ = with_paper[with_paper["paper ✓"] != with_paper["our ✓"]]
    sensitivity = _discretization_sensitivity(results, sens)
    ver = versions()
    lines = [
        "# Reproduction of Tables 3–5",
        "",
        "Generated by `redres reproduce` from this run's results; do not edit by hand.",
        f"Date: {datetime.date.today().isoformat()}. Versions: "
        + ", ".join(f"{k} {v}" for k, v in ver.items()) + ".",
        "",
        "## In short",
        "",
        *_summary(cells),
        "",
        "## Every cell: the paper's value and ours",
        "",
        cells.to_markdown(index=False, floatfmt=".3g", missingval="—"),
        "",
        f"Of the {len(with_paper)} cells where the paper states whether the constraints hold, "
        f"{len(agree)} agree with ours and {len(differ)} differ (listed below). Columns without a "
        "paper value are our extra baselines.",
        "",
        "Figures: `figures/<table>_error.png` (tracking error of every method), "
        + " and ".join(f"`figures/<table>_{m}.png`" for m in DETAIL_METHODS) + " (joints against limits, error, "
        "σ_min, virtual velocities, weights, each c_i against its threshold), "
        "`figures/table5_<method>_paths.png` (relative path, tool A in its sphere).",
        *_replay_lines(Path(out)),
        "",
        "## Choices where the paper is silent",
        "",
        *[f"- **{title}.** {text}" for title, text in choices()],
        "",
        "## The paper's notation, corrected",
        "",
        *[f"- {text}" for text in NOTATION],
        "",
        "The set-up facts the paper leaves implicit (the arms' mounts, the circles' start and direction, "
        "the frame of Case II's task) are in the docstring of `redres_studies.paper`.",
        "",
        "## Differences from the paper, explained",
        "",
        "### The IAE values",
        "",
        "With the initial error and its rate both zero (every trajectory starts at the forward "
        "kinematics of the initial joints), the closed loop of any method that realizes "
        "J q̈ = ẍ_d − J̇q̇ + K_Dė + K_Pe exactly (LN always; the proposed scheme while σ_min stays above "
        "the damping threshold) is ë + K_Dė + K_Pe = 0 with e(0) = ė(0) = 0, so e ≡ 0 in continuous "
        "time. The IAE such methods show is therefore entirely the discretization's, and depends on "
        "the integrator and the step, not on the method. This run measures it:",
        "",
        sensitivity.to_markdown(index=False, floatfmt=".3g", missingval="—"),
        "",
        _sensitivity_text(sensitivity),
        "",
        "### Cells whose constraint verdict differs",
        "",
    ]
    if differ.empty:
        lines.append("None: every verdict the paper states is reproduced.")
    for rec in differ.to_dict("records"):
        note = DIFFERENCE_NOTES.get((rec["table"], rec["method"]), "")
        lines.append(
            f"- **{rec['table']}, {rec['column']} (`{rec['method']}`)**: paper {rec['paper ✓']}, ours "
            f"{rec['our ✓']} (max violation {rec['max violation']:.3g}"
            + (f"; {rec['violated rows'].replace(' ', ', ')}" if rec["violated rows"] else "")
            + f"). {note or 'No explanation recorded for this cell yet.'}"
        )
    rho = _rho_sensitivity(results, sens)
    lines += [
        "",
        "### The QP cascade's IAE and the regularization ρ²",
        "",
        "Every level of our [23] carries ρ²‖q̈‖², so even the task level alone is a damped least "
        "squares, q̈ = Jᵀ(JJᵀ + ρ²I)⁻¹b, which lags the reference. The paper gives ρ² = 0.01 and not "
        "where it enters; how strongly the IAE depends on it:",
        "",
        rho.to_markdown(index=False, floatfmt=".3g"),
        "",
        _constraints_first_text(results),
        "",
        "### How each method meets the constraints",
        "",
        *method_notes(results),
        "",
        "### Case II (Table 5)",
        "",
        _table5_text(results),
        "",
        "## Other observations",
        "",
        _chattering_text(results),
        "",
        _sns_text(results, sens),
        "",
        *extra,
    ]
    return write_text(Path(out) / "REPRODUCTION.md", "\n".join(lines))


def _replay_lines(out: Path) -> list[str]:
    """Links to the 3D replays written beside the figures (none with ``--no-replays``)."""
    replays = sorted((out / "figures").glob("table*_*.html"))
    if not replays:
        return []
    links = ", ".join(f"[{p.stem}](figures/{p.name})" for p in replays)
    return ["", f"3D replays (one self-contained HTML file each, opens offline in a browser: the arm on its "
            f"mount, the reference and traced tool paths, the sphere, each joint turning red near a limit; "
            f"time slider under Open Controls → Animations): {links}."]


def _constraints_first_text(results: list[StudyResult]) -> str:
    table4 = next((r for r in results if r.study.name == "table4"), None)
    if table4 is None or "hqp-constraints-first" not in table4.logs:
        return ""
    rec = table4.table.set_index("method").loc["hqp-constraints-first"]
    kept = "keeps" if rec["satisfied"] else "does not keep"
    return (
        f"Our [23]‡ in Table 4 {kept} the constraints with an IAE of {rec['iae']:.3g} m; the paper's "
        f"{rec['paper_iae']:.3g} m says its task was lost. With the constraints first, the task gets "
        "the room the one-step constraint rows leave; the paper does not say how it discretized the "
        "constraints for [23], and a stricter translation (a longer horizon, or the position limits "
        "without Proposition 1) leaves less room."
    )


def _chattering_text(results: list[StudyResult]) -> str:
    """How often the weights (43) switch between suppressed and free in the proposed runs."""
    parts = []
    for res in results:
        log = res.logs.get("vjwln")
        if log is None or "weights" not in log.diagnostics:
            continue
        w = log.diagnostics["weights"][:-1]
        switches = int(np.sum((w[1:] == 1.0) != (w[:-1] == 1.0)))
        parts.append(f"{res.study.name}: {switches} switches over {w.shape[0]} steps and {w.shape[1]} rows")
    if not parts:
        return ""
    return (
        "The switching law (43) makes a weight jump between 1 (row moving away) and its suppressed "
        "value whenever the sign of ν_i changes; near a stopped limit it changes at almost every "
        "step (a discrete sliding mode, visible as bands in `figures/<table>_vjwln.png`): "
        + "; ".join(parts) + ". The constraints hold through it (Theorem 1 only needs w_i → 0 at the "
        "threshold), but σ_min and the virtual velocities chatter with it. The paper's figures show "
        "discontinuous weights too, without saying whether they chatter."
    )


def _sns_text(results: list[StudyResult], sens: dict) -> str:
    """Where SNS scaled the task, from its logs."""
    parts = []
    for res in results:
        log = res.logs.get("sns")
        if log is None or "scale" not in log.diagnostics:
            continue
        scale = log.diagnostics["scale"][:-1]
        scaled = np.flatnonzero(scale < 0.999)
        if scaled.size:
            parts.append(f"{res.study.name}: {scaled.size} steps scaled, the first at t = {log.t[scaled[0]]:.2f} s, "
                         f"the smallest scale {scale.min():.2g}")
        else:
            parts.append(f"{res.study.name}: never scaled")
    if not parts:
        return ""
    gentle = sens["sns-3"]
    return (
        "SNS acts only once a joint's shaped bound binds: a joint that reaches its braking curve near a "
        "limit must then decelerate at the full acceleration bound, the remaining joints cannot carry the "
        "task, and SNS scales the task down (its IAE comes from those steps): " + "; ".join(parts) + ". "
        "The weighted least-norm methods and GPM start slowing a joint well before its limit. A smaller "
        "acceleration bound brakes earlier but restricts every joint: on Table 3 with 3 rad/s² instead of "
        f"the default 10 rad/s², SNS scaled {gentle['scaled_steps']} steps, IAE {gentle['iae']:.2g} m. The default "
        "(about 12× LN's peak acceleration on Case I) is kept for every table."
    )


def _table5_text(results: list[StudyResult]) -> str:
    table5 = next((r for r in results if r.study.name == "table5"), None)
    if table5 is None:
        return "Table 5 was not run."
    rows = table5.table.set_index("method")
    parts = []
    for method in ("ln", "vjwln"):
        if method in rows.index and rows.loc[method, "status"] == "completed":
            ours, theirs = rows.loc[method, "iae"], rows.loc[method, "paper_iae"]
            parts.append(f"{method}: IAE {ours:.3g} m against the paper's {theirs:.3g} m "
                         f"({theirs / ours:.0f}× ours)")
    reach = ""
    if "vjwln" in table5.logs:
        radius = paper.SPHERE_RADIUS
        closest = float(np.nanmin(table5.logs["vjwln"].margins[:, 0]))
        reach = (f" Tool A under the proposed scheme comes within {closest * 1e3:.2g} mm of the sphere's surface "
                 f"(radius {radius * 1e3:.0f} mm), so it is far from the paper's \"almost stationary\" arm "
                 "A: our WLN lets both arms share the relative motion until the sphere's weight stops A "
                 "(`figures/table5_vjwln_paths.png`).")
    return (
        "; ".join(parts) + ". The relative circle is tracked by both; the proposed scheme keeps tool A "
        "inside the sphere and LN does not, as in the paper." + reach + " The paper's Case II IAE values are much "
        "larger than Case I's for the same gains, which a discretization effect alone does not "
        "explain: the paper does not give the circle's direction, whether its relative Jacobian "
        "includes the rotation of tool A's frame (ours does, and is checked against finite "
        "differences), nor whether it started from Table 2's rounded pose (a 5 mm initial error "
        "would add an IAE of the order of millimetre-seconds). We cannot tell which; our numbers are "
        "what our kinematics, checked against finite differences, give."
    )


def _rho_sensitivity(results: list[StudyResult], sens: dict) -> pd.DataFrame:
    """IAE of hqp-task-first on Table 3 for the paper's ρ² = 0.01 (this run) and ρ² = 0.001."""
    rows = [{"method": "hqp-task-first", "ρ²": rho2, "IAE [m]": value,
             "paper IAE [m]": paper.PAPER["table3"]["hqp-task-first"][0]}
            for rho2, value in ((0.01, _table3_iae(results, "hqp-task-first")),
                                (0.001, sens["hqp-rho-0.001"]["iae"]))]
    return pd.DataFrame(rows)
