"""The visual geometry of a replayed robot: a Pinocchio model and its visual ``GeometryModel``.

Two kinds, as the run's record says (:mod:`redres.replay.record`):

- ``"links"`` (the DH arms, which have no visual geometry): a cylinder per
  link between successive joint frames (from each joint's origin to its
  child joints' and tool frames' origins), an arm from the world origin to
  each chain's mount, and a pedestal under the world origin;
- ``"urdf"``: the URDF's visual meshes (``pin.buildGeomFromUrdf``, reduced
  like the model when joints are locked), each simplified to at most
  :data:`MAX_TRIANGLES` triangles (``fast_simplification``: quadric edge
  collapse) so that a replay stays a few MB; each mesh is embedded once.

Lengths in m.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..kinematics import Robot
from ..robots import EXAMPLE_ROBOTS, _example_robot_data_dir, link_end_points

__all__ = ["scene_models", "MAX_TRIANGLES", "LINK_RADIUS"]

#: Triangles kept per visual mesh of a URDF.
MAX_TRIANGLES = 4000
#: Radius of a DH arm's link cylinders [m].
LINK_RADIUS = 0.035
_GREY = np.array([0.75, 0.75, 0.78, 1.0])


def _link(name: str, joint: int, start: np.ndarray, end: np.ndarray, radius: float) -> pin.GeometryObject | None:
    """A link about the segment start→end (in the joint's frame), None when it is a point.

    A cylinder (a few bytes in the viewer, where a capsule is a triangle
    mesh); the joint markers' spheres round off its ends.
    """
    import coal

    d = end - start
    length = float(np.linalg.norm(d))
    if length < 1e-6:
        return None
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d / length).matrix()
    obj = pin.GeometryObject(name, joint, pin.SE3(rotation, (start + end) / 2), coal.Cylinder(radius, length))
    obj.meshColor = _GREY
    return obj


def _link_geometry(model: pin.Model) -> pin.GeometryModel:
    import coal

    geom = pin.GeometryModel()
    for j in range(1, model.njoints):
        for k, end in enumerate(link_end_points(model, j)):
            obj = _link(f"{model.names[j]}_link{k}", j, np.zeros(3), end, LINK_RADIUS)
            if obj is not None:
                geom.addGeometryObject(obj)
    for c in range(1, model.njoints):
        if model.parents[c] == 0:
            obj = _link(f"mount_{model.names[c]}", 0, np.zeros(3), model.jointPlacements[c].translation,
                           LINK_RADIUS * 1.3)
            if obj is not None:
                geom.addGeometryObject(obj)
    pedestal = pin.GeometryObject("pedestal", 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.3])),
                                  coal.Cylinder(0.1, 0.6))
    pedestal.meshColor = np.array([0.45, 0.45, 0.5, 1.0])
    geom.addGeometryObject(pedestal)
    return geom


def _urdf_path(source: dict) -> Path:
    if source.get("builder") == "example_robot":
        name = source.get("name")
        if name not in EXAMPLE_ROBOTS:
            raise InputError(f"unknown example robot {name!r}; expected one of {sorted(EXAMPLE_ROBOTS)}")
        return _example_robot_data_dir() / EXAMPLE_ROBOTS[name]
    path = Path(str(source.get("path")))
    if not path.is_file():
        raise InputError(f"URDF file {str(path)!r} of the run does not exist; give --urdf PATH")
    return path


def _simplify(obj: pin.GeometryObject) -> None:
    """Replace a loaded mesh by its simplification (at most MAX_TRIANGLES triangles), in place."""
    import coal
    import fast_simplification

    mesh = obj.geometry
    if not isinstance(mesh, coal.BVHModelBase):
        return
    points = np.asarray(mesh.vertices(), dtype=float)
    faces = np.array([[t[0], t[1], t[2]] for t in (mesh.tri_indices(i) for i in range(mesh.num_tris))],
                     dtype=np.int64)
    if len(faces) > MAX_TRIANGLES:
        points, faces = fast_simplification.simplify(points, faces, target_reduction=1 - MAX_TRIANGLES / len(faces))
    simple = coal.BVHModelOBBRSS()
    simple.beginModel(len(faces), len(points))
    simple.addVertices(np.asarray(points, dtype=float))
    simple.addTriangles(np.asarray(faces, dtype=np.int64))
    simple.endModel()
    obj.geometry = simple
    obj.meshPath = ""  # the viewer then sends the (scaled, simplified) triangles, not the file
    obj.meshScale = np.ones(3)  # the loader already scaled the vertices


def _urdf_geometry(source: dict) -> tuple[pin.Model, pin.GeometryModel]:
    path = _urdf_path(source)
    packages = [str(p) for p in (path.parent, *path.parents[:4])] + [str(_example_robot_data_dir().parent.parent)]
    model = pin.buildModelFromUrdf(str(path))
    try:
        geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL, package_dirs=packages)
    except Exception as exc:  # Pinocchio's loader raises ValueError/RuntimeError for a mesh it cannot find
        raise InputError(f"the visual meshes of {str(path)!r} cannot be loaded ({type(exc).__name__}: {exc})") from exc
    locked = source.get("locked") or []
    if locked:
        ids = [model.getJointId(name) for name in locked]
        model, geom = pin.buildReducedModel(model, geom, ids, pin.neutral(model))
    for obj in geom.geometryObjects:
        _simplify(obj)
    return model, geom


def scene_models(robot: Robot, geometry: str) -> tuple[pin.Model, pin.GeometryModel]:
    """The kinematic model to replay with and its visual geometry.

    Parameters
    ----------
    robot : the run's robot (its ``source`` locates a URDF's meshes).
    geometry : "links" or "urdf" (see the module docstring).

    Returns
    -------
    (model, visual_model); for "links" the model is ``robot.model``, for
    "urdf" the URDF's model reduced like the robot's (same joints, same order).

    Raises
    ------
    InputError
        An unknown kind, a URDF robot without a source, or meshes that cannot be loaded.
    """
    if geometry == "links":
        return robot.model, _link_geometry(robot.model)
    if geometry != "urdf":
        raise InputError(f"replay geometry must be 'links' or 'urdf', got {geometry!r}")
    if robot.source is None or robot.source.get("builder") not in ("load_urdf", "example_robot"):
        raise InputError(f"robot {robot.name!r} has no URDF source for its visual meshes")
    model, geom = _urdf_geometry(robot.source)
    if model.nv != robot.n or [model.names[j] for j in range(1, model.njoints)] != robot.joint_names:
        raise InputError(f"the URDF's model (nv = {model.nv}) does not match robot {robot.name!r} "
                         f"(joints {robot.joint_names})")
    return model, geom
