"""The paper's scenario families for campaigns: its arms and limits, random starts and circles.

They register through the entry-point group ``redres.families`` (see
pyproject.toml) like any outside family; the campaign engine never imports
this module. Ranges in :attr:`redres.Family.ranges`, printed in CAMPAIGN.md:

- ``case1``: the paper's arm (Table 1) with the limits (48), start uniform
  inside the limits with a 0.2 rad margin, a circle through the start's tool
  position with a random radius, plane orientation and direction (a uniformly
  random orthonormal pair u, w) and duration;
- ``case1-vel``: the same draws with the velocity limits (49) added;
- ``case1-fast``: ``case1`` with faster circles: one turn in U(4, 8) s, radius
  U(0.05, 0.25) m, random planes (the same arm, limits and start draws; its
  own seeds, not paired with ``case1``'s);
- ``case1-pose``: the draws of ``case1`` with a full-pose task
  (:class:`~redres.tasks.FramePoseTask`, m = 6): the tool's start orientation
  held while its position draws the circle;
- ``dual-arm``: the paper's dual arm (Case II), the limits (48) on both arms,
  random starts, a random circle of tool B relative to tool A (in A's frame),
  tool A inside a sphere of random radius about its start position;
- ``case1-obstacles``: :mod:`redres_studies.paper_obstacles`.

Families that draw in the same order share their draws: ``case1`` and
``case1-vel`` with the same seed have the same start and circle (only the
velocity limits differ), which makes them a paired comparison too.

Units: rad, rad/s, m, s.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from redres.constraints import Constraint, JointPositionLimits, JointVelocityLimits, SphereConstraint
from redres.family import Family
from redres.robots import paper_arm, paper_dual_arm
from redres.study import ScenarioInstance
from redres.tasks import FramePositionTask, RelativePositionTask

from .campaign.families import START_MARGIN, _circle, _held_pose, random_plane
from .paper import DQ_MAX, DQ_MIN, Q_MAX, Q_MIN

__all__ = ["CASE1", "CASE1_VELOCITY", "CASE1_POSE", "CASE1_FAST", "DUAL_ARM", "CASE1_RADIUS", "CASE1_DURATION",
           "FAST_RADIUS", "FAST_DURATION", "DUAL_RADIUS", "DUAL_SPHERE", "DUAL_DURATION"]


# --- case1 / case1-vel -------------------------------------------------------

CASE1_RADIUS = (0.05, 0.30)  # [m]
CASE1_DURATION = (5.0, 10.0)  # [s]
FAST_RADIUS = (0.05, 0.25)  # [m] case1-fast
FAST_DURATION = (4.0, 8.0)  # [s] case1-fast: one turn


def _case1(velocity: bool, pose: bool = False, radii: tuple[float, float] = CASE1_RADIUS,
           durations: tuple[float, float] = CASE1_DURATION) -> Callable:
    def draw(rng: np.random.Generator, robot: str):
        arm = paper_arm("left")
        q0 = rng.uniform(Q_MIN + START_MARGIN, Q_MAX - START_MARGIN)
        radius = rng.uniform(*radii)
        duration = rng.uniform(*durations)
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
CASE1 = Family("case1", _case1(False), "paper's arm, limits (48), random start and circle",
                       ("paper-arm",), _CASE1_RANGES)
CASE1_VELOCITY = Family("case1-vel", _case1(True),
                       "case1 with the velocity limits (49) (the same draws per seed)",
                       ("paper-arm",), {**_CASE1_RANGES, "velocity limits": "(49)"})
CASE1_POSE = Family("case1-pose", _case1(False, pose=True),
                       "case1 with a full-pose task: the tool's start orientation held while its position draws "
                       "the circle (the same draws per seed); m = 6, one degree of redundancy",
                       ("paper-arm",), {**_CASE1_RANGES, "task": "FramePoseTask, orientation held at the start's"})

CASE1_FAST = Family("case1-fast", _case1(False, radii=FAST_RADIUS, durations=FAST_DURATION),
                    "case1 with faster circles: one turn in 4-8 s, radius 0.05-0.25 m, random planes",
                    ("paper-arm",),
                    {**_CASE1_RANGES, "radius": f"U{FAST_RADIUS} m",
                     "duration": f"U{FAST_DURATION} s (quintic timing, one turn)"})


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


DUAL_ARM = Family(
    "dual-arm", _dual_arm,
    "paper's dual arm (Case II), limits (48) on both arms, tool A in a sphere, relative circle",
    ("paper-dual-arm",),
    {"q0": f"uniform in the limits (48) of both arms with a {START_MARGIN} rad margin",
     "radius": f"U{DUAL_RADIUS} m (B relative to A, in A's frame)",
     "sphere_radius": f"U{DUAL_SPHERE} m about tool A's start",
     "duration": f"U{DUAL_DURATION} s", "plane": "uniformly random orthonormal (u, w)", "dt": "1 ms"},
)
