"""Scenario families: a seed turns into one random scenario, deterministically.

A :class:`Family` wraps a *draw* function ``draw(rng, robot) -> ScenarioInstance``
(or ``(ScenarioInstance, extra parameters)``). :meth:`Family.build` gives it
``rng = numpy.random.default_rng(numpy.random.SeedSequence(seed))``, so a
scenario depends only on (family, robot, seed): no global random state, the
same numbers in any process, on any worker, in any order. Families that draw
in the same order share their draws: ``case1`` and ``case1-vel`` with the same
seed have the same start and circle (only the velocity limits differ), which
makes them a paired comparison too.

Built-in families (ranges in :attr:`Family.ranges`, printed in CAMPAIGN.md):

- ``case1``: the paper's arm (Table 1) with the limits (48), start uniform
  inside the limits with a 0.2 rad margin, a circle through the start's tool
  position with a random radius, plane orientation and direction (a uniformly
  random orthonormal pair u, w) and duration;
- ``case1-vel``: the same draws with the velocity limits (49) added;
- ``dual-arm``: the paper's dual arm (Case II), the limits (48) on both arms,
  random starts, a random circle of tool B relative to tool A (in A's frame),
  tool A inside a sphere of random radius about its start position;
- ``urdf``: an arm of example-robot-data (``panda``, 7 joints, its two
  finger joints locked; ``xarm7``; ``kinova``, Kinova's 6-joint Jaco² with
  three continuous joints), the URDF's position and velocity limits shrunk
  by ``shrink`` (0.75) about their middle, random start and circle. A
  continuous joint has no position limit: its start angle is uniform in
  [−π, π) and q0 holds one position per joint (its angle);
- ``case1-pose`` and ``urdf-pose`` (Panda by default): the draws of ``case1``
  and ``urdf`` with a full-pose task (:class:`~redres.tasks.FramePoseTask`,
  m = 6): the tool's start orientation held while its position draws the
  circle. The summaries report their orientation IAE [rad·s] apart.

Units: rad, rad/s, m, s.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from redres.constraints import Constraint, JointPositionLimits, JointVelocityLimits, SphereConstraint
from redres.errors import InputError, UnknownNameError
from redres.kinematics import Robot, example_robot, lock_joints, paper_arm, paper_dual_arm
from redres.pose_trajectories import HeldOrientation, pose_trajectory
from redres.study import ScenarioInstance
from redres.tasks import FramePoseTask, FramePositionTask, RelativePositionTask
from redres.trajectories import QuinticCircle
from redres_studies.paper import DQ_MAX, DQ_MIN, Q_MAX, Q_MIN

__all__ = [
    "Family", "UnknownFamilyError", "FAMILIES", "register_family", "get_family", "random_plane",
    "urdf_family", "START_MARGIN", "CASE1_RADIUS", "CASE1_DURATION", "DUAL_RADIUS", "DUAL_SPHERE",
    "DUAL_DURATION", "URDF_ARMS", "URDF_RADIUS", "URDF_DURATION",
]

START_MARGIN = 0.2  # [rad] the start is at least this far inside every position limit


class UnknownFamilyError(UnknownNameError):
    kind = "scenario family"


@dataclass(frozen=True)
class Family:
    """A named family of random scenarios.

    Parameters
    ----------
    name : str
        The family's name (``--family``).
    draw : callable ``(rng: numpy.random.Generator, robot: str) -> ScenarioInstance``
        or ``-> (ScenarioInstance, dict)``. It must draw every random number
        from ``rng``; the dict holds extra scenario parameters to record
        (numbers, strings or vectors).
    description : str
        One line for the report.
    robots : tuple of str
        The robots it accepts (``--robot``); the first is the default.
    ranges : mapping
        Parameter name → the range it is drawn from, as text (documentation).
    """

    name: str
    draw: Callable
    description: str = ""
    robots: tuple[str, ...] = ("default",)
    ranges: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self):
        if not (isinstance(self.name, str) and self.name):
            raise InputError(f"a family needs a non-empty name, got {self.name!r}")
        if not callable(self.draw):
            raise InputError(f"family {self.name!r}: draw must be callable, got {self.draw!r}")
        if not self.robots or not all(isinstance(r, str) and r for r in self.robots):
            raise InputError(f"family {self.name!r}: robots must be non-empty names, got {self.robots!r}")

    def build(self, seed: int, robot: str | None = None) -> tuple[ScenarioInstance, dict]:
        """The scenario of ``seed`` and its parameters (JSON-ready scalars and strings).

        Parameters always present: ``q0`` (JSON list [rad]), ``duration`` [s]
        (the trajectory's), ``dt`` [s], ``radius`` [m] (NaN when the
        trajectory has none), then the family's own.

        Raises
        ------
        InputError
            A negative or non-integer seed, a robot the family does not
            accept, or a draw that does not return a ScenarioInstance.
        """
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError(f"a seed must be an integer ≥ 0, got {seed!r}")
        robot = self.robots[0] if robot is None else robot
        if robot not in self.robots:
            raise InputError(f"family {self.name!r} takes the robots {list(self.robots)}, got {robot!r}")
        rng = np.random.default_rng(np.random.SeedSequence(int(seed)))
        out = self.draw(rng, robot)
        inst, extra = out if isinstance(out, tuple) else (out, {})
        if not isinstance(inst, ScenarioInstance):
            raise InputError(f"family {self.name!r} must return a ScenarioInstance, got {type(inst).__name__}")
        described = inst.trajectory.describe()
        params = {
            "q0": _json(inst.q0),
            "duration": float(described.get("duration", np.nan)),
            "dt": float(inst.dt),
            "radius": float(described.get("radius", np.nan)),
        }
        params.update({key: _json(value) for key, value in dict(extra).items()})
        return inst, params


def _json(value):
    """A scenario parameter as a scalar (float, int, str) or a JSON list (exact reprs)."""
    if isinstance(value, (str, bool, int, float)):
        return value
    arr = np.asarray(value)
    if arr.ndim == 0:
        return arr.item()
    return json.dumps(arr.tolist())


FAMILIES: dict[str, Family] = {}


def register_family(family: Family) -> Family:
    """Add ``family`` to the registry under its name (replacing one of the same name)."""
    if not isinstance(family, Family):
        raise InputError(f"register_family takes a Family, got {type(family).__name__}")
    FAMILIES[family.name] = family
    return family


def get_family(name: str) -> Family:
    """The registered family called ``name``; lists the valid names if unknown."""
    if isinstance(name, Family):
        return name
    if name not in FAMILIES:
        raise UnknownFamilyError(str(name), FAMILIES)
    return FAMILIES[name]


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


# --- case1 / case1-vel -------------------------------------------------------

CASE1_RADIUS = (0.05, 0.30)  # [m]
CASE1_DURATION = (5.0, 10.0)  # [s]


def _held_pose(arm: Robot, frame: str, q0, radius, duration, plane):
    """A pose task on ``frame`` and its reference: the circle through the start, the start orientation held."""
    task = FramePoseTask(arm, frame)
    x0 = task.value(q0)
    circle = QuinticCircle.through(x0[:3], radius, duration=duration, axes=plane)
    return task, pose_trajectory(circle, HeldOrientation(x0[3:], duration=duration))


def _case1(velocity: bool, pose: bool = False) -> Callable:
    def draw(rng: np.random.Generator, robot: str):
        arm = paper_arm("left")
        q0 = rng.uniform(Q_MIN + START_MARGIN, Q_MAX - START_MARGIN)
        radius = rng.uniform(*CASE1_RADIUS)
        duration = rng.uniform(*CASE1_DURATION)
        u, w = random_plane(rng)
        constraints: list[Constraint] = [JointPositionLimits(Q_MIN, Q_MAX, gain=1.0)]
        if velocity:
            constraints.append(JointVelocityLimits(DQ_MIN, DQ_MAX))
        if pose:
            task, traj = _held_pose(arm, "tool", q0, radius, duration, (u, w))
            inst = ScenarioInstance(arm, task, traj, constraints, q0)
            return inst, {"radius": radius, "plane_u": u, "plane_w": w}
        task = FramePositionTask(arm, "tool")
        inst = ScenarioInstance(arm, task, _circle(task, q0, radius, duration, (u, w)), constraints, q0)
        return inst, {"plane_u": u, "plane_w": w}

    return draw


_CASE1_RANGES = {
    "q0": f"uniform in the limits (48) with a {START_MARGIN} rad margin on each side",
    "radius": f"U{CASE1_RADIUS} m",
    "duration": f"U{CASE1_DURATION} s (quintic timing, one turn)",
    "plane": "uniformly random orthonormal (u, w): plane, orientation and direction",
    "dt": "1 ms",
}
register_family(Family("case1", _case1(False), "paper's arm, limits (48), random start and circle",
                       ("paper-arm",), _CASE1_RANGES))
register_family(Family("case1-vel", _case1(True),
                       "case1 with the velocity limits (49) (the same draws per seed)",
                       ("paper-arm",), {**_CASE1_RANGES, "velocity limits": "(49)"}))
register_family(Family("case1-pose", _case1(False, pose=True),
                       "case1 with a full-pose task: the tool's start orientation held while its position draws "
                       "the circle (the same draws per seed); m = 6, one degree of redundancy",
                       ("paper-arm",), {**_CASE1_RANGES, "task": "FramePoseTask, orientation held at the start's"}))


# --- dual-arm ----------------------------------------------------------------

DUAL_RADIUS = (0.05, 0.15)  # [m] relative circle
DUAL_SPHERE = (0.03, 0.08)  # [m] sphere about tool A's start
DUAL_DURATION = (4.0, 10.0)  # [s]


def _dual_arm(rng: np.random.Generator, robot: str):
    arms = paper_dual_arm()
    task = RelativePositionTask(arms, "A_tool", "B_tool")
    lower, upper = np.tile(Q_MIN, 2), np.tile(Q_MAX, 2)
    q0 = rng.uniform(lower + START_MARGIN, upper - START_MARGIN)
    radius = rng.uniform(*DUAL_RADIUS)
    sphere = rng.uniform(*DUAL_SPHERE)
    duration = rng.uniform(*DUAL_DURATION)
    u, w = random_plane(rng)
    centre = arms.forward_position(q0, "A_tool")
    constraints = [JointPositionLimits(lower, upper, gain=1.0),
                   SphereConstraint("A_tool", centre, sphere, gain=1.0, name="sphere[A_tool]")]
    inst = ScenarioInstance(arms, task, _circle(task, q0, radius, duration, (u, w)), constraints, q0)
    return inst, {"sphere_radius": sphere, "plane_u": u, "plane_w": w}


register_family(Family(
    "dual-arm", _dual_arm,
    "paper's dual arm (Case II), limits (48) on both arms, tool A in a sphere, relative circle",
    ("paper-dual-arm",),
    {"q0": f"uniform in the limits (48) of both arms with a {START_MARGIN} rad margin",
     "radius": f"U{DUAL_RADIUS} m (B relative to A, in A's frame)",
     "sphere_radius": f"U{DUAL_SPHERE} m about tool A's start",
     "duration": f"U{DUAL_DURATION} s", "plane": "uniformly random orthonormal (u, w)", "dt": "1 ms"},
))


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


def urdf_family(shrink: float = 0.75, name: str = "urdf", pose: bool = False) -> Family:
    """The ``urdf`` family with the URDF limits shrunk by ``shrink`` ∈ (0, 1] about their middle.

    With ``pose`` the task is the tool's full pose (start orientation held), drawn as the position family.
    """
    if not (isinstance(shrink, (int, float)) and 0 < shrink <= 1):
        raise InputError(f"shrink must be in (0, 1], got {shrink!r}")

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
        tuple(URDF_ARMS),
        {"q0": f"uniform in the shrunk limits with a margin of min({START_MARGIN} rad, a quarter of the range); "
               "a continuous joint's angle uniform in [-π, π)",
         "limits": f"URDF position limits shrunk × {shrink} about their middle; velocity limits × {shrink}",
         "radius": f"U{URDF_RADIUS} m", "duration": f"U{URDF_DURATION} s",
         "plane": "uniformly random orthonormal (u, w)", "dt": "1 ms",
         "robots": "panda (fingers locked), xarm7, kinova (3 continuous joints)"},
    )


register_family(urdf_family())
register_family(urdf_family(name="urdf-pose", pose=True))
