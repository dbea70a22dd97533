"""Position maps of frames on live views of Pinocchio's data, with compiled kernels.

For the task maps and constraints that run every control step on frame
origins (:class:`~redres.tasks.FramePositionTask`, :class:`~redres.tasks.RelativePositionTask`,
:class:`~redres.constraints.SphereConstraint`). After
:meth:`Robot.update <redres.kinematics.Robot.update>`, Pinocchio's data holds
the frames' placements ``oMf`` and the joint Jacobians in the world frame
``data.J`` (6, n); the arrays of :class:`FrameViews` are numpy views of that
memory, made once, so a step reads them without a call into Pinocchio. From
``⁰J`` (each joint's motion as a spatial velocity at the world origin, in
world axes) and the joints that move the frame (its support) come

- the frame origin's world-aligned Jacobian: column j is
  ``s_j (⁰J_lin,j + ⁰J_ang,j × p)`` (s_j = 1 on the support, else 0), the
  velocity of the point p of the moving body;
- its velocity ``ṗ = J_p q̇`` and angular velocity ``ω = Σ_j s_j ⁰J_ang,j q̇_j``.

The drift accelerations (J̇q̇) stay Pinocchio's
(:meth:`Robot.frame_acceleration <redres.kinematics.Robot.frame_acceleration>`).
The kernels (numba, compiled once per machine like :mod:`redres.numerics.kernels`)
write into buffers their callers own and validate nothing;
``tests/test_loop_fast_paths.py`` checks them against the numpy forms.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..kinematics import Robot

__all__ = ["FrameViews", "frame_views", "point_jacobian_into", "relative_position_into", "sphere_rates_into"]


class FrameViews(NamedTuple):
    """Live views of one frame's kinematics in a robot's Pinocchio data (valid while that data lives)."""

    position: np.ndarray  # (3,) world position of the frame's origin [m]
    rotation: np.ndarray  # (3, 3) world orientation
    jacobians: np.ndarray  # (6, n) data.J: every joint's world Jacobian column [linear; angular]
    support: np.ndarray  # (n,) 1.0 on the velocity coordinates of the joints that move the frame, else 0.0
    data: object  # the Pinocchio data viewed (a task compares it with robot.data before reading)


def frame_views(robot: Robot, frame_id: int) -> FrameViews:
    """The :class:`FrameViews` of frame ``frame_id`` of ``robot`` (made once per run, outside loops)."""
    model, data = robot.model, robot.data
    placement = data.oMf[frame_id]
    support = np.zeros(robot.n)
    for j in list(model.supports[model.frames[frame_id].parentJoint])[1:]:  # from the root, universe first
        joint = model.joints[j]
        support[joint.idx_v:joint.idx_v + joint.nv] = 1.0
    return FrameViews(placement.translation, placement.rotation, data.J, support, data)


@njit(cache=True)
def point_jacobian_into(p, jacobians, support, J):
    """The world-aligned Jacobian J (3, n) of the point ``p`` (3,) of a moving body.

    ``jacobians`` (6, n) ``⁰J``, ``support`` (n,) 1.0 on the joints that move
    the body: column j is ``s_j (⁰J_lin,j + ⁰J_ang,j × p)`` (Pinocchio's
    ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)[:3]`` of a frame at p).
    """
    p0, p1, p2 = p[0], p[1], p[2]
    for j in range(support.shape[0]):
        if support[j] == 0.0:
            J[0, j] = J[1, j] = J[2, j] = 0.0
            continue
        o0, o1, o2 = jacobians[3, j], jacobians[4, j], jacobians[5, j]
        J[0, j] = jacobians[0, j] + (o1 * p2 - o2 * p1)
        J[1, j] = jacobians[1, j] + (o2 * p0 - o0 * p2)
        J[2, j] = jacobians[2, j] + (o0 * p1 - o1 * p0)


@njit(cache=True)
def relative_position_into(R, p_a, p_b, jacobians, on_a, on_b, dq, acc_a, acc_b, x, J, drift):
    """The position x = Rᵀ (p_B − p_A) (3,), J (3, n) and J̇q̇ (3,) of B's origin relative to A's, in A's axes.

    ``R`` (3, 3) A's orientation; ``p_a``, ``p_b`` (3,) the origins;
    ``jacobians`` (6, n) ``⁰J``; ``on_a``, ``on_b`` (n,) the supports;
    ``dq`` (n,); ``acc_a``, ``acc_b`` (6,) the frames' classical accelerations
    at q̈ = 0, world-aligned [linear; angular] (see RelativePositionTask). With
    d = p_B − p_A and ω, α of A:

        J = Rᵀ (J_pB − J_pA + S(d) J_ωA),  column j = (s_Bj − s_Aj) Rᵀ (⁰J_lin,j + ⁰J_ang,j × p_B),
        J̇q̇ = Rᵀ (d̈₀ + d × α − ω × (2ḋ − ω × d)),  d̈₀ = a_B − a_A.
    """
    n = dq.shape[0]
    a0, a1, a2 = p_a[0], p_a[1], p_a[2]
    b0, b1, b2 = p_b[0], p_b[1], p_b[2]
    d0, d1, d2 = b0 - a0, b1 - a1, b2 - a2
    va0 = va1 = va2 = vb0 = vb1 = vb2 = w0 = w1 = w2 = 0.0  # ṗ_A, ṗ_B, ω_A (world)
    for j in range(n):
        sa, sb = on_a[j], on_b[j]
        if sa == 0.0 and sb == 0.0:  # a joint moving neither frame
            J[0, j] = J[1, j] = J[2, j] = 0.0
            continue
        l0, l1, l2 = jacobians[0, j], jacobians[1, j], jacobians[2, j]
        o0, o1, o2 = jacobians[3, j], jacobians[4, j], jacobians[5, j]
        c0, c1, c2 = l0 + o1 * b2 - o2 * b1, l1 + o2 * b0 - o0 * b2, l2 + o0 * b1 - o1 * b0  # at p_B
        if sa != 0.0:
            qa = sa * dq[j]
            va0 += qa * (l0 + o1 * a2 - o2 * a1)
            va1 += qa * (l1 + o2 * a0 - o0 * a2)
            va2 += qa * (l2 + o0 * a1 - o1 * a0)
            w0 += qa * o0
            w1 += qa * o1
            w2 += qa * o2
        if sb != 0.0:
            qb = sb * dq[j]
            vb0 += qb * c0
            vb1 += qb * c1
            vb2 += qb * c2
        s = sb - sa  # 0: a joint moving both frames moves them rigidly
        for i in range(3):
            J[i, j] = 0.0 if s == 0.0 else s * (R[0, i] * c0 + R[1, i] * c1 + R[2, i] * c2)
    al0, al1, al2 = acc_a[3], acc_a[4], acc_a[5]
    e0, e1, e2 = w1 * d2 - w2 * d1, w2 * d0 - w0 * d2, w0 * d1 - w1 * d0  # ω × d
    h0, h1, h2 = 2.0 * (vb0 - va0) - e0, 2.0 * (vb1 - va1) - e1, 2.0 * (vb2 - va2) - e2  # 2ḋ − ω × d
    g0 = acc_b[0] - acc_a[0] + (d1 * al2 - d2 * al1) - (w1 * h2 - w2 * h1)
    g1 = acc_b[1] - acc_a[1] + (d2 * al0 - d0 * al2) - (w2 * h0 - w0 * h2)
    g2 = acc_b[2] - acc_a[2] + (d0 * al1 - d1 * al0) - (w0 * h1 - w1 * h0)
    for i in range(3):
        x[i] = R[0, i] * d0 + R[1, i] * d1 + R[2, i] * d2
        drift[i] = R[0, i] * g0 + R[1, i] * g1 + R[2, i] * g2


@njit(cache=True)
def sphere_rates_into(delta, dist, sign, gain, Jp, dq, acc, direction, c, kc, dtau):
    """The rate terms (50) of a sphere row on a frame's origin, written into ``direction`` (3,) and (1,)-buffers.

    ``delta`` (3,) = p − centre, ``dist`` = ‖δ‖ > 0, ``sign`` +1 keeps the
    point in (f = radius − ‖δ‖), −1 keeps it out; ``gain`` k; ``Jp`` (3, n)
    the world-aligned Jacobian of p, ``dq`` (n,), ``acc`` (6,) the frame's
    classical acceleration at q̈ = 0 (world-aligned, a₀ its first 3 entries).
    With u = δ/‖δ‖ and ṗ = J_p q̇: ``direction = −s u`` (A = directionᵀ J_p),
    ``c = −s uᵀ ṗ``, ``k_c = −s ((‖ṗ‖² − (uᵀṗ)²)/‖δ‖ + uᵀ a₀)``, ``τ̇ = k c``
    (see :class:`~redres.constraints.SphereConstraint`).
    """
    n = dq.shape[0]
    u0, u1, u2 = delta[0] / dist, delta[1] / dist, delta[2] / dist
    v0 = v1 = v2 = 0.0
    for j in range(n):
        v0 += Jp[0, j] * dq[j]
        v1 += Jp[1, j] * dq[j]
        v2 += Jp[2, j] * dq[j]
    radial = u0 * v0 + u1 * v1 + u2 * v2
    kc_in = -(v0 * v0 + v1 * v1 + v2 * v2 - radial * radial) / dist - (u0 * acc[0] + u1 * acc[1] + u2 * acc[2])
    direction[0], direction[1], direction[2] = -sign * u0, -sign * u1, -sign * u2
    c[0] = -sign * radial
    kc[0] = sign * kc_in
    dtau[0] = -gain * sign * radial
