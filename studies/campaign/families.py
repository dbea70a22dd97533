"""Scenario families: a seed turns into one random scenario, deterministically.

A :class:`Family` wraps a *draw* function ``draw(rng, robot) -> ScenarioInstance``
(or ``(ScenarioInstance, extra parameters)``). :meth:`Family.build` gives it
``rng = numpy.random.default_rng(numpy.random.SeedSequence(seed))``, so a
scenario depends only on (family, robot, seed): no global random state, the
same numbers in any process, on any worker, in any order. Families that draw
in the same order share their draws: ``case1`` and ``case1-vel`` with the same
seed have the same start and circle (only the velocity limits differ), which
makes them a paired comparison too.

The family type, its registry and the entry-point group ``redres.families``
are the core's (:mod:`redres.family`, re-exported here); this module holds the
helpers families share (:func:`random_plane`, the start margin) and the
families of robots outside the paper. The paper's families (``case1``,
``case1-vel``, ``case1-fast``, ``case1-pose``, ``dual-arm``, ``case1-obstacles``) live on the
paper's side (:mod:`redres_studies.paper_families`) and register through the
same group. Families here (ranges in :attr:`Family.ranges`, printed in CAMPAIGN.md):

- ``urdf``: an arm of example-robot-data (``panda``, 7 joints, its two
  finger joints locked; ``xarm7``; ``kinova``, Kinova's 6-joint Jaco² with
  three continuous joints), the URDF's position and velocity limits shrunk
  by ``shrink`` (0.75) about their middle, random start and circle. A
  continuous joint has no position limit: its start angle is uniform in
  [−π, π) and q0 holds one position per joint (its angle);
- ``urdf-pose`` (Panda by default): the draws of ``urdf`` with a full-pose
  task (:class:`~redres.tasks.FramePoseTask`, m = 6): the tool's start
  orientation held while its position draws the circle. The summaries report
  its orientation IAE [rad·s] apart;
- ``urdf-deploy``: the ``urdf`` Panda with the URDF's own position and
  velocity limits (not shrunk) as constraints, random start and circle as in
  ``urdf``, and the Panda datasheet's limits on the command as *optional*
  constraints (:func:`redres.study.enforceable`): acceleration, jerk, torque
  and the viability rows of the position limits at the datasheet's
  accelerations. A method enforces those it can express; the others are left
  out of its run and named in the row's ``unenforced``. Every run is judged
  (``deployable``) against the same datasheet.

Units: rad, rad/s, m, s.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np

from redres.constraints import (
    Constraint,
    JointAccelerationLimits,
    JointJerkLimits,
    JointPositionLimits,
    JointTorqueLimits,
    JointVelocityLimits,
    ViabilityLimits,
)
from redres.errors import InputError, UnknownFamilyError
from redres.family import Family, available_families, get_family, register_family
from redres.kinematics import Robot
from redres.pose_trajectories import HeldOrientation, pose_trajectory
from redres.robots import example_robot, lock_joints
from redres.study import ScenarioInstance
from redres.tasks import FramePoseTask, FramePositionTask
from redres.trajectories import QuinticCircle

__all__ = [
    "Family", "UnknownFamilyError", "FAMILIES", "register_family", "get_family", "random_plane",
    "urdf_family", "START_MARGIN", "URDF_ARMS", "URDF_RADIUS", "URDF_DURATION", "URDF", "URDF_POSE", "URDF_DEPLOY",
    "datasheet_constraints", "DATASHEET_BLOCKS",
]

START_MARGIN = 0.2  # [rad] the start is at least this far inside every position limit


class _Families(Mapping[str, Family]):
    """The registered families as a read-only mapping (:func:`redres.available_families`, read live)."""

    def __getitem__(self, name: str) -> Family:
        return available_families()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(available_families())

    def __len__(self) -> int:
        return len(available_families())


#: Name → family, read from the registry at each access (kept for scripts that read it).
FAMILIES: Mapping[str, Family] = _Families()


def random_plane(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A uniformly random orthonormal pair (u, w) (3,) (Gram–Schmidt on two Gaussian vectors).

    It fixes the circle's plane, its orientation and its direction (about u × w).
    """
    a, b = rng.standard_normal((2, 3))
    u = a / np.linalg.norm(a)
    w = b - (b @ u) * u
    return u, w / np.linalg.norm(w)


def _circle(task, q0, radius, duration, plane) -> QuinticCircle:
    return QuinticCircle.through(task.value(q0), radius, duration=duration, axes=plane)


def _held_pose(arm: Robot, frame: str, q0, radius, duration, plane):
    """A pose task on ``frame`` and its reference: the circle through the start, the start orientation held."""
    task = FramePoseTask(arm, frame)
    x0 = task.value(q0)
    circle = QuinticCircle.through(x0[:3], radius, duration=duration, axes=plane)
    return task, pose_trajectory(circle, HeldOrientation(x0[3:], duration=duration))


# --- urdf --------------------------------------------------------------------

#: robot → (tool frame, joints locked at their neutral value)
URDF_ARMS = {
    "panda": ("panda_hand_tcp", ("panda_finger_joint1", "panda_finger_joint2")),
    "xarm7": ("link_eef", ()),
    "kinova": ("j2s6s200_end_effector", ()),
}
URDF_RADIUS = (0.05, 0.20)  # [m]
URDF_DURATION = (5.0, 10.0)  # [s]


def _arm(name: str) -> Robot:
    """The arm ``name`` of example-robot-data, extra joints locked (pin.buildReducedModel)."""
    robot = example_robot(name)
    locked = URDF_ARMS[name][1]
    return lock_joints(robot, locked) if locked else robot


def urdf_family(shrink: float = 0.75, name: str = "urdf", pose: bool = False,
                robots: tuple[str, ...] = tuple(URDF_ARMS)) -> Family:
    """The ``urdf`` family with the URDF limits shrunk by ``shrink`` ∈ (0, 1] about their middle.

    With ``pose`` the task is the tool's full pose (start orientation held), drawn as the position family.
    ``robots``: the arms of :data:`URDF_ARMS` it takes (the first is the default).
    """
    if not (isinstance(shrink, (int, float)) and 0 < shrink <= 1):
        raise InputError(f"shrink must be in (0, 1], got {shrink!r}")
    unknown = [r for r in robots if r not in URDF_ARMS]
    if unknown or not robots:
        raise InputError(f"urdf_family takes robots among {list(URDF_ARMS)}, got {list(robots)!r}")

    def draw(rng: np.random.Generator, robot: str):
        arm = _arm(robot)
        bounded = ~arm.continuous  # a continuous joint has no position limit (±inf)
        lo, hi = (np.where(bounded, limit, 0.0) for limit in arm.position_limits())
        mid, half = (lo + hi) / 2, shrink * (hi - lo) / 2
        lower, upper = np.where(bounded, mid - half, -np.inf), np.where(bounded, mid + half, np.inf)
        vmax = shrink * arm.velocity_limits()
        margin = np.minimum(START_MARGIN, 0.25 * (upper - lower))
        q0 = rng.uniform(np.where(bounded, lower + margin, -np.pi), np.where(bounded, upper - margin, np.pi))
        radius = rng.uniform(*URDF_RADIUS)
        duration = rng.uniform(*URDF_DURATION)
        u, w = random_plane(rng)
        constraints: list[Constraint] = [JointPositionLimits(lower, upper, gain=1.0), JointVelocityLimits(-vmax, vmax)]
        if pose:
            task, traj = _held_pose(arm, URDF_ARMS[robot][0], q0, radius, duration, (u, w))
            inst = ScenarioInstance(arm, task, traj, constraints, q0)
            return inst, {"radius": radius, "shrink": shrink, "plane_u": u, "plane_w": w}
        task = FramePositionTask(arm, URDF_ARMS[robot][0])
        inst = ScenarioInstance(arm, task, _circle(task, q0, radius, duration, (u, w)), constraints, q0)
        return inst, {"shrink": shrink, "plane_u": u, "plane_w": w}

    what = "full pose (start orientation held) of the tool, " if pose else ""
    return Family(
        name, draw, f"arm of example-robot-data, {what}URDF limits × {shrink}, random start and circle",
        tuple(robots),
        {"q0": f"uniform in the shrunk limits with a margin of min({START_MARGIN} rad, a quarter of the range); "
               "a continuous joint's angle uniform in [-π, π)",
         "limits": f"URDF position limits shrunk × {shrink} about their middle; velocity limits × {shrink}",
         "radius": f"U{URDF_RADIUS} m", "duration": f"U{URDF_DURATION} s",
         "plane": "uniformly random orthonormal (u, w)", "dt": "1 ms",
         "robots": "panda (fingers locked), xarm7, kinova (3 continuous joints)"},
    )


#: The families of this module, registered as the entry points ``urdf``, ``urdf-pose`` and ``urdf-deploy``.
URDF = urdf_family()
URDF_POSE = urdf_family(name="urdf-pose", pose=True)


def _deploy_family() -> Family:
    """``urdf-deploy``: the Panda of ``urdf`` with its own (unshrunk) URDF limits as constraints,
    judged against its full datasheet profile (:data:`redres.limits.PANDA_DATASHEET`)."""
    base = urdf_family(shrink=1.0, name="urdf-deploy", robots=("panda",))
    ranges = {**base.ranges,
              "limits": "the URDF's own position and velocity limits (not shrunk) as constraints",
              "robots": "panda (example-robot-data's panda.urdf, finger joints locked at 0)",
              "profile": "Franka Emika Panda datasheet: acceleration, jerk, torque, torque rate "
                         "(the deployable verdict; all but the torque rate also optional constraints)",
              "command limits": "datasheet acceleration, jerk, torque and viability (braking at the datasheet "
                                "acceleration) as optional constraints: each method enforces those it can express"}
    def draw(rng: np.random.Generator, robot: str):
        inst, extra = base.draw(rng, robot)
        inst.constraints.extend(datasheet_constraints(inst.robot))
        return inst, extra

    return Family(base.name, draw,
                  "Panda, its URDF position and velocity limits, random start and circle, the datasheet's "
                  "limits on the command where a method can express them; judged against the datasheet",
                  base.robots, ranges)


#: The blocks :func:`datasheet_constraints` makes, by name → the deployability ratio that judges each (None: none).
DATASHEET_BLOCKS = {"datasheet-acceleration": "acc_ratio", "datasheet-viability": None,
                    "datasheet-jerk": "jerk_ratio", "datasheet-torque": "torque_ratio"}


def datasheet_constraints(robot: Robot) -> list[Constraint]:
    """The robot's limit profile as optional constraints: acceleration, jerk, torque, viability.

    Each kind the profile knows for every joint becomes one block with
    ``optional = True`` (:func:`redres.study.enforceable`); the viability
    rows use the profile's position range and accelerations.

    Raises
    ------
    InputError
        A robot without a limit profile.
    """
    profile = robot.limits
    if profile is None:
        raise InputError(f"robot {robot.model.name!r} has no limit profile; datasheet constraints need one")
    profile = profile.restrict(robot.joint_names)
    blocks: list[Constraint] = []
    if profile.has("acceleration"):
        blocks.append(JointAccelerationLimits(profile.acceleration, name="datasheet-acceleration"))
        if profile.has("position"):
            blocks.append(ViabilityLimits(profile.position_lower, profile.position_upper, profile.acceleration,
                                          name="datasheet-viability"))
    if profile.has("jerk"):
        blocks.append(JointJerkLimits(profile.jerk, name="datasheet-jerk"))
    if profile.has("torque"):
        blocks.append(JointTorqueLimits(profile.torque, name="datasheet-torque"))
    for block in blocks:
        block.optional = True  # type: ignore[attr-defined]
    return blocks


URDF_DEPLOY = _deploy_family()
