"""Collision geometry for distance constraints: the robot's links, obstacles and candidate pairs.

Everything is a Pinocchio ``GeometryModel`` whose shapes are coal's (spheres,
boxes, capsules, meshes), so that distances come from coal through
``pin.computeDistances``:

- :func:`capsule_geometry`: a capsule per link of a DH arm (or any model),
  from each joint's origin to each child joint's and tool frame's origin;
  the paper gives no collision geometry for its arm, so the radii are ours
  (:data:`DH_LINK_RADIUS` by default, one per joint if given);
- :func:`urdf_collision_geometry`: a URDF's own collision geometry
  (``pin.buildGeomFromUrdf`` with ``COLLISION``);
- :class:`Obstacle` and :func:`add_obstacles`: spheres, boxes and capsules
  placed in the world (to move one along a path, give the path to the
  :class:`~redres.constraints.DistanceConstraint`: ``paths={name: path}``);
- :func:`link_pairs`, :func:`self_collision_pairs`: candidate pairs by name.

Lengths in m. Object names are ``<joint>_link<k>`` for the capsules.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..kinematics import Robot
from ..robots import link_end_points
from ..validation import as_vector, positive_number

__all__ = ["DH_LINK_RADIUS", "Obstacle", "capsule_geometry", "urdf_collision_geometry", "add_obstacles",
           "link_pairs", "self_collision_pairs", "shape_core"]

#: Default capsule radius of a DH arm's links [m] (about a Baxter arm's link).
DH_LINK_RADIUS = 0.06
_SHAPES = ("sphere", "box", "capsule")


def _coal():
    import coal  # installed with Pinocchio (its collision back-end)

    return coal


def _segment(name: str, joint: int, end: np.ndarray, radius: float) -> pin.GeometryObject | None:
    """A capsule about the segment 0 → ``end`` in joint ``joint``'s frame; None for a point."""
    length = float(np.linalg.norm(end))
    if length < 1e-6:
        return None
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), end / length).matrix()
    return pin.GeometryObject(name, joint, pin.SE3(rotation, end / 2), _coal().Capsule(radius, length))


def capsule_geometry(robot: Robot, radius: float | Sequence[float] = DH_LINK_RADIUS) -> pin.GeometryModel:
    """A capsule per link of ``robot``: from each joint's origin to its children's origins.

    Parameters
    ----------
    robot : the robot (its Pinocchio model gives the joint placements).
    radius : one radius [m] for every link, or one per joint (n,) in joint order.

    Returns
    -------
    A ``pin.GeometryModel`` with the objects ``<joint>_link<k>`` (k: the k-th
    child of the joint, tool frames included), no collision pairs.

    Raises
    ------
    InputError
        For a radius that is not a positive number, or the wrong number of radii.
    """
    model = robot.model
    if np.ndim(radius) == 0:
        radii = [positive_number(radius, "capsule_geometry: radius [m]")] * robot.n
    else:
        radii = [positive_number(r, f"capsule_geometry: radius[{i}] [m]")
                 for i, r in enumerate(cast(Sequence[float], radius))]
        if len(radii) != robot.n:
            raise InputError(f"capsule_geometry: {len(radii)} radii given for a robot with {robot.n} joints")
    geom = pin.GeometryModel()
    for j in range(1, model.njoints):
        for k, end in enumerate(link_end_points(model, j)):
            obj = _segment(f"{model.names[j]}_link{k}", j, end, radii[j - 1])
            if obj is not None:
                geom.addGeometryObject(obj)
    return geom


def urdf_collision_geometry(robot: Robot) -> pin.GeometryModel:
    """The collision geometry of a URDF robot (from ``robot.source``), as Pinocchio loads it.

    Raises
    ------
    InputError
        When the robot was not loaded from a URDF, or its meshes cannot be found.
    """
    from ..robots import EXAMPLE_ROBOTS, _example_robot_data_dir

    source = robot.source or {}
    if source.get("builder") == "example_robot":
        path = _example_robot_data_dir() / EXAMPLE_ROBOTS[source["name"]]
    elif source.get("builder") == "load_urdf":
        path = Path(source["path"])
    else:
        raise InputError(f"robot {robot.name!r} was not loaded from a URDF (source {source!r}); "
                         f"use capsule_geometry for it")
    packages = [str(p) for p in (path.parent, *path.parents[:4])]
    if source.get("builder") == "example_robot":
        packages.append(str(_example_robot_data_dir().parent.parent))
    try:
        model = pin.buildModelFromUrdf(str(path))
        geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION, package_dirs=packages)
    except Exception as exc:  # Pinocchio's loader raises ValueError/RuntimeError
        raise InputError(f"the collision geometry of {str(path)!r} cannot be loaded "
                         f"({type(exc).__name__}: {exc})") from exc
    if source.get("locked"):
        ids = [model.getJointId(name) for name in source["locked"]]
        model, geom = pin.buildReducedModel(model, geom, ids, pin.neutral(model))
    return geom


@dataclass(frozen=True)
class Obstacle:
    """A shape fixed in the world.

    ``shape``: "sphere" (``size`` = (radius,)), "box" (``size`` = the three
    side lengths) or "capsule" (``size`` = (radius, length), axis along the
    local z); ``center`` (3,) [m] and ``rotation`` (3, 3) place it.
    """

    name: str
    shape: str
    size: tuple[float, ...]
    center: tuple[float, float, float]
    rotation: tuple = field(default=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputError(f"an obstacle needs a name (str), got {self.name!r}")
        if self.shape not in _SHAPES:
            raise InputError(f"obstacle {self.name!r}: shape must be one of {_SHAPES}, got {self.shape!r}")
        count = {"sphere": 1, "box": 3, "capsule": 2}[self.shape]
        size = np.atleast_1d(np.asarray(self.size, dtype=object))
        if size.size != count:
            raise InputError(f"obstacle {self.name!r}: a {self.shape} needs {count} size value(s), got {self.size!r}")
        sizes = tuple(positive_number(s, f"obstacle {self.name!r}: size") for s in size)
        object.__setattr__(self, "size", sizes)
        object.__setattr__(self, "center", tuple(as_vector(self.center, 3, f"obstacle {self.name!r}: center")))
        rot = np.asarray(self.rotation, dtype=float)
        if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
            raise InputError(f"obstacle {self.name!r}: rotation must be a 3x3 rotation matrix, got {self.rotation!r}")

    def geometry_object(self) -> pin.GeometryObject:
        """The obstacle as a ``pin.GeometryObject`` attached to the world (joint 0)."""
        coal = _coal()
        if self.shape == "sphere":
            shape = coal.Sphere(*self.size)
        elif self.shape == "box":
            shape = coal.Box(*self.size)
        else:
            shape = coal.Capsule(*self.size)
        placement = pin.SE3(np.asarray(self.rotation, dtype=float), np.asarray(self.center, dtype=float))
        return pin.GeometryObject(self.name, 0, placement, shape)

    def describe(self) -> dict:
        """Plain data for run records."""
        return {"name": self.name, "shape": self.shape, "size": list(self.size), "center": list(self.center),
                "rotation": np.asarray(self.rotation, dtype=float).tolist()}


def add_obstacles(geometry: pin.GeometryModel, obstacles: Sequence[Obstacle]) -> pin.GeometryModel:
    """Add ``obstacles`` to ``geometry`` (in place; returned for chaining).

    Raises
    ------
    InputError
        For an object that is not an :class:`Obstacle`, or a name already in ``geometry``.
    """
    for obs in obstacles:
        if not isinstance(obs, Obstacle):
            raise InputError(f"expected Obstacle objects, got {obs!r}")
        if geometry.existGeometryName(obs.name):
            raise InputError(f"obstacle name {obs.name!r} is already used in the geometry model")
        geometry.addGeometryObject(obs.geometry_object())
    return geometry


def _names(geometry: pin.GeometryModel) -> list[str]:
    return [g.name for g in geometry.geometryObjects]


def link_pairs(geometry: pin.GeometryModel, first: Sequence[str] | str, second: Sequence[str] | str
               ) -> list[tuple[str, str]]:
    """Every pair (a, b), a in ``first`` and b in ``second``: object names, or a name prefix (str).

    A prefix selects every object whose name starts with it (``"A_"``: arm A's
    links of the dual arm; ``""``: every object).

    Raises
    ------
    InputError
        For an unknown name, or a prefix that selects nothing.
    """
    names = _names(geometry)

    def pick(sel):
        if isinstance(sel, str):
            out = [n for n in names if n.startswith(sel)]
            if not out:
                raise InputError(f"no geometry object's name starts with {sel!r} (objects: {names})")
            return out
        for n in sel:
            if n not in names:
                raise InputError(f"unknown geometry object {n!r} (objects: {names})")
        return list(sel)

    a, b = pick(first), pick(second)
    return [(x, y) for x in a for y in b if x != y]


def self_collision_pairs(robot: Robot, geometry: pin.GeometryModel, *, skip_adjacent: bool = True
                         ) -> list[tuple[str, str]]:
    """Pairs of the robot's own links, without pairs on one joint and (by default) on a parent and its child.

    Links of adjacent joints share a joint and always touch; they are not candidates.
    """
    model = robot.model
    objs = [g for g in geometry.geometryObjects if g.parentJoint > 0]
    out = []
    for i, a in enumerate(objs):
        for b in objs[i + 1:]:
            ja, jb = a.parentJoint, b.parentJoint
            if ja == jb or (skip_adjacent and (model.parents[ja] == jb or model.parents[jb] == ja)):
                continue
            out.append((a.name, b.name))
    return out


def shape_core(obj: pin.GeometryObject) -> tuple[float, float, bool]:
    """``(radius, half_length, analytic)`` of a shape seen as a swept sphere [m].

    A sphere is a point swept by its radius (half length 0), a capsule a
    segment along its local z swept by its radius; both are ``analytic``
    (the distance's second derivative has a closed form). Every other shape
    (box, mesh...) is its own core: (0, 0, False).
    """
    coal = _coal()
    shape = obj.geometry
    if isinstance(shape, coal.Sphere):
        return float(shape.radius), 0.0, True
    if isinstance(shape, coal.Capsule):
        return float(shape.radius), float(shape.halfLength), True
    return 0.0, 0.0, False
