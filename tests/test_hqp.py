"""The hierarchical QP baseline (Kanoun et al. [23]): the cascade and the resolver."""

from __future__ import annotations

import functools

import cvxpy as cp
import numpy as np
import pytest
import qpsolvers
import qpsolvers.solvers

from redres.constraints import JointPositionLimits, JointVelocityLimits
from redres.errors import InputError, SolverError, UnknownSolverError
from redres.qp import CROSS_CHECK_TOLERANCE, available_solvers
from redres.resolver import make_resolver
from redres.robots import paper_arm
from redres.simulate import simulate
from redres.tasks import FramePositionTask
from redres.trajectories import QuinticCircle
from redres_baselines.hqp import HQPResolver
from redres_baselines.hqp.cascade import Level, level_slack, solve_hierarchy

SOLVER_NAMES = available_solvers()
N_PROBLEMS = 60
RHO2 = 0.01


# ------------------------------------------------------------ random hierarchies

def random_hierarchy(seed: int) -> tuple[list[Level], int]:
    """2–4 levels mixing equality, inequality and mixed levels over n = 4..7.

    Inequality rows get bounds around a random point (some active, some not),
    sometimes one-sided or free; some levels are infeasible on their own
    (contradictory bounds through duplicated rows) or given the levels above
    (more equality rows than the freedom left).
    """
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 8))
    levels = []
    for k in range(int(rng.integers(2, 5))):
        kind = rng.choice(["eq", "ineq", "mixed"])
        level = Level(name=f"L{k}")
        if kind in ("eq", "mixed"):
            m = int(rng.integers(1, n))
            level.A = rng.standard_normal((m, n))
            level.b = rng.standard_normal(m)
        if kind in ("ineq", "mixed"):
            m = int(rng.integers(1, n + 3))
            C = rng.standard_normal((m, n))
            centre = C @ rng.standard_normal(n)
            lower = centre - rng.uniform(-0.5, 1.5, m)
            upper = np.maximum(centre + rng.uniform(-0.5, 1.5, m), lower)
            lower[rng.random(m) < 0.2] = -np.inf
            upper[rng.random(m) < 0.2] = np.inf
            if m >= 2 and rng.random() < 0.4:  # contradictory pair: infeasible level
                C[1] = C[0]
                lower[1], upper[1] = upper[0] + 1.0 if np.isfinite(upper[0]) else 3.0, np.inf
            level.C, level.lower, level.upper = C, lower, upper
        levels.append(level)
    return levels, n


def cvxpy_cascade(levels: list[Level], n: int, rho2: float) -> tuple[np.ndarray, list[np.ndarray]]:
    """Independent lexicographic reference, written directly in cvxpy.

    Level k: min ½‖A x − b‖² + ½‖w‖² + ½ρ²‖x‖² s.t. lower ≤ C x − w ≤ upper and,
    for every level j < k, Kanoun's relaxed constraints with the optimal slack
    of level j: A_j x − b_j = e_j* (plain residual rows, no orthonormal basis),
    violated inequality rows at their optimal value C_j,i x = r_i, satisfied
    ones within their own bounds; every inequality row has its own slack
    variable in the level that owns it; solved by Clarabel through cvxpy's
    own canonicalization.
    """
    x = cp.Variable(n)
    hard = []
    sol = None
    for level in levels:
        cost = 0.5 * rho2 * cp.sum_squares(x)
        cons = list(hard)
        if level.A is not None:
            cost += 0.5 * cp.sum_squares(level.A @ x - level.b)
        if level.C is not None:
            m = level.C.shape[0]
            w = cp.Variable(m)
            cost += 0.5 * cp.sum_squares(w)
            r = level.C @ x - w
            fu, fl = np.isfinite(level.upper), np.isfinite(level.lower)
            if fu.any():
                cons.append(r[np.flatnonzero(fu)] <= level.upper[fu])
            if fl.any():
                cons.append(r[np.flatnonzero(fl)] >= level.lower[fl])
        problem = cp.Problem(cp.Minimize(cost), cons)
        problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9)
        assert problem.status == cp.OPTIMAL, problem.status
        sol = x.value.copy()
        if level.A is not None:
            hard.append(level.A @ x - level.b == level.A @ sol - level.b)
        if level.C is not None:
            rv = level.C @ sol
            wv = rv - np.clip(rv, level.lower, level.upper)
            fu, fl = np.isfinite(level.upper), np.isfinite(level.lower)
            slackened = 1e-9  # round-off of the reference's own solution
            bad = np.abs(wv) > 1e-7 * (1 + np.abs(rv - wv))
            if bad.any():
                hard.append(level.C[bad] @ x == rv[bad])
            fu, fl = fu & ~bad, fl & ~bad
            if fu.any():
                hard.append(level.C[fu] @ x <= np.maximum(level.upper[fu], rv[fu]) + slackened)
            if fl.any():
                hard.append(level.C[fl] @ x >= np.minimum(level.lower[fl], rv[fl]) - slackened)
    return sol, [level_slack(level, sol) for level in levels]


@functools.cache
def reference(seed: int):
    levels, n = random_hierarchy(seed)
    return cvxpy_cascade(levels, n, RHO2)


def _tol(solver: str, x_ref: np.ndarray) -> float:
    tol = max(CROSS_CHECK_TOLERANCE[solver], CROSS_CHECK_TOLERANCE["cvxpy"])
    return tol * (1.0 + np.max(np.abs(x_ref)))


def test_random_set_covers_the_cases():
    """The seeded set holds active, inactive, violated rows and infeasible levels."""
    kinds = {"eq": 0, "ineq": 0, "active": 0, "inactive": 0, "violated": 0, "eq_residual": 0}
    for seed in range(N_PROBLEMS):
        levels, n = random_hierarchy(seed)
        x, slacks = reference(seed)
        for level, w in zip(levels, slacks, strict=True):
            me = 0 if level.A is None else level.A.shape[0]
            if me:
                kinds["eq"] += 1
                kinds["eq_residual"] += np.linalg.norm(w[:me]) > 1e-6
            if level.C is not None:
                kinds["ineq"] += 1
                r = level.C @ x
                wi = w[me:]
                on = (np.abs(r - level.lower) < 1e-6) | (np.abs(r - level.upper) < 1e-6)
                kinds["violated"] += int(np.sum(np.abs(wi) > 1e-6))
                kinds["active"] += int(np.sum(on & (np.abs(wi) <= 1e-6)))
                kinds["inactive"] += int(np.sum(~on & (np.abs(wi) <= 1e-6)))
    assert all(v >= 5 for v in kinds.values()), kinds


def _degenerate(levels: list[Level]) -> bool:
    """Whether a level has a row with equal finite bounds (l = u: two opposite G rows, both active)."""
    return any(level.C is not None and np.any(np.isfinite(level.lower) & (level.lower == level.upper))
               for level in levels)


def _solve_or_skip(levels, n, solver, **options):
    """``solve_hierarchy``, or None where quadprog gives up on a degenerate hierarchy (see below).

    quadprog's dual active-set method adds the two opposite rows of an l = u
    row one after the other; whether the second counts as violated (then as
    dependent: "no solution" for a feasible QP) is decided by round-off in the
    QP data (seen on one seed of the random set, with one of two LAPACK builds
    of the SVD of the kept equalities). Its answers elsewhere, and every other
    back-end's everywhere, are checked.
    """
    try:
        return solve_hierarchy(levels, n, rho2=RHO2, solver=solver, **options)
    except SolverError:
        if solver != "quadprog" or not _degenerate(levels):
            raise
        return None


def test_some_random_hierarchies_are_degenerate_and_quadprog_solves_most_of_them():
    degenerate = [seed for seed in range(N_PROBLEMS) if _degenerate(random_hierarchy(seed)[0])]
    assert len(degenerate) >= 5
    solved = sum(_solve_or_skip(*random_hierarchy(seed), "quadprog", closed_form=False) is not None
                 for seed in degenerate)
    assert solved >= len(degenerate) - 2, (solved, len(degenerate))


@pytest.mark.parametrize("solver", SOLVER_NAMES)
def test_cascade_matches_cvxpy_on_random_hierarchies(solver):
    for seed in range(N_PROBLEMS):
        levels, n = random_hierarchy(seed)
        x_ref, w_ref = reference(seed)
        for closed_form in (True, False):
            answer = _solve_or_skip(levels, n, solver, closed_form=closed_form)
            if answer is None:
                continue
            x, slacks = answer
            tol = _tol(solver, x_ref)
            assert np.max(np.abs(x - x_ref)) <= tol, (seed, closed_form, x - x_ref)
            for w, wr in zip(slacks, w_ref, strict=True):
                assert np.max(np.abs(w - wr), initial=0.0) <= tol, (seed, w, wr)


@pytest.mark.parametrize("seed", range(N_PROBLEMS))
def test_back_ends_agree_with_each_other(seed):
    levels, n = random_hierarchy(seed)
    answers = {s: _solve_or_skip(levels, n, s, closed_form=False) for s in SOLVER_NAMES}
    ref = answers["proxqp"][0]
    for s, answer in answers.items():
        if answer is not None:
            assert np.max(np.abs(answer[0] - ref)) <= 2 * _tol(s, ref), (s, answer[0] - ref)


@pytest.mark.parametrize("seed", range(N_PROBLEMS))
def test_lower_levels_never_degrade_higher_ones(seed):
    """Lexicographic order: the levels below j never make level j's optimal slack worse.

    Compared with the cascade cut after level j (whose last level sits at its
    own optimum w_j*): the slack of level j is reproduced exactly.
    """
    levels, n = random_hierarchy(seed)
    x_full, w_full = solve_hierarchy(levels, n, rho2=RHO2)
    for j in range(len(levels)):
        _, w_cut = solve_hierarchy(levels[: j + 1], n, rho2=RHO2)
        tol = 1e-6 * (1.0 + np.max(np.abs(x_full)))
        np.testing.assert_allclose(w_full[j], w_cut[j], atol=tol)
        assert np.linalg.norm(w_full[j]) <= np.linalg.norm(w_cut[j]) + tol


def test_feasible_inequalities_below_an_equality_level():
    """A 2-D example worked by hand: the task fixes x₁ + x₂, the box picks the rest."""
    task = Level.equality(np.array([[1.0, 1.0]]), np.array([2.0]))
    box = Level.inequality(np.eye(2), np.array([-np.inf, -np.inf]), np.array([0.5, np.inf]))
    x, (w_task, w_box) = solve_hierarchy([task, box], 2, rho2=0.0)
    # task alone (ρ² = 0): any x with x₁ + x₂ = 2; the box then needs x₁ ≤ 0.5
    assert abs(x.sum() - 2.0) < 1e-7 and x[0] <= 0.5 + 1e-7
    np.testing.assert_allclose(w_task, 0.0, atol=1e-7)
    np.testing.assert_allclose(w_box, 0.0, atol=1e-7)
    # constraints first with a box that excludes the task: the task does what it can
    tight = Level.inequality(np.eye(2), np.array([-np.inf, -np.inf]), np.array([0.5, 0.5]))
    x, (w_t, w_task) = solve_hierarchy([tight, task], 2, rho2=0.0)
    np.testing.assert_allclose(x, [0.5, 0.5], atol=1e-7)
    np.testing.assert_allclose(w_task, [-1.0], atol=1e-7)


def test_rho2_is_damped_least_squares_on_a_single_level():
    rng = np.random.default_rng(0)
    J, b = rng.standard_normal((3, 7)), rng.standard_normal(3)
    for closed_form in (True, False):
        x, _ = solve_hierarchy([Level.equality(J, b)], 7, rho2=0.01, closed_form=closed_form)
        np.testing.assert_allclose(x, J.T @ np.linalg.solve(J @ J.T + 0.01 * np.eye(3), b), atol=1e-7)


def test_dependent_and_vanishing_rows_reach_no_back_end_inconsistent():
    """Duplicate and zero rows fixed by a higher level: quadprog would refuse them raw."""
    C = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    lvl1 = Level.inequality(C, np.array([-np.inf, 2.0, -1.0]), np.array([1.0, np.inf, -0.5]))
    lvl2 = Level.equality(np.eye(3), np.array([0.3, 0.2, 0.1]))
    # level 1: min (x₀ − 1)₊² + (2 − x₀)₊² + ρ² x₀² → x₀ = 3 / (2 + ρ²); the zero row keeps slack 0.5
    for solver in SOLVER_NAMES:
        x, (w1, w2) = solve_hierarchy([lvl1, lvl2], 3, rho2=RHO2, solver=solver)
        tol = 10 * CROSS_CHECK_TOLERANCE[solver]
        assert abs(x[0] - 3 / (2 + RHO2)) < tol, (solver, x)
        assert abs(abs(w1[2]) - 0.5) < tol and abs(w1[0] - w1[1] - 1.0) < tol
        np.testing.assert_allclose(x[1:], np.array([0.2, 0.1]) / (1 + RHO2), atol=tol)  # free there


def test_an_inequality_level_below_a_violated_zero_row_only():
    """The only equality kept is a violated zero row (rank 0): the level below starts from no equality at all."""
    top = Level.inequality(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]]), np.array([0.5, -np.inf]),
                           np.array([1.0, 0.2]))  # row 0: 0 ∈ [0.5, 1] never holds
    below = Level.inequality(np.eye(3), np.array([0.3, -1.0, 0.1]), np.array([1.0, 1.0, 1.0]))
    for levels in ([top, below], [top, below, Level.equality(np.ones((1, 3)), np.array([2.0]))]):
        x_ref, w_ref = cvxpy_cascade(levels, 3, RHO2)
        for closed_form in (True, False):
            x, slacks = solve_hierarchy(levels, 3, rho2=RHO2, closed_form=closed_form)
            np.testing.assert_allclose(x, x_ref, atol=_tol("proxqp", x_ref))
            assert abs(slacks[0][0] + 0.5) < 1e-6  # the zero row keeps its violation


def test_levels_below_a_fully_determined_x_change_nothing():
    rng = np.random.default_rng(3)
    top = Level.equality(rng.standard_normal((4, 4)), rng.standard_normal(4))
    below = Level.inequality(rng.standard_normal((2, 4)), -np.ones(2), np.ones(2))
    x1, _ = solve_hierarchy([top], 4, rho2=RHO2)
    for solver in SOLVER_NAMES:
        x2, (w_top, w_below) = solve_hierarchy([top, below], 4, rho2=RHO2, solver=solver)
        np.testing.assert_allclose(x2, x1, atol=1e-9)


def test_bad_arguments():
    lvl = Level.equality(np.eye(2), np.zeros(2))
    with pytest.raises(UnknownSolverError) as info:
        solve_hierarchy([lvl], 2, solver="nope")
    assert info.value.valid == sorted(SOLVER_NAMES)
    with pytest.raises(InputError, match="rho2"):
        solve_hierarchy([lvl], 2, rho2=-1.0)
    with pytest.raises(InputError, match=r"\(m, 3\)"):
        solve_hierarchy([lvl], 3)
    with pytest.raises(InputError, match="lower"):
        solve_hierarchy([Level.inequality(np.eye(2), np.ones(2), np.zeros(2))], 2)
    with pytest.raises(InputError, match="priority"):
        HQPResolver(priority="middle")
    with pytest.raises(UnknownSolverError):
        HQPResolver(solver="nope")
    with pytest.raises(InputError, match="rho2"):
        HQPResolver(rho2=float("nan"))


# ------------------------------------------------------------ the resolver on the paper's Case I

QMIN = np.array([-2.50, -1.70, -3.05, -1.57, -1.57, -1.05, -3.05])
QMAX = np.array([2.50, 1.70, 3.05, 2.61, 1.57, 3.05, 3.05])
Q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])


def _case1(duration=None, velocity=False):
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    traj = QuinticCircle.through(task.value(Q0), 0.3, duration=10.0)
    cons = [JointPositionLimits(QMIN, QMAX)]
    if velocity:
        cons.append(JointVelocityLimits([-0.5, -0.3, -1, -1, -1, -1, -1], [1, 1, 0.5, 1, 1, 1, 1]))
    return robot, task, traj, cons


@pytest.mark.parametrize("priority", ["task-first", "constraints-first"])
def test_table3_runs_to_the_end_within_the_limits(priority):
    robot, task, traj, cons = _case1()
    resolver = make_resolver("hqp", priority=priority)
    log = simulate(robot, task, traj, resolver, Q0, constraints=cons)
    assert log.status == "completed", log.error
    assert log.n_steps == 10000
    assert np.min(log.margins) >= 0.0  # the paper: satisfied in both configurations
    iae = np.trapezoid(log.error_norm, log.t)
    assert iae < 0.05
    for key in ("slack_task", "slack_constraints", "n_active", "n_violated"):
        assert key in log.diagnostics
    assert log.settings["priority"] == priority and log.settings["solver"] == "proxqp"
    assert log.settings["rho2"] == 0.01


def test_velocity_limits_hold_constraints_first_short_run():
    """One-step (34) on v = q̇ is exact on the double integrator: q̇ stays in its box."""
    robot, task, traj, cons = _case1(velocity=True)
    log = simulate(robot, task, traj, make_resolver("hqp", priority="constraints-first"),
                   Q0, constraints=cons, duration=2.0)
    assert log.status == "completed", log.error
    vel = [i for i, f in enumerate(log.constraint_families) if f == "velocity"]
    assert np.min(log.margins[:, vel]) > -1e-4


#: Joint 4 starts on its Proposition-1 threshold (v = q̇ + q = q_max, gain 1) moving outwards: q̈ = 0
#: would leave it, so the constraint level of step 0 needs the back-end (no closed form).
_DQ0_OUTWARD = np.array([0.0, 0.0, 0.0, QMAX[3] - Q0[3], 0.0, 0.0, 0.0])


def test_back_end_failure_is_recorded_by_simulate(monkeypatch):
    from proxsuite import proxqp

    solve = proxqp.dense.solve

    def broken(*args, **kwargs):  # ProxQP (called directly by redres.qp) reports that it did not converge
        result = solve(*args, **kwargs)
        result.info.status = proxqp.QPSolverOutput.PROXQP_MAX_ITER_REACHED
        return result

    monkeypatch.setattr(proxqp.dense, "solve", broken)
    robot, task, traj, cons = _case1()
    log = simulate(robot, task, traj, make_resolver("hqp", priority="constraints-first"), Q0, constraints=cons,
                   dq0=_DQ0_OUTWARD, duration=0.05)
    assert log.status == "failed"
    assert log.failed_step == 0
    assert "SolverError" in log.error and "found no solution" in log.error


def test_back_end_failure_raises_from_step(monkeypatch):
    def broken(problem, **kwargs):
        raise ValueError("bad matrix")

    monkeypatch.setitem(qpsolvers.solvers.solve_function, "quadprog", broken)
    robot, task, traj, cons = _case1()
    resolver = make_resolver("hqp", priority="constraints-first", solver="quadprog")
    from redres.errors import SimulationError

    with pytest.raises(SimulationError) as info:
        simulate(robot, task, traj, resolver, Q0, constraints=cons, dq0=_DQ0_OUTWARD, duration=0.01,
                 record_failure=False)
    assert isinstance(info.value.__cause__, SolverError)
    assert isinstance(info.value.__cause__.problem, qpsolvers.Problem)


# ------------------------------------------------------------ active rows from the duals

@pytest.mark.parametrize("seed", range(20))
def test_active_rows_from_duals_match_the_geometry(seed):
    """A row reported active sits on its bound (or beyond it); a row far inside is never active."""
    from redres_baselines.hqp.cascade import solve_hierarchy_detailed

    levels, n = random_hierarchy(seed)
    sol = solve_hierarchy_detailed(levels, n, rho2=RHO2, solver="quadprog")
    x_ref, _ = reference(seed)  # the independent cvxpy cascade
    for level, active in zip(levels, sol.active, strict=True):
        if level.C is None:
            continue
        r = level.C @ x_ref
        gap = np.minimum(r - level.lower, level.upper - r)  # < 0 outside, 0 on a bound
        assert np.all(gap[active] < 1e-5), (gap, active)
        assert not np.any(active[gap > 1e-4])


def test_active_rows_of_a_simple_box():
    """min ‖x − (2, −3, 0.5)‖ in the box [−1, 1]³ below an empty task: rows 0 and 1 active, 2 not."""
    from redres_baselines.hqp.cascade import solve_hierarchy_detailed

    target = np.array([2.0, -3.0, 0.5])
    task = Level.equality(np.eye(3), target)
    box = Level.inequality(np.eye(3), -np.ones(3), np.ones(3))
    for solver in SOLVER_NAMES:
        sol = solve_hierarchy_detailed([box, task], 3, rho2=0.01, solver=solver)
        np.testing.assert_allclose(sol.x, [1.0, -1.0, 0.5 / 1.01], atol=CROSS_CHECK_TOLERANCE[solver])
        np.testing.assert_array_equal(sol.active[0], [True, True, False])


@pytest.mark.parametrize("solver", SOLVER_NAMES)
@pytest.mark.parametrize("priority", ["task-first", "constraints-first"])
def test_nan_gradient_is_an_error_not_a_hang(solver, priority):
    import time

    from redres.errors import NonFiniteError
    from redres_baselines.hqp.cascade import solve_hierarchy_detailed

    rng = np.random.default_rng(3)
    task = Level.equality(rng.standard_normal((3, 7)), rng.standard_normal(3))
    C = rng.standard_normal((7, 7))
    C[2, 4] = np.nan
    cons = Level.inequality(C, -np.ones(7), np.ones(7))
    levels = [task, cons] if priority == "task-first" else [cons, task]
    start = time.perf_counter()
    with pytest.raises(NonFiniteError, match="holds nan"):
        solve_hierarchy_detailed(levels, 7, solver=solver)
    assert time.perf_counter() - start < 1.0


# ------------------------------------------------------------ closed forms against the back-end cascade

@functools.cache
def _recorded_case1(priority: str):
    """Case I with velocity limits, 5 s of hqp: the rows become active from 4.05 s, violated from 4.05 s / 4.88 s."""
    from redres_studies import paper

    inst = paper.case_one(True)
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("hqp", priority=priority), inst.q0,
                   constraints=inst.constraints, duration=5.0)
    assert log.status == "completed", log.error
    return inst, log


@pytest.mark.parametrize("priority", ["task-first", "constraints-first"])
def test_hqp_steps_equal_the_back_end_cascade_on_recorded_inputs(priority):
    """Each step's q̈ (closed forms where exact) against the cascade sent whole to the back-ends.

    The steps replayed hold inactive, active and violated constraint rows; the
    references are the same levels solved with ``closed_form=False`` through
    qpsolvers' front door (ProxQP with explicit settings, and quadprog) and
    the independent cvxpy cascade, to the back-ends' cross-check tolerances;
    the step's slack norms and active-row count against the back-end cascade's.
    """
    from redres.constraints import ConstraintSet
    from redres.qp import DEFAULT_SETTINGS
    from redres.resolver import Problem, StepInput
    from redres_baselines.hqp.cascade import solve_hierarchy_detailed

    inst, log = _recorded_case1(priority)
    cs = ConstraintSet(inst.constraints).bind(inst.robot)
    res = make_resolver("hqp", priority=priority)
    res.reset(Problem(inst.robot, inst.task, cs, inst.dt))
    n = inst.robot.n
    active = np.asarray(log.diagnostics["n_active"])
    violated = np.asarray(log.diagnostics["n_violated"])
    steps = [int(idx[i]) for idx in (np.flatnonzero(active == 0), np.flatnonzero(active), np.flatnonzero(violated))
             for i in np.linspace(0, idx.size - 1, 8).astype(int)]
    seen = {"inactive": 0, "active": 0, "violated": 0}
    proxqp_front_door = {k: v for k, v in DEFAULT_SETTINGS["proxqp"].items()}  # settings: not the direct call
    for k in steps:
        q, dq, t = log.q[k], log.dq[k], float(log.t[k])
        inst.robot.update(q, dq)
        x, J, drift = (np.array(a) for a in inst.task.evaluate())
        cs.evaluate(q, dq, t)
        cmd = res.step(StepInput(t, q, dq, x, J, drift, *inst.trajectory(t), cs))
        seen["inactive"] += cmd.diagnostics["n_active"] == 0
        seen["active"] += cmd.diagnostics["n_active"] > 0
        seen["violated"] += cmd.diagnostics["n_violated"] > 0
        generic = solve_hierarchy_detailed(res._levels, n, closed_form=False, settings=proxqp_front_door)
        refs = {
            "proxqp": generic.x,
            "quadprog": solve_hierarchy_detailed(res._levels, n, closed_form=False, solver="quadprog").x,
            "cvxpy": cvxpy_cascade(res._levels, n, RHO2)[0],
        }
        # the step's diagnostics: the slacks and the violated rows as the back-end cascade finds them
        i_cons = res._icons
        tol = CROSS_CHECK_TOLERANCE["proxqp"] * (1.0 + np.max(np.abs(generic.x)))
        assert abs(cmd.diagnostics["slack_task"] - np.linalg.norm(generic.slacks[res._itask])) <= tol
        assert abs(cmd.diagnostics["slack_constraints"] - np.linalg.norm(generic.slacks[i_cons])) <= tol
        assert cmd.diagnostics["n_active"] == np.count_nonzero(generic.active[i_cons]), k
        for name, ref in refs.items():
            tol = max(CROSS_CHECK_TOLERANCE[name], CROSS_CHECK_TOLERANCE["proxqp"]) * (1.0 + np.max(np.abs(ref)))
            assert np.max(np.abs(cmd.value - ref)) <= tol, (k, name, cmd.value - ref)
    assert min(seen.values()) >= 5, seen


@pytest.mark.parametrize("priority", ["task-first", "constraints-first"])
@pytest.mark.parametrize("where", ["A", "b", "C", "lower", "upper"])
def test_nan_is_an_error_on_the_closed_form_path(where, priority):
    """Wide bounds (no back-end call without the NaN): the NaN is still named, wherever it is."""
    from redres.errors import NonFiniteError
    from redres_baselines.hqp.cascade import solve_hierarchy_detailed

    rng = np.random.default_rng(4)
    task = Level.equality(rng.standard_normal((3, 7)), rng.standard_normal(3))
    cons = Level.inequality(rng.standard_normal((7, 7)), -1e3 * np.ones(7), 1e3 * np.ones(7))
    levels = [task, cons] if priority == "task-first" else [cons, task]
    solve_hierarchy_detailed(levels, 7)  # finite: fine
    array = getattr(task if where in ("A", "b") else cons, where)
    array.flat[2] = np.nan
    with pytest.raises(NonFiniteError, match=f"{where} holds nan"):
        solve_hierarchy_detailed(levels, 7, validate=False)  # (as hqp calls it: no threshold check)


def test_closed_forms_replace_back_end_calls_on_inequality_levels(monkeypatch):
    """The random set exercises the closed form of levels with inequality rows (not only pure equality ones).

    Counted: back-end QPs with inequality rows, with and without closed forms;
    the answers are checked against cvxpy in the tests above.
    """
    import redres_baselines.hqp.cascade as hierarchy

    calls = {"with": 0}
    solve = hierarchy.solve_qp

    def counting(P, q, G, h, *args, **kwargs):
        calls["with"] += G is not None and G.shape[0] > 0
        return solve(P, q, G, h, *args, **kwargs)

    monkeypatch.setattr(hierarchy, "solve_qp", counting)
    counts = {}
    for closed_form in (False, True):
        calls["with"] = 0
        for seed in range(N_PROBLEMS):
            levels, n = random_hierarchy(seed)
            solve_hierarchy(levels, n, rho2=RHO2, closed_form=closed_form)
        counts[closed_form] = calls["with"]
    assert 0 < counts[True] <= counts[False] - 5, counts  # (the set is built to hold active rows)


def test_a_qp_solved_from_its_active_set_is_the_back_ends_answer_and_a_wrong_guess_is_refused():
    """redres_baselines.hqp.warm: the KKT solve of the true active set equals the back-end's optimum; a guess
    missing an active row (a row violated) or holding an inactive one (λ < 0) returns None."""
    from redres.qp import solve_qp
    from redres_baselines.hqp.warm import active_rows, solve_from_guess

    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(40):
        nz, m, p = 6, 8, 1
        M = rng.standard_normal((nz, nz))
        P, q = M.T @ M + 0.1 * np.eye(nz), rng.standard_normal(nz)
        z0 = rng.standard_normal(nz)  # feasible: the QP has an optimum
        G, A = rng.standard_normal((m, nz)), rng.standard_normal((p, nz))
        h, b = G @ z0 + rng.uniform(0.0, 0.5, m), A @ z0
        ref = solve_qp(P, q, G, h, A, b, solver="quadprog")
        W = active_rows(ref, G, h, 1e-6)
        warm = solve_from_guess(P, q, G, h, A, b, W)
        assert warm is not None and np.max(np.abs(warm.x - ref.x)) <= 1e-7
        assert np.allclose(warm.z, ref.z, atol=1e-7) and np.allclose(warm.y, ref.y, atol=1e-7)
        if W.size:
            assert solve_from_guess(P, q, G, h, A, b, W[1:]) is None  # an active row left out: it is violated
            checked += 1
        inactive = np.setdiff1d(np.arange(m), W)
        if inactive.size:  # an inactive row forced onto its bound: a negative multiplier, or a violated row
            guess = np.sort(np.append(W, inactive[0]))
            forced = solve_from_guess(P, q, G, h, A, b, guess)
            assert forced is None or np.max(np.abs(forced.x - ref.x)) <= 1e-7  # (a row on its bound by chance)
    assert checked >= 10


def _hqp_commands(monkeypatch, warm: bool, priority: str) -> tuple[np.ndarray, int]:
    """The commands of an hqp run on Table 4's scenario with or without the warm start, and its back-end QPs."""
    import redres_baselines.hqp.cascade as cascade
    from redres_studies import paper

    calls = []
    real = cascade.solve_qp

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(cascade, "solve_qp", counted)
    if not warm:
        monkeypatch.setattr(cascade.warm_start, "solve_from_guess", lambda *args: None)
    inst = paper.case_one(True)
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("hqp", priority=priority), inst.q0,
                   constraints=inst.constraints, dt=inst.dt, duration=6.0)
    monkeypatch.undo()
    assert log.status == "completed"
    return log.ddq[:-1], len(calls)  # (the last sample has no command)


@pytest.mark.parametrize("priority", ["constraints-first", "task-first"])
def test_the_warm_started_cascade_gives_the_back_ends_commands_in_closed_loop(monkeypatch, priority):
    """Table 4's run (constraints active from about 4 s): every command as with the back-end at every QP,
    to the back-end's tolerance, and most back-end QPs avoided."""
    warm, warm_calls = _hqp_commands(monkeypatch, True, priority)
    plain, plain_calls = _hqp_commands(monkeypatch, False, priority)
    assert np.max(np.abs(warm - plain)) <= 1e-6 * (1.0 + np.max(np.abs(plain)))
    assert plain_calls > 500 and warm_calls < plain_calls / 20, (warm_calls, plain_calls)


@pytest.mark.parametrize("seed", range(3))
def test_the_compiled_warm_start_equals_its_plain_form(seed):
    """redres_baselines.hqp.warm: the compiled KKT solve and checks against the numpy steps, on right guesses,
    guesses missing an active row, guesses forcing an inactive one, without equalities and without rows."""
    from redres.qp import solve_qp
    from redres_baselines.hqp.warm import active_rows, solve_from_guess, solve_from_guess_plain

    rng = np.random.default_rng(100 + seed)
    outcomes = set()
    for trial in range(40):
        nz, m, p = 6, 8, trial % 2
        M = rng.standard_normal((nz, nz))
        P, q = M.T @ M + 0.1 * np.eye(nz), rng.standard_normal(nz)
        z0 = rng.standard_normal(nz)
        G, A = rng.standard_normal((m, nz)), rng.standard_normal((p, nz))
        h, b = G @ z0 + rng.uniform(0.0, 0.5, m), A @ z0
        A, b = (A, b) if p else (None, None)
        W = active_rows(solve_qp(P, q, G, h, A, b, solver="quadprog"), G, h, 1e-6)
        inactive = np.setdiff1d(np.arange(m), W)
        guesses = [W, W[1:], np.sort(np.append(W, inactive[:1]))]
        for guess in guesses:
            got, want = solve_from_guess(P, q, G, h, A, b, guess), solve_from_guess_plain(P, q, G, h, A, b, guess)
            assert (got is None) == (want is None)
            outcomes.add(got is None)
            if want is not None:
                np.testing.assert_allclose(got.x, want.x, rtol=1e-12, atol=1e-12)
                np.testing.assert_allclose(got.z, want.z, rtol=1e-12, atol=1e-12)
                assert (got.y is None) == (want.y is None)
    assert outcomes == {True, False}
    got = solve_from_guess(np.eye(3), np.ones(3), None, None, None, None, np.zeros(0, dtype=np.intp))
    np.testing.assert_array_equal(got.x, -np.ones(3))
