"""Case III, ours (not the paper's): obstacles and collisions as constraints of the form (34).

Two studies on the paper's arms, with the paper's gains, step and circles,
and a distance constraint ``d(q) ≥ d_safe`` through Proposition 1
(:class:`redres.constraints.DistanceConstraint`; distances from coal):

- ``case3``: Case I (the +y arm draws its 0.3 m circle, joint limits (48))
  with a ball of radius :data:`BALL_RADIUS` standing where the arm's elbow
  passes under LN (LN's upper arm goes through it near t = 7.4 s); the four
  link capsules of the arm (radius :data:`~redres.collision.DH_LINK_RADIUS`)
  against the ball, the nearest pair as one row, ``d_safe`` = :data:`D_SAFE`.
- ``case3-dual``: Case II (the relative circle, tool A in its sphere) with
  the distance between arm A's and arm B's link capsules (16 candidate
  pairs, the nearest as one row) kept above :data:`ARM_D_SAFE`. Case II's
  motion keeps the arms' capsules 0.35–0.38 m apart; the clearance is chosen
  so that LN breaks it near the end and the constraint binds.

Every method runs with its defaults, as in Tables 3–5. The table has the
paper studies' columns plus ``min_distance`` [m] (the smallest distance of
any row over the run), ``min_distance_time`` [s] and ``min_distance_pair``
(the objects of that row then; every pair within ``TIE_DISTANCE`` = 1 µm of
it, by name, when active rows hold several at d_safe); the figure ``<study>_distance.png`` draws
each method's nearest distance over time against d_safe.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pinocchio as pin

from redres.collision import Obstacle, add_obstacles, capsule_geometry, link_pairs
from redres.constraints import DistanceConstraint
from redres.latex import latex_table
from redres.report import column_label, format_number, method_layout
from redres.study import MethodSpec, Scenario, ScenarioInstance, Study, StudyResult

from . import scenarios as paper

__all__ = ["STUDIES", "CASE_III", "CASE_III_DUAL", "case_three", "case_three_dual", "distance_columns",
           "write_distance_figure", "report_section", "case3_layout", "case3_latex", "BALL_CENTER",
           "BALL_RADIUS", "D_SAFE", "ARM_D_SAFE",
           "ACTIVATION", "TIE_DISTANCE", "tied_pairs"]

BALL_CENTER = (0.475, 0.41, 0.38)  # [m], world frame: on LN's elbow path near t = 7.4 s
BALL_RADIUS = 0.05  # [m]
D_SAFE = 0.03  # [m] link ↔ ball
ARM_D_SAFE = 0.36  # [m] arm A ↔ arm B
ACTIVATION = 0.25  # [m]: d_safe + 0.2 m/s over k = 1 1/s, with margin (see DistanceConstraint)


def case_three() -> ScenarioInstance:
    """Case I with the ball: joint limits (48) and the arm ↔ ball distance row."""
    inst = paper.case_one()
    geometry = add_obstacles(capsule_geometry(inst.robot), [Obstacle("ball", "sphere", (BALL_RADIUS,), BALL_CENTER)])
    distance = DistanceConstraint(geometry, link_pairs(geometry, "joint", ["ball"]), D_SAFE,
                                  activation=ACTIVATION, gain=1.0, name="distance[arm-ball]")
    inst.constraints.append(distance)
    return inst


def case_three_dual() -> ScenarioInstance:
    """Case II with the arm A ↔ arm B distance row beside tool A's sphere."""
    inst = paper.case_two()
    geometry = capsule_geometry(inst.robot)
    distance = DistanceConstraint(geometry, link_pairs(geometry, "A_", "B_"), ARM_D_SAFE,
                                  activation=ARM_D_SAFE + 0.2, gain=1.0, name="distance[A-B]")
    inst.constraints.append(distance)
    return inst


CASE_III = Scenario(
    "case-III-ball",
    "Case III (ours): Case I with a ball of radius 0.05 m on LN's elbow path, link capsules of radius "
    "0.06 m kept 0.03 m from it, joint position limits (48)",
    case_three,
    {**paper.CASE_I.settings, "ball_center": list(BALL_CENTER), "ball_radius": BALL_RADIUS, "d_safe": D_SAFE,
     "activation": ACTIVATION, "link_radius": 0.06},
)
CASE_III_DUAL = Scenario(
    "case-III-dual",
    "Case III dual (ours): Case II with arm A's and arm B's link capsules (radius 0.06 m) kept 0.36 m apart",
    case_three_dual,
    {**paper.CASE_II.settings, "d_safe": ARM_D_SAFE, "activation": ARM_D_SAFE + 0.2, "link_radius": 0.06},
)


def _methods() -> tuple[MethodSpec, ...]:
    return tuple(MethodSpec(method, resolver, params, label) for method, resolver, params, label in paper.METHODS)



STUDIES = {
    "case3": Study("case3", "Case III (ours, not in the paper): a ball on the elbow's path", CASE_III, _methods()),
    "case3-dual": Study("case3-dual", "Case III dual (ours, not in the paper): arm A and arm B kept apart",
                        CASE_III_DUAL, _methods()),
}


#: Pairs whose distances differ by less than this [m] are reported together as the nearest.
TIE_DISTANCE = 1e-6


def _distance_block(constraints) -> tuple[int, DistanceConstraint] | None:
    start = 0
    for block in constraints:
        if isinstance(block, DistanceConstraint):
            return start, block
        start += block.size
    return None


def _nearest(log, inst) -> tuple[float, float, str]:
    """(min distance [m], its time [s], its pair "a–b") of the first distance block over the run."""
    found = _distance_block(inst.constraints)
    assert found is not None  # the caller checked
    start, block = found
    margins = log.margins[:, start:start + block.size] + block.d_safe
    if not np.isfinite(margins).any():
        return np.nan, np.nan, ""
    k = int(np.nanargmin(np.where(np.isfinite(margins), margins, np.inf).min(axis=1)))
    robot = inst.robot
    block.bind(robot)
    q = log.q[k]
    robot.update(q, np.zeros(robot.n))
    block.evaluate(robot, q, np.zeros(robot.n), float(log.t[k]))
    # every candidate pair within TIE_DISTANCE of the nearest, by name: when two pairs are
    # (nearly) equally near, round-off between runs must not decide which one is named
    nearest = block.nearest  # evaluate() placed the objects at (q, t)
    d = np.array([pin.computeDistance(nearest.geometry, nearest.data, i).min_distance
                  for i in range(len(nearest.names))])
    return float(np.nanmin(margins[k])), float(log.t[k]), tied_pairs(nearest.names, d)


def tied_pairs(names, distances) -> str:
    """The label of the nearest pairs: every pair within :data:`TIE_DISTANCE` of the nearest, as
    "a–b" sorted by name and joined by ", " (the same label whatever order the pairs come in)."""
    d = np.asarray(distances, dtype=float)
    return ", ".join(sorted("–".join(names[i]) for i in np.flatnonzero(d <= d.min() + TIE_DISTANCE)))


def distance_columns(result: StudyResult) -> StudyResult:
    """``result`` with ``min_distance``, ``min_distance_time`` and ``min_distance_pair`` (Case III only).

    A study without a distance constraint is returned unchanged.
    """
    inst = result.study.scenario.build()
    if _distance_block(inst.constraints) is None:
        return result
    values: dict[str, list] = {"min_distance": [], "min_distance_time": [], "min_distance_pair": []}
    for method in result.table["method"]:
        log = result.logs.get(method)
        d, t, pair = _nearest(log, result.study.scenario.build()) if log is not None else (np.nan, np.nan, "")
        for key, value in zip(values, (d, t, pair), strict=True):
            values[key].append(value)
    table = result.table.copy()
    at = list(table.columns).index("max_violation") + 1
    for offset, (key, column) in enumerate(values.items()):
        table.insert(at + offset, key, column)
    result.table = table
    return result


def case3_layout(table: pd.DataFrame) -> pd.DataFrame:
    """Methods as columns; the rows of :func:`redres.report.method_layout` plus the nearest distance [m]."""
    shown = method_layout(table)
    shown.loc["Min. distance [m]"] = [format_number(rec["min_distance"]) if rec["status"] == "completed" else "—"
                                      for rec in table.to_dict("records")]
    return shown


def case3_latex(result: StudyResult) -> dict[str, str]:
    """``""``: one column (IAE, verdict, nearest distance), methods as rows; ``"-full"``: a ``table*``
    with the maximum violation too. The cells are the Markdown table's."""
    shown = case3_layout(result.table).T
    shown.index = [column_label(rec) for rec in result.table.to_dict("records")]
    d_safe = result.study.scenario.settings["d_safe"]
    notes = [f"Ours, not in the paper. Min. distance: the smallest distance of the constrained shapes over the "
             f"run, in m (d_safe = {d_safe} m; negative: they overlap)."]
    full = notes + ["Max. violation: the largest excess over a limit, in its units (rad or m)."]
    name, title = result.study.name, result.study.title
    return {
        "": latex_table(shown.drop(columns="Max. violation"), caption=title, label=f"tab:{name}", stub="Method",
                        notes=notes, legend={"—": "no value"}),
        "-full": latex_table(shown, caption=f"{title}, with the violations", label=f"tab:{name}-full", wide=True,
                             stub="Method", notes=full, legend={"—": "no value"}),
    }


def write_distance_figure(result: StudyResult, out: Path) -> Path | None:
    """``figures/<study>_distance.png``: each method's nearest distance [m] over time, and d_safe."""
    inst = result.study.scenario.build()
    found = _distance_block(inst.constraints)
    if found is None:
        return None
    start, block = found
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for method, log in result.logs.items():
        d = log.margins[:, start:start + block.size].min(axis=1) + block.d_safe
        ax.plot(log.t, d, label=result.study.method(method).label or method, lw=1.2)
    ax.axhline(block.d_safe, color="k", ls="--", lw=1, label=f"d_safe = {block.d_safe:g} m")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("nearest distance [m]")
    ax.set_title(f"{result.study.title}: nearest distance")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    path = Path(out) / "figures" / f"{result.study.name}_distance.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _verdicts(table: pd.DataFrame) -> list[str]:
    lines = []
    for rec in table.to_dict("records"):
        label = f"{rec['label']} (`{rec['method']}`)"
        if rec["status"] != "completed":
            message = str(rec.get("error", ""))
            reason = message.split(": ", 1)[-1].split(". ", 1)[0].rstrip(".")  # without the error class
            lines.append(f"- {label}: {rec['status']}: {reason}.")
            continue
        broken = str(rec.get("violated") or "a constraint").replace(" ", ", ")
        kept = "keeps every constraint" if rec["satisfied"] else f"breaks {broken}"
        lines.append(f"- {label}: {kept}; nearest distance {rec['min_distance']:.3g} m at "
                     f"t = {rec['min_distance_time']:.2f} s ({rec['min_distance_pair']}), IAE {rec['iae']:.3g} m·s.")
    return lines


def report_section(results: list[StudyResult]) -> list[str]:
    """The reproduction report's section on the Case III studies that ran (Markdown lines)."""
    ours = [r for r in results if r.study.name in STUDIES and "min_distance" in r.table]
    if not ours:
        return []
    lines = ["## Case III (ours, not in the paper): obstacles and collisions", "",
             "Distances between collision shapes (capsules about the links, a ball) come from coal through "
             "Pinocchio, each candidate pair's gradient from its witness points and normal, and the nearest "
             "pair is one row `d − d_safe ≥ 0` of (34) through Proposition 1 (k = 1); pairs farther than the "
             "activation distance are not rows. Every method translates the row by its kind (a position-type "
             "f(q)): `vjwln` and `hqp` as a row of (34), GWLN as a virtual joint (it needs r ≤ n), GPM as a "
             "repulsive index (no guarantee), Pink as its own discrete barrier on the linearized distance (a "
             "curved f can then be exceeded by a second-order amount in the step); SNS is joint-space by design. "
             "The set-up is in `redres_studies.paper.case3`; the paper has no such case, so there is nothing to "
             "compare with.", ""]
    for res in ours:
        settings = res.study.scenario.settings
        lines += [f"### {res.study.title}", "", res.study.scenario.description + f" (d_safe = {settings['d_safe']} m).",
                  "", *_verdicts(res.table), "",
                  f"Table: `{res.study.name}.csv` / `.md`; figure: `figures/{res.study.name}_distance.png` "
                  "(each method's nearest distance against d_safe).", ""]
    return lines
