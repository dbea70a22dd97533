"""Robot models on Pinocchio: a standard-DH builder, the paper's arms, URDFs.

Forward kinematics and Jacobians come from Pinocchio only. A :class:`Robot`
owns one ``pinocchio.Model`` and its ``Data``; :meth:`Robot.update` runs the
kinematics once per control step (placements, velocities, the drift
accelerations at q̈ = 0, joint Jacobians), and the task maps and constraints
then read what they need from ``Robot.data``.

Units: lengths in m, angles in rad, joint velocities in rad/s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import InputError, UnknownFrameError, UnknownRobotError
from .validation import as_vector, real_number

__all__ = [
    "DHJoint",
    "Robot",
    "build_dh_chain",
    "build_dh_robot",
    "paper_arm",
    "paper_dual_arm",
    "load_urdf",
    "example_robot",
    "lock_joints",
    "link_end_points",
    "PAPER_DH",
    "BAXTER_MOUNTS",
    "EXAMPLE_ROBOTS",
]


@dataclass(frozen=True)
class DHJoint:
    """One revolute joint in standard DH: ``Rz(θ + offset) Tz(d) Tx(a) Rx(alpha)``."""

    d: float
    a: float
    alpha: float
    offset: float = 0.0


#: Table 1 of the paper (a Baxter arm).
PAPER_DH: tuple[DHJoint, ...] = (
    DHJoint(0.270, 0.069, -np.pi / 2),
    DHJoint(0.0, 0.0, np.pi / 2, np.pi / 2),
    DHJoint(0.364, 0.069, -np.pi / 2),
    DHJoint(0.0, 0.0, np.pi / 2),
    DHJoint(0.374, 0.01, -np.pi / 2),
    DHJoint(0.0, 0.0, np.pi / 2),
    DHJoint(0.23, 0.0, 0.0),
)


def _yaw_mount(xyz: Sequence[float], yaw: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("z", yaw), np.asarray(xyz, dtype=float))


#: Baxter-style base placements: translation [0.064, ±0.259, 0.130] m and a yaw
#: of ±π/4 ("left", the +y arm: arm A of Case II and the arm of Case I;
#: "right", the −y arm: arm B). The paper does not print the mount; with this
#: one, the forward kinematics of Table 2's joint vectors give Table 2's tool
#: positions to about 1 mm (Case I) and 5 mm (Case II, whose joint values are
#: rounded to 0.01 rad).
BAXTER_MOUNTS: dict[str, pin.SE3] = {
    "left": _yaw_mount([0.064, 0.259, 0.130], np.pi / 4),
    "right": _yaw_mount([0.064, -0.259, 0.130], -np.pi / 4),
}


def _dh_link(joint: DHJoint) -> pin.SE3:
    """The fixed part ``Tz(d) Tx(a) Rx(alpha)`` of a DH transform."""
    return pin.SE3(np.eye(3), np.array([0.0, 0.0, joint.d])) * pin.SE3(
        pin.utils.rotate("x", joint.alpha), np.array([joint.a, 0.0, 0.0])
    )


def build_dh_chain(
    model: pin.Model,
    joints: Sequence[DHJoint],
    base: pin.SE3 | None = None,
    *,
    prefix: str = "",
    tool_frame: str = "tool",
) -> int:
    """Append a serial chain of revolute DH joints to ``model`` (in place).

    Joint ``i`` rotates about the z axis of DH frame ``i-1``; the tool frame
    is the origin of the last DH frame. Returns the tool frame's id.
    """
    if isinstance(joints, (str, bytes)) or not hasattr(joints, "__len__"):
        raise InputError(f"a DH chain needs a sequence of DHJoint rows, got {joints!r}")
    if len(joints) == 0:
        raise InputError("a DH chain needs at least one joint, got an empty table")
    for i, joint in enumerate(joints):
        if not isinstance(joint, DHJoint):
            raise InputError(f"DH row {i} must be a DHJoint, got {joint!r}")
        for field_name in ("d", "a", "alpha", "offset"):
            real_number(getattr(joint, field_name), f"DH row {i}: {field_name}")
    placement = pin.SE3.Identity() if base is None else base
    parent = 0
    inertia = pin.Inertia(1.0, np.zeros(3), np.eye(3) * 1e-2)  # kinematics only
    for i, joint in enumerate(joints):
        name = f"{prefix}joint{i + 1}"
        offset = pin.SE3(pin.utils.rotate("z", joint.offset), np.zeros(3))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement * offset, name)
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        placement = _dh_link(joint)
    return model.addFrame(
        pin.Frame(f"{prefix}{tool_frame}", parent, 0, placement, pin.FrameType.OP_FRAME)
    )


def build_dh_robot(
    joints: Sequence[DHJoint], base: pin.SE3 | None = None, *, name: str = "dh_robot"
) -> Robot:
    """A single serial chain from a DH table; its tool frame is called ``tool``."""
    model = pin.Model()
    model.name = name
    build_dh_chain(model, joints, base)
    robot = Robot(model)
    robot.source = {"builder": "build_dh_robot", "name": name,
                    "joints": [[j.d, j.a, j.alpha, j.offset] for j in joints],
                    "base": (pin.SE3.Identity() if base is None else base).homogeneous.tolist()}
    return robot


def paper_arm(side: str = "left") -> Robot:
    """The paper's 7-DOF arm (Table 1) on its Baxter mount; tool frame ``tool``.

    ``side="left"`` is the +y arm used in Case I.
    """
    if side not in BAXTER_MOUNTS:
        raise InputError(f"side must be one of {sorted(BAXTER_MOUNTS)}, got {side!r}")
    model = pin.Model()
    model.name = f"paper_arm_{side}"
    build_dh_chain(model, PAPER_DH, BAXTER_MOUNTS[side])
    robot = Robot(model)
    robot.source = {"builder": "paper_arm", "side": side}
    return robot


def paper_dual_arm() -> Robot:
    """The dual arm of Case II: 14 joints, arm A (+y) first, then arm B (−y).

    Tool frames ``A_tool`` and ``B_tool``; joints ``A_joint1`` … ``B_joint7``.
    """
    model = pin.Model()
    model.name = "paper_dual_arm"
    build_dh_chain(model, PAPER_DH, BAXTER_MOUNTS["left"], prefix="A_")
    build_dh_chain(model, PAPER_DH, BAXTER_MOUNTS["right"], prefix="B_")
    robot = Robot(model)
    robot.source = {"builder": "paper_dual_arm"}
    return robot


def load_urdf(path: str | Path) -> Robot:
    """Any fixed-base URDF; pass tool frames by name to the task maps.

    Parameters
    ----------
    path : the URDF file.

    Raises
    ------
    InputError
        When ``path`` is not a path, does not exist, cannot be parsed by
        Pinocchio (the parser's message is kept), or describes a robot with
        no joints or with joints other than revolute, prismatic and continuous.
    """
    if not isinstance(path, (str, Path)):
        raise InputError(f"URDF path must be a str or pathlib.Path, got {path!r}")
    path = Path(path)
    if not path.is_file():
        raise InputError(f"URDF file {str(path)!r} does not exist")
    try:
        model = pin.buildModelFromUrdf(str(path))
    except Exception as exc:  # Pinocchio's parser raises ValueError/RuntimeError on bad XML
        raise InputError(
            f"URDF file {str(path)!r} cannot be read by Pinocchio ({type(exc).__name__}: {exc}); "
            f"expected a well-formed URDF of a fixed-base robot"
        ) from exc
    robot = Robot(model)
    robot.source = {"builder": "load_urdf", "path": str(path.resolve())}
    return robot


def _example_robot_data_dir() -> Path:
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as exc:  # pragma: no cover - a core dependency
        raise InputError("example-robot-data is not installed") from exc
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


#: URDFs of example-robot-data usable with :func:`example_robot`.
EXAMPLE_ROBOTS = {
    "panda": "panda_description/urdf/panda.urdf",
    "baxter": "baxter_description/urdf/baxter.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
}


def example_robot(name: str) -> Robot:
    """A robot shipped by the ``example-robot-data`` package ("panda", "baxter", "xarm7", "kinova").

    ``kinova`` is Kinova's 6-joint Jaco² arm (j2s6s200) with three continuous
    joints (1, 4 and 6); its tool frame is ``j2s6s200_end_effector``.
    """
    if name not in EXAMPLE_ROBOTS:
        raise UnknownRobotError(name, EXAMPLE_ROBOTS)
    robot = load_urdf(_example_robot_data_dir() / EXAMPLE_ROBOTS[name])
    robot.source = {"builder": "example_robot", "name": name}
    return robot


def lock_joints(robot: Robot, joints: Sequence[str]) -> Robot:
    """``robot`` with the named joints locked at their neutral value (``pin.buildReducedModel``).

    Raises
    ------
    InputError
        When a name is not a joint of ``robot`` (the valid names are listed).
    """
    model = robot.model
    for joint in joints:
        if not isinstance(joint, str) or not model.existJointName(joint):
            raise InputError(f"cannot lock joint {joint!r}: expected one of {robot.joint_names}")
    ids = [model.getJointId(joint) for joint in joints]
    reduced = Robot(pin.buildReducedModel(model, ids, pin.neutral(model)))
    if robot.source is not None:
        reduced.source = {**robot.source, "locked": [*robot.source.get("locked", []), *joints]}
    return reduced


def link_end_points(model: pin.Model, joint: int) -> list[np.ndarray]:
    """Where the link of ``joint`` ends, in that joint's frame (each (3,) [m]).

    The placements of its child joints, then of the operational frames it carries.
    """
    ends = [model.jointPlacements[c].translation for c in range(1, model.njoints) if model.parents[c] == joint]
    ends += [f.placement.translation for f in model.frames
             if f.parentJoint == joint and f.type == pin.FrameType.OP_FRAME]
    return [np.array(end, dtype=float) for end in ends]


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
        self._motions: dict[int, tuple[list[float], list[float]]] = {}  # frame_motion's, until the next update
        self.source: dict | None = None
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
        acceleration read afterwards is the drift term ``J̇ q̇``.
        """
        pin.forwardKinematics(self.model, self.data, q, dq, self._zero)
        pin.computeJointJacobians(self.model, self.data)
        pin.updateFramePlacements(self.model, self.data)
        self._motions.clear()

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

    def frame_motion(self, frame_id: int) -> tuple[list[float], list[float]]:
        """:meth:`frame_velocity`, :meth:`frame_drift` as 6 floats each, read once per update (shared: read only)."""
        if frame_id not in self._motions:
            self._motions[frame_id] = self.frame_velocity(frame_id).np.tolist(), self.frame_drift(frame_id).np.tolist()
        return self._motions[frame_id]

    def forward_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        """Position (3,) of ``frame`` at ``q`` (a convenience outside control loops; see :meth:`as_configuration`)."""
        q = self.as_configuration(q, "q")
        fid = self.frame_id(frame)
        self.update(q, self._zero)
        return self.frame_position(fid).copy()
