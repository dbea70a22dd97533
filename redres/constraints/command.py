"""Limits on the command itself: joint acceleration, jerk and torque boxes.

These are not of the paper's form (34): they bound the decision variable q̈
of a step (n,) [rad/s²], not a function of the state, so they have no
virtual variable and no terms. A :class:`ConstraintSet` keeps them apart
(``command_blocks``) from the rows it stacks; each method that declares
their kinds translates them itself (:mod:`redres.command_bounds` holds the
shared translation: one box on q̈ plus the torque rows). Their kinds:

- ``JOINT_ACCELERATION``: ``|q̈_s| ≤ a_s`` [rad/s²];
- ``JOINT_JERK``: ``|q̈_k,s − q̈_k−1,s| ≤ j_s · dt`` between the commands of
  consecutive control periods [rad/s³] (none before the first command:
  the deployability measurement counts no jump from rest either);
- ``JOINT_TORQUE``: ``|M(q) q̈ + h(q, q̇)|_s ≤ τ_s`` [N·m], M the joint-space
  inertia (CRBA) and h the bias forces (Coriolis, centrifugal, gravity:
  RNEA at q̈ = 0) of the robot's URDF inertias, both from Pinocchio: rows
  linear in q̈ at each step (:meth:`JointTorqueLimits.rows`).

Each block promises ``index`` (size,) joint indices and raw symmetric
``bounds`` (−limit, limit). Whether a run kept them is the deployability
verdict's question (:mod:`redres.deployability`, on the logged commands),
so they have no margin on the state.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..kinematics import Robot
from .base import Constraint, ConstraintKind, ConstraintTerms, thresholds
from .joints import _check_joints, _joint_indices

__all__ = ["CommandConstraint", "JointAccelerationLimits", "JointJerkLimits", "JointTorqueLimits"]


class CommandConstraint(Constraint):
    """A symmetric per-joint limit on the command: ``size`` joints, ``bounds = (−limit, limit)``.

    Parameters
    ----------
    limit : scalar or (size,) > 0, the limit in the block's unit (inf: none for that joint).
    joints : indices or names of the limited joints (default: all, in order).
    name : the block's name (unique within a set).
    """

    family = "command"
    unit = ""

    def __init__(self, limit, *, joints=None, name: str):
        if not isinstance(name, str):
            raise InputError(f"a constraint name must be a string, got {name!r}")
        self.name = name
        self._joints = _check_joints(joints, name)
        values = np.atleast_1d(np.asarray(limit, dtype=float)) if _numeric(limit) else None
        if values is None or values.ndim != 1 or np.isnan(values).any() or not (values > 0).all():
            raise InputError(f"{name}: the limit must be a number > 0 or one per joint [{self.unit}], "
                             f"got {limit!r}")
        self._limit = values

    def bind(self, robot: Robot) -> None:
        """Resolve the joints against ``robot``; ``bounds`` becomes (−limit, limit) per limited joint."""
        super().bind(robot)
        self.index = _joint_indices(self._joints, robot.n, robot, self.name)
        self.size = self.index.size
        limit = self._limit if self._limit.size != 1 else np.full(self.size, self._limit[0])
        if limit.size != self.size:
            raise InputError(f"{self.name}: {limit.size} limits given for {self.size} joints")
        self.bounds = thresholds(-limit, limit, self.size, self.name)
        self.lower, self.upper = self.bounds
        self._joint_names = [robot.joint_names[i] for i in self.index]

    def limits(self, n: int) -> np.ndarray:
        """The limit per joint (n,), inf for the joints the block leaves free (after :meth:`bind`)."""
        out = np.full(n, np.inf)
        out[self.index] = self.bounds[1]
        return out

    def row_names(self) -> list[str]:
        """One name per limited joint, ``name[joint]``."""
        return [f"{self.name}[{j}]" for j in getattr(self, "_joint_names", range(self.size))]

    def evaluate(self, robot, q, dq, t) -> ConstraintTerms:
        """Refused: a limit on the command has no terms of the form (34)."""
        raise InputError(f"{self.name}: a limit on the command has no terms of the form (34); "
                         f"methods read it through redres.command_bounds")

    def margin(self, robot, q, dq, t) -> np.ndarray:
        """Refused: a limit on the command has no margin on the state."""
        raise InputError(f"{self.name}: a limit on the command has no margin on the state; "
                         f"the deployability ratios judge it")

    def describe(self) -> dict:
        """Name, type, kind, the limit per joint and its unit (plain data)."""
        return {"name": self.name, "type": type(self).__name__, "kind": str(self.kind),
                "limit": self.bounds[1].tolist(), "unit": self.unit}


def _numeric(value) -> bool:
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        return False
    return arr.dtype.kind in "iuf" and not isinstance(value, bool)


class JointAccelerationLimits(CommandConstraint):
    """``|q̈_j| ≤ a_j`` [rad/s²] on the command of every period."""

    kind = ConstraintKind.JOINT_ACCELERATION
    unit = "rad/s^2"

    def __init__(self, ddq_max, *, joints=None, name="acceleration"):
        super().__init__(ddq_max, joints=joints, name=name)


class JointJerkLimits(CommandConstraint):
    """``|q̈_k,j − q̈_k−1,j| / dt ≤ j_j`` [rad/s³] between consecutive commands."""

    kind = ConstraintKind.JOINT_JERK
    unit = "rad/s^3"

    def __init__(self, jerk_max, *, joints=None, name="jerk"):
        super().__init__(jerk_max, joints=joints, name=name)


class JointTorqueLimits(CommandConstraint):
    """``|τ_j| ≤ τ_max,j`` [N·m] with τ = M(q) q̈ + h(q, q̇), the robot's rigid-body dynamics.

    The robot must carry inertias (a URDF's; the paper's DH arms carry
    Baxter's, :mod:`redres.inertial`): :meth:`bind` refuses a model whose links are all massless.
    """

    kind = ConstraintKind.JOINT_TORQUE
    unit = "N.m"

    def __init__(self, tau_max, *, joints=None, name="torque"):
        super().__init__(tau_max, joints=joints, name=name)

    def bind(self, robot: Robot) -> None:
        """As every command limit; refuses a robot whose links are all massless."""
        super().bind(robot)
        if sum(inertia.mass for inertia in robot.model.inertias) <= 0.0:
            raise InputError(f"{self.name}: robot {robot.model.name!r} has no inertias; torque limits need "
                             f"the links' masses (load it from a URDF that has them)")
        self._data = robot.model.createData()
        self._zero = np.zeros(robot.n)

    def rows(self, robot: Robot, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(M_s (size, n), h_s (size,))`` at (q (nq,), q̇ (n,)): the torque is ``M_s q̈ + h_s``.

        M by Pinocchio's CRBA (upper triangle filled in), h = RNEA(q, q̇, 0).
        """
        model, data = robot.model, self._data
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.rnea(model, data, q, dq, self._zero)
        return M[self.index], h[self.index]
