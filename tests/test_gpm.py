"""Tests of the ``gpm`` baseline (acceleration-level gradient projection)."""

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
from redres.errors import ConstraintError, InputError, UnsupportedConstraintError
from redres.resolver import Problem, StepInput, make_resolver
from redres.robots import paper_arm
from redres.simulate import simulate
from redres.tasks import FramePositionTask
from redres.trajectories import QuinticCircle
from redres_baselines.gpm import GPMResolver, joint_limit_index, shaped_velocity_bounds

QMIN = np.array([-2.50, -1.70, -3.05, -1.57, -1.57, -1.05, -3.05])
QMAX = np.array([2.50, 1.70, 3.05, 2.61, 1.57, 3.05, 3.05])
DQMIN = np.array([-0.5, -0.3, -1, -1, -1, -1, -1.0])
DQMAX = np.array([1, 1, 0.5, 1, 1, 1, 1.0])
Q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])


def _run(constraints):
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    traj = QuinticCircle.through(task.value(Q0), 0.3, duration=10.0)
    return simulate(robot, task, traj, make_resolver("gpm"), Q0, constraints=constraints)


def test_registry_and_params():
    res = make_resolver("gpm", gain=3.0)
    assert isinstance(res, GPMResolver)
    p = res.get_params()
    assert p["gain"] == 3.0 and p["null_damping"] == 5.0 and p["horizon"] == 0.1


def test_table3_runs_to_the_end():
    log = _run([JointPositionLimits(QMIN, QMAX)])
    assert log.status == "completed", log.error
    assert np.all(np.isfinite(log.q))
    assert np.all(log.diagnostics["velocity_index"][:-1] == 0.0)


def test_table4_runs_to_the_end():
    log = _run([JointPositionLimits(QMIN, QMAX), JointVelocityLimits(DQMIN, DQMAX)])
    assert log.status == "completed", log.error
    assert np.all(np.isfinite(log.q))
    assert np.all(log.diagnostics["velocity_index"][:-1] >= 7.0 - 1e-9)  # ≥ 1 per joint


def _fd_grad(f, x, h=1e-6):
    g = np.empty_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        g[i] = (f(x + e) - f(x - e)) / (2 * h)
    return g


@pytest.mark.parametrize("seed", range(6))
def test_index_gradient_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    lo = -rng.uniform(0.5, 3.0, 7)
    hi = rng.uniform(0.5, 3.0, 7)
    x = lo + (hi - lo) * rng.uniform(0.05, 0.95, 7)
    H, g = joint_limit_index(x, lo, hi)
    np.testing.assert_allclose(g, _fd_grad(lambda y: joint_limit_index(y, lo, hi)[0], x), rtol=1e-5, atol=1e-7)
    # eq. (10) written out
    ref = np.sum(0.25 * (hi - lo) ** 2 / ((hi - x) * (x - lo)))
    assert H == pytest.approx(ref, rel=1e-12)


def test_index_is_one_per_joint_at_mid_range_with_zero_gradient():
    H, g = joint_limit_index((QMIN + QMAX) / 2, QMIN, QMAX)
    assert H == pytest.approx(7.0)
    np.testing.assert_allclose(g, 0.0, atol=1e-12)


def test_index_outside_bounds_points_back_inside():
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    H, g = joint_limit_index(np.array([1.2, -1.5]), lo, hi)
    assert np.isfinite(H) and np.all(np.isfinite(g))
    assert g[0] > 0 and g[1] < 0  # −∇H pushes the first down, the second up


@pytest.mark.parametrize("seed", range(4))
def test_shaped_velocity_index_gradient_matches_finite_differences(seed):
    rng = np.random.default_rng(10 + seed)
    q = QMIN + (QMAX - QMIN) * rng.uniform(0.02, 0.98, 7)
    lo, hi = shaped_velocity_bounds(q, DQMIN, DQMAX, QMIN, QMAX, 0.1, 10.0)
    dq = lo + (hi - lo) * rng.uniform(0.1, 0.9, 7)
    _, g = joint_limit_index(dq, lo, hi)
    fd = _fd_grad(lambda v: joint_limit_index(v, lo, hi)[0], dq, h=1e-7)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-6)
    # and the resolver's null-space acceleration uses exactly that term (K_N = K_GPM = 0)
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    cs = ConstraintSet([JointVelocityLimits(DQMIN, DQMAX), JointPositionLimits(QMIN, QMAX)]).bind(robot)
    res = GPMResolver(gain=0.0, null_damping=0.0, velocity_gain=1e-3)
    res.reset(Problem(robot, task, cs, 1e-3))
    ddq0, _, _ = res.null_acceleration(q, dq)
    np.testing.assert_allclose(ddq0, -np.clip(1e-3 * fd, -10, 10), rtol=1e-5, atol=1e-8)


def test_shaped_bounds_follow_flacco():
    q = np.array([0.0, 0.95, -0.999, 0.5])
    qmin, qmax = -np.ones(4), np.ones(4)
    dqmin, dqmax = -2 * np.ones(4), 2 * np.ones(4)
    T, A = 0.1, 10.0
    lo, hi = shaped_velocity_bounds(q, dqmin, dqmax, qmin, qmax, T, A)
    exp_hi = np.minimum.reduce([(qmax - q) / T, dqmax, np.sqrt(2 * A * (qmax - q))])
    exp_lo = np.maximum.reduce([(qmin - q) / T, dqmin, -np.sqrt(2 * A * (q - qmin))])
    np.testing.assert_allclose(hi, exp_hi)
    np.testing.assert_allclose(lo, exp_lo)
    assert np.all(lo <= 0) and np.all(hi >= 0)
    # no position limit: the velocity box alone
    lo, hi = shaped_velocity_bounds(q, dqmin, dqmax, -np.inf, np.inf, T, A)
    np.testing.assert_allclose(lo, dqmin)
    np.testing.assert_allclose(hi, dqmax)


def test_step_tracks_task_and_projects_gradient():
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    cs = ConstraintSet([JointPositionLimits(QMIN, QMAX)]).bind(robot)
    res = GPMResolver()
    res.reset(Problem(robot, task, cs, 1e-3))
    rng = np.random.default_rng(3)
    q, dq = Q0 + 0.1 * rng.normal(size=7), 0.2 * rng.normal(size=7)
    robot.update(q, dq)
    x, J, drift = (a.copy() for a in task.evaluate())
    cs.evaluate(q, dq, 0.0)
    x_d, dx_d, ddx_d = x + 0.01, np.zeros(3), np.zeros(3)
    out = res.step(StepInput(0.0, q, dq, x, J, drift, x_d, dx_d, ddx_d, cs))
    b = ddx_d - drift + 7.0 * (dx_d - J @ dq) + 15.0 * (x_d - x)
    Jp = np.linalg.pinv(J)
    _, g = joint_limit_index(q, QMIN, QMAX)
    ddq0 = -10.0 * g - 5.0 * dq
    np.testing.assert_allclose(out.value, Jp @ b + (np.eye(7) - Jp @ J) @ ddq0, atol=1e-8)
    np.testing.assert_allclose(J @ out.value, b, atol=1e-9)


def test_the_general_form_is_refused_by_name():
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    cs = ConstraintSet([FunctionConstraint(lambda q, dq: dq[:1], -1.0, 1.0, size=1, name="rate")]).bind(robot)
    with pytest.raises(UnsupportedConstraintError, match="'rate' .FunctionConstraint."):
        GPMResolver().reset(Problem(robot, task, cs, 1e-3))


def test_position_type_rows_push_along_the_gradient_of_their_repulsive_index():
    """The sphere (one-sided) and a two-sided f(q): −K ∇_q Σ H_i, checked against central differences of H(q)."""
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    sphere = SphereConstraint("tool", task.value(Q0) + np.array([0.02, 0.0, 0.0]), 0.05)
    two = PositionConstraint(lambda q: np.array([q[0] + q[2] ** 2]), -1.0, 2.0, size=1)
    cs = ConstraintSet([JointPositionLimits(QMIN, QMAX), sphere, two]).bind(robot)
    res = GPMResolver(gain=2.0)
    res.reset(Problem(robot, task, cs, 1e-3))
    q = Q0 + 0.01

    def state(x):
        robot.update(x, np.zeros(7))
        cs.evaluate(x, np.zeros(7), 0.0)
        xt, J, drift = (np.array(a) for a in task.evaluate())
        return StepInput(0.0, x, np.zeros(7), xt, J, drift, xt, np.zeros(3), np.zeros(3), cs)

    push, H = res.repulsive_acceleration(state(q))  # sets ρ_i at this first call
    assert H == pytest.approx(1.0 + 0.25 * 9 / ((2 - q[0] - q[2] ** 2) * (q[0] + q[2] ** 2 + 1)))
    grad = np.array([(res.repulsive_acceleration(state(q + 1e-6 * e))[1]
                      - res.repulsive_acceleration(state(q - 1e-6 * e))[1]) / 2e-6 for e in np.eye(7)])
    np.testing.assert_allclose(push, -2.0 * grad, atol=1e-6)
    out = res.step(state(q))
    assert "repulsive_index" in out.diagnostics


def test_one_sided_limits_are_refused():
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    cs = ConstraintSet([JointPositionLimits(QMIN, np.where(np.arange(7) == 2, np.inf, QMAX))]).bind(robot)
    with pytest.raises(ConstraintError, match="joint3"):
        GPMResolver().reset(Problem(robot, task, cs, 1e-3))


@pytest.mark.parametrize(
    "kwargs, text",
    [({"gain": -1.0}, "-1.0"), ({"null_damping": float("inf")}, "inf"), ({"horizon": 0.0}, "horizon"),
     ({"max_acceleration": -5}, "-5"), ({"distance_floor": "x"}, "'x'"), ({"velocity_gain": None}, "None")],
)
def test_bad_parameters(kwargs, text):
    with pytest.raises(InputError, match=text):
        GPMResolver(**kwargs)


def test_the_compiled_null_acceleration_is_the_plain_form_and_the_closed_loop_unchanged(monkeypatch):
    """gpm's step uses redres_baselines.kernels: q̈₀, H and H_v as the numpy form of null_acceleration
    (states inside, near and beyond the bounds), and Table 4's run gives the same commands through either."""
    from redres_baselines import gpm as gpm_module
    from redres_studies import paper

    inst = paper.case_one(True)
    robot = inst.robot
    resolver = make_resolver("gpm")
    from redres.constraints import ConstraintSet

    resolver.reset(Problem(robot, inst.task, ConstraintSet(inst.constraints).bind(robot), inst.dt))
    rng = np.random.default_rng(5)
    for scale in (0.2, 1.0, 1.3):
        for _ in range(20):
            q = rng.uniform(QMIN, QMAX) * scale
            dq = rng.uniform(DQMIN, DQMAX) * scale
            ddq0, H, Hv = resolver.null_acceleration(q, dq)
            out = np.empty(7)
            H2, Hv2 = gpm_module.null_acceleration_into(
                q, dq, resolver._iq, resolver._qlo, resolver._qhi, resolver._iv, resolver._vlo, resolver._vhi,
                resolver._vqlo, resolver._vqhi, resolver.null_damping, resolver.gain, resolver.velocity_gain,
                resolver.horizon, resolver.max_acceleration, resolver.distance_floor, out)
            np.testing.assert_allclose(out, ddq0, rtol=1e-13, atol=1e-13)
            assert H2 == pytest.approx(H, rel=1e-13) and Hv2 == pytest.approx(Hv, rel=1e-13)

    def run():
        log = simulate(robot, inst.task, inst.trajectory, make_resolver("gpm"), inst.q0,
                       constraints=inst.constraints, dt=inst.dt, duration=6.0)
        assert log.status == "completed"
        return log.ddq[:-1]

    fast = run()

    def plain(q, dq, iq, qlo, qhi, iv, vlo, vhi, vqlo, vqhi, kn, kg, kv, T, a, floor, out):
        r = GPMResolver(null_damping=kn, gain=kg, velocity_gain=kv, horizon=T, max_acceleration=a,
                        distance_floor=floor)
        r._iq, r._qlo, r._qhi, r._iv, r._vlo, r._vhi, r._vqlo, r._vqhi = iq, qlo, qhi, iv, vlo, vhi, vqlo, vqhi
        ddq0, H, Hv = r.null_acceleration(q, dq)
        out[:] = ddq0
        return H, Hv

    monkeypatch.setattr(gpm_module, "null_acceleration_into", plain)
    np.testing.assert_array_equal(fast, run())  # the same operations in the same order: the same numbers
