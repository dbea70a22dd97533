"""A run's record: what a run log's numbers belong to, in the sidecar ``<run>.json`` beside it.

The log (``<run>.parquet`` or ``<run>.csv``, :mod:`redres.run_files`) holds
the numbers of a run; the record says what they belong to, so that a viewer
(:mod:`redres.replay`) can rebuild the scene:

- ``robot``: how it was built (:attr:`redres.kinematics.Robot.source`: a
  built-in arm and its arguments, a URDF path or an example-robot name, the
  locked joints), its name, joint names and number of joints;
- ``task``: its type and frames (the tool frames a viewer traces);
- ``limits``: each joint's position limits [rad] (from the run's
  :class:`~redres.constraints.JointPositionLimits`, else the model's);
- ``obstacles``: the shapes every block draws (:meth:`Constraint.drawing
  <redres.constraints.Constraint.drawing>`): the spheres of the sphere
  constraints (frame, centre [m], radius [m]), the balls fixed in the world
  of a :class:`~redres.constraints.DistanceConstraint` (frame None), a
  plugin block's own;
  ``constraints``: every block's description;
- ``geometry``: ``"links"`` (a cylinder per link between successive joint
  frames: the DH arms, which have no visual geometry) or ``"urdf"`` (the
  URDF's visual meshes).

Building the record costs a few microseconds per run and never raises: a
robot built without a ``source`` records ``None``, and the replay then needs
``--robot`` or ``--urdf``. This module sits below the simulator, which
records every run; it imports nothing of the replay.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import write_text
from .errors import InputError
from .kinematics import Robot

__all__ = ["FORMAT", "run_record", "write_record", "read_record", "record_path", "check_record"]

#: The record's format tag; a reader refuses any other.
FORMAT = "redres-run/1"


def record_path(log_path: str | Path) -> Path:
    """The sidecar of a run log: ``runs/x/vjwln.parquet`` (or ``.csv``) → ``runs/x/vjwln.json``."""
    return Path(log_path).with_suffix(".json")


def _task_record(task) -> dict[str, Any]:
    if task is None:
        return {"type": None, "frames": []}
    kind = type(task).__name__
    if hasattr(task, "levels") and hasattr(task, "tasks"):  # a TaskStack: the frames of its tasks
        frames = [f for t in task.tasks for f in _task_record(t)["frames"]]
        return {"type": kind, "frames": list(dict.fromkeys(frames))}
    if hasattr(task, "frame_a") and hasattr(task, "frame_b"):
        return {"type": kind, "frame_a": task.frame_a, "frame_b": task.frame_b,
                "frames": [task.frame_a, task.frame_b]}
    if hasattr(task, "frame"):
        return {"type": kind, "frame": task.frame, "frames": [task.frame]}
    return {"type": kind, "frames": []}


def _limits(robot: Robot, blocks) -> dict[str, Any]:
    lower, upper = robot.position_limits()
    origin = "model"
    for block in blocks:
        if getattr(block, "family", None) == "position" and hasattr(block, "index") and hasattr(block, "bounds"):
            lower[block.index], upper[block.index] = block.bounds
            origin = f"constraint {block.name!r}"
    # None for no limit: ±inf, or the ±DBL_MAX that Pinocchio gives a model without limits
    finite = lambda a: [float(v) if np.isfinite(v) and abs(v) < 1e300 else None for v in a]
    return {"lower": finite(lower), "upper": finite(upper), "from": origin}


def run_record(robot: Robot, task=None, constraints=None, *, dt: float | None = None) -> dict[str, Any]:
    """The record of a run of ``robot`` on ``task`` with ``constraints`` (bound to the robot).

    Parameters
    ----------
    robot : the run's robot; task : its task (or None);
    constraints : a bound :class:`~redres.constraints.ConstraintSet`, a list of
        bound constraints, or None; dt : the step [s].

    Returns
    -------
    A JSON-able dict (see the module docstring).
    """
    blocks = list(getattr(constraints, "blocks", constraints) or [])
    obstacles = []
    for b in blocks:  # every block draws itself (Constraint.drawing)
        try:
            obstacles += json.loads(json.dumps(list(b.drawing()), default=_plain))
        except Exception:  # a plugin's drawing() must not stop a run's record
            continue
    source = robot.source
    urdf = source is not None and source.get("builder") in ("load_urdf", "example_robot")
    described = []
    for block in blocks:
        try:
            described.append(json.loads(json.dumps(block.describe(), default=_plain)))
        except Exception:  # a plugin's describe() must not stop a run's record
            described.append({"name": getattr(block, "name", "?"), "type": type(block).__name__})
    return {
        "format": FORMAT,
        "robot": {"source": source, "name": robot.name, "n": robot.n, "joint_names": robot.joint_names},
        "task": _task_record(task),
        "limits": _limits(robot, blocks),
        "obstacles": obstacles,
        "constraints": described,
        "geometry": "urdf" if urdf else "links",
        "dt": dt,
    }


def _plain(value):
    return value.tolist() if isinstance(value, np.ndarray) else str(value)


def write_record(path: str | Path, record: dict[str, Any]) -> Path:
    """Write ``record`` as JSON to ``path`` (atomically)."""
    return write_text(path, json.dumps(record, indent=1, sort_keys=True) + "\n")


def read_record(path: str | Path) -> dict[str, Any]:
    """Read a run's record.

    Raises
    ------
    InputError
        The file is missing, is not JSON, or is not a record of this format.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"run record {str(path)!r} does not exist (it is written beside each run log "
                         "by write_study and by campaigns' --save-runs); give --robot or --urdf instead")
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"run record {str(path)!r} is not JSON: {exc}") from exc
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        found = record.get("format") if isinstance(record, dict) else type(record).__name__
        raise InputError(f"run record {str(path)!r} has format {found!r}; expected {FORMAT!r}")
    check_record(record, path)
    return record


#: The fields of a record a reader uses and their JSON types (only ``robot`` must be there).
_RECORD_TYPES: dict[str, type] = {"robot": dict, "task": dict, "limits": dict, "obstacles": list, "geometry": str}


def check_record(record: dict[str, Any], path: str | Path) -> None:
    """Raise :class:`InputError` unless ``record`` is a record a reader can use.

    ``robot`` must be an object with a ``source``; every other field a reader
    uses (task, limits, obstacles, geometry) is absent, null or of its type.
    """
    where = f"run record {str(path)!r}"
    if not isinstance(record.get("robot"), dict) or "source" not in record["robot"]:
        found = "missing" if "robot" not in record else repr(record["robot"])[:80]
        raise InputError(f"{where}: the field 'robot' (an object with the 'source' the robot was built "
                         f"from) is {found}; give --robot or --urdf instead")
    for key, kind in _RECORD_TYPES.items():
        value = record.get(key)
        if value is not None and not isinstance(value, kind):
            raise InputError(f"{where}: the field {key!r} is {type(value).__name__} {value!r:.80}; expected "
                             f"a JSON {dict(dict='object', list='list', str='string')[kind.__name__]}")
    limits = record.get("limits") or {}
    for side in ("lower", "upper"):
        if side in limits and not isinstance(limits[side], list):
            raise InputError(f"{where}: limits.{side} is {limits[side]!r:.80}; expected a list (null: no limit)")
