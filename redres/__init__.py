"""redres: kinematic redundancy resolution under inequality constraints.

The core: Pinocchio kinematics (:mod:`redres.kinematics`, :mod:`redres.robots`, :mod:`redres.tasks`),
method-neutral constraints (:mod:`redres.constraints`), the resolver interface
and registry (:mod:`redres.resolver`), the proposed scheme
(:mod:`redres.vjwln`), the online controller (:mod:`redres.controller`), the
plants it runs against (:mod:`redres.plants`), the closed loop (:mod:`redres.loop`), the simulator
(:mod:`redres.simulate`; a run's data :mod:`redres.run_log`, its files
:mod:`redres.run_files`, its record :mod:`redres.run_record`), the
vocabulary of results (:mod:`redres.columns`), the study
harness (:mod:`redres.study`, :mod:`redres.report`) and the scenario
families' registry (:mod:`redres.family`). Everything a plugin author
subclasses or returns is importable from here (``__all__``).
"""

from importlib import metadata as _metadata

from .constraints import (
    Constraint,
    ConstraintKind,
    ConstraintSet,
    ConstraintTerms,
    DistanceConstraint,
    FunctionConstraint,
    JointPositionLimits,
    JointVelocityLimits,
    KeepOutSphere,
    PositionConstraint,
    SphereConstraint,
)
from .controller import OnlineController
from .errors import RedresError
from .family import Family, available_families, register_family
from .kinematics import Robot
from .limits import LimitProfile
from .loop import DivergenceBounds, LoopObserver
from .plants import Plant, available_plants
from .pose_trajectories import HeldOrientation, HeldTrajectory, SlerpOrientation, StackedTrajectory, pose_trajectory
from .resolver import Command, Problem, RedundancyResolver, StepInput, available_resolvers, make_resolver, register
from .robots import build_dh_robot, example_robot, load_urdf, paper_arm, paper_dual_arm
from .run_files import read_run_log
from .simulate import SimulationLog, simulate
from .study import MethodSpec
from .tasks import (
    FrameOrientationTask,
    FramePoseTask,
    FramePositionTask,
    PostureTask,
    RelativePositionTask,
    Task,
    TaskStack,
)
from .trajectories import CallableTrajectory, QuinticCircle

try:
    __version__ = _metadata.version("redres")
except _metadata.PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = [
    "ConstraintSet", "FunctionConstraint", "JointPositionLimits", "JointVelocityLimits",
    "PositionConstraint", "SphereConstraint", "RedresError", "Robot", "build_dh_robot",
    "example_robot", "load_urdf", "paper_arm", "paper_dual_arm", "RedundancyResolver",
    "available_resolvers", "make_resolver", "register", "SimulationLog", "simulate", "read_run_log", "DivergenceBounds",
    "FramePositionTask", "RelativePositionTask", "CallableTrajectory", "QuinticCircle",
    "FrameOrientationTask", "FramePoseTask", "PostureTask", "TaskStack", "HeldOrientation", "HeldTrajectory",
    "SlerpOrientation",
    "StackedTrajectory", "pose_trajectory",
    "ConstraintKind", "DistanceConstraint", "KeepOutSphere", "__version__",
    # what a plugin author needs: a resolver's step types, a constraint's, a task, an observer, a family
    "StepInput", "Command", "Problem", "Constraint", "ConstraintTerms", "Task", "LoopObserver", "MethodSpec",
    "Family", "available_families", "register_family", "Plant", "available_plants",
    "OnlineController",
    # a robot's joint limits (Robot.limits), built by users for their own robots
    "LimitProfile",
]
