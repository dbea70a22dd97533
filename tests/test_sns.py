"""Tests of the ``sns`` baseline (saturation in the null space, acceleration level)."""

import numpy as np
import pytest
from scipy.optimize import linprog

from redres.constraints import ConstraintSet, JointPositionLimits, SphereConstraint
from redres.errors import InputError, UnsupportedConstraintError
from redres.resolver import Problem, make_resolver
from redres.robots import paper_arm
from redres.simulate import simulate
from redres.tasks import FramePositionTask
from redres.trajectories import QuinticCircle
from redres_baselines.sns import SNSResolver, acceleration_bounds, sns_solve, task_scaling

QMIN = np.array([-2.50, -1.70, -3.05, -1.57, -1.57, -1.05, -3.05])
QMAX = np.array([2.50, 1.70, 3.05, 2.61, 1.57, 3.05, 3.05])
DQMIN = np.array([-0.5, -0.3, -1, -1, -1, -1, -1.0])
DQMAX = np.array([1, 1, 0.5, 1, 1, 1, 1.0])
Q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])


def _lp_scale(J, b, lo, hi):
    """Oracle: max s s.t. J u = s b, lo ≤ u ≤ hi, 0 ≤ s ≤ 1 (scipy/HiGHS)."""
    m, n = J.shape
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    res = linprog(cost, A_eq=np.hstack([J, -b[:, None]]), b_eq=np.zeros(m),
                  bounds=list(zip(lo, hi, strict=True)) + [(0.0, 1.0)], method="highs")
    assert res.status == 0
    return res.x[-1]


def _random_problem(seed, m=3, n=7):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(m, n))
    b = rng.normal(size=m) * rng.uniform(0.5, 5.0)
    lo = -rng.uniform(0.05, 1.5, n)
    hi = rng.uniform(0.05, 1.5, n)
    return J, b, lo, hi


def test_registry_and_params():
    res = make_resolver("sns", max_acceleration=20.0)
    assert isinstance(res, SNSResolver)
    assert res.get_params()["max_acceleration"] == 20.0


def test_table3_runs_to_the_end():
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    traj = QuinticCircle.through(task.value(Q0), 0.3, duration=10.0)
    log = simulate(robot, task, traj, make_resolver("sns"), Q0, constraints=[JointPositionLimits(QMIN, QMAX)])
    assert log.status == "completed", log.error
    assert np.all(np.isfinite(log.q))
    d = log.diagnostics
    assert {"scale", "saturated", "n_saturated", "feasible", "sigma_min"} <= set(d)
    assert d["saturated"].shape == (log.t.size, 7)
    assert np.all((d["scale"][:-1] >= 0) & (d["scale"][:-1] <= 1))


def test_unconstrained_step_is_least_norm():
    J, b, _, _ = _random_problem(0)
    res = sns_solve(J, b, -np.full(7, np.inf), np.full(7, np.inf))
    np.testing.assert_allclose(res.ddq, np.linalg.pinv(J) @ b, atol=1e-10)
    assert res.scale == 1.0 and not res.saturated.any()


@pytest.mark.parametrize("seed", range(40))
def test_solution_is_feasible_and_scaled_task_is_exact(seed):
    J, b, lo, hi = _random_problem(seed)
    res = sns_solve(J, b, lo, hi)
    assert res.feasible
    assert np.all(res.ddq >= lo - 1e-9) and np.all(res.ddq <= hi + 1e-9)
    np.testing.assert_allclose(J @ res.ddq, res.scale * b, atol=1e-9)
    # saturated joints sit on a bound
    sat = res.saturated
    assert np.all(np.isclose(res.ddq[sat], lo[sat]) | np.isclose(res.ddq[sat], hi[sat]))
    # never better than the LP optimum
    assert res.scale <= _lp_scale(J, b, lo, hi) + 1e-7


def test_scale_matches_lp_oracle():
    """The scale factor of SNS against the LP optimum on seeded random problems.

    Flacco's basic SNS is greedy (it saturates the most critical joint of the
    minimum-norm solution and never releases it), so it is not LP-optimal on
    every problem: on this family about 92 % of the problems agree to 1e-6 and
    the others lose a few percent of scale. The test asserts agreement on the
    large majority, a small mean gap, and exact agreement whenever the LP
    says the full task is feasible and SNS needs fewer than n − m saturations.
    """
    agree, gaps = 0, []
    N = 200
    for seed in range(1000, 1000 + N):
        J, b, lo, hi = _random_problem(seed)
        res = sns_solve(J, b, lo, hi)
        s_lp = _lp_scale(J, b, lo, hi)
        gap = s_lp - res.scale
        gaps.append(gap)
        agree += abs(gap) < 1e-6
        if s_lp > 1 - 1e-9 and res.saturated.sum() < 7 - 3:
            assert res.scale == pytest.approx(1.0)
    assert agree >= 0.85 * N
    assert np.mean(gaps) < 0.02


def test_infeasible_task_reports_scale_and_saturation():
    J = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]])
    b = np.array([10.0, 10.0])
    lo, hi = -np.ones(3), np.ones(3)
    res = sns_solve(J, b, lo, hi)
    s_lp = _lp_scale(J, b, lo, hi)
    assert res.scale == pytest.approx(s_lp, abs=1e-9) and res.scale < 1
    assert res.saturated.any()


def test_offset_is_compensated_not_scaled():
    J, b, lo, hi = _random_problem(5)
    off = 0.05 * np.ones(3)
    res = sns_solve(J, b, lo, hi, offset=off)
    np.testing.assert_allclose(J @ res.ddq, res.scale * b + off, atol=1e-9)


def test_task_scaling_helper():
    a = np.array([2.0, -1.0, 0.0])
    c = np.array([0.0, 0.0, 0.5])
    s, j = task_scaling(a, c, -np.ones(3), np.ones(3), np.ones(3, bool))
    assert s == pytest.approx(0.5) and j == 0


def test_acceleration_bounds_follow_flacco():
    dt, A = 1e-3, 10.0
    q = np.array([0.0, 0.99, -0.5])
    dq = np.array([0.0, 0.5, -2.0])
    qmin, qmax = -np.ones(3), np.ones(3)
    dqmin, dqmax = -np.ones(3), np.ones(3)
    lo, hi, conflict = acceleration_bounds(q, dq, qmin, qmax, dqmin, dqmax, dt, A)
    # joint 0 at rest mid-range: the acceleration box
    assert lo[0] == -A and hi[0] == A
    # joint 1: braking velocity √(2A·0.01) ≈ 0.447 < 0.5 → must decelerate by (0.447−0.5)/dt < −A:
    # velocity beats acceleration (priority), lower = upper = that value
    v = np.sqrt(2 * A * 0.01)
    assert hi[1] == pytest.approx((v - 0.5) / dt) and lo[1] == hi[1] and conflict[1]
    # joint 2 beyond its velocity limit: lower bound (−1 − (−2))/dt = 1000 > A, velocity has priority
    assert lo[2] == pytest.approx(1.0 / dt)
    # a double-integrator step with any admissible value keeps position inside
    for u in (lo, hi):
        qn = q + dt * dq + 0.5 * dt**2 * u
        assert np.all(qn >= qmin) and np.all(qn <= qmax)


def test_sphere_is_refused():
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    cs = ConstraintSet([SphereConstraint("tool", task.value(Q0), 0.05)]).bind(robot)
    with pytest.raises(UnsupportedConstraintError, match="sphere"):
        SNSResolver().reset(Problem(robot, task, cs, 1e-3))


@pytest.mark.parametrize(
    "kwargs, text",
    [({"max_acceleration": 0.0}, "0.0"), ({"max_acceleration": float("nan")}, "nan"),
     ({"null_damping": -1}, "-1"), ({"rank_tol": "q"}, "'q'"), ({"tol": float("inf")}, "inf")],
)
def test_bad_parameters(kwargs, text):
    with pytest.raises(InputError, match=text):
        SNSResolver(**kwargs)


def test_the_compiled_box_is_the_plain_form_and_the_closed_loop_unchanged(monkeypatch):
    """sns's step uses redres_baselines.kernels: the box (conflicts, ±inf limits, states beyond the limits
    included) bit for bit as acceleration_bounds, and Table 4's run gives the same commands through either."""
    from redres_baselines import kernels
    from redres_baselines import sns as sns_module
    from redres_studies import paper

    rng = np.random.default_rng(11)
    q_min, q_max = np.array([-1.0, -2.0, -np.inf, -1.5, -1.0]), np.array([1.0, 2.0, np.inf, 1.5, np.inf])
    dq_min, dq_max = np.full(5, -0.8), np.array([0.8, 0.8, 0.8, np.inf, 0.8])
    for _ in range(200):
        q, dq = rng.uniform(-2.5, 2.5, 5), rng.uniform(-1.5, 1.5, 5)
        dt, A = float(rng.choice([1e-3, 1e-2])), float(rng.choice([10.0, np.inf, 0.5]))
        ref = acceleration_bounds(q, dq, q_min, q_max, dq_min, dq_max, dt, A)
        out = np.empty(5), np.empty(5), np.empty(5, dtype=bool)
        kernels.acceleration_bounds_into(q, dq, q_min, q_max, dq_min, dq_max, dt, A, *out)
        for got, want in zip(out, ref, strict=True):
            np.testing.assert_array_equal(got, want)
        tol = 1e-9
        u = rng.uniform(-2, 2, 5)
        assert kernels.inside_box(u, ref[0], ref[1], tol) == bool((u >= ref[0] - tol).all() and
                                                                  (u <= ref[1] + tol).all())
    assert not kernels.inside_box(np.array([np.nan]), np.array([-1.0]), np.array([1.0]), 0.0)

    inst = paper.case_one(True)

    def run():
        log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("sns"), inst.q0,
                       constraints=inst.constraints, dt=inst.dt, duration=6.0)
        assert log.status == "completed"
        return log.ddq[:-1]

    fast = run()

    def plain_box(q, dq, q_min, q_max, dq_min, dq_max, dt, A, lower, upper, conflict):
        lower[:], upper[:], conflict[:] = acceleration_bounds(q, dq, q_min, q_max, dq_min, dq_max, dt, A)

    monkeypatch.setattr(sns_module, "acceleration_bounds_into", plain_box)
    monkeypatch.setattr(sns_module, "inside_box",
                        lambda u, lo, hi, tol: bool((u >= lo - tol).all() and (u <= hi + tol).all()))
    np.testing.assert_array_equal(fast, run())  # the same operations in the same order: the same numbers


def _agree(got, want):
    """Two SNSResults with the same decisions (scale, saturated set, iterations) and q̈ to round-off."""
    assert (got.feasible, got.iterations, got.saturated.tolist()) == (want.feasible, want.iterations,
                                                                      want.saturated.tolist())
    assert got.scale == pytest.approx(want.scale, rel=1e-12, abs=1e-14)
    assert (got.sigma_min is None) == (want.sigma_min is None)
    if want.sigma_min is not None:
        assert got.sigma_min == pytest.approx(want.sigma_min, rel=1e-12, abs=1e-15)
    np.testing.assert_allclose(got.ddq, want.ddq, rtol=1e-11, atol=1e-11 * max(1.0, np.abs(want.ddq).max()))


@pytest.mark.parametrize("seed", range(60))
def test_the_compiled_sns_equals_the_plain_form(seed):
    """Random problems (many saturate joints, some scale the task), with an offset and a secondary vector."""
    from redres_baselines.sns import sns_solve_compiled

    J, b, lo, hi = _random_problem(seed)
    rng = np.random.default_rng(seed)
    off, ddq0 = 0.02 * rng.standard_normal(3), (0.1 * rng.standard_normal(7) if seed % 2 else None)
    want = sns_solve(J, b, lo, hi, offset=off, ddq0=ddq0)
    _agree(sns_solve_compiled(J, b, lo, hi, offset=off, ddq0=ddq0), want)
    if seed % 3 == 0:  # a task far beyond the box: the scale, or no feasible saturation set
        big = 50.0 * b
        _agree(sns_solve_compiled(J, big, lo, hi, offset=20.0 * off), sns_solve(J, big, lo, hi, offset=20.0 * off))


def test_the_compiled_sns_reports_a_lost_task_and_infeasibility_as_the_plain_form():
    from redres_baselines.sns import sns_solve_compiled

    J = np.zeros((3, 7))  # no task at all: lost at the first iteration
    lo, hi = -np.ones(7), np.ones(7)
    _agree(sns_solve_compiled(J, np.ones(3), lo, hi, offset=np.zeros(3)), sns_solve(J, np.ones(3), lo, hi))
    J = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]])  # an offset no saturation set can meet
    want = sns_solve(J, np.ones(2), -np.ones(3), np.ones(3), offset=np.array([10.0, -10.0]))
    assert not want.feasible
    _agree(sns_solve_compiled(J, np.ones(2), -np.ones(3), np.ones(3), offset=np.array([10.0, -10.0])), want)
