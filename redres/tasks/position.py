"""Position tasks: a frame's world position and one frame's position relative to another.

Both are vector-valued: their error is ``x_d − x`` (the base class's) in metres.
"""

from __future__ import annotations

import numpy as np
from pinocchio import LOCAL_WORLD_ALIGNED, WORLD, getFrameClassicalAcceleration, getFrameJacobian

from ..kinematics import Robot
from .base import Task, _frame_name

__all__ = ["FramePositionTask", "RelativePositionTask"]


class FramePositionTask(Task):
    """World position of a frame: ``x = p(q)`` (m = 3), ``J`` its linear Jacobian."""

    dim = 3

    def __init__(self, robot: Robot, frame: str):
        super().__init__(robot)
        self.frame = _frame_name(frame, "FramePositionTask: frame")
        self.frame_id = robot.frame_id(frame)

    def evaluate(self):
        """``(p (3,) [m], J_p (3, n), J̇_p q̇ (3,) [m/s²])`` of the frame, world-aligned."""
        robot, fid = self.robot, self.frame_id
        model, data = robot.model, robot.data  # Robot.frame_jacobian / frame_drift / frame_position, inlined
        J = getFrameJacobian(model, data, fid, LOCAL_WORLD_ALIGNED)[:3]
        drift = getFrameClassicalAcceleration(model, data, fid, LOCAL_WORLD_ALIGNED).linear
        return data.oMf[fid].translation, J, drift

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

    Evaluated with few numpy calls: with the world (spatial) Jacobians
    ``ΔJ = ⁰J_B − ⁰J_A`` (6, n), whose linear rows are velocities of the points
    at the world origin, the same J is ``C ΔJ`` with ``C = R_Aᵀ [I, −S(p_B)]``
    (3, 6), the top rows of the inverse action matrix of the placement
    (R_A, p_B): the relative velocity of B's origin seen from A, in A's axes.
    The drift is 3-vector arithmetic on floats.
    """

    dim = 3

    def __init__(self, robot: Robot, frame_a: str, frame_b: str):
        super().__init__(robot)
        self.frame_a = _frame_name(frame_a, "RelativePositionTask: frame_a")
        self.frame_b = _frame_name(frame_b, "RelativePositionTask: frame_b")
        self.id_a = robot.frame_id(frame_a)
        self.id_b = robot.frame_id(frame_b)

    def evaluate(self):
        """``(x (3,) [m], J (3, n), J̇q̇ (3,) [m/s²])`` of B relative to A, in A's frame."""
        robot = self.robot
        model, data, ia, ib = robot.model, robot.data, self.id_a, self.id_b
        oMf = data.oMf
        placement_a, p_b = oMf[ia], oMf[ib].translation
        R = placement_a.rotation
        d = p_b - placement_a.translation
        x = R.T.dot(d)  # numpy's rounding, as before: the trajectories built from value() stay bitwise the same
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
        d0, d1, d2 = d.tolist()
        at_b = placement_a.copy()  # (R_A, p_B)
        at_b.translation = p_b
        C = at_b.toActionMatrixInverse()[:3]  # R_Aᵀ [I, −S(p_B)]
        J = C.dot(getFrameJacobian(model, data, ib, WORLD) - getFrameJacobian(model, data, ia, WORLD))
        (va0, va1, va2, w0, w1, w2), (aa0, aa1, aa2, al0, al1, al2) = robot.frame_motion(ia)
        (vb0, vb1, vb2, _, _, _), (ab0, ab1, ab2, _, _, _) = robot.frame_motion(ib)
        # g = d̈₀ + d × α₀ − ω × (2ḋ − ω × d) (world), then drift = R_Aᵀ g
        e0, e1, e2 = w1 * d2 - w2 * d1, w2 * d0 - w0 * d2, w0 * d1 - w1 * d0  # ω × d
        h0, h1, h2 = 2.0 * (vb0 - va0) - e0, 2.0 * (vb1 - va1) - e1, 2.0 * (vb2 - va2) - e2
        g0 = ab0 - aa0 + (d1 * al2 - d2 * al1) - (w1 * h2 - w2 * h1)
        g1 = ab1 - aa1 + (d2 * al0 - d0 * al2) - (w2 * h0 - w0 * h2)
        g2 = ab2 - aa2 + (d0 * al1 - d1 * al0) - (w0 * h1 - w1 * h0)
        drift = np.array((r00 * g0 + r10 * g1 + r20 * g2, r01 * g0 + r11 * g1 + r21 * g2,
                          r02 * g0 + r12 * g1 + r22 * g2))
        return x, J, drift

    def describe(self) -> dict:
        """The base description plus the two frame names."""
        return {**super().describe(), "frame_a": self.frame_a, "frame_b": self.frame_b}
