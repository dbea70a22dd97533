"""The benchmark's scenarios (:data:`SCENARIOS`); see the package docstring for each series."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from redres.constraints import Constraint, JointAccelerationLimits, JointPositionLimits, PositionConstraint
from redres.errors import InputError
from redres.kinematics import Robot
from redres.robots import BAXTER_MOUNTS, PAPER_DH, build_dh_chain
from redres.study import ScenarioInstance
from redres.tasks import FramePositionTask
from redres.trajectories import QuinticCircle

from .. import paper
from ..paper.case3 import case_three

__all__ = ["BenchScenario", "SCENARIOS", "REFERENCE", "VARIANTS", "dh_chain", "coupling_matrix",
           "case_one_coupled", "case_one_acceleration", "TABLE4_ACC_LIMIT"]

REFERENCE = "pink"

#: Further rows: a registered resolver under other parameters (bench id → (name, parameters)).
VARIANTS = {"hqp-constraints-first": ("hqp", {"priority": "constraints-first"})}


def dh_chain(blocks: int) -> ScenarioInstance:
    """A 7·``blocks``-DOF chain of the Table-1 rows; position box (48) repeated."""
    import pinocchio as pin

    model = pin.Model()
    model.name = f"dh_chain_{7 * blocks}"
    build_dh_chain(model, PAPER_DH * blocks, BAXTER_MOUNTS["left"])
    robot = Robot(model)
    task = FramePositionTask(robot, "tool")
    q0 = np.tile(paper.Q0_CASE_I, blocks)
    trajectory = QuinticCircle.through(task.value(q0), 0.05, duration=paper.DURATION)
    constraints: list[Constraint] = [JointPositionLimits(np.tile(paper.Q_MIN, blocks), np.tile(paper.Q_MAX, blocks))]
    return ScenarioInstance(robot, task, trajectory, constraints, q0, dt=paper.DT)


def coupling_matrix(rows: int, n: int = 7) -> np.ndarray:
    """``rows`` (≤ n(n−1)) coupling rows e_i + e_j, e_i − e_j over the pairs i < j, shape (rows, n)."""
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            for sign in (1.0, -1.0):
                row = np.zeros(n)
                row[i], row[j] = 1.0, sign
                out.append(row)
    if rows > len(out):
        raise InputError(f"at most {len(out)} coupling rows exist for n = {n}, asked for {rows}")
    return np.array(out[:rows])


def case_one_coupled(extra_rows: int) -> ScenarioInstance:
    """Table 4's scenario plus ``extra_rows`` joint-coupling rows (bounds ±1 rad about the start)."""
    inst = paper.case_one(True)
    C = coupling_matrix(extra_rows)
    f0 = C @ inst.q0
    inst.constraints.append(
        PositionConstraint(lambda q: C @ q, f0 - 1.0, f0 + 1.0, size=extra_rows,
                           gradient=lambda q: C, name="coupling")
    )
    return inst


#: The acceleration limit of ``table4-acc`` [rad/s²]: SNS's default bound, about ten times Case I's peak q̈.
TABLE4_ACC_LIMIT = 10.0


def case_one_acceleration() -> ScenarioInstance:
    """Table 4's scenario plus a joint acceleration box |q̈| ≤ :data:`TABLE4_ACC_LIMIT` (a limit on the command)."""
    inst = paper.case_one(True)
    inst.constraints.append(JointAccelerationLimits(TABLE4_ACC_LIMIT))
    return inst


@dataclass(frozen=True)
class BenchScenario:
    """A scenario of the benchmark; ``series`` groups the plotted ones."""

    name: str
    description: str
    build: Callable[[], ScenarioInstance]
    series: tuple[str, ...] = ()


SCENARIOS: dict[str, BenchScenario] = {
    s.name: s
    for s in (
        BenchScenario("table3", "Case I, 7 DOF, position box (48), r = 7",
                      lambda: paper.case_one(False), ("constraints",)),
        BenchScenario("table4", "Case I, 7 DOF, position and velocity boxes (48)-(49), r = 14",
                      lambda: paper.case_one(True), ("constraints",)),
        BenchScenario("table4-acc", f"Table 4 plus a joint acceleration box |q̈| ≤ {TABLE4_ACC_LIMIT:g} rad/s² "
                      "(a limit on the command)", case_one_acceleration),
        BenchScenario("table5", "Case II, dual arm, 14 DOF, relative task, one sphere row, r = 1",
                      paper.case_two),
        BenchScenario("case3", "Case III, Case I with a ball: position box (48) and one distance row "
                      "(four link capsules against the ball, Proposition 1), r = 8", case_three),
        BenchScenario("dof-7", "Table-1 chain x1 (7 DOF), 0.05 m circle, position box, r = 7",
                      lambda: dh_chain(1), ("dof",)),
        BenchScenario("dof-14", "Table-1 chain x2 (14 DOF), 0.05 m circle, position box, r = 14",
                      lambda: dh_chain(2), ("dof",)),
        BenchScenario("dof-28", "Table-1 chain x4 (28 DOF), 0.05 m circle, position box, r = 28",
                      lambda: dh_chain(4), ("dof",)),
        BenchScenario("cons-28", "Case I, 7 DOF, boxes (48)-(49) + 14 joint-coupling rows, r = 28",
                      lambda: case_one_coupled(14), ("constraints",)),
        BenchScenario("cons-56", "Case I, 7 DOF, boxes (48)-(49) + 42 joint-coupling rows, r = 56",
                      lambda: case_one_coupled(42), ("constraints",)),
    )
}
