"""Translation by capability: a constraint class defined here, in the test, runs through every
method that handles its kind, with no edit of any method module; methods that cannot express a
kind refuse it by name."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from redres.constraints import (
    Constraint,
    ConstraintKind,
    ConstraintSet,
    ConstraintTerms,
    FunctionConstraint,
    JointPositionLimits,
    JointVelocityLimits,
)
from redres.errors import UnsupportedConstraintError
from redres.kinematics import Robot
from redres.resolver import make_resolver
from redres.simulate import simulate
from redres.tasks import FramePositionTask
from redres_studies import paper


class HalfSpace(Constraint):
    """A new position-type block: a frame's height stays above a floor, ``f = z − z_min ≥ 0``."""

    family = "task-space"
    kind = ConstraintKind.POSITION

    def __init__(self, frame, z_min, gain=1.0, name="wall"):
        self.frame, self.z_min, self.gain, self.name, self.size = frame, float(z_min), float(gain), name, 1
        self.bounds = (np.zeros(1), np.full(1, np.inf))
        self.lower, self.upper = np.zeros(1), np.full(1, np.inf)

    def bind(self, robot):
        super().bind(robot)
        self.fid = robot.frame_id(self.frame)

    def evaluate(self, robot, q, dq, t):
        Jz = robot.frame_jacobian(self.fid)[2]
        c = Jz @ dq
        kc = robot.frame_drift(self.fid).linear[2]
        f = robot.frame_position(self.fid)[2] - self.z_min
        return ConstraintTerms(np.array([c]), Jz[None, :].copy(), np.array([kc]), np.array([self.gain * f]),
                               np.array([self.gain * c]))

    def margin(self, robot, q, dq, t):
        return np.array([robot.frame_position(self.fid)[2] - self.z_min])


def _wall_scenario():
    """Case I with a floor under the elbow at 0.45 m: LN's elbow dips to about 0.35 m, the tool's
    circle is untouched (the floor is left to the self-motion)."""
    inst = paper.case_one()
    model = inst.robot.model.copy()
    model.addFrame(pin.Frame("elbow", 4, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    robot = Robot(model)
    task = FramePositionTask(robot, "tool")
    inst = dataclasses.replace(inst, robot=robot, task=task)
    return inst, HalfSpace("elbow", 0.45)


def _run(inst, resolver, constraints, duration):
    return simulate(inst.robot, inst.task, inst.trajectory, resolver, inst.q0, constraints=constraints,
                    dt=inst.dt, duration=duration)


@pytest.mark.parametrize("method, params, tol", [
    ("vjwln", {}, 1e-6), ("hqp", {"priority": "constraints-first"}, 1e-6),
    ("gwln", {}, 1e-3),  # a weighting: in discrete time its weights slow the approach, stop it only nearly
    ("pink", {"solver": "quadprog"}, 1e-6),
])
def test_a_new_position_type_class_runs_through_every_method_that_handles_the_kind(method, params, tol):
    inst, wall = _wall_scenario()
    unconstrained = _run(inst, make_resolver("ln"), [_wall_scenario()[1]], 7.0)
    assert np.nanmin(unconstrained.margins) < -0.05  # without the constraint the elbow goes through the floor
    log = _run(inst, make_resolver(method, **params), [wall], 7.0)
    assert log.status == "completed", log.error
    assert np.nanmin(log.margins) > -tol
    assert np.nanmin(log.margins) < 0.15  # the floor was approached, and it did steer


def test_gpm_steers_with_the_new_class_without_a_guarantee():
    inst, wall = _wall_scenario()
    log = _run(inst, make_resolver("gpm"), [wall], 1.0)
    assert log.status == "completed", log.error
    assert "repulsive_index" in log.diagnostics


@pytest.mark.parametrize("method", ["sns"])
def test_joint_space_methods_refuse_the_new_class_by_name(method):
    inst, wall = _wall_scenario()
    with pytest.raises(UnsupportedConstraintError, match="'wall' .HalfSpace."):
        _run(inst, make_resolver(method), [wall], 0.01)


@pytest.mark.parametrize("method", ["gwln", "gpm", "pink", "sns"])
def test_the_general_form_is_refused_by_name_where_it_cannot_be_expressed(method):
    inst = paper.case_one()
    rate = FunctionConstraint(lambda q, dq: dq[:1], -1.0, 1.0, size=1, name="rate")
    with pytest.raises(UnsupportedConstraintError, match="'rate' .FunctionConstraint."):
        simulate(inst.robot, inst.task, inst.trajectory, make_resolver(method), inst.q0,
                 constraints=[rate], dt=inst.dt, duration=0.01)


def test_joint_boxes_are_found_by_kind():
    class MyBox(JointVelocityLimits):
        pass

    inst = paper.case_one()
    cs = ConstraintSet([JointPositionLimits(paper.Q_MIN, paper.Q_MAX), MyBox(-0.2, 0.3, joints=[2])]).bind(inst.robot)
    boxes = cs.joint_boxes()
    assert boxes.has_velocity.tolist() == [False, False, True, False, False, False, False]
    assert boxes.dq_upper[2] == 0.3 and np.all(boxes.has_position)
