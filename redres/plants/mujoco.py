"""``mujoco``: the ``dynamic`` plant's joint controller on the robot simulated by MuJoCo (optional extra).

Needs ``pip install "redres[mujoco]"``; without it, ``--plant mujoco`` is
refused before any run, saying so. The robot's URDF (a robot built by
:func:`redres.robots.load_urdf` or :func:`redres.robots.example_robot`, its
locked joints made fixed) is read by MuJoCo with its visual and collision
geometry removed (the meshes are not needed: only the links' inertias are),
static bodies fused. MuJoCo's own joint terms are set to what ``dynamic``
models: no armature, no dry friction (``frictionloss``), no joint limits or
contacts, and the viscous friction b as each joint's ``damping``. Gravity
is the same (−9.81 m/s² along z).

Each period is ``substeps`` steps of MuJoCo's RK4 integrator (timestep
dt / substeps) under the torque of :class:`~redres.plants.dynamic.DynamicPlant`'s
computed-torque law (Pinocchio's RNEA on the controller's model, from the
state MuJoCo reports), applied as generalized forces (``qfrc_applied``) and
saturated the same way; ``qpos`` / ``qvel`` are read back after every step.
Without ``torque_hold`` the torque is recomputed at every MuJoCo step (held
over its RK4 stages).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..kinematics import Robot
from ..robots import EXAMPLE_ROBOTS, _example_robot_data_dir
from .dynamic import DynamicPlant

__all__ = ["MujocoPlant", "mujoco_model", "mujoco_substep"]

_INSTALL = 'pip install "redres[mujoco]"'


def _mujoco():
    """The ``mujoco`` module, or an InputError saying how to install it."""
    try:
        import mujoco
    except ImportError as exc:
        raise InputError(f"plant 'mujoco' needs MuJoCo, which is not installed ({exc}): {_INSTALL}") from None
    return mujoco


def _urdf_path(robot: Robot) -> Path:
    source = robot.source or {}
    if source.get("builder") == "load_urdf":
        return Path(source["path"])
    if source.get("builder") == "example_robot":
        return _example_robot_data_dir() / EXAMPLE_ROBOTS[source["name"]]
    raise InputError(f"plant 'mujoco': robot {robot.name!r} was not built from a URDF (built by "
                     f"{source.get('builder', 'unknown code')!r}); MuJoCo loads a URDF robot "
                     "(redres.robots.load_urdf or example_robot)")


def _urdf_for_mujoco(text: str, locked: list[str]) -> str:
    """The URDF without visual and collision elements, the ``locked`` joints fixed, MuJoCo's compiler options added."""
    text = re.sub(r"<visual\b.*?</visual>|<visual\b[^>]*/>", "", text, flags=re.S)
    text = re.sub(r"<collision\b.*?</collision>|<collision\b[^>]*/>", "", text, flags=re.S)
    for joint in locked:
        text, count = re.subn(rf'(<joint\b[^>]*\bname="{re.escape(joint)}"[^>]*\btype=")\w+(")', r"\1fixed\2", text)
        if not count:
            text = re.sub(rf'(<joint\b[^>]*\btype=")\w+("[^>]*\bname="{re.escape(joint)}")', r"\1fixed\2", text)
    options = '<mujoco><compiler discardvisual="true" fusestatic="true" balanceinertia="false"/></mujoco>'
    return re.sub(r"(<robot\b[^>]*>)", r"\1" + options, text, count=1)


def mujoco_model(robot: Robot, timestep: float, friction: np.ndarray):
    """The robot's URDF as a MuJoCo model (module docstring), with its joints in the robot's order.

    Returns (model, qpos index (n,), qvel index (n,)).

    Raises
    ------
    InputError
        MuJoCo is missing, the robot has no URDF, MuJoCo cannot read it, or its joints are not the robot's.
    """
    mujoco = _mujoco()
    path = _urdf_path(robot)
    text = _urdf_for_mujoco(path.read_text(), list((robot.source or {}).get("locked", [])))
    try:
        model = mujoco.MjModel.from_xml_string(text)
    except Exception as exc:  # MuJoCo's parser raises ValueError with its message
        raise InputError(f"plant 'mujoco': MuJoCo cannot read the URDF {str(path)!r} of robot {robot.name!r} "
                         f"({type(exc).__name__}: {exc})") from exc
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    if sorted(names) != sorted(robot.joint_names):
        raise InputError(f"plant 'mujoco': MuJoCo's joints of {robot.name!r} are {names}, the robot's "
                         f"{robot.joint_names}")
    joints = [names.index(name) for name in robot.joint_names]
    moving = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    if any(int(model.jnt_type[j]) not in moving for j in joints):
        raise InputError(f"plant 'mujoco': robot {robot.name!r} has a joint MuJoCo reads as neither a hinge nor a "
                         "slide (a continuous joint?); only revolute and prismatic joints are supported")
    qpos, qvel = model.jnt_qposadr[joints], model.jnt_dofadr[joints]
    model.opt.timestep = timestep
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.gravity[:] = robot.model.gravity.linear
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    model.jnt_limited[:] = 0
    model.dof_armature[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    model.dof_damping[:] = 0.0
    model.dof_damping[qvel] = friction
    return model, qpos, qvel


def mujoco_substep(robot: Robot, q0: np.ndarray, dq0: np.ndarray, h: float, friction: np.ndarray) -> Callable:
    """``substep(q, q̇, s, force) → (q, q̇)``: one MuJoCo step of h [s] under ``force(q, q̇, s)`` (n,) held over it.

    MuJoCo holds the state (started at q0, q̇0): ``q`` and ``q̇`` are the ones it returned last (the loop
    passes them back); they are read from ``qpos`` / ``qvel`` after every step.
    """
    mujoco = _mujoco()
    model, qpos, qvel = mujoco_model(robot, h, friction)
    data = mujoco.MjData(model)
    data.qpos[qpos], data.qvel[qvel] = q0, dq0
    mujoco.mj_forward(model, data)
    step, applied = mujoco.mj_step, data.qfrc_applied

    def substep(q: np.ndarray, v: np.ndarray, s: float, force: Callable) -> tuple[np.ndarray, np.ndarray]:
        applied[qvel] = force(q, v, s)
        step(model, data)
        return data.qpos[qpos], data.qvel[qvel]  # fancy indexing: fresh arrays

    return substep


class MujocoPlant(DynamicPlant):
    """:class:`DynamicPlant`'s joint controller on MuJoCo's simulation of the robot (module docstring).

    Parameters: those of :class:`DynamicPlant` (``friction`` is MuJoCo's joint damping).
    """

    name = "mujoco"
    description = ("the dynamic plant's computed-torque joint controller on the robot's URDF simulated by MuJoCo "
                   f"(RK4; optional: {_INSTALL})")

    def __init__(self, kp=400.0, kd=40.0, substeps=2, friction=0.1, saturate=True, torque_hold=True):
        _mujoco()  # refused here, before any run, when the extra is missing
        super().__init__(kp=kp, kd=kd, substeps=substeps, friction=friction, saturate=saturate,
                         torque_hold=torque_hold)

    def check_robot(self, robot: Robot) -> None:
        """:meth:`DynamicPlant.check_robot`, and a robot MuJoCo can load from its URDF."""
        super().check_robot(robot)
        if not robot.vector_space:
            raise InputError(f"plant 'mujoco': robot {robot.name!r} has continuous joints "
                             f"({', '.join(robot.continuous_joints)}); only revolute and prismatic joints are "
                             "supported")
        _urdf_path(robot)

    def _physics(self, robot: Robot, q0: np.ndarray, dq0: np.ndarray, h: float, friction: np.ndarray) -> Callable:
        return mujoco_substep(robot, q0, dq0, h, friction)
