"""Translation by capability: a constraint class defined here, in the test, runs through every
method that declares its kind, with no edit of any method module; methods that do not declare a
kind (a new kind defined here included) refuse it by name."""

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
from redres.errors import InputError, UnsupportedConstraintError
from redres.kinematics import Robot
from redres.replay import run_record
from redres.resolver import available_resolvers, get_resolver_class, make_resolver
from redres.simulate import simulate
from redres.study import MethodSpec, run_method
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

    def drawing(self):
        return [{"type": "plane", "name": self.name, "frame": self.frame, "point": [0.0, 0.0, self.z_min],
                 "normal": [0.0, 0.0, 1.0]}]


#: A kind no method declares: joint accelerations in a box (a block of it promises ``index`` and ``bounds``).
JOINT_ACCELERATION = ConstraintKind("joint-acceleration", joint_box=True)


class AccelerationBox(JointVelocityLimits):
    """A block of the new kind (its terms are a velocity box's: what matters is that no method declares it)."""

    kind = JOINT_ACCELERATION

    def joint_selection(self):
        return None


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


#: Settings for the wall runs (default otherwise) and tolerances other than the class's own.
_PARAMS = {"hqp": {"priority": "constraints-first"}, "pink": {"solver": "quadprog"}}
_TOLERANCE = {"gwln": 1e-3}  # a weighting: in discrete time its weights slow the approach, stop it only nearly


def _position_enforcers() -> list[str]:
    """Every registered method that declares POSITION rows and promises to keep its constraints."""
    return [name for name in available_resolvers()
            if ConstraintKind.POSITION in get_resolver_class(name).constraint_kinds
            and get_resolver_class(name).enforces_constraints]


def test_the_position_enforcers_are_the_expected_ones():
    assert _position_enforcers() == ["gwln", "hqp", "pink", "vjwln", "vjwln-robust"]


@pytest.mark.parametrize("method", _position_enforcers())
def test_a_new_position_type_class_runs_through_every_method_that_handles_the_kind(method):
    params = _PARAMS.get(method, {})
    tol = _TOLERANCE.get(method, get_resolver_class(method).constraint_tolerance)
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


@pytest.mark.parametrize("method", available_resolvers())
def test_a_new_kind_is_refused_by_name_by_every_method_that_does_not_declare_it(method):
    cls = get_resolver_class(method)
    assert JOINT_ACCELERATION not in cls.constraint_kinds
    inst = paper.case_one()
    box = AccelerationBox(-1.0, 1.0, joints=[0], name="jerk-box")
    assert not make_resolver(method).supports(box)
    log, status, message = run_method(lambda: dataclasses.replace(inst, constraints=[box], duration=0.01),
                                      MethodSpec(method, method))
    assert status == "unsupported", message
    assert "'jerk-box'" in message and "AccelerationBox" in message and "joint-acceleration" in message


def test_a_method_that_declares_the_new_kind_accepts_it():
    cls = get_resolver_class("vjwln")
    declaring = type("Declaring", (cls,), {"name": "declaring",
                                             "constraint_kinds": cls.constraint_kinds | {JOINT_ACCELERATION}})
    assert declaring().supports(AccelerationBox(-1.0, 1.0, joints=[0]))


def test_constraint_kinds_are_values_with_their_promises():
    assert ConstraintKind("position", position_type=True) == ConstraintKind.POSITION
    assert ConstraintKind.JOINT_POSITION.position_type and ConstraintKind.JOINT_POSITION.joint_box
    assert not ConstraintKind.GENERAL.position_type and ConstraintKind.POSITION.name == "POSITION"
    assert [str(k) for k in ConstraintKind.builtin()] == ["joint-position", "joint-velocity", "position", "general"]
    with pytest.raises(InputError, match="non-empty name"):
        ConstraintKind("")


def test_the_new_position_class_is_drawn_in_the_replay_record():
    inst, wall = _wall_scenario()
    cs = ConstraintSet([wall]).bind(inst.robot)
    shapes = run_record(inst.robot, inst.task, cs)["obstacles"]
    assert shapes == [{"type": "plane", "name": "wall", "frame": "elbow", "point": [0.0, 0.0, 0.45],
                       "normal": [0.0, 0.0, 1.0]}]


def test_every_shipped_sphere_draws_itself():
    from redres.constraints import KeepOutSphere, SphereConstraint

    inst = paper.case_one()
    blocks = [SphereConstraint("tool", [0.1, 0.2, 0.3], 0.5), KeepOutSphere("tool", [1.0, 1.0, 1.0], 0.1)]
    shapes = run_record(inst.robot, inst.task, blocks)["obstacles"]
    assert [(s["name"], s["side"], s["radius"]) for s in shapes] == [("sphere[tool]", "in", 0.5),
                                                                     ("keep-out[tool]", "out", 0.1)]


def test_position_rows_is_one_view_of_the_position_type_blocks():
    inst, wall = _wall_scenario()
    box = JointPositionLimits(paper.Q_MIN, paper.Q_MAX, gain=2.0)
    vel = JointVelocityLimits(paper.DQ_MIN, paper.DQ_MAX)
    cs = ConstraintSet([box, vel, wall]).bind(inst.robot)
    every, others = cs.position_rows(), cs.position_rows(joint_boxes=False)
    assert every.rows.tolist() == [*range(7), 14] and others.rows.tolist() == [14]
    assert np.array_equal(every.lower[:7], paper.Q_MIN) and np.array_equal(every.upper[:7], paper.Q_MAX)
    assert every.gain.tolist() == [2.0] * 7 + [1.0] and not every.constant_gradient
    assert others.names == ["wall[0]"] and others.lower.tolist() == [0.0] and others.upper.tolist() == [np.inf]
    q, dq = inst.q0, np.linspace(-0.1, 0.1, 7)
    inst.robot.update(q, dq)
    cs.evaluate(q, dq, 0.0)
    assert np.allclose(every.f(cs)[:7], q, rtol=0, atol=1e-15)
    assert np.allclose(every.f(cs)[7], wall.margin(inst.robot, q, dq, 0.0)[0], rtol=0, atol=1e-15)
    assert np.array_equal(every.gradient(cs), cs.A[every.rows])


def test_a_joint_box_subclass_that_changes_its_terms_leaves_the_fast_path():
    """A block opts into the stacked joint-box evaluation by joint_selection(), never by its class."""

    class Doubled(JointVelocityLimits):
        def joint_selection(self):
            return None

        def evaluate(self, robot, q, dq, t):
            terms = super().evaluate(robot, q, dq, t)
            return ConstraintTerms(2 * terms.c, terms.A, terms.kc, terms.tau, terms.dtau)

    inst = paper.case_one()
    cs = ConstraintSet([Doubled(-1.0, 1.0, name="doubled")]).bind(inst.robot)
    dq = np.linspace(-0.3, 0.3, 7)
    inst.robot.update(inst.q0, dq)
    cs.evaluate(inst.q0, dq, 0.0)
    assert np.array_equal(cs.c, 2 * dq)
