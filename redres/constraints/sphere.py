"""Task-space constraints on a frame's origin: inside a sphere (the paper's (50)) or outside one.

:class:`SphereConstraint` keeps the point in (keep-in), :class:`KeepOutSphere`
keeps it out, for the cases where a point model of the robot is enough;
distances between shapes are :class:`~redres.constraints.DistanceConstraint`.
"""

from __future__ import annotations

from math import sqrt

import numpy as np

from ..errors import InputError
from ..kinematics import Robot
from ..numerics.frame_maps import frame_views, point_jacobian_into, sphere_rates_into
from ..validation import as_vector, positive_number
from .base import Constraint, ConstraintKind, ConstraintTerms, proposition1_gain

__all__ = ["SphereConstraint", "KeepOutSphere"]


class SphereConstraint(Constraint):
    """A frame's origin stays inside a sphere: ``d(q) = ‖p(q) − centre‖ ≤ radius`` (50).

    Written as ``f = radius − ‖p − centre‖ ≥ 0``, the paper's distance form,
    then through Proposition 1 with gain k. With ``δ = p − centre``, the unit
    direction ``u = δ/‖δ‖``, ``ṗ = J_p q̇`` and the drift ``a₀ = J̇_p q̇``:

    - ``c = ḟ = −uᵀ ṗ``,  ``A = −uᵀ J_p`` (1, n): a unit direction through J_p,
      so the row is as well scaled as a joint box;
    - ``k_c = (∂c/∂q) q̇ = −(‖ṗ‖² − (uᵀṗ)²)/‖δ‖ − uᵀ a₀``;
    - ``τ = k f``, ``τ̇ = k ḟ``; thresholds ``[0, +inf)``.

    The direction is undefined at the centre, and there ``k_c`` grows like
    1/‖δ‖. Within ``center_tolerance`` of the centre (default 2 % of the
    radius, where the margin is at least 98 % of the radius) the constraint
    reports ``c = A = k_c = 0``: it cannot be steered there and needs no
    steering. The squared distance was the alternative: smooth, but its
    gradient −2δᵀJ_p shrinks to zero near the centre, so T_c's row (and
    ‖T_c⁻¹‖ ∝ 1/‖δ‖) degenerates over a whole neighbourhood of the start.
    ``margin`` is ``radius − ‖δ‖`` [m].
    """

    family = "task-space"
    kind = ConstraintKind.POSITION
    #: +1: f = radius − ‖δ‖ (keep in); −1: f = ‖δ‖ − radius (keep out)
    _sign = 1.0

    def __init__(self, frame: str, center, radius: float, *, gain: float = 1.0,
                 center_tolerance: float | None = None, name=None):
        name = name or f"sphere[{frame}]"
        if not isinstance(frame, str):
            raise InputError(f"{name}: frame must be a frame name (str), got {frame!r}")
        radius = positive_number(radius, f"{name}: radius [m]")
        gain = proposition1_gain(gain, name)
        if center_tolerance is None:
            tol = 0.02 * radius
        else:
            tol = positive_number(center_tolerance, f"{name}: center_tolerance [m]")
        if not tol < radius:
            raise InputError(f"{name}: center_tolerance must be in (0, radius={radius}), got {center_tolerance}")
        self.frame = frame
        self.center = as_vector(center, 3, f"{name}: centre [m]")
        self.radius = float(radius)
        self.gain = float(gain)
        self.center_tolerance = tol
        self.name = name
        self.size = 1
        self.bounds = (np.zeros(1), np.full(1, np.inf))  # f = radius − ‖δ‖ ≥ 0 [m]
        self.lower, self.upper = np.zeros(1), np.full(1, np.inf)

    def bind(self, robot: Robot) -> None:
        """Resolve the frame against ``robot`` and view its kinematics in the robot's data (once per run)."""
        super().bind(robot)
        self.frame_id = robot.frame_id(self.frame)
        self._views = frame_views(robot, self.frame_id)  # live views of that data
        self._Jp = np.zeros((3, robot.n))  # J_p, written at each evaluation
        self._direction = np.zeros(3)  # −s u, written at each evaluation

    def _viewed(self, robot: Robot):
        """The frame's views, made again if the robot's data was replaced since :meth:`bind`."""
        if self._views.data is not robot.data:
            self.bind(robot)
        return self._views

    def evaluate(self, robot, q, dq, t):
        """Terms (50) at (q, q̇, t); zero ``c``, ``A`` and ``k_c`` within ``center_tolerance`` of the centre."""
        terms = ConstraintTerms(np.empty(1), np.empty((1, robot.n)), np.empty(1), np.empty(1), np.empty(1))
        self.evaluate_into(robot, q, dq, t, terms.c, terms.A, terms.kc, terms.tau, terms.dtau)
        return terms

    def evaluate_into(self, robot, q, dq, t, c, A, kc, tau, dtau):
        """:meth:`evaluate`'s terms written into ``c``, ``A`` (1, n), ``kc``, ``tau``, ``dtau`` (1,).

        ``τ`` from ``‖δ‖`` (numpy's dot, as :meth:`margin`); ``J_p`` from the
        joints' world Jacobians (:func:`~redres.numerics.frame_maps.point_jacobian_into`,
        Pinocchio's ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)[:3]`` to
        round-off); ``c``, ``k_c``, ``τ̇`` and the direction from one compiled
        kernel (:func:`~redres.numerics.frame_maps.sphere_rates_into`) with
        ṗ = J_p q̇ and the drift a₀ of :meth:`Robot.frame_acceleration` (shared
        with a task on the same frame); ``A = −s uᵀ J_p``.
        """
        views = self._viewed(robot)
        delta = views.position - self.center
        dist = sqrt(delta.dot(delta))
        sign = self._sign
        tau[0] = self.gain * sign * (self.radius - dist)
        if dist < self.center_tolerance:
            c[0] = kc[0] = dtau[0] = 0.0
            A.fill(0.0)
            return
        Jp, direction = self._Jp, self._direction
        point_jacobian_into(views.position, views.jacobians, views.support, Jp)
        sphere_rates_into(delta, dist, sign, self.gain, Jp, dq, robot.frame_acceleration(self.frame_id), direction,
                          c, kc, dtau)
        direction.dot(Jp, out=A[0])  # A = −s uᵀ J_p

    def margin(self, robot, q, dq, t):
        """``radius − ‖δ‖`` (1,) [m]: < 0 once the frame is outside the sphere (keep-out: the opposite)."""
        out = np.empty(1)
        self.margin_into(robot, q, dq, t, out)
        return out

    def margin_into(self, robot, q, dq, t, out):
        """:meth:`margin` written into ``out`` (1,)."""
        delta = self._viewed(robot).position - self.center
        out[0] = self._sign * (self.radius - sqrt(delta.dot(delta)))

    def drawing(self):
        """The sphere, about the constrained frame (see :meth:`Constraint.drawing`)."""
        return [{"type": "sphere", "frame": self.frame, "center": [float(c) for c in self.center],
                 "radius": self.radius, "name": self.name, "side": "in" if self._sign > 0 else "out"}]

    def row_names(self):
        """The single row's name: the block's name."""
        return [self.name]

    def describe(self):
        """The base description plus frame, centre [m], radius [m], gain [1/s] and centre tolerance [m]."""
        return {
            **super().describe(),
            "frame": self.frame,
            "center": self.center.tolist(),
            "radius": self.radius,
            "gain": self.gain,
            "center_tolerance": self.center_tolerance,
        }


class KeepOutSphere(SphereConstraint):
    """A frame's origin stays outside a sphere: ``f = ‖p(q) − centre‖ − radius ≥ 0``.

    The keep-in sphere's terms with the opposite sign (see
    :class:`SphereConstraint`): ``c = uᵀṗ``, ``A = uᵀJ_p``,
    ``k_c = (‖ṗ‖² − (uᵀṗ)²)/‖δ‖ + uᵀa₀``, ``τ = k f``, thresholds ``[0, +inf)``.
    The centre is inside the forbidden ball (a start there is refused as
    violating the constraint), so ``center_tolerance`` only keeps the terms
    finite there. ``margin`` is ``‖δ‖ − radius`` [m]. Parameters as for
    :class:`SphereConstraint` (default name ``keep-out[frame]``).
    """

    _sign = -1.0

    def __init__(self, frame: str, center, radius: float, *, gain: float = 1.0,
                 center_tolerance: float | None = None, name=None):
        super().__init__(frame, center, radius, gain=gain, center_tolerance=center_tolerance,
                         name=name or f"keep-out[{frame}]")
