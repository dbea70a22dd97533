"""The ``case1-obstacles`` campaign family: the ``case1`` scenarios with random balls near the arm.

Each seed draws what ``case1`` draws (start, circle radius, duration, plane),
in the same order, then 1 to :data:`MAX_BALLS` balls of radius
U:data:`BALL_RADIUS` whose centres lie at U:data:`BALL_OFFSET` from a point
drawn uniformly on the arm's links at the start, in a uniformly random
direction. A ball is kept only if the start is at least
:data:`START_CLEARANCE` clear of it (beyond d_safe) and the tool's circle is
at least the link radius plus d_safe plus :data:`PATH_CLEARANCE` away from it,
so that every scenario is feasible for the task and starts inside its
constraints; draws that fail are drawn again (from the same generator, so
the scenario still depends on the seed only). The constraints are the limits
(48) and the distance rows (two per ball: the nearest link ↔ ball pairs,
d_safe = :data:`D_SAFE`, gain :data:`DISTANCE_GAIN`). The family registers
through the entry-point group ``redres.families``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from redres.collision import DH_LINK_RADIUS, NearestPairs, Obstacle, add_obstacles, capsule_geometry, link_pairs
from redres.constraints import DistanceConstraint, JointPositionLimits
from redres.family import Family
from redres.robots import paper_arm
from redres.study import ScenarioInstance
from redres.tasks import FramePositionTask

from .campaign.families import START_MARGIN, _circle, random_plane
from .paper import Q_MAX, Q_MIN
from .paper_families import CASE1_DURATION, CASE1_RADIUS

__all__ = ["MAX_BALLS", "BALL_RADIUS", "BALL_OFFSET", "D_SAFE", "DISTANCE_GAIN", "START_CLEARANCE",
           "PATH_CLEARANCE", "OBSTACLE_FAMILY"]

MAX_BALLS = 3
BALL_RADIUS = (0.04, 0.08)  # [m]
BALL_OFFSET = (0.12, 0.30)  # [m] from a point of the arm at the start
D_SAFE = 0.02  # [m]
#: Proposition-1 gain of the distance rows [1/s]. A pair becomes a row at the activation distance
#: (d_safe + 0.2 m) with its approach speed: it starts inside its virtual bound (ḋ + k (d − d_safe) ≥ 0)
#: up to 1 m/s. With k = 1 (up to 0.2 m/s) links approaching a ball at 0.25 m/s entered outside it,
#: where no weighting can bring them back (Theorem 1 assumes a start inside).
DISTANCE_GAIN = 5.0
START_CLEARANCE = 0.05  # [m] beyond d_safe
PATH_CLEARANCE = 0.02  # [m] between the tool's circle and a ball, beyond the link radius and d_safe
_TRIES = 200


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def _link_point(robot, q0, rng) -> np.ndarray:
    """A point drawn uniformly along the arm's link segments at q0 (by length)."""
    model, data = robot.model, robot.data
    robot.update(q0, np.zeros(robot.n))
    segments = []
    for j in range(1, model.njoints):
        start = data.oMi[j].translation
        ends = [data.oMi[c].translation for c in range(1, model.njoints) if model.parents[c] == j]
        ends += [data.oMf[f].translation for f in range(len(model.frames))
                 if model.frames[f].parentJoint == j and model.frames[f].type == pin.FrameType.OP_FRAME]
        segments += [(start.copy(), end.copy()) for end in ends if np.linalg.norm(end - start) > 1e-6]
    lengths = np.array([np.linalg.norm(b - a) for a, b in segments])
    i = rng.choice(len(segments), p=lengths / lengths.sum())
    a, b = segments[i]
    return a + rng.uniform() * (b - a)


def _draw(rng: np.random.Generator, robot: str):
    arm = paper_arm("left")
    task = FramePositionTask(arm, "tool")
    q0 = rng.uniform(Q_MIN + START_MARGIN, Q_MAX - START_MARGIN)
    radius = rng.uniform(*CASE1_RADIUS)
    duration = rng.uniform(*CASE1_DURATION)
    u, w = random_plane(rng)
    trajectory = _circle(task, q0, radius, duration, (u, w))
    path = np.array([trajectory(t)[0] for t in np.linspace(0.0, duration, 200)])
    geometry = capsule_geometry(arm)
    wanted = int(rng.integers(1, MAX_BALLS + 1))
    balls: list[Obstacle] = []
    for _ in range(_TRIES):
        if len(balls) == wanted:
            break
        ball_radius = rng.uniform(*BALL_RADIUS)
        centre = _link_point(arm, q0, rng) + rng.uniform(*BALL_OFFSET) * _unit(rng)
        if np.min(np.linalg.norm(path - centre, axis=1)) < ball_radius + DH_LINK_RADIUS + D_SAFE + PATH_CLEARANCE:
            continue
        x, y, z = (float(c) for c in centre)
        ball = Obstacle(f"ball{len(balls)}", "sphere", (ball_radius,), (x, y, z))
        trial = add_obstacles(capsule_geometry(arm), [ball])
        near = NearestPairs(arm, trial, link_pairs(trial, "joint", [ball.name]), 1, 10.0)
        arm.update(q0, np.zeros(arm.n))
        if near.compute(arm, np.zeros(arm.n)).distance[0] >= D_SAFE + START_CLEARANCE:
            balls.append(ball)
    if not balls:  # pragma: no cover - the ranges leave room in practice
        raise RuntimeError(f"no ball could be placed in {_TRIES} draws")
    add_obstacles(geometry, balls)
    pairs = link_pairs(geometry, "joint", [b.name for b in balls])
    # two rows per ball: two links may be near one ball at once
    distance = DistanceConstraint(geometry, pairs, D_SAFE, rows=min(len(pairs), 2 * len(balls)),
                                  gain=DISTANCE_GAIN, name="distance[arm-balls]")
    constraints = [JointPositionLimits(Q_MIN, Q_MAX, gain=1.0), distance]
    inst = ScenarioInstance(arm, task, trajectory, constraints, q0)
    return inst, {"plane_u": u, "plane_w": w, "balls": len(balls),
                  "ball_centers": np.array([b.center for b in balls]).ravel(),
                  "ball_radii": np.array([b.size[0] for b in balls])}


OBSTACLE_FAMILY = Family(
    "case1-obstacles", _draw,
    "case1 with 1-3 random balls near the arm; the nearest link-ball distance kept above d_safe",
    ("paper-arm",),
    {"q0, radius, duration, plane": "as case1 (the same draws per seed)",
     "balls": f"1 to {MAX_BALLS}, radius U{BALL_RADIUS} m, centre at U{BALL_OFFSET} m from a point of the "
              "arm at the start, random direction",
     "kept if": f"start ≥ d_safe + {START_CLEARANCE} m from it; tool circle ≥ link radius + d_safe + "
                f"{PATH_CLEARANCE} m from it",
     "distance": f"nearest link capsule (radius {DH_LINK_RADIUS} m) ↔ ball, d_safe = {D_SAFE} m, "
                 f"gain {DISTANCE_GAIN} /s", "dt": "1 ms"},
)
