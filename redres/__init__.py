"""redres: kinematic redundancy resolution under inequality constraints.

The core: Pinocchio kinematics (:mod:`redres.kinematics`, :mod:`redres.tasks`),
method-neutral constraints (:mod:`redres.constraints`), the resolver interface
and registry (:mod:`redres.resolver`), the proposed scheme
(:mod:`redres.vjwln`), the closed loop (:mod:`redres.loop`), the simulator
(:mod:`redres.simulate`) and the study
harness (:mod:`redres.study`, :mod:`redres.report`).
"""

from importlib import metadata as _metadata

from .constraints import (
    ConstraintKind,
    ConstraintSet,
    DistanceConstraint,
    FunctionConstraint,
    JointPositionLimits,
    JointVelocityLimits,
    KeepOutSphere,
    PositionConstraint,
    SphereConstraint,
)
from .errors import RedresError
from .kinematics import Robot, build_dh_robot, example_robot, load_urdf, paper_arm, paper_dual_arm
from .loop import DivergenceBounds
from .pose_trajectories import HeldOrientation, HeldTrajectory, SlerpOrientation, StackedTrajectory, pose_trajectory
from .resolver import RedundancyResolver, available_resolvers, make_resolver, register
from .simulate import SimulationLog, simulate
from .tasks import FrameOrientationTask, FramePoseTask, FramePositionTask, PostureTask, RelativePositionTask, TaskStack
from .trajectories import CallableTrajectory, QuinticCircle

try:
    __version__ = _metadata.version("redres")
except _metadata.PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = [
    "ConstraintSet", "FunctionConstraint", "JointPositionLimits", "JointVelocityLimits",
    "PositionConstraint", "SphereConstraint", "RedresError", "Robot", "build_dh_robot",
    "example_robot", "load_urdf", "paper_arm", "paper_dual_arm", "RedundancyResolver",
    "available_resolvers", "make_resolver", "register", "SimulationLog", "simulate", "DivergenceBounds",
    "FramePositionTask", "RelativePositionTask", "CallableTrajectory", "QuinticCircle",
    "FrameOrientationTask", "FramePoseTask", "PostureTask", "TaskStack", "HeldOrientation", "HeldTrajectory",
    "SlerpOrientation",
    "StackedTrajectory", "pose_trajectory",
    "ConstraintKind", "DistanceConstraint", "KeepOutSphere", "__version__",
]
