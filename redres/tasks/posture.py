"""A posture task: joint angles held near (or driven to) reference values, for lower priority levels.

``x = q_S`` (k,) [rad], the angles of the selected joints S, ``J = E_S`` (k, n)
the rows of the identity that select them, ``J̇q̇ = 0``; the error is
``q_S,d − q_S`` (the base class's). Typical use: the second level of a
:class:`~redres.tasks.TaskStack` below a pose, pulling the remaining degrees
of freedom toward a comfortable posture.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..kinematics import Robot
from .base import Task

__all__ = ["PostureTask"]


class PostureTask(Task):
    """Angles of some (default: all) joints of ``robot``, by joint name; m = number of joints selected.

    Raises
    ------
    InputError
        For a name that is not a joint of the robot (the valid ones are
        listed), a repeated or empty selection, or a joint whose
        configuration is not one angle (nq ≠ 1 or nv ≠ 1, e.g. continuous).
    """

    def __init__(self, robot: Robot, joints: Sequence[str] | None = None):
        super().__init__(robot)
        names = robot.joint_names
        chosen = list(names) if joints is None else joints
        if isinstance(chosen, str) or not isinstance(chosen, Sequence) or len(chosen) == 0:
            raise InputError(f"PostureTask: joints must be a non-empty list of joint names, got {joints!r}")
        if len(set(chosen)) != len(chosen):
            raise InputError(f"PostureTask: joint names repeated in {list(chosen)}")
        model = robot.model
        ids, cols = [], []
        for name in chosen:
            if not isinstance(name, str) or name not in names:
                raise InputError(f"PostureTask: {name!r} is not a joint of {robot.name!r}; expected one of {names}")
            jid = model.getJointId(name)
            joint = model.joints[jid]
            if joint.nq != 1 or joint.nv != 1:
                raise InputError(f"PostureTask: joint {name!r} has nq = {joint.nq}, nv = {joint.nv}; "
                                 "only one-angle joints (revolute, prismatic) can be held")
            ids.append(jid)
            cols.append(joint.idx_v)
        self.joints = list(chosen)
        self.dim = len(ids)
        self._ids = ids
        self._J = np.zeros((self.dim, robot.n))
        self._J[np.arange(self.dim), cols] = 1.0
        self._J.setflags(write=False)
        self._drift = np.zeros(self.dim)
        self._drift.setflags(write=False)
        self._x = np.zeros(self.dim)

    @property
    def row_kinds(self):
        """What each row measures (see :data:`~redres.tasks.ROW_KINDS`)."""
        return ("joint",) * self.dim

    def evaluate(self):
        """``(q_S (k,) [rad], E_S (k, n), 0 (k,))`` at the last ``robot.update``."""
        joints = self.robot.data.joints
        x = self._x
        for i, jid in enumerate(self._ids):
            x[i] = joints[jid].joint_q[0]
        return x, self._J, self._drift

    def describe(self) -> dict:
        """The base description plus the joint names."""
        return {**super().describe(), "joints": self.joints}
