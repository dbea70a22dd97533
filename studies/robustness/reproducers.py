"""Three failing runs of the proposed scheme as scenario instances, for the robustness study.

- :func:`reproducer_case1`: a Case I run that loses Theorem 1's hypothesis;
- :func:`reproducer_discretization`: a crossing while σ_min stays healthy
  (a discrete-time effect, :func:`~.analysis.discrete_rate_bound`);
- :func:`reproducer_dual_arm`: the sphere of the dual arm left with r > n, the issue's second reproducer.
"""

from __future__ import annotations

import numpy as np

from redres.constraints import Constraint, JointPositionLimits, JointVelocityLimits, SphereConstraint
from redres.robots import paper_arm, paper_dual_arm
from redres.study import ScenarioInstance
from redres.tasks import FramePositionTask, RelativePositionTask
from redres.trajectories import QuinticCircle

from .. import paper

__all__ = ["reproducer_case1", "reproducer_discretization", "reproducer_dual_arm"]


def _circle_on_paper_arm(q0, radius, duration, turns, u, w, velocity_limits: bool) -> ScenarioInstance:
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    q0 = np.array(q0, dtype=float)
    u, w = _orthonormal(u, w)
    trajectory = QuinticCircle.through(task.value(q0), radius, duration=duration, turns=turns, axes=(u, w))
    constraints: list[Constraint] = [JointPositionLimits(paper.Q_MIN, paper.Q_MAX)]
    if velocity_limits:
        constraints.append(JointVelocityLimits(paper.DQ_MIN, paper.DQ_MAX))
    return ScenarioInstance(robot, task, trajectory, constraints, q0)


def _orthonormal(u, w) -> tuple[np.ndarray, np.ndarray]:
    """Axes given to 4 digits, made orthonormal again (Gram–Schmidt)."""
    u = np.array(u, dtype=float)
    u /= np.linalg.norm(u)
    w = np.array(w, dtype=float) - (np.dot(w, u)) * u
    return u, w / np.linalg.norm(w)


def reproducer_case1() -> ScenarioInstance:
    """A Case I run that loses Theorem 1's hypothesis (limits (48) only).

    From a seeded random draw of the case1 family (start, circle, plane given to 4
    digits here). With the paper's damping and no step guard, σ_min of
    J_v W⁻¹ J_vᵀ reaches 0 near t = 3.6 s and the run ends in a SolverError
    after the state has grown past 1e170.
    """
    return _circle_on_paper_arm([-0.7734, 0.3357, 0.0435, -0.7792, 0.8330, -0.7802, -2.4128], 0.2947, 9.323,
                                -1.0, [-0.5665, -0.4719, 0.6755], [-0.3686, -0.5880, -0.7199], False)


def reproducer_discretization() -> ScenarioInstance:
    """A Case I run with the velocity limits (49) that crosses while σ_min stays healthy.

    Without the step guard q̇1 and q̇3 leave their limits by 6.5e-4 rad/s while
    σ_min ≥ 2.4e-5, above the paper's threshold 1e-6: a crossing within one step
    (|ν| above :func:`discrete_rate_bound`), not a loss of rank.
    """
    return _circle_on_paper_arm([0.5495, -0.7468, 2.1557, 1.3623, 0.2383, 0.1637, -1.0004], 0.1068, 7.328,
                                -1.0, [-0.8419, 0.2163, 0.4945], [-0.5346, -0.4600, -0.7090], True)


def reproducer_dual_arm(*, sphere: bool = True, limits: bool = True) -> ScenarioInstance:
    """The issue's second reproducer: the paper's dual arm, limits (48) on both arms and/or
    tool A in a 0.0485 m sphere about its start, a 0.0977 m relative circle in 4.084 s."""
    robot = paper_dual_arm()
    task = RelativePositionTask(robot, "A_tool", "B_tool")
    q0 = np.array([0.1299, -1.045, -0.9276, 2.0955, 0.4686, 1.231, -0.3636,
                   0.0263, -0.7508, 1.2185, 2.0791, -0.7077, 0.922, 0.8197])
    u, w = _orthonormal([0.1931, -0.9522, -0.2368], [-0.3861, 0.1481, -0.9105])
    trajectory = QuinticCircle.through(task.value(q0), 0.0977, duration=4.084, axes=(u, w))
    constraints: list[Constraint] = []
    if limits:
        constraints.append(JointPositionLimits(np.tile(paper.Q_MIN, 2), np.tile(paper.Q_MAX, 2)))
    if sphere:
        constraints.append(SphereConstraint("A_tool", robot.forward_position(q0, "A_tool"), 0.0485,
                                            name="sphere[A_tool]"))
    return ScenarioInstance(robot, task, trajectory, constraints, q0)
