"""Position tasks: a frame's world position and one frame's position relative to another.

Both are vector-valued: their error is ``x_d − x`` (the base class's) in metres.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..kinematics import Robot
from ..numerics.frame_maps import FrameViews, frame_views, point_jacobian_into, relative_position_into
from .base import Task, _frame_name, moved_frame

__all__ = ["FramePositionTask", "RelativePositionTask"]


class FramePositionTask(Task):
    """World position of a frame: ``x = p(q)`` (m = 3), ``J`` its linear Jacobian."""

    dim = 3

    def __init__(self, robot: Robot, frame: str):
        super().__init__(robot)
        self.frame = _frame_name(frame, "FramePositionTask: frame")
        self.frame_id = moved_frame(robot, frame, "FramePositionTask")
        self._J = np.zeros((3, robot.n))
        self._views: FrameViews | None = None

    def evaluate(self):
        """``(p (3,) [m], J_p (3, n), J̇_p q̇ (3,) [m/s²])`` of the frame, world-aligned.

        p is a live view of Pinocchio's placement of the frame, J_p the
        frame's linear Jacobian from the joints' world Jacobians
        (:func:`~redres.numerics.frame_maps.point_jacobian_into`: column j is
        ``⁰J_lin,j + ⁰J_ang,j × p`` on the frame's support), J̇_p q̇ Pinocchio's
        classical acceleration at q̈ = 0 (:meth:`Robot.frame_acceleration`). The
        arrays are overwritten by the next update and evaluate.
        """
        robot = self.robot
        views = self._views
        if views is None or views.data is not robot.data:
            views = self._views = frame_views(robot, self.frame_id)
        p = views.position
        point_jacobian_into(p, views.jacobians, views.support, self._J)
        return p, self._J, robot.frame_acceleration(self.frame_id)[:3]

    def describe(self) -> dict:
        """The base description plus the frame name."""
        return {**super().describe(), "frame": self.frame}


class RelativePositionTask(Task):
    """Position of frame B relative to frame A, expressed in A: ``p = R_Aᵀ (p_B − p_A)``.

    Expressed in A's frame, as the paper's Case II needs (its relative start
    ``[0, −0.5, 0]`` holds in A's frame, not in the world frame). With
    ``d = p_B − p_A`` and ω_A the angular velocity of A:

    - ``J = R_Aᵀ (J_pB − J_pA + S(d) J_ωA)``
    - ``J̇q̇ = R_Aᵀ (d̈₀ − α₀ × d − 2 ω × ḋ + ω × (ω × d))`` with the drift
      accelerations ``d̈₀ = a_B − a_A`` and ``α₀`` of A at q̈ = 0.

    For the dual arm (A's joints first) the columns of ``J`` are
    ``R_Aᵀ[−J_pA + S(d) J_ωA, J_pB]``.

    x, J and J̇q̇ come from one compiled kernel (:func:`redres.numerics.frame_maps.relative_position_into`)
    on live views of Pinocchio's data, into buffers the task owns: with the world (spatial) Jacobians
    ``⁰J`` of the joints, column j of J is ``(s_Bj − s_Aj) R_Aᵀ (⁰J_lin,j +
    ⁰J_ang,j × p_B)`` (s the frames' supports): the relative velocity of B's
    origin seen from A, in A's axes; the velocities in the drift come from
    ``⁰J q̇``, the accelerations a_A, α₀, a_B from Pinocchio.
    """

    dim = 3

    def __init__(self, robot: Robot, frame_a: str, frame_b: str):
        super().__init__(robot)
        self.frame_a = _frame_name(frame_a, "RelativePositionTask: frame_a")
        self.frame_b = _frame_name(frame_b, "RelativePositionTask: frame_b")
        self.id_a = robot.frame_id(frame_a)
        self.id_b = robot.frame_id(frame_b)
        joints = robot.model.frames[self.id_a].parentJoint, robot.model.frames[self.id_b].parentJoint
        if joints[0] == joints[1]:
            raise InputError(f"RelativePositionTask: frames {frame_a!r} and {frame_b!r} are on the same "
                             f"{'world' if joints[0] == 0 else 'link'}: no joint moves one relative to the other, "
                             "so their relative position cannot be tracked; expected frames on different links")
        self._x, self._J, self._drift = np.zeros(3), np.zeros((3, robot.n)), np.zeros(3)
        self._views: tuple[FrameViews, FrameViews] | None = None

    def _bind(self) -> tuple[FrameViews, FrameViews]:
        """The frames' views into the robot's current Pinocchio data (once, and again if it is replaced)."""
        self._views = (frame_views(self.robot, self.id_a), frame_views(self.robot, self.id_b))
        return self._views

    def evaluate(self):
        """``(x (3,) [m], J (3, n), J̇q̇ (3,) [m/s²])`` of B relative to A, in A's frame."""
        robot = self.robot
        views = self._views
        if views is None or views[0].data is not robot.data:
            views = self._bind()
        a, b = views
        relative_position_into(a.rotation, a.position, b.position, a.jacobians, a.support, b.support, robot.dq,
                               robot.frame_acceleration(self.id_a), robot.frame_acceleration(self.id_b),
                               self._x, self._J, self._drift)
        return self._x, self._J, self._drift

    def describe(self) -> dict:
        """The base description plus the two frame names."""
        return {**super().describe(), "frame_a": self.frame_a, "frame_b": self.frame_b}
