"""The paper's scenarios (Case I and Case II) and its Tables 3–5 as studies.

Parameters are the paper's (Section 4): dt = 1 ms, 10 s, K_P = 15 I,
K_D = 7 I, α = 0.1, λ = 1e-6, K_GPM = 10 I, ρ² = 0.01, the limits (48) and
(49), the sphere of radius 0.05 m about tool A's initial position. Every
method runs with its defaults, which are these values; nothing is tuned per
table. The paper's values are kept here only to be printed beside ours:
each method spec carries them as its ``reference`` (the columns
``paper_iae`` and ``paper_satisfied`` of the tables), and
:func:`paper_layout` prints them beside ours.

Set-up facts the paper leaves implicit (checked numerically against its
Table 2 and its reported verdicts):

- Table 1's arm is a Baxter arm (standard DH); each base sits on a Baxter
  mount (see :data:`redres.kinematics.BAXTER_MOUNTS`). Case I uses the +y
  arm; in Case II arm A is the +y arm and arm B the −y arm.
- Every circle starts at the forward kinematics of Table 2's joint vector
  (zero initial error; Table 2's rounded poses are off by up to 5 mm), at
  the circle's point at angle π/2 from its centre, and runs
  counter-clockwise seen from +z with quintic timing over 10 s (zero
  velocity and acceleration at both ends). With this direction the plain
  pseudoinverse exceeds exactly the limits of q4, q5 and q6, as the paper
  reports for LN.
- Case II's task is tool B's position relative to tool A expressed in tool
  A's frame, ``R_Aᵀ (p_B − p_A)`` (Table 2's relative row ``[0, −0.5, 0]``
  holds in that frame, not in the world frame); its circle lies in that
  frame's x–y plane. Only positions are controlled (m = 3) in both cases.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from redres.columns import heading
from redres.constraints import Constraint, JointPositionLimits, JointVelocityLimits, SphereConstraint
from redres.latex import latex_table, split_table_title
from redres.report import column_label, format_number, verdict_mark
from redres.robots import paper_arm, paper_dual_arm
from redres.study import MethodSpec, Scenario, ScenarioInstance, Study, StudyResult
from redres.tasks import FramePositionTask, RelativePositionTask
from redres.trajectories import QuinticCircle

__all__ = [
    "STUDIES", "PAPER", "SETUP_NOTES", "CASE_I", "CASE_I_VELOCITY", "CASE_II", "case_one", "case_two",
    "paper_layout", "paper_latex", "METHODS", "campaign_methods",
    "Q0_CASE_I", "Q0_CASE_II_A", "Q0_CASE_II_B", "Q_MIN", "Q_MAX", "DQ_MIN", "DQ_MAX",
    "DURATION", "DT", "CIRCLE_RADIUS_I", "CIRCLE_RADIUS_II", "SPHERE_RADIUS",
]

# Table 2 initial joint vectors [rad]
Q0_CASE_I = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])
Q0_CASE_II_A = np.array([0.03, -1.01, -1.12, 1.91, 0.62, 1.03, -0.59])
Q0_CASE_II_B = np.array([0.01, -0.98, 1.12, 1.89, -0.62, 1.02, 0.59])

# (48) joint position limits [rad] and (49) joint velocity limits [rad/s]
Q_MIN = np.array([-2.50, -1.70, -3.05, -1.57, -1.57, -1.05, -3.05])
Q_MAX = np.array([2.50, 1.70, 3.05, 2.61, 1.57, 3.05, 3.05])
DQ_MIN = np.array([-0.5, -0.3, -1.0, -1.0, -1.0, -1.0, -1.0])
DQ_MAX = np.array([1.0, 1.0, 0.5, 1.0, 1.0, 1.0, 1.0])

DURATION = 10.0  # [s]
DT = 1e-3  # [s]
CIRCLE_RADIUS_I = 0.3  # [m]
CIRCLE_RADIUS_II = 0.1  # [m]
SPHERE_RADIUS = 0.05  # [m]


def case_one(with_velocity_limits: bool = False) -> ScenarioInstance:
    """Case I: the +y arm draws a 0.3 m circle in a horizontal plane (see the module docstring)."""
    robot = paper_arm("left")
    task = FramePositionTask(robot, "tool")
    trajectory = QuinticCircle.through(task.value(Q0_CASE_I), CIRCLE_RADIUS_I, duration=DURATION)
    constraints: list[Constraint] = [JointPositionLimits(Q_MIN, Q_MAX, gain=1.0)]
    if with_velocity_limits:
        constraints.append(JointVelocityLimits(DQ_MIN, DQ_MAX))
    return ScenarioInstance(robot, task, trajectory, constraints, Q0_CASE_I.copy(), dt=DT)


def case_two() -> ScenarioInstance:
    """Case II: B's tool draws a 0.1 m circle relative to A's tool, in A's frame,
    while A's tool stays in a 0.05 m sphere about its initial position."""
    robot = paper_dual_arm()
    task = RelativePositionTask(robot, "A_tool", "B_tool")
    q0 = np.concatenate((Q0_CASE_II_A, Q0_CASE_II_B))
    trajectory = QuinticCircle.through(task.value(q0), CIRCLE_RADIUS_II, duration=DURATION)
    centre = robot.forward_position(q0, "A_tool")
    constraints: list[Constraint] = [SphereConstraint("A_tool", centre, SPHERE_RADIUS, gain=1.0, name="sphere[A_tool]")]
    return ScenarioInstance(robot, task, trajectory, constraints, q0, dt=DT)


CASE_I = Scenario(
    "case-I-position",
    "Case I, single 7-DOF arm, circle of radius 0.3 m in 10 s, joint position limits (48)",
    lambda: case_one(False),
    {"q0": Q0_CASE_I.tolist(), "q_min": Q_MIN.tolist(), "q_max": Q_MAX.tolist(),
     "radius": CIRCLE_RADIUS_I, "duration": DURATION, "dt": DT},
)
CASE_I_VELOCITY = Scenario(
    "case-I-position-velocity",
    "Case I with the joint velocity limits (49) added: r = 14 > n = 7",
    lambda: case_one(True),
    {**CASE_I.settings, "dq_min": DQ_MIN.tolist(), "dq_max": DQ_MAX.tolist()},
)
CASE_II = Scenario(
    "case-II-sphere",
    "Case II, dual arm (14 DOF), relative circle of radius 0.1 m in tool A's frame, "
    "tool A inside a sphere of radius 0.05 m",
    case_two,
    {"q0_A": Q0_CASE_II_A.tolist(), "q0_B": Q0_CASE_II_B.tolist(), "radius": CIRCLE_RADIUS_II,
     "sphere_radius": SPHERE_RADIUS, "duration": DURATION, "dt": DT},
)

# The paper's Tables 3–5: (IAE [m·s], printed there as m; constraints satisfied) per column.
PAPER = {
    "table3": {"ln": (0.0017, False), "vjwln": (0.0022, True), "gpm": (0.0026, True),
               "hqp-task-first": (0.0015, True), "hqp-constraints-first": (0.0016, True)},
    "table4": {"ln": (0.0017, False), "vjwln": (0.0019, True), "gpm": (0.0022, False),
               "hqp-task-first": (0.0014, False), "hqp-constraints-first": (7.46, True)},
    "table5": {"ln": (0.048, False), "vjwln": (0.0068, True),
               "hqp-task-first": (0.397, False), "hqp-constraints-first": (0.389, True)},
}

# (row id, registry name, parameters, the paper's column label)
_METHODS: tuple[tuple[str, str, dict[str, Any], str], ...] = (
    ("ln", "ln", {}, "LN"),
    ("vjwln", "vjwln", {}, "Proposed"),
    ("gpm", "gpm", {}, "GPM"),
    ("hqp-task-first", "hqp", {"priority": "task-first"}, "[23]†"),
    ("hqp-constraints-first", "hqp", {"priority": "constraints-first"}, "[23]‡"),
    ("sns", "sns", {}, "SNS"),
    ("gwln", "gwln", {}, "GWLN"),
    ("dls", "dls", {}, "DLS"),
    ("pink", "pink", {}, "Pink"),
    ("pink-quadprog", "pink", {"solver": "quadprog"}, "Pink (quadprog)"),
)


#: The methods of every paper study (and of the Case III studies of :mod:`.case3`).
METHODS = _METHODS

#: Set-up notes of this study's method columns (why a column exists or is set
#: up so); what a method does is told by its resolver class.
SETUP_NOTES = {
    "hqp-task-first": "The task level is above the constraint level ([23]†); every level carries the "
                      "regularization ρ²‖q̈‖², so the constraints are met only where the task leaves room.",
    "hqp-constraints-first": "The constraint level is first ([23]‡): the one-step discretization of (34) "
                             "is kept whenever it is feasible, and the task gets what is left.",
    "pink-quadprog": "Pink's QP variable is the displacement over one step, so ProxQP's default "
                     "tolerance becomes about 1e-2 rad/s on the joint velocities; quadprog, an "
                     "active-set back-end, meets the limits exactly.",
}


def _methods(table: str, skip: tuple[str, ...] = ()) -> tuple[MethodSpec, ...]:
    specs = []
    for method, resolver, params, label in _METHODS:
        if method in skip:
            continue
        iae, ok = PAPER[table].get(method, (None, None))
        specs.append(MethodSpec(method, resolver, params, label,
                                reference={"paper_iae": iae, "paper_satisfied": ok}))
    return tuple(specs)


STUDIES = {
    "table3": Study("table3", "Table 3. Case I, constraint (48): methods comparison", CASE_I,
                    _methods("table3")),
    "table4": Study("table4", "Table 4. Case I, constraints (48) and (49): methods comparison",
                    CASE_I_VELOCITY, _methods("table4")),
    # The paper has no GPM column in Table 5 (eq. 10 is a joint-limit index).
    "table5": Study("table5", "Table 5. Case II: methods comparison", CASE_II,
                    _methods("table5", skip=("gpm",))),
}


def campaign_methods() -> list[MethodSpec]:
    """The methods of the paper's studies, once each, without their paper references.

    Registered as the ``paper`` entry point of ``redres.methods``: the method
    ids a campaign knows (``ln``, ``vjwln``, ``hqp-task-first``, ...).
    """
    out: dict[str, MethodSpec] = {}
    for study in STUDIES.values():
        for spec in study.methods:
            out.setdefault(spec.method, MethodSpec(spec.method, spec.resolver, dict(spec.params), spec.label))
    return list(out.values())


def _paper_number(value: object) -> str:
    """The paper's value as the paper prints it."""
    if not isinstance(value, (int, float)) or not np.isfinite(value):
        return "—"
    return f"{value:g}"


def paper_layout(table: pd.DataFrame) -> pd.DataFrame:
    """Methods as columns; the IAE and constraint rows, ours beside the paper's.

    Parameters
    ----------
    table : a study's results table with the reference columns ``paper_iae``
        and ``paper_satisfied`` (missing or empty: the paper's rows are left out).

    Returns
    -------
    A DataFrame of display strings, for :func:`redres.report.write_study`.
    """
    paper_cols = [c for c in ("paper_iae", "paper_satisfied") if c in table.columns]
    with_paper = any(table[c].notna().any() for c in paper_cols)
    body = {}
    for rec in table.to_dict("records"):
        ok = rec["status"] == "completed"
        cells = {
            f"{heading('iae')}, ours": format_number(rec["iae"]) if ok else rec["status"],
            f"{heading('iae')}, paper": _paper_number(rec.get("paper_iae")),
            "Constraints, ours": verdict_mark(rec["satisfied"]) if ok else rec["status"],
            "Constraints, paper": verdict_mark(rec.get("paper_satisfied")),
            "Max. violation, ours": format_number(rec["max_violation"]) if ok else "—",
        }
        if not with_paper:
            cells = {k: v for k, v in cells.items() if not k.endswith("paper")}
        body[column_label(rec)] = cells
    return pd.DataFrame(body)


PAPER_ROWS_NOTE = ("“paper”: the values printed in {where}; “ours”: recomputed by redres on the "
                   "same set-up (redres reproduce).")
HQP_NOTE = ("[23]†, [23]‡: the hierarchical QP of [23] (Kanoun et al.) with the task, resp. the "
            "constraints, at the top level.")
VIOLATION_NOTE = "Max. violation: the largest excess over a limit, in its units (rad, rad/s or m)."


def _grouped(shown: pd.DataFrame) -> pd.DataFrame:
    """Row labels "IAE [m·s], ours" → the two levels ("IAE [m·s]", "ours")."""
    return shown.set_axis(pd.MultiIndex.from_tuples([tuple(r.split(", ", 1)) for r in shown.index]))


def paper_latex(result: StudyResult) -> dict[str, str]:
    """The LaTeX tables of a paper study, for :func:`redres.report.write_study`.

    ``""`` (``<study>.tex``): the paper's columns (the methods with a
    reference value; every method if none has one) as columns, ours beside
    the paper's, in a one-column ``table`` (252 pt). ``"-full"``
    (``<study>-full.tex``): every method as a row, in a ``table*`` across
    the page (516 pt). The cells are :func:`paper_layout`'s, so the digits
    are the Markdown table's.
    """
    table, name = result.table, result.study.name
    number, caption = split_table_title(result.study.title)
    columns = [c for c in ("paper_iae", "paper_satisfied") if c in table]
    in_paper = table[columns].notna().any(axis=1) if columns else pd.Series(False, index=table.index)
    own = table[in_paper] if in_paper.any() else table
    where = f"the paper's {number}" if number else "the paper"
    legend = {"—": "no value (not in the paper)"}

    def notes(rows: pd.DataFrame) -> list[str]:
        out = [PAPER_ROWS_NOTE.format(where=where)] if in_paper.loc[rows.index].any() else []
        if {column_label(rec) for rec in rows.to_dict("records")} & {"[23]†", "[23]‡"}:
            out.append(HQP_NOTE)
        return out + [VIOLATION_NOTE]

    return {
        "": latex_table(_grouped(paper_layout(own)), caption=caption, label=f"tab:{name}",
                        notes=notes(own), legend=legend),
        "-full": latex_table(_grouped(paper_layout(table)).T, caption=f"{caption}, every method",
                             label=f"tab:{name}-full", wide=True, stub="Method", notes=notes(table),
                             legend=legend),
    }
