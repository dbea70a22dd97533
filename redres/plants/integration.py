"""The double integrator every built-in plant moves its true state with (the paper's Section 3.5).

A second-order command q̈ held over the period (``integrator="zoh"``, exact)
or explicit Euler (``"euler"``, drops the ½ dt² q̈ term):
``q_{k+1} = q_k ⊕ (dt q̇_k + ½ dt² q̈_k)``, ``q̇_{k+1} = q̇_k + dt q̈_k``. A
first-order command q̇ is the velocity over the period:
``q_{k+1} = q_k ⊕ dt q̇_cmd``, ``q̇_{k+1} = q̇_cmd``. ``⊕`` is
``pin.integrate`` (exact on each joint's manifold); when nq == nv it is plain
addition, chosen once per run.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..bounds import DivergenceBounds, check_state
from ..kinematics import Robot
from ..numerics.kernels import double_integrator_step

__all__ = ["DoubleIntegrator"]


class DoubleIntegrator:
    """One period of the double integrator, with the state's divergence checks.

    Parameters
    ----------
    robot : the robot (its model, for ``pin.integrate`` when nq ≠ nv).
    order : the command's order, 2 (q̈ [rad/s²]) or 1 (q̇ [rad/s]).
    dt : the period [s]; ``integrator``: "zoh" or "euler".
    bounds : the state's bounds (max_velocity, max_displacement).
    q0 : the start configuration (nq,), the origin of the displacement bound.
    """

    def __init__(self, robot: Robot, order: int, dt: float, integrator: str, bounds: DivergenceBounds,
                 q0: np.ndarray):
        self.model, self.flat, self.names = robot.model, robot.nq == robot.n, robot.joint_names
        self.second, self.dt = order == 2, dt
        self.half_dt2 = 0.5 * dt * dt if integrator == "zoh" else 0.0
        self.vmax, self.dmax = bounds.max_velocity, bounds.max_displacement
        self.vmax2, self.dmax2 = self.vmax * self.vmax, self.dmax * self.dmax
        self.start_q = np.array(q0, dtype=float)
        self.travel = np.zeros(robot.n)  # nq ≠ nv: q ⊖ q0 without wrapping continuous joints' angles
        #: ``advance(k, t, q, q̇, u)``: (q_{k+1}, q̇_{k+1}) from (q_k, q̇_k) under the command ``u`` (n,), fresh
        #: read-only arrays; raises DivergenceError (``step`` k, time t) for a q̇ or a displacement from q0
        #: beyond the bounds
        self.advance = self._make_advance()

    def _make_advance(self) -> Callable[[int, float, np.ndarray, np.ndarray, np.ndarray],
                                         tuple[np.ndarray, np.ndarray]]:
        """:attr:`advance`, with every constant bound once (a closure: no attribute lookups per period)."""
        dt, half_dt2, second, flat, model, names = (self.dt, self.half_dt2, self.second, self.flat, self.model,
                                                    self.names)
        vmax, dmax, vmax2, dmax2, start_q, travel = (self.vmax, self.dmax, self.vmax2, self.dmax2, self.start_q,
                                                     self.travel)
        integrate, empty, n = pin.integrate, np.empty, self.travel.size

        def advance(k: int, t: float, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            if flat and second:  # nq == nv: plain addition, exact, in one compiled pass (fresh arrays)
                q_next, dq_next = empty(n), empty(n)
                vv, dd = double_integrator_step(q, dq, u, dt, half_dt2, start_q, q_next, dq_next)
                q, dq = q_next, dq_next
                if not (vv <= vmax2):
                    check_state(k, t, dq, vmax, "q̇", "rad/s", "max_velocity", names)
                if not (dd <= dmax2):
                    check_state(k, t, q - start_q, dmax, "q − q0", "rad", "max_displacement", names)
            else:
                if flat:
                    q = q + dt * u
                    dq = u.copy()
                    d = q - start_q
                else:  # the same tangent step through pin.integrate, the travel summed in the tangent space
                    step = dt * dq + half_dt2 * u if second else dt * u
                    q = integrate(model, q, step)
                    np.add(travel, step, out=travel)
                    if second:
                        dq = dq + dt * u
                        if not (dq.dot(dq) <= vmax2):
                            check_state(k, t, dq, vmax, "q̇", "rad/s", "max_velocity", names)
                    else:
                        dq = u.copy()
                    d = travel
                if not (d.dot(d) <= dmax2):
                    check_state(k, t, d, dmax, "q − q0", "rad", "max_displacement", names)
            q.setflags(write=False)
            dq.setflags(write=False)
            return q, dq

        return advance

    def predict(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`advance`'s (q_{k+1}, q̇_{k+1}) by the same operations, without checks or travel."""
        dt, half_dt2 = self.dt, self.half_dt2
        if self.flat and self.second:
            q_next, dq_next = np.empty(q.size), np.empty(q.size)
            double_integrator_step(q, dq, u, dt, half_dt2, self.start_q, q_next, dq_next)
            return q_next, dq_next
        if self.flat:
            return q + dt * u, u.copy()
        if self.second:
            return pin.integrate(self.model, q, dt * dq + half_dt2 * u), dq + dt * u
        return pin.integrate(self.model, q, dt * u), u.copy()
