"""Continuous joints (nq ≠ nv): Kinova's arm, a configuration of (cos θ, sin θ) pairs.

Derivatives are checked against central differences taken on the manifold
(pin.integrate / pin.difference); the loop's integration against the
closed form of a double integrator on each joint's circle.
"""

import numpy as np
import pinocchio as pin
import pytest

import redres
from redres.constraints import (
    FunctionConstraint,
    JointPositionLimits,
    JointVelocityLimits,
    PositionConstraint,
    SphereConstraint,
)
from redres.errors import InputError
from redres.kinematics import Robot
from redres.loop import DivergenceBounds
from redres.metrics import run_metrics
from redres.resolver import Command, RedundancyResolver
from redres.tasks import FramePositionTask, RelativePositionTask
from redres.trajectories import QuinticCircle

TOOL = "j2s6s200_end_effector"
H = 1e-6


@pytest.fixture(scope="module")
def kinova():
    return redres.example_robot("kinova")


def _random_state(robot, rng):
    q = robot.configuration(rng.uniform(-np.pi, np.pi, robot.n))
    return q, rng.uniform(-1, 1, robot.n)


def test_kinova_keeps_pinocchios_configuration_and_tangent(kinova):
    assert (kinova.nq, kinova.n) == (9, 6)
    assert kinova.continuous_joints == ["j2s6s200_joint_1", "j2s6s200_joint_4", "j2s6s200_joint_6"]
    assert kinova.continuous.tolist() == [True, False, False, True, False, True]
    lo, hi = kinova.position_limits()
    assert np.isinf(lo[kinova.continuous]).all() and np.isinf(hi[kinova.continuous]).all()
    assert np.isfinite(lo[~kinova.continuous]).all() and (lo < hi).all()
    assert kinova.velocity_limits().shape == (6,)


def test_joint_positions_and_configuration_are_inverse(kinova, rng):
    angles = rng.uniform(-np.pi, np.pi, kinova.n)
    q = kinova.configuration(angles)
    np.testing.assert_allclose(q, kinova.integrate(kinova.neutral(), angles), atol=1e-15)
    np.testing.assert_allclose(kinova.joint_positions(q), angles, atol=1e-15)
    # as_configuration takes either form; a pair off the unit circle is named
    np.testing.assert_array_equal(kinova.as_configuration(angles), q)
    np.testing.assert_array_equal(kinova.as_configuration(q), q)
    bad = q.copy()
    bad[4:6] *= 2
    with pytest.raises(InputError, match="j2s6s200_joint_4.*unit circle"):
        kinova.as_configuration(bad)
    with pytest.raises(InputError, match=r"shape \(9,\).*6 joint positions"):
        kinova.as_configuration(np.zeros(7))


def test_vector_space_robots_are_unchanged(rng):
    robot = redres.example_robot("panda")
    assert robot.vector_space and robot.nq == robot.n and not robot.continuous.any()
    q = rng.uniform(-1, 1, robot.n)
    assert robot.joint_positions(q) is q
    np.testing.assert_array_equal(robot.position_limits()[0], robot.model.lowerPositionLimit)


def test_unsupported_joint_type_is_named():
    model = pin.Model()
    model.name = "ball"
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "shoulder_ball")
    with pytest.raises(InputError, match="'shoulder_ball'.*JointModelSpherical"):
        Robot(model)


def _tasks(robot):
    return [FramePositionTask(robot, TOOL), RelativePositionTask(robot, "j2s6s200_link_2", TOOL),
            RelativePositionTask(robot, TOOL, "j2s6s200_link_3")]


@pytest.mark.parametrize("seed", range(4))
def test_every_task_matches_manifold_finite_differences(kinova, seed):
    """J against x(q ⊕ h e_j); J̇q̇ against d/dt (J(q ⊕ t q̇) q̇) (the motion with q̈ = 0)."""
    rng = np.random.default_rng(seed)
    for task in _tasks(kinova):
        q, v = _random_state(kinova, rng)
        kinova.update(q, v)
        x, J, drift = (np.array(a) for a in task.evaluate())
        assert J.shape == (task.dim, kinova.n)

        def jacobian(qq, task=task):
            kinova.update(qq, np.zeros(kinova.n))
            return np.array(task.evaluate()[1])

        J_fd = np.column_stack([(task.value(kinova.integrate(q, H * e)) - task.value(kinova.integrate(q, -H * e)))
                                / (2 * H) for e in np.eye(kinova.n)])
        np.testing.assert_allclose(J, J_fd, atol=1e-6)
        drift_fd = (jacobian(kinova.integrate(q, H * v)) - jacobian(kinova.integrate(q, -H * v))) @ v / (2 * H)
        np.testing.assert_allclose(drift, drift_fd, atol=1e-6)
        # the tangent of pin.difference is the one the Jacobian's columns belong to
        q1 = kinova.integrate(q, 1e-3 * v)
        np.testing.assert_allclose(task.value(q1) - x, J @ kinova.difference(q, q1), atol=1e-5)


def test_constraint_derivatives_on_the_manifold(kinova, rng):
    """A sphere's A and k_c, and user constraints' FD gradients, in the tangent space (size, n)."""
    q, v = _random_state(kinova, rng)
    kinova.update(q, v)
    centre = kinova.frame_position(kinova.frame_id(TOOL)) + 0.1
    sphere = SphereConstraint(TOOL, centre, 1.0)
    def height_gradient(qq):  # the analytic tangent gradient: FD of an FD gradient is too coarse for 1e-6
        kinova.update(qq, np.zeros(kinova.n))
        return kinova.frame_jacobian(kinova.frame_id(TOOL))[2:3].copy()

    height = PositionConstraint(lambda qq: kinova.forward_position(qq, TOOL)[2:], -1.0, 2.0, size=1,
                                gradient=height_gradient)
    speed = FunctionConstraint(lambda qq, dd: [kinova.forward_position(qq, TOOL) @ dd[:3]], -5, 5, size=1)
    for block in (sphere, height, speed):
        block.bind(kinova)
        kinova.update(q, v)
        terms = block.evaluate(kinova, q, v, 0.0)
        assert terms.A.shape == (1, kinova.n)
        dc_dq = block.dc_dq(kinova, q, v, 0.0)
        assert dc_dq.shape == (1, kinova.n)
        np.testing.assert_allclose(terms.kc, dc_dq @ v, atol=1e-6, err_msg=block.name)
    # the height's FD gradient, from f alone, is the tangent Jacobian's row
    kinova.update(q, v)
    J_z = kinova.frame_jacobian(kinova.frame_id(TOOL))[2:3].copy()
    plain = PositionConstraint(height.f, size=1)
    plain.bind(kinova)
    np.testing.assert_allclose(plain.grad(q), J_z, atol=1e-6)
    # the sphere's gradient is the tangent derivative of its distance
    def tau(qq):
        kinova.update(qq, np.zeros(kinova.n))
        return sphere.evaluate(kinova, qq, np.zeros(kinova.n), 0.0).tau
    kinova.update(q, v)
    A = sphere.evaluate(kinova, q, v, 0.0).A
    A_fd = np.column_stack([(tau(kinova.integrate(q, H * e)) - tau(kinova.integrate(q, -H * e))) / (2 * H)
                            for e in np.eye(kinova.n)])
    np.testing.assert_allclose(A, A_fd, atol=1e-6)


def test_position_limits_skip_continuous_joints_and_name_them(kinova):
    lo, hi = kinova.position_limits()
    block = JointPositionLimits(lo, hi)
    block.bind(kinova)
    assert block.size == 3 and block.index.tolist() == [1, 2, 4]
    assert block.row_names() == [f"position[j2s6s200_joint_{i}]" for i in (2, 3, 5)]
    q = kinova.configuration(np.array([3.0, 2.0, 1.5, -3.0, 2.5, 1.0]))
    np.testing.assert_allclose(block.margin(kinova, q, np.zeros(6), 0.0),
                               np.minimum(np.array([2.0, 1.5, 2.5]) - lo[[1, 2, 4]], hi[[1, 2, 4]] - [2.0, 1.5, 2.5]))
    block.bind(redres.example_robot("kinova"))  # binding again starts from the rows as given
    assert block.size == 3
    with pytest.raises(InputError, match="'j2s6s200_joint_4' is continuous"):
        JointPositionLimits([-1.0], [1.0], joints=["j2s6s200_joint_4"]).bind(kinova)
    with pytest.raises(InputError, match="'j2s6s200_joint_1' is continuous.*got \\[-3.0, 3.0\\]"):
        JointPositionLimits(-3.0, 3.0).bind(kinova)
    velocity = JointVelocityLimits(-1.0, 1.0)
    velocity.bind(kinova)
    assert velocity.size == 6


class _Constant(RedundancyResolver):
    """A fixed command (q̈ or q̇), to check the integration alone."""

    name, description = "constant", "a constant command"

    def __init__(self, *, value=(0.0,), order=2):
        self.value, self._order = value, order

    @property
    def order(self):
        return self._order

    def step(self, s):
        return Command(np.array(self.value, dtype=float), {})


def _still_circle(task, q0, duration):
    return QuinticCircle.through(task.value(q0), 1e-3, duration=duration)


def test_zero_order_hold_is_exact_on_each_joints_circle(kinova):
    task = FramePositionTask(kinova, TOOL)
    q0 = np.array([3.0, 2.5, 2.0, -3.1, 3.0, 0.1])
    a, v0 = np.array([0.4, -0.1, 0.1, -0.5, 0.2, 0.6]), np.array([0.8, 0.0, 0.0, -0.7, 0.0, 0.5])
    log = redres.simulate(kinova, task, _still_circle(task, q0, 1.0), _Constant(value=a), q0, dq0=v0,
                          bounds=DivergenceBounds(max_task_error=np.inf))
    assert log.status == "completed"
    T = log.t[-1]
    expected = kinova.configuration(q0 + v0 * T + 0.5 * a * T * T)
    final = kinova.configuration(log.q[-1])
    np.testing.assert_allclose(kinova.difference(expected, final), 0.0, atol=1e-12)
    np.testing.assert_allclose(log.dq[-1], v0 + a * T, atol=1e-12)
    # joints 1 and 4 crossed ±π: the log holds the wrapped angle atan2(sin, cos)
    assert np.all(np.abs(log.q[:, kinova.continuous]) <= np.pi)
    assert np.ptp(log.q[:, 0]) > np.pi and log.q.shape == (log.t.size, 6)


def test_displacement_bound_counts_whole_turns(kinova):
    """A continuous joint's displacement is its unwrapped travel, not the wrapped difference."""
    task = FramePositionTask(kinova, TOOL)
    q0 = np.array([0.0, 2.5, 2.0, 0.0, 3.0, 0.0])
    log = redres.simulate(kinova, task, _still_circle(task, q0, 2.0), _Constant(value=[2.0, 0, 0, 0, 0, 0], order=1),
                          q0, bounds=DivergenceBounds(max_task_error=np.inf, max_displacement=3.5))
    assert log.status == "diverged"
    assert "q − q0 of joint 'j2s6s200_joint_1'" in log.error
    assert log.failed_time == pytest.approx(1.749, abs=2e-3)


@pytest.mark.parametrize("method", ["ln", "vjwln", "hqp"])
def test_methods_run_on_kinova_with_the_usual_verdicts(method):
    from redres.study import MethodSpec, run_method
    from redres_studies.campaign.families import get_family

    def build(seed):
        inst = get_family("urdf").build(seed, "kinova")[0]
        inst.duration = 1.0  # the first second of the campaign's scenario
        return inst

    for seed in range(2):
        log, status, message = run_method(lambda seed=seed: build(seed), MethodSpec(method, method))
        assert status == "completed", message
        metrics = run_metrics(log)
        assert np.isfinite(metrics["iae"]) and metrics["n_steps"] == log.t.size - 1
        assert log.constraint_names[:3] == [f"position[j2s6s200_joint_{i}]" for i in (2, 3, 5)]
        if method == "vjwln":
            assert metrics["satisfied"], metrics["violated"]


def test_run_log_header_names_the_continuous_joints(kinova, tmp_path):
    from redres.report import write_study
    from redres.study import MethodSpec, Scenario, ScenarioInstance, Study, run_study

    def build():
        task = FramePositionTask(kinova, TOOL)
        q0 = [3.0, 2.5, 2.0, -3.0, 3.0, 0.1]
        return ScenarioInstance(kinova, task, QuinticCircle.through(task.value(q0), 0.05, duration=0.05), [], q0)

    result = run_study(Study("kin", "Kinova", Scenario("kin", "Kinova circle", build), (MethodSpec("ln", "ln"),)))
    write_study(result, tmp_path, run_format="csv")
    lines = (tmp_path / "runs" / "kin" / "ln.csv").read_text().splitlines()
    assert lines[0].startswith("# q1, q4, q6: continuous joints, written as the angle atan2(sin, cos)")
    assert lines[1].startswith("t,q1,q2,")
    import pandas as pd

    frame = pd.read_csv(tmp_path / "runs" / "kin" / "ln.csv", comment="#")
    np.testing.assert_allclose(frame[["q1", "q4"]].iloc[0], [3.0, -3.0], atol=1e-8)
    # a vector-space robot's log keeps its plain header
    assert result.logs["ln"].csv_header(["t", "q1"]).startswith("# ")
    panda_log = redres.simulate(*_panda_run())
    assert panda_log.csv_header(["t", "q1"]) == "t,q1"


def _panda_run():
    robot = redres.example_robot("panda")
    task = FramePositionTask(robot, "panda_hand_tcp")
    q0 = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8, 0.02, 0.02]
    return robot, task, QuinticCircle.through(task.value(q0), 0.01, duration=0.01), redres.make_resolver("ln"), q0


def test_bench_times_a_robot_with_continuous_joints():
    """The bench replays logged joint positions as configurations and times the loop on Kinova."""
    from redres_studies.bench.profile import loop_parts
    from redres_studies.bench.scenarios import BenchScenario
    from redres_studies.bench.timing import BenchSettings, time_resolver
    from redres_studies.campaign.families import get_family

    scenario = BenchScenario("kinova", "Kinova, urdf family seed 0", lambda: get_family("urdf").build(0, "kinova")[0])
    row = time_resolver("vjwln", scenario, BenchSettings.for_mode(quick=True))
    assert row["status"] == "completed", row["message"]
    assert row["n_dof"] == 6 and np.isfinite(row["us_per_step_median"])
    parts, inputs, problem = loop_parts(scenario.build(), "ln", 20)
    assert inputs[0].q.shape == (9,) and inputs[0].dq.shape == (6,) and problem.robot.nq == 9
