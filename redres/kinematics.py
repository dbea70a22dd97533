"""Robot models on Pinocchio: the :class:`Robot` a control loop updates once per step.

Forward kinematics and Jacobians come from Pinocchio only. A :class:`Robot`
owns one ``pinocchio.Model`` and its ``Data``; :meth:`Robot.update` runs the
kinematics once per control step (placements, velocities, the drift
accelerations at q̈ = 0, joint Jacobians), and the task maps and constraints
then read what they need from ``Robot.data``. The builders (a standard-DH
chain, the paper's arms, URDFs) live in :mod:`redres.robots` (which imports
this module, never the reverse).

Units: lengths in m, angles in rad, joint velocities in rad/s.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import InputError, UnknownFrameError
from .limits import LimitProfile
from .validation import as_vector

__all__ = ["Robot"]


class Robot:
    """A Pinocchio model with its data, updated once per control step.

    The configuration ``q`` is Pinocchio's (size ``nq``) and the velocity
    ``q̇`` lives in the tangent space (size ``n = nv``): a continuous
    (unbounded revolute) joint has the two coordinates (cos θ, sin θ) in q
    and one in q̇. Jacobians, commands and velocity limits are (…, n).
    :meth:`integrate`, :meth:`difference` and :meth:`neutral` are Pinocchio's
    configuration-space operations; :meth:`joint_positions` gives one
    coordinate per joint (a continuous joint's angle ``atan2(sin, cos)``),
    the form run logs, tables and figures use. When ``nq == nv`` (revolute and
    prismatic joints only) q is that vector itself and every operation is
    plain vector arithmetic.

    Joints whose configuration is neither a vector (``nq == nv``) nor a
    continuous joint (nq = 2, nv = 1), and models without joints, raise
    :class:`~redres.errors.InputError`.

    ``source`` records how the robot was built (a JSON-able dict naming the
    builder and its arguments, e.g. ``{"builder": "paper_arm", "side":
    "left"}``; ``"locked"`` lists joints locked by :func:`lock_joints`), so
    that a run's record can rebuild it; None for a model built elsewhere.
    ``limits`` is its :class:`~redres.limits.LimitProfile` (a URDF's limits,
    a datasheet's, the user's), None when none is known.
    """

    def __init__(self, model: pin.Model):
        if not isinstance(model, pin.Model):
            raise InputError(f"Robot needs a pinocchio.Model, got {type(model).__name__}")
        if model.nv == 0:
            raise InputError(
                f"robot model {model.name!r} has no joints (nv = 0); expected at least one "
                f"revolute or prismatic joint"
            )
        self.model = model
        self.data = model.createData()
        self.n = model.nv
        self.nq = model.nq
        self._zero = np.zeros(self.n)
        self._motions: dict[int, tuple] = {}  # frame_acceleration's, until the next update
        self.dq = self._zero  # the q̇ of the last update (the caller's array)
        self.source: dict | None = None
        #: the joint limit profile (:class:`redres.limits.LimitProfile`), None when unknown
        self.limits: LimitProfile | None = None
        self._joint_maps()

    def _joint_maps(self) -> None:
        """Per tangent coordinate: its q index and whether it is a continuous joint's angle."""
        model = self.model
        q_index = np.zeros(self.n, dtype=int)
        continuous = np.zeros(self.n, dtype=bool)
        for j in range(1, model.njoints):
            joint = model.joints[j]
            if joint.nq == joint.nv:
                q_index[joint.idx_v:joint.idx_v + joint.nv] = np.arange(joint.idx_q, joint.idx_q + joint.nq)
            elif joint.nq == 2 and joint.nv == 1:  # continuous: (cos θ, sin θ)
                q_index[joint.idx_v] = joint.idx_q
                continuous[joint.idx_v] = True
            else:
                raise InputError(
                    f"joint {model.names[j]!r} of robot model {model.name!r} is a {joint.shortname()} "
                    f"(nq = {joint.nq}, nv = {joint.nv}); expected revolute, prismatic or continuous joints"
                )
        #: q index (n,) of each tangent coordinate (a continuous joint: its cos θ entry)
        self.q_index = q_index
        #: (n,) True where the coordinate is a continuous joint's angle (no position limit)
        self.continuous = continuous
        #: True when q is the vector of joint positions itself (nq == nv)
        self.vector_space = self.nq == self.n
        self._cos = q_index[continuous]

    @property
    def name(self) -> str:
        """The Pinocchio model's name."""
        return self.model.name

    @property
    def joint_names(self) -> list[str]:
        """Names of the ``n`` actuated joints, in velocity (tangent) order."""
        return [
            self.model.names[j]
            for j in range(1, self.model.njoints)
            if self.model.joints[j].nv > 0
        ]

    @property
    def continuous_joints(self) -> list[str]:
        """Names of the continuous joints (no position limit; (cos θ, sin θ) in q)."""
        model = self.model
        return [model.names[j] for j in range(1, model.njoints) if model.joints[j].nq == 2 * model.joints[j].nv]

    @property
    def frame_names(self) -> list[str]:
        """Names of every frame of the model (joints, bodies, tools...)."""
        return [frame.name for frame in self.model.frames]

    def frame_id(self, name: str) -> int:
        """Pinocchio id of the frame called ``name``; lists the valid ones if unknown."""
        if not self.model.existFrame(name):
            raise UnknownFrameError(name, self.frame_names)
        return self.model.getFrameId(name)

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The model's joint position limits (lower, upper) (n,), e.g. from a URDF.

        One entry per joint coordinate (:meth:`joint_positions`); a continuous
        joint has no limit: −inf and +inf.
        """
        lower, upper = self.model.lowerPositionLimit, self.model.upperPositionLimit
        if self.vector_space:
            return lower.copy(), upper.copy()
        lower, upper = lower[self.q_index], upper[self.q_index]
        lower[self.continuous], upper[self.continuous] = -np.inf, np.inf
        return lower, upper

    def velocity_limits(self) -> np.ndarray:
        """The model's joint velocity limits (n,) (symmetric, e.g. from a URDF)."""
        return self.model.velocityLimit.copy()

    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration (nq,) (zero angles)."""
        return pin.neutral(self.model)

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``q ⊕ v`` (nq,): the configuration reached from q (nq,) along the tangent v (n,) in unit time."""
        return pin.integrate(self.model, q, v)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """``q1 ⊖ q0`` (n,): the tangent v with ``integrate(q0, v) = q1`` (angles wrapped to (−π, π])."""
        return pin.difference(self.model, q0, q1)

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """One coordinate per joint (n,) [rad or m] of the configuration q (nq,).

        q itself (not a copy) when nq == nv; else a continuous joint's angle
        ``atan2(sin θ, cos θ)`` ∈ (−π, π] and the other joints' positions.
        """
        if self.vector_space:
            return q
        out = q[self.q_index]
        out[self.continuous] = np.arctan2(q[self._cos + 1], q[self._cos])
        return out

    def configuration(self, positions: np.ndarray) -> np.ndarray:
        """The configuration (nq,) of joint positions (n,) (:meth:`joint_positions`' inverse)."""
        if self.vector_space:
            return np.array(positions, dtype=float)
        q = np.zeros(self.nq)
        q[self.q_index] = positions
        angles = positions[self.continuous]
        q[self._cos], q[self._cos + 1] = np.cos(angles), np.sin(angles)
        return q

    def as_configuration(self, q, what: str = "q") -> np.ndarray:
        """``q`` checked as a configuration (nq,): a fresh float array, outside control loops.

        When nq ≠ nv, the joint positions (n,) (a continuous joint's angle) are
        accepted too and converted; a configuration (nq,) must have each
        continuous joint's (cos θ, sin θ) on the unit circle (within 1e-6).

        Raises
        ------
        InputError, ShapeError, NonFiniteError
            A value that is not a finite vector of either size, or a pair off the circle.
        """
        if self.vector_space:
            return as_vector(q, self.n, what)
        if np.ndim(q) == 1 and np.size(q) == self.n:
            return self.configuration(as_vector(q, self.n, what))
        try:
            q = as_vector(q, self.nq, what)
        except InputError as exc:
            raise type(exc)(f"{exc} (or the {self.n} joint positions, a continuous joint's angle in rad)") from exc
        norms = np.hypot(q[self._cos], q[self._cos + 1])
        bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-6)
        if bad.size:
            i = int(bad[0])
            joint = self.joint_names[int(np.flatnonzero(self.continuous)[i])]
            raise InputError(
                f"{what}: continuous joint {joint!r} has (cos θ, sin θ) = ({q[self._cos[i]]:.6g}, "
                f"{q[self._cos[i] + 1]:.6g}) of norm {norms[i]:.6g}; expected a point of the unit circle "
                f"(or give the {self.n} joint positions, its angle in rad)"
            )
        return q

    def update(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Kinematics at (q (nq,), q̇ (n,)): placements, velocities, drift accelerations, Jacobians.

        The accelerations are computed with q̈ = 0, so a frame's classical
        acceleration read afterwards is the drift term ``J̇ q̇``. ``dq`` is kept
        as :attr:`dq` (the caller's array, not a copy) for task maps that use q̇.
        """
        pin.forwardKinematics(self.model, self.data, q, dq, self._zero)
        pin.computeJointJacobians(self.model, self.data)
        pin.updateFramePlacements(self.model, self.data)
        self._motions.clear()
        self.dq = dq

    def frame_position(self, frame_id: int) -> np.ndarray:
        """World position (3,) of a frame [m], after :meth:`update`."""
        return self.data.oMf[frame_id].translation

    def frame_rotation(self, frame_id: int) -> np.ndarray:
        """World orientation (3, 3) of a frame, after :meth:`update`."""
        return self.data.oMf[frame_id].rotation

    def frame_jacobian(self, frame_id: int) -> np.ndarray:
        """Jacobian (6, n) of a frame, world-aligned at the frame's origin: [linear; angular]."""
        return pin.getFrameJacobian(self.model, self.data, frame_id, pin.LOCAL_WORLD_ALIGNED)

    def frame_velocity(self, frame_id: int) -> pin.Motion:
        """Velocity of a frame, world-aligned at its origin."""
        return pin.getFrameVelocity(self.model, self.data, frame_id, pin.LOCAL_WORLD_ALIGNED)

    def frame_drift(self, frame_id: int) -> pin.Motion:
        """Classical acceleration at q̈ = 0 (``J̇ q̇``), world-aligned: linear and angular."""
        return pin.getFrameClassicalAcceleration(self.model, self.data, frame_id, pin.LOCAL_WORLD_ALIGNED)

    def frame_acceleration(self, frame_id: int) -> np.ndarray:
        """:meth:`frame_drift` as one (6,) array [linear; angular], read once per update (shared: read only)."""
        read = self._motions.get(frame_id)
        if read is None:  # the array views the Motion's memory: the Motion is kept with it
            motion = self.frame_drift(frame_id)
            read = self._motions[frame_id] = (motion.np, motion)
        return read[0]

    def forward_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        """Position (3,) of ``frame`` at ``q`` (a convenience outside control loops; see :meth:`as_configuration`)."""
        q = self.as_configuration(q, "q")
        fid = self.frame_id(frame)
        self.update(q, self._zero)
        return self.frame_position(fid).copy()
