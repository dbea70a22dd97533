"""Tests of the ``gwln`` baseline (general weighted least norm, first order)."""

import numpy as np
import pytest

from redres.constraints import (
    ConstraintSet,
    FunctionConstraint,
    JointPositionLimits,
    JointVelocityLimits,
    PositionConstraint,
    SphereConstraint,
)
from redres.errors import DependentConstraintsError, InputError, UnsupportedConstraintError
from redres.resolver import Problem, StepInput, make_resolver
from redres.robots import paper_arm
from redres.simulate import simulate
from redres.tasks import FramePositionTask
from redres.trajectories import QuinticCircle
from redres_baselines.gwln import GWLNResolver, chan_dubey_gradient, transformation

QMIN = np.array([-2.50, -1.70, -3.05, -1.57, -1.57, -1.05, -3.05])
QMAX = np.array([2.50, 1.70, 3.05, 2.61, 1.57, 3.05, 3.05])
Q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])


def _setup(blocks, **kw):
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    cs = ConstraintSet(blocks).bind(robot)
    res = GWLNResolver(**kw)
    res.reset(Problem(robot, task, cs, 1e-3))
    return robot, task, cs, res


def _step_input(robot, task, cs, q, x_d, dx_d):
    dq = np.zeros(q.size)
    robot.update(q, dq)
    x, J, drift = (a.copy() for a in task.evaluate())
    cs.evaluate(q, dq, 0.0)
    return StepInput(0.0, q, dq, x, J, drift, x_d, dx_d, np.zeros(3), cs)


def test_registry_and_params():
    res = make_resolver("gwln", kp=5.0)
    assert isinstance(res, GWLNResolver) and res.order == 1
    assert res.get_params()["velocity_limits"] == "raise"


def test_table3_runs_to_the_end():
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    traj = QuinticCircle.through(task.value(Q0), 0.3, duration=10.0)
    log = simulate(robot, task, traj, make_resolver("gwln"), Q0, constraints=[JointPositionLimits(QMIN, QMAX)])
    assert log.status == "completed", log.error
    assert np.all(np.isfinite(log.q))
    assert log.diagnostics["weights"].shape == (log.t.size, 7)
    assert np.all(log.diagnostics["weights"][:-1] >= 1.0)


def _sphere_and_function(q_center):
    robot = paper_arm()
    c = robot.forward_position(q_center, "tool")
    sphere = SphereConstraint("tool", c, 0.3)
    pc = PositionConstraint(lambda q: np.array([np.sin(q[0]) + q[1] ** 2]), -2.0, 2.0, size=1, name="pc")
    return sphere, pc


@pytest.mark.parametrize("seed", range(3))
def test_T_rows_match_finite_differences_of_H(seed):
    rng = np.random.default_rng(seed)
    sphere, pc = _sphere_and_function(Q0 + 0.2)
    robot, task, cs, res = _setup([sphere, pc])
    q = Q0 + 0.1 * rng.normal(size=7)
    s = _step_input(robot, task, cs, q, np.zeros(3), np.zeros(3))
    H, G = res.virtual_joints(s)

    def H_of(qq):
        p = robot.forward_position(qq, "tool")
        d = p - sphere.center
        return np.array([0.3 - np.sqrt(d @ d), np.sin(qq[0]) + qq[1] ** 2])  # distance form (50)

    np.testing.assert_allclose(H, H_of(q), atol=1e-12)
    fd = np.empty((2, 7))
    h = 1e-6
    for j in range(7):
        e = np.zeros(7)
        e[j] = h
        fd[:, j] = (H_of(q + e) - H_of(q - e)) / (2 * h)
    np.testing.assert_allclose(G, fd, atol=1e-7)
    T, Tinv = transformation(G)
    np.testing.assert_allclose(T[:2], fd, atol=1e-7)  # the constrained rows of T(q) (16)
    np.testing.assert_allclose(T[:2] @ T[2:].T, 0.0, atol=1e-12)  # ∇H_i Kᵀ = 0
    np.testing.assert_allclose(T @ Tinv, np.eye(7), atol=1e-10)


def _kkt(Q, A, y):
    """min ½ uᵀ Q u s.t. A u = y via the KKT system, solved with lstsq."""
    n, m = Q.shape[0], A.shape[0]
    K = np.block([[Q, A.T], [A, np.zeros((m, m))]])
    return np.linalg.lstsq(K, np.concatenate([np.zeros(n), y]), rcond=None)[0][:n]


def test_resolver_step_is_weighted_qp_in_joint_space():
    """q̇ = T⁻¹ q̇_v minimises ½ q̇ᵀ Tᵀ W T q̇ subject to J q̇ = ẋ_d + K_P e."""
    sphere, pc = _sphere_and_function(Q0 + 0.2)
    robot, task, cs, res = _setup([sphere, pc], damping=0.0)
    q = Q0 + 0.05
    x_d, dx_d = robot.forward_position(Q0, "tool"), np.array([0.1, -0.2, 0.05])
    s = _step_input(robot, task, cs, q, x_d, dx_d)
    out = res.step(s)
    H, G = res.virtual_joints(s)
    T, _ = transformation(G)
    W = np.diag(np.concatenate([out.diagnostics["weights"], np.ones(5)]))
    y = dx_d + 15.0 * (x_d - s.x)
    np.testing.assert_allclose(out.value, _kkt(T.T @ W @ T, s.J, y), atol=1e-8)
    np.testing.assert_allclose(s.J @ out.value, y, atol=1e-9)


def test_chan_dubey_weights():
    v = np.array([0.0, 0.9, 0.5])
    lo = np.array([-1.0, -1.0, 0.0])
    hi = np.array([1.0, 1.0, np.inf])
    g = chan_dubey_gradient(v, lo, hi, rho=np.array([1.0, 1.0, 2.0]))
    assert g[0] == pytest.approx(0.0)
    assert g[1] == pytest.approx(0.25 * 4 * (1.9 - 0.1) / (1.9 * 0.1) ** 2)
    assert g[2] == pytest.approx(2.0 / (4 * 0.25))


def test_sphere_at_its_centre_is_set_aside():
    robot = paper_arm()
    sphere = SphereConstraint("tool", robot.forward_position(Q0, "tool"), 0.05)
    robot, task, cs, res = _setup([sphere])
    s = _step_input(robot, task, cs, Q0.copy(), np.zeros(3), np.zeros(3))
    out = res.step(s)
    assert out.diagnostics["n_set_aside"] == 1.0
    assert np.all(np.isfinite(out.value))


def test_too_many_virtual_joints():
    sphere, _ = _sphere_and_function(Q0)
    with pytest.raises(UnsupportedConstraintError, match="8 virtual joints"):
        _setup([JointPositionLimits(QMIN, QMAX), sphere])


def test_too_many_virtual_joints_read_unsupported_in_a_run():
    """r > n is a set-up GWLN cannot express: the run's status is ``unsupported``, never ``failed``."""
    from redres.study import MethodSpec, run_method
    from redres_studies.paper.case3 import STUDIES

    log, status, message = run_method(STUDIES["case3"].scenario.build, MethodSpec("gwln", "gwln"))
    assert status == "unsupported" and log is None and "virtual joints" in message


def test_dependent_rows():
    with pytest.raises(DependentConstraintsError, match="dependent"):
        robot, task, cs, res = _setup([JointPositionLimits(-1.0, 1.0, joints=[0]),
                                       JointPositionLimits(-2.0, 2.0, joints=[0], name="again")])
        res.step(_step_input(robot, task, cs, np.zeros(7), np.zeros(3), np.zeros(3)))


def test_velocity_limits_refused_or_scaled():
    vel = JointVelocityLimits(-0.1, 0.1)
    with pytest.raises(UnsupportedConstraintError, match="velocity"):
        _setup([vel])
    robot, task, cs, res = _setup([JointPositionLimits(QMIN, QMAX), vel], velocity_limits="scale")
    s = _step_input(robot, task, cs, Q0.copy(), robot.forward_position(Q0, "tool"), np.array([0.5, 0, 0]))
    out = res.step(s)
    assert 0 < out.diagnostics["velocity_scale"] < 1
    assert np.max(np.abs(out.value)) == pytest.approx(0.1)


def test_function_constraint_refused():
    fc = FunctionConstraint(lambda q, dq: dq[:1], -1.0, 1.0, size=1)
    with pytest.raises(UnsupportedConstraintError):
        _setup([fc])


@pytest.mark.parametrize(
    "kwargs, text",
    [({"damping": -1.0}, "-1.0"), ({"grad_tol": 0}, "grad_tol"), ({"velocity_limits": "clip"}, "'clip'"),
     ({"one_sided_range": float("nan")}, "nan"), ({"damping_threshold": "z"}, "'z'"),
     ({"damping": None}, "None"), ({"kp": -15}, "-15"), ({"kp": "1"}, "'1'"), ({"grad_tol": False}, "False")],
)
def test_bad_parameters(kwargs, text):
    with pytest.raises(InputError, match=text):
        GWLNResolver(**kwargs)
