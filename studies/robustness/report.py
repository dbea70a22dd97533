"""The generated robustness report, ``ROBUSTNESS.md``, and the ``redres robustness`` command.

Why the proposed scheme leaves its limits off the paper's path, what the fixes
and ``vjwln-robust`` do about it, measured on campaigns. Every number in the
report is computed when it is written: the counts and targets from the
campaigns' ``runs.parquet`` (:mod:`.robustness_tables`), the classification of
failures, the r > n direction analysis and the figures from runs made in this
process (:mod:`.robustness_runs`, :mod:`.robustness_figures`). The prose only
explains; it states no number the code does not compute.

``redres robustness [--campaign DIR ...] [--out DIR] [--reruns N]
[--tracking-seeds N]``: the first campaign is the main one (its ``vjwln`` rows
and its scenarios are rerun), the others are counted beside it; section 6
(the damping's gating, :mod:`.tracking`) runs its own seeds.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from redres.atomic import write_text
from redres.cli import output_directory
from redres.errors import InputError
from redres.tolerance import SUCCESS_TOLERANCE
from redres.vjwln import BINDING_WEIGHT, VirtualJointWLNResolver
from redres.vjwln_robust import RELEASE_FRACTION, RobustVirtualJointWLNResolver

from ..paper_families import FAST_DURATION, FAST_RADIUS
from . import analysis as rb
from . import runs as rr
from . import tracking as rt
from .figures import plot_reproducer
from .tables import cost_table, load_campaign, outcome_counts, target_table

__all__ = ["write_robustness_report", "register", "DEFAULT_CAMPAIGNS", "MAX_RERUNS", "TRACKING_SEEDS"]

DEFAULT_CAMPAIGNS = ("reports/campaign", "reports/campaign-robust")
#: At most this many scenarios of the main campaign are rerun with the old vjwln.
MAX_RERUNS = 40
#: Seeds per family of section 6's tracking comparison (seeds 0 … N − 1).
TRACKING_SEEDS = 20


def _md(frame: pd.DataFrame) -> str:
    """A markdown table, floats to 3 significant digits, missing values as —."""
    if not len(frame):
        return "(none)"
    cells = frame.astype(object).map(lambda v: _g(v) if isinstance(v, (float, np.floating)) else
                                     ("—" if v is None else v))
    return cells.to_markdown(index=False, disable_numparse=True)


def _g(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}g}"


def _defaults() -> dict:
    """The parameters the prose quotes, read from the resolvers themselves."""
    v, r = VirtualJointWLNResolver(), RobustVirtualJointWLNResolver()
    return {"alpha": v.alpha, "damping": v.damping, "step_fraction": v.step_fraction,
            "wp_reg": v.wp_regularization, "ratio": r.damping_ratio, "dt": 1e-3,
            "bound": rb.discrete_rate_bound(v.alpha, 1e-3), "gated": r.gated}


# --- sections ------------------------------------------------------------------


def _counts_section(campaigns: dict[str, pd.DataFrame]) -> list[str]:
    counts = pd.concat([outcome_counts(runs, label) for label, runs in campaigns.items()], ignore_index=True)
    out = ["## 1. The campaigns' counts and the issue's targets", "",
           "Outcome of every run of `vjwln`, `vjwln-robust` and `sns` (*kept*: completed with every margin "
           "≥ −its success tolerance; *violating*: completed with a margin below that; the success rate is over "
           "the runs the method accepted, with its 95 % Wilson interval).", ""]
    if counts.empty:
        return out + ["The campaigns hold no run of these methods yet.", ""]
    shown = counts.assign(**{"success rate [95 % CI]": [
        "—" if not math.isfinite(r) else f"{r:.1%} [{lo:.1%}, {hi:.1%}]"
        for r, lo, hi in zip(counts["success_rate"], counts["ci_low"], counts["ci_high"], strict=True)]})
    shown = shown.drop(columns=["success_rate", "ci_low", "ci_high"])
    out += [_md(shown), "", "### The targets for `vjwln-robust`", ""]
    targets = target_table(campaigns)
    out += [_md(targets) if len(targets) else "No campaign ran `vjwln-robust` yet.", ""]
    return out


def _rerun_section(main_label: str, main: pd.DataFrame, limit: int) -> list[str]:
    d = _defaults()
    table, facts = rr.rerun_campaign(main, limit)
    eps = d["damping"]
    out = ["## 2. What is the method and what is ours", "",
           f"`vjwln` as it was before this work (`step_guard=False, realized_direction=False`) rerun in this "
           f"process on the first {facts['screened']} of the {facts['available']} scenarios of `{main_label}` "
           "(by seed, the families interleaved; rebuilt from family and seed). Each run that did not keep every "
           f"limit is classified with `classify_run` against the damping threshold ε = {eps:g}: "
           "*hypothesis-lost* when σ_min of J_v W⁻¹ J_vᵀ fell below ε before the first crossing (Theorem 1 "
           "does not apply), *healthy-violation* when it had not (a defect of the discrete scheme), *failed* "
           "when the run did not complete. The crossing is the earlier of the virtual variable (34) leaving its "
           "thresholds and a margin going negative. The current `vjwln` (both fixes on, the same paper "
           "parameters) is then run on the same scenarios.", ""]
    if facts["screened"] < facts["available"]:
        out += [f"Bounded: {facts['available'] - facts['screened']} later scenarios were not rerun.", ""]
    if facts["campaign_vjwln"]:
        got = ", ".join(f"{k}: {v}" for k, v in sorted(facts["campaign_vjwln"].items()))
        out += [f"The campaign's own `vjwln` rows (current `vjwln`) on these scenarios: {got}.", ""]
    if table.empty:
        return out + ["The old `vjwln` kept every limit on every rerun scenario.", ""]
    if not table["campaign_vjwln"].astype(bool).any():
        table = table.drop(columns=["campaign_vjwln"])
    rows = []
    for family, g in table.groupby("family", sort=False):
        low = Counter(r for rows_ in g["old_low_rows"] for r in rows_.split())
        rows.append({"family": family, "old vjwln: not kept": len(g),
                     **{f"old: {v}": int((g["old_verdict"] == v).sum())
                        for v in ("failed", "hypothesis-lost", "healthy-violation")},
                     "old: σ_min < ε at some step": int(g["old_sigma_lost"].sum()),
                     "old: first crossing with σ_min ≥ ε": int(g["old_healthy_crossing"].sum()),
                     "old: median σ_min before the crossing": float(np.nanmedian(g["old_sigma_before"]))
                     if g["old_sigma_before"].notna().any() else math.nan,
                     f"rows with w < {BINDING_WEIGHT:g} (most frequent)": ", ".join(
                         f"{r} ×{c}" for r, c in low.most_common(3)) or "none",
                     "vjwln now: kept": int((g["new_verdict"] == "kept").sum()),
                     "vjwln now: violating": int(g["new_verdict"].isin(["hypothesis-lost", "healthy-violation"])
                                                 .sum()),
                     "vjwln now: failed": int((g["new_verdict"] == "failed").sum())})
    out += [_md(pd.DataFrame(rows)), "", "Per run:", "",
            _md(table.drop(columns=["robot", "old_sigma_lost"])), "",
            "(`campaign_sns`, `campaign_sns_iae`: the campaign's `sns` on the same scenario, beside its median "
            f"IAE {_g(facts['sns_iae_median'])} m·s over its successes in these families: an IAE far above it "
            "says the circle is out of reach with the limits, whatever the method.)", "",
            f"Reading. A row's weight (43) is (2/π) arctan(d/α), so one step of length dt moves it by at most "
            f"dt (2/π)(d/α)|ν_i|, which exceeds its distance d once |ν_i| > πα/(2 dt) = {d['bound']:.4g} "
            f"(α = {d['alpha']:g}, dt = {d['dt']:g} s; `discrete_rate_bound`), whatever σ_min is: a first "
            f"crossing with σ_min ≥ ε (here in {int(table['old_healthy_crossing'].sum())} of {len(table)} runs) "
            "is the discretization, not a loss of rank, since ν grows like ‖b‖/σ_min as the free rows stop "
            "spanning the task. A position limit enters through Proposition 1 (q̇ ≤ k (q_max − q)), so a row is "
            "suppressed while its joint is still inside the box.", ""]
    return out


def _direction_section(found: dict) -> list[str]:
    out = ["## 3. The dual arm with r > n: the direction the weights read", "",
           "`reproducer_dual_arm()`: the paper's dual arm, the limits (48) on both arms and tool A inside a "
           "sphere (eq. (45)–(47) since r > n). The weights (43) read the sign of the WLN's *desired* virtual "
           "rate; for r > n the command realizes T_c T_c^# (…) instead, which can differ in sign.", ""]
    rows = [{"run": label, "r": v.get("r"), "n": v.get("n"), "status": v["status"],
             "smallest sphere margin [mm]": 1e3 * v["sphere_margin"] if "sphere_margin" in v else math.nan,
             "smallest box margin [rad]": v.get("box_margin", math.nan), "min σ_min": v.get("sigma_min", math.nan)}
            for label, v in found["runs"].items()]
    out += [_md(pd.DataFrame(rows)), ""]
    if "mismatch" in found:
        m, (t0, t1) = found["mismatch"], found["window"]
        out += [f"Old `vjwln`, from t = {t0:.3f} s to the sphere's first virtual crossing at t = {t1:.3f} s: "
                f"while the sphere row reads as free (w > 0.9), its desired and realized rates have opposite "
                f"signs at {m['fraction_opposite_while_free']:.0%} of the steps (medians {_g(m['median_desired'])} "
                f"desired, {_g(m['median_realized'])} realized, in the row's units per second). "
                f"Its median weight there is "
                f"{_g(found['sphere_weight'])} (smallest {_g(found['sphere_min_weight'])}), so W_p (46) gives it "
                f"{_g(found['wp'])}: the lowest priority in T_c^# exactly while its realized motion heads out. "
                + (f"Its margin goes negative at t = {found['margin_crossing']:.3f} s. "
                   if found.get("margin_crossing") is not None else "")
                + _kept_sentence(found["runs"]), ""]
    return out


def _kept_sentence(runs: dict) -> str:
    """Which of the runs kept the sphere, from their computed margins."""
    def kept(label: str) -> str:
        v = runs.get(label, {})
        if "sphere_margin" not in v:
            return f"{label}: no log ({v.get('status', 'not run')})"
        kept = v["sphere_margin"] >= -SUCCESS_TOLERANCE.of("task-space")
        return (f"{label} {'keeps' if kept else 'leaves'} the sphere "
                f"({1e3 * v['sphere_margin']:.3g} mm)")
    return ("With the realized direction (`realized_direction=True`: a row's weight is the smaller of those "
            "read from ν and from the rate the previous command realized), and with the sphere alone (r ≤ n: "
            "exact inverse, realized = desired): " + "; ".join(kept(k) for k in runs if k != "vjwln (old)") + ".")


def _figures_section(runs: dict[str, dict[str, rr.Run]], out: Path) -> list[str]:
    lines = ["## 4. Typical failures", "",
             "σ_min of J_v W⁻¹ J_vᵀ, the smallest weight and the worst margin over time, for the old `vjwln`, "
             "`vjwln` and `vjwln-robust` on the three reproducers of `redres_studies.robustness`.", ""]
    table = []
    for name, by_method in runs.items():
        _build, title = rr.REPRODUCERS[name]
        path = plot_reproducer(by_method, out / "figures" / f"robustness_{name}.png", title)
        lines += [f"![{title}](figures/{path.name})", ""]
        for method, r in by_method.items():
            c = r.classify()
            table.append({"reproducer": name, "method": method, "status": r.status,
                          "verdict": c.verdict if c else r.status, "ε": r.threshold,
                          "min σ_min": c.sigma_min if c else math.nan,
                          "max violation": c.max_violation if c else math.nan,
                          "crossed (34) or a margin while σ_min ≥ ε": bool(c and c.healthy_crossing),
                          "largest joint acceleration [rad/s²]": _largest(r)})
    return lines + [_md(pd.DataFrame(table)), ""]


def _largest(r: rr.Run) -> float:
    """The largest joint acceleration |q̈_j| the run commanded [rad/s²] (NaN without one)."""
    if r.log is None or not np.isfinite(r.log.ddq).any():
        return math.nan
    return float(np.nanmax(np.abs(r.log.ddq)))


def _fixes_section(campaigns: dict[str, pd.DataFrame]) -> list[str]:
    d = _defaults()
    costs = cost_table(campaigns)
    return [
        "## 5. The fixes and what they cost", "",
        f"1. **Step guard** (`vjwln(step_guard=True, step_fraction={d['step_fraction']:g})`, the default): the "
        "discrete form of (43). After the WLN solve, a row whose realized rate would use more than "
        "`step_fraction` of its room to the threshold it heads for within one step has its weight scaled by the "
        "ratio and the step is solved again (a few passes, then the rows still over their share are frozen, "
        "w = 0). A cheap gate skips it on ordinary steps; it acts only once |ν| has passed the bound of "
        "section 2.",
        "2. **Realized direction for r > n** (`vjwln(realized_direction=True)`, the default): a row's weight "
        "is the smaller of the weights read from the previous step's ν and from the rate the previous command "
        "realized (A q̈ + k). For r ≤ n the two agree.",
        f"3. **`vjwln-robust`** (`damping_ratio={d['ratio']:g}`): `vjwln` with the guard and the variable "
        "damping (13) whose threshold is scaled to the task, ε = λ_max² = `damping_ratio` · tr(J Jᵀ)/m (J at "
        f"the first step). While σ_min ≥ ε it is `vjwln`; below it ν stays bounded, so the command stays "
        "physical and the tracking gives way instead (section 4's last column). The threshold is unit-free. "
        f"The paper's `vjwln` keeps λ = ε = {d['damping']:g}, which only guards against round-off. With "
        f"`gated={d['gated']}` (the default) the damping acts only while `vjwln`'s undamped step would drive a "
        "row past the rate cap ρ (section 6).",
        "4. **Diagnostics**: a `SolverError` names the rows that bind (w < "
        f"{BINDING_WEIGHT:g}) and σ_min; the run log carries per-row `weights` (1 − w: suppression), "
        "`step_scale` (the guard's factor) and `guard_passes`; `vjwln-robust` adds `binding` and "
        "`task_residual`, which `redres_studies.robustness.task_events` groups into events.",
        "",
        "Per-step cost: the median over each campaign's runs of their median step time (campaign workers, "
        "loaded machine; the target on Table 4's scenario is measured by `redres bench`, see reports/bench.md).",
        "", _md(costs) if len(costs) else "(no timings in the campaigns)", "",
        "Tables 3–5 of the paper with the default `vjwln`: see reports/REPRODUCTION.md.", ""]


def _tracking_section(runs: pd.DataFrame, cost: dict | None) -> list[str]:
    d = _defaults()
    nu_cap = d["step_fraction"] * d["bound"]
    families = ", ".join(f"`{f}`" + (f" ({r})" if r else "") for f, r in (*rt.TRACKING_FAMILIES,
                                                                        *rt.KEEPING_FAMILIES))
    seeds = int(runs["seed"].nunique()) if len(runs) else 0
    out = ["## 6. The damping only where it is needed", "",
           f"Runs made in this process on the seeds 0–{seeds - 1} of {families} (rebuilt from family and "
           f"seed; `case1-fast`: `case1` with one turn in {FAST_DURATION[0]:g}–{FAST_DURATION[1]:g} s and a "
           f"radius of {FAST_RADIUS[0]:g}–{FAST_RADIUS[1]:g} m). Three variants: "
           "`vjwln`; `vjwln-robust, ungated` (`gated=False`: the damping (13) whenever σ_min < ε, the form of "
           "section 5 before this change); `vjwln-robust` (the default, gated). The step guard and the realized "
           "direction are the same in all three, so where `vjwln` keeps every constraint the only mechanism "
           "that can differ is the damping.", "",
           "Gating. Each solve of (40) first takes `vjwln`'s undamped step (λ = ε = "
           f"{d['damping']:g}). When σ_min ≥ ε, (13) gives λ = 0 too and the step stands. When σ_min < ε it "
           "stands while every realized rate |v̇_i| = |A_i q̈ + k_i| is at most ρ = γ πα/(2 dt) = "
           f"{nu_cap:.4g} (γ = {d['step_fraction']:g}: section 2's bound times the guard's share; at ρ one step "
           "moves a row by γ πα/2, more than its share of the room of any row within πα/2 of its threshold). "
           "Past ρ the undamped step is the runaway Remark 4 speaks of (ν grows like ‖b‖/σ_min, toward the "
           "commands of section 4), and the step is solved again with the damping (13); the damping then stays "
           f"engaged until σ_min ≥ ε or the undamped rates fall below {RELEASE_FRACTION:g} ρ (hysteresis). "
           "Keeping each row within one step stays the step guard's job, as in `vjwln`. So the damping equals "
           "(13) while the undamped rates run away and vanishes elsewhere; `gated=False` is the form before.",
           ""]
    if runs.empty:
        return out + ["(no runs)", ""]
    table = rt.tracking_table(runs)
    out += [f"IAE ratio = (IAE + {rt.IAE_FLOOR:g} m·s) / (`vjwln`'s IAE + {rt.IAE_FLOOR:g} m·s) over the seeds "
            "where `vjwln` kept every constraint (below the floor both track); targets: median ≤ "
            f"{rt.RATIO_TARGETS[0.5]:g}, 90th percentile ≤ {rt.RATIO_TARGETS[0.9]:g}. *seeds it damped*: of "
            "those seeds, how many had at least one damped step; *seeds the gating spared*: on how many "
            "the gating left the damping out on some step with σ_min < ε.", "",
            _md(table), ""]
    keep = rt.keeping_table(runs)
    out += ["Constraint-keeping of every run (kept: completed with every margin ≥ −its success tolerance; "
            "the rate over all seeds, whatever `vjwln` did), the share of the steps with λ > 0 (median over the "
            "runs; for `vjwln` the paper's round-off guard, σ_min < its ε) and the largest joint acceleration "
            "commanded (the cap ρ bounds the gated rates, not the accelerations, which the damping alone "
            "keeps lower):",
            "", _md(keep), ""]
    if cost is not None:
        verdict = "met" if cost["ratio"] <= rt.COST_TARGET else "NOT met"
        out += [f"Per-step cost on Table 4's scenario (`redres bench`'s replay timer, both in this process, "
                f"interleaved, the median of the repeats): `vjwln` {cost['vjwln']:.3g} µs, `vjwln-robust` "
                f"{cost['vjwln-robust']:.3g} µs, ratio {cost['ratio']:.3g} (target ≤ {rt.COST_TARGET:g}: "
                f"{verdict}).", ""]
    return out


# --- the report ----------------------------------------------------------------


def write_robustness_report(campaign_dirs, out, *, reruns: int = MAX_RERUNS, reproducers: bool = True,
                            tracking_seeds: int = TRACKING_SEEDS, progress=None) -> Path:
    """Write ``out/ROBUSTNESS.md`` and ``out/figures/robustness_*.png``.

    Parameters
    ----------
    campaign_dirs : campaign output directories (each with ``runs.parquet``);
        the first is the main one (its scenarios are rerun with the old ``vjwln``).
    out : the output directory (created when missing).
    reruns : at most this many scenarios of the main campaign are rerun (0: none).
    reproducers : run the three reproducers (sections 3 and 4).
    tracking_seeds : seeds per family of section 6 (0: the section and its step timing are left out).
    progress : callable(str) for progress messages, or None.

    Returns
    -------
    The path of ``ROBUSTNESS.md``.

    Raises
    ------
    InputError
        No campaign, a directory that is not a campaign, a negative ``reruns`` or ``tracking_seeds``.
    """
    dirs = [campaign_dirs] if isinstance(campaign_dirs, (str, Path)) else list(campaign_dirs)
    if not dirs:
        raise InputError("write_robustness_report needs at least one campaign directory")
    if isinstance(reruns, bool) or not isinstance(reruns, int) or reruns < 0:
        raise InputError(f"--reruns must be an integer ≥ 0, got {reruns!r}")
    if isinstance(tracking_seeds, bool) or not isinstance(tracking_seeds, int) or tracking_seeds < 0:
        raise InputError(f"--tracking-seeds must be an integer ≥ 0, got {tracking_seeds!r}")
    campaigns = {str(d): load_campaign(d) for d in dirs}
    out = Path(out)
    say = progress or (lambda _msg: None)
    main_label = str(dirs[0])
    sections = ["# Robustness of the proposed scheme off the paper's path", "",
                "Generated by `redres robustness` from the campaigns " + ", ".join(f"`{k}`" for k in campaigns)
                + " and from runs made while writing it; nothing here is typed by hand. Success = completed "
                f"with every margin ≥ −its success tolerance; success tolerance: {SUCCESS_TOLERANCE.describe()} "
                "(`redres.tolerance`, the campaigns' too); IAE in m·s.", ""]
    for d in dirs:  # a campaign still running has batches not yet in runs.parquet
        pending = len(list((Path(d) / "parts").glob("part-*.parquet")))
        if pending:
            sections += [f"Note: `{d}` holds {pending} batch files not yet folded into runs.parquet (a "
                         "campaign still running or interrupted): its counts below are partial.", ""]
    sections += _counts_section(campaigns)
    if reruns:
        say(f"rerunning up to {reruns} scenarios of {main_label} with the old vjwln...")
        sections += _rerun_section(main_label, campaigns[main_label], reruns)
    if reproducers:
        say("running the reproducers...")
        runs = rr.reproducer_runs()
        found = rr.dual_arm_direction(runs["dual_arm"]["vjwln (old)"], runs["dual_arm"]["vjwln"])
        sections += _direction_section(found)
        sections += _figures_section(runs, out)
    sections += _fixes_section(campaigns)
    if tracking_seeds:
        tracked = rt.tracking_runs(tracking_seeds, progress=say)
        sections += _tracking_section(tracked, rt.step_cost(progress=say))
    path = write_text(out / "ROBUSTNESS.md", "\n".join(sections))
    from ..freshness import write_stamp

    write_stamp(out, "robustness", [path, *sorted((out / "figures").glob("robustness_*"))])
    return path


# --- the command ---------------------------------------------------------------


def _handler(args: argparse.Namespace) -> int:
    for path in args.campaign:  # every argument checked before any work
        load_campaign(path)
    if args.reruns < 0:
        raise InputError(f"--reruns must be at least 0, got {args.reruns}")
    if args.tracking_seeds < 0:
        raise InputError(f"--tracking-seeds must be at least 0, got {args.tracking_seeds}")
    out = output_directory(args.out)
    path = write_robustness_report(args.campaign, out, reruns=args.reruns, tracking_seeds=args.tracking_seeds,
                                   progress=lambda msg: print(msg, file=sys.stderr, flush=True))
    print(f"wrote {path}", file=sys.stderr)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``redres robustness`` (the generated ROBUSTNESS.md from campaigns)."""
    p = subparsers.add_parser("robustness", help="write ROBUSTNESS.md: why vjwln leaves its limits, the fixes, "
                                                 "vjwln-robust against the issue's targets")
    p.add_argument("--campaign", nargs="+", default=list(DEFAULT_CAMPAIGNS), metavar="DIR",
                   help="campaign directories, the main one first (default: reports/campaign "
                        "reports/campaign-robust)")
    p.add_argument("--out", default="reports", help="output directory (default: reports/)")
    p.add_argument("--reruns", type=int, default=MAX_RERUNS,
                   help=f"scenarios of the main campaign rerun with the old vjwln (default {MAX_RERUNS})")
    p.add_argument("--tracking-seeds", type=int, default=TRACKING_SEEDS,
                   help=f"seeds per family of section 6, vjwln-robust's tracking against vjwln "
                        f"(default {TRACKING_SEEDS}; 0 leaves the section out)")
    p.set_defaults(func=_handler)
