"""Rebuilding a run's robot from its record (:mod:`redres.run_record`, re-exported here).

The record itself (building, writing and reading the sidecar ``<run>.json``)
lives below the simulator in :mod:`redres.run_record`; this module adds what
a replay needs on top: the robots a replay can be given by name and
rebuilding a robot from its :attr:`~redres.kinematics.Robot.source`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError
from ..kinematics import Robot
from ..robots import (
    EXAMPLE_ROBOTS,
    DHJoint,
    build_dh_robot,
    example_robot,
    load_urdf,
    lock_joints,
    paper_arm,
    paper_dual_arm,
)
from ..run_record import FORMAT, read_record, record_path, run_record, write_record

__all__ = ["FORMAT", "run_record", "write_record", "read_record", "record_path", "robot_from_source",
           "BUILT_IN_ROBOTS"]

#: Robots a replay can be given by name (``--robot``).
BUILT_IN_ROBOTS = {
    "paper_arm_left": {"builder": "paper_arm", "side": "left"},
    "paper_arm_right": {"builder": "paper_arm", "side": "right"},
    "paper_dual_arm": {"builder": "paper_dual_arm"},
    **{name: {"builder": "example_robot", "name": name} for name in EXAMPLE_ROBOTS},
}


def robot_from_source(source: dict[str, Any] | None) -> Robot:
    """Rebuild a robot from its :attr:`~redres.kinematics.Robot.source`.

    Raises
    ------
    InputError, UnknownRobotError
        No source (a model built outside redres's builders), or one that
        names an unknown builder or a missing URDF.
    """
    if not isinstance(source, dict):
        raise InputError("the run's robot was not built by a redres builder, so its record cannot rebuild it; "
                         "give --robot NAME or --urdf PATH")
    builder = source.get("builder")
    if builder == "paper_arm":
        robot = paper_arm(source.get("side", "left"))
    elif builder == "paper_dual_arm":
        robot = paper_dual_arm()
    elif builder == "build_dh_robot":
        import pinocchio as pin

        joints = [DHJoint(*row) for row in source["joints"]]
        robot = build_dh_robot(joints, pin.SE3(np.asarray(source["base"], dtype=float)),
                               name=source.get("name", "dh_robot"))
    elif builder == "example_robot":
        robot = example_robot(str(source.get("name")))
    elif builder == "load_urdf":
        robot = load_urdf(str(source.get("path")))
    else:
        raise InputError(f"the run record names robot builder {builder!r}; expected one of "
                         "'paper_arm', 'paper_dual_arm', 'build_dh_robot', 'example_robot', 'load_urdf'")
    locked = source.get("locked") or []
    return lock_joints(robot, locked) if locked else robot
