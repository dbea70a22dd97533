"""Robot builders on Pinocchio: a standard-DH chain, the paper's arms, URDFs, example robots.

Each returns a :class:`~redres.kinematics.Robot` whose ``source`` records
how it was built (so that a run's record can rebuild it).

Units: lengths in m, angles in rad.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import InputError, UnknownRobotError
from .inertial import BAXTER_EFFORT, baxter_inertias
from .kinematics import Robot
from .limits import DATASHEETS, urdf_profile, with_datasheet
from .validation import real_number

__all__ = [
    "DHJoint",
    "build_dh_chain",
    "build_dh_robot",
    "paper_arm",
    "paper_dual_arm",
    "load_urdf",
    "check_joint_axes",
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
    inertias: Sequence[pin.Inertia] | None = None,
    effort: Sequence[float] | None = None,
) -> int:
    """Append a serial chain of revolute DH joints to ``model`` (in place).

    Joint ``i`` rotates about the z axis of DH frame ``i-1``; the tool frame
    is the origin of the last DH frame. Returns the tool frame's id.
    ``inertias`` (one per joint, in its frame; default a placeholder 1 kg
    link, for kinematics only) and ``effort`` (the joints' torque limits
    [N·m], Pinocchio's ``effortLimit``; default none) give the chain its dynamics.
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
    placeholder = pin.Inertia(1.0, np.zeros(3), np.eye(3) * 1e-2)  # kinematics only
    for i, joint in enumerate(joints):
        name = f"{prefix}joint{i + 1}"
        offset = pin.SE3(pin.utils.rotate("z", joint.offset), np.zeros(3))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement * offset, name)
        if effort is not None:
            model.effortLimit[model.joints[parent].idx_v] = effort[i]
        model.appendBodyToJoint(parent, placeholder if inertias is None else inertias[i], pin.SE3.Identity())
        placement = _dh_link(joint)
    return model.addFrame(
        pin.Frame(f"{prefix}{tool_frame}", parent, 0, placement, pin.FrameType.OP_FRAME)
    )


def build_dh_robot(
    joints: Sequence[DHJoint], base: pin.SE3 | None = None, *, name: str = "dh_robot"
) -> Robot:
    """A single serial chain from a DH table; its tool frame is called ``tool``.

    Parameters
    ----------
    joints : a non-empty sequence of :class:`DHJoint` (finite d, a [m], alpha, offset [rad]).
    base : the chain's base in the world (a ``pin.SE3`` or a 4×4 homogeneous matrix; default identity).
    name : the model's name.

    Raises
    ------
    InputError
        For anything else.
    """
    joints, base = _check_dh(joints, base, name)
    model = pin.Model()
    model.name = name
    build_dh_chain(model, joints, base)
    robot = Robot(model)
    robot.source = {"builder": "build_dh_robot", "name": name,
                    "joints": [[j.d, j.a, j.alpha, j.offset] for j in joints],
                    "base": (pin.SE3.Identity() if base is None else base).homogeneous.tolist()}
    return robot


def _check_dh(joints, base, name) -> tuple[Sequence[DHJoint], pin.SE3 | None]:
    """The name and base of :func:`build_dh_robot` checked; the base as a ``pin.SE3``.

    The joints are checked by :func:`build_dh_chain`.
    """
    if not isinstance(name, str) or not name:
        raise InputError(f"build_dh_robot: name must be a non-empty string, got {name!r}")
    if base is None or isinstance(base, pin.SE3):
        return joints, base
    try:
        matrix = np.asarray(base, dtype=float)
    except (TypeError, ValueError):
        matrix = np.zeros(0)
    rigid = matrix.shape == (4, 4) and np.all(np.isfinite(matrix)) and np.allclose(matrix[3], [0, 0, 0, 1]) \
        and np.allclose(matrix[:3, :3].T @ matrix[:3, :3], np.eye(3), atol=1e-9) \
        and abs(np.linalg.det(matrix[:3, :3]) - 1.0) < 1e-9
    if not rigid:
        raise InputError(f"build_dh_robot: base must be a pinocchio.SE3 or a 4×4 rigid transform, got {base!r}")
    return joints, pin.SE3(matrix)


def paper_arm(side: str = "left") -> Robot:
    """The paper's 7-DOF arm (Table 1) on its Baxter mount; tool frame ``tool``.

    ``side="left"`` is the +y arm used in Case I. Its links carry Baxter's
    inertias and its joints Baxter's effort limits (:mod:`redres.inertial`);
    it has no limit profile (``limits`` None).
    """
    if side not in BAXTER_MOUNTS:
        raise InputError(f"side must be one of {sorted(BAXTER_MOUNTS)}, got {side!r}")
    model = pin.Model()
    model.name = f"paper_arm_{side}"
    build_dh_chain(model, PAPER_DH, BAXTER_MOUNTS[side], inertias=baxter_inertias(), effort=BAXTER_EFFORT)
    robot = Robot(model)
    robot.source = {"builder": "paper_arm", "side": side}
    return robot


def paper_dual_arm() -> Robot:
    """The dual arm of Case II: 14 joints, arm A (+y) first, then arm B (−y).

    Tool frames ``A_tool`` and ``B_tool``; joints ``A_joint1`` … ``B_joint7``.
    """
    model = pin.Model()
    model.name = "paper_dual_arm"
    for prefix, side in (("A_", "left"), ("B_", "right")):
        build_dh_chain(model, PAPER_DH, BAXTER_MOUNTS[side], prefix=prefix, inertias=baxter_inertias(),
                       effort=BAXTER_EFFORT)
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
        no joints, with joints other than revolute, prismatic and continuous,
        or with a joint whose axis is zero.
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
    check_joint_axes(model, f"URDF file {str(path)!r}")
    robot = Robot(model)
    robot.source = {"builder": "load_urdf", "path": str(path.resolve())}
    robot.limits = urdf_profile(robot)
    return robot


def check_joint_axes(model: pin.Model, where: str) -> None:
    """Raise :class:`InputError` for a joint whose axis is zero (or not finite).

    Pinocchio takes ``<axis xyz="0 0 0"/>`` as it is: the joint then "rotates"
    by a matrix that is not a rotation (cos q · I) and moves nothing.
    """
    for jid in range(1, model.njoints):
        axis = getattr(model.joints[jid].extract(), "axis", None)
        if axis is None:  # an aligned joint (RX, PZ, ...): a unit axis by construction
            continue
        axis = np.asarray(axis, dtype=float)
        if not (np.all(np.isfinite(axis)) and np.linalg.norm(axis) > 1e-9):
            raise InputError(f"{where}: joint {model.names[jid]!r} has the axis {axis.tolist()}; expected a "
                             "non-zero finite vector (e.g. <axis xyz=\"0 0 1\"/>)")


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
    Its ``limits`` are the URDF's, with a built-in datasheet profile
    (:data:`redres.limits.DATASHEETS`: the Panda's) laid over them.
    """
    if name not in EXAMPLE_ROBOTS:
        raise UnknownRobotError(name, EXAMPLE_ROBOTS)
    robot = load_urdf(_example_robot_data_dir() / EXAMPLE_ROBOTS[name])
    robot.source = {"builder": "example_robot", "name": name}
    if name in DATASHEETS:
        robot.limits = with_datasheet(robot.limits, DATASHEETS[name])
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
    if robot.limits is not None:  # the profile of the joints left
        reduced.limits = robot.limits.restrict(reduced.joint_names)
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
