"""redres.qp: the front door to the QP back-ends (names, agreement, failures)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import qpsolvers
import qpsolvers.solvers

import redres.qp as rq
from redres.errors import NonFiniteError, SolverError, UnknownSolverError
from redres.qp import CROSS_CHECK_TOLERANCE, SOLVERS, QPSolution, available_solvers, check_solver, solve_qp

SOLVER_NAMES = available_solvers()


def _random_qp(seed: int, n: int = 6, p: int = 5, m: int = 2):
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    P = M @ M.T + 0.5 * np.eye(n)
    q = rng.standard_normal(n)
    G = rng.standard_normal((p, n))
    h = 0.1 * rng.random(p)  # x = 0 is strictly feasible for G x ≤ h
    A = rng.standard_normal((m, n))
    b = A @ (0.01 * rng.standard_normal(n))
    return P, q, G, h, A, b


def test_available_solvers_are_known_and_default_first():
    assert SOLVER_NAMES, "no QP back-end installed"
    assert set(SOLVER_NAMES) <= set(SOLVERS)
    assert set(SOLVER_NAMES) <= set(qpsolvers.available_solvers)
    assert SOLVER_NAMES[0] == "proxqp"
    for name in SOLVERS:  # one tolerance per back-end, in one place
        assert name in CROSS_CHECK_TOLERANCE and name in rq.DEFAULT_SETTINGS


@pytest.mark.parametrize("solver", SOLVER_NAMES)
@pytest.mark.parametrize("seed", range(10))
def test_back_ends_agree_on_random_qps(solver, seed):
    P, q, G, h, A, b = _random_qp(seed)
    ref = solve_qp(P, q, G, h, A, b, solver="quadprog" if "quadprog" in SOLVER_NAMES else "proxqp").x
    sol = solve_qp(P, q, G, h, A, b, solver=solver)
    assert isinstance(sol, QPSolution) and sol.solver == solver and sol.status == "solved"
    x = sol.x
    assert x.shape == (6,)
    np.testing.assert_allclose(x, ref, atol=CROSS_CHECK_TOLERANCE[solver])
    assert np.all(G @ x <= h + CROSS_CHECK_TOLERANCE[solver])
    np.testing.assert_allclose(A @ x, b, atol=CROSS_CHECK_TOLERANCE[solver])


@pytest.mark.parametrize("solver", SOLVER_NAMES)
def test_box_bounds_and_unconstrained(solver):
    P = np.diag([1.0, 2.0, 4.0])
    q = np.array([-2.0, 2.0, -1.0])
    x = solve_qp(P, q, solver=solver).x  # unconstrained: x = −P⁻¹q
    np.testing.assert_allclose(x, [2.0, -1.0, 0.25], atol=CROSS_CHECK_TOLERANCE[solver])
    sol = solve_qp(P, q, lb=np.full(3, -0.5), ub=np.full(3, 0.5), solver=solver)
    np.testing.assert_allclose(sol.x, [0.5, -0.5, 0.25], atol=CROSS_CHECK_TOLERANCE[solver])
    # box duals: stationarity P x + q + z_box = 0, upper bound on x₁ (> 0), lower on x₂ (< 0)
    np.testing.assert_allclose(P @ sol.x + q + sol.z_box, 0.0, atol=10 * CROSS_CHECK_TOLERANCE[solver])
    assert sol.z_box[0] > 0.1 and sol.z_box[1] < -0.1


def test_unknown_solver_lists_installed_ones():
    P, q, *_ = _random_qp(0)
    with pytest.raises(UnknownSolverError) as info:
        solve_qp(P, q, solver="gurobix")
    assert info.value.name == "gurobix"
    assert info.value.valid == sorted(SOLVER_NAMES)
    for name in SOLVER_NAMES:
        assert name in str(info.value)
    assert isinstance(info.value, LookupError)


@pytest.mark.filterwarnings("ignore")  # quadprog's wrapper warns before reporting failure
@pytest.mark.parametrize("solver", SOLVER_NAMES)
def test_infeasible_qp_raises_solver_error_with_problem(solver):
    P, q = np.eye(2), np.zeros(2)
    G = np.array([[1.0, 0.0], [-1.0, 0.0]])
    h = np.array([-1.0, -1.0])  # x₁ ≤ −1 and x₁ ≥ 1
    with pytest.raises(SolverError) as info:
        solve_qp(P, q, G, h, solver=solver)
    err = info.value
    assert solver in str(err)
    assert isinstance(err.problem, qpsolvers.Problem)
    G_sent = err.problem.G
    np.testing.assert_array_equal(G_sent.toarray() if hasattr(G_sent, "toarray") else G_sent, G)
    np.testing.assert_array_equal(err.problem.h, h)
    assert err.detail is not None


def test_back_end_returning_nothing_raises(monkeypatch):
    def broken(problem, **kwargs):
        solution = qpsolvers.Solution(problem)
        solution.found = False
        solution.x = None
        return solution

    monkeypatch.setitem(qpsolvers.solvers.solve_function, "quadprog", broken)  # (proxqp, daqp: test_fast_paths)
    P, q, G, h, A, b = _random_qp(1)
    with pytest.raises(SolverError, match="found no solution") as info:
        solve_qp(P, q, G, h, A, b, solver="quadprog")
    assert isinstance(info.value.problem, qpsolvers.Problem)
    np.testing.assert_array_equal(info.value.problem.P, P)
    assert isinstance(info.value.detail, qpsolvers.Solution)


def test_back_end_exception_is_wrapped_and_chained(monkeypatch):
    def broken(problem, **kwargs):
        raise RuntimeError("segfault avoided")

    monkeypatch.setitem(qpsolvers.solvers.solve_function, "quadprog", broken)  # (proxqp, daqp: test_fast_paths)
    P, q, G, h, *_ = _random_qp(2)
    with pytest.raises(SolverError, match="RuntimeError: segfault avoided") as info:
        solve_qp(P, q, G, h, solver="quadprog")
    assert isinstance(info.value.__cause__, RuntimeError)
    assert info.value.detail is info.value.__cause__
    assert isinstance(info.value.problem, qpsolvers.Problem)


def test_non_finite_solution_raises(monkeypatch):
    def broken(problem, **kwargs):
        solution = qpsolvers.Solution(problem)
        solution.found = True
        solution.x = np.full(problem.q.shape, np.nan)
        return solution

    monkeypatch.setitem(qpsolvers.solvers.solve_function, "quadprog", broken)  # (proxqp, daqp: test_fast_paths)
    P, q, G, h, *_ = _random_qp(3)
    with pytest.raises(SolverError, match="non-finite"):
        solve_qp(P, q, G, h, solver="quadprog")


def test_unconstrained_qp_is_a_linear_solve_for_every_name(monkeypatch):
    monkeypatch.setitem(qpsolvers.solvers.solve_function, "proxqp", None)  # would fail if called
    P, q, *_ = _random_qp(5)
    sol = solve_qp(P, q)
    np.testing.assert_allclose(sol.x, -np.linalg.solve(P, q), atol=1e-12)
    assert sol.status == "closed-form" and sol.z is None


def test_settings_override_defaults():
    P, q, G, h, A, b = _random_qp(4)
    loose = solve_qp(P, q, G, h, A, b, solver="proxqp", eps_abs=1e-3).x
    tight = solve_qp(P, q, G, h, A, b, solver="proxqp").x
    assert np.max(np.abs(loose - tight)) < 1e-1


@pytest.mark.parametrize("solver", SOLVER_NAMES)
@pytest.mark.parametrize("seed", [0, 1, 2, 5])
def test_duals_satisfy_the_kkt_conditions(solver, seed):
    """The duals are checked against the KKT conditions, not against another back-end."""
    P, q, G, h, A, b = _random_qp(seed, p=8)
    h = h - 0.3  # make some rows active (x = 0 no longer feasible, the QP stays feasible)
    A, b = A[:1], b[:1] * 0.0
    G = np.vstack([G, -G[:1]])  # a slab: G₀ x ≤ h₀ and −G₀ x ≤ 1
    h = np.concatenate([h, [1.0]])
    ref = solve_qp(P, q, G, h, A, b, solver="quadprog")  # these seeds give feasible QPs
    sol = solve_qp(P, q, G, h, A, b, solver=solver)
    tol = 10 * CROSS_CHECK_TOLERANCE[solver]
    np.testing.assert_allclose(sol.x, ref.x, atol=CROSS_CHECK_TOLERANCE[solver])
    z, y = sol.z, sol.y
    assert z.shape == (G.shape[0],) and y.shape == (A.shape[0],)
    np.testing.assert_allclose(P @ sol.x + q + G.T @ z + A.T @ y, 0.0, atol=tol)  # stationarity
    assert np.all(z >= -tol)  # dual feasibility
    np.testing.assert_allclose(z * (h - G @ sol.x), 0.0, atol=tol)  # complementarity
    active = z > 1e-6
    assert active.any()
    np.testing.assert_allclose((G @ sol.x)[active], h[active], atol=tol)


@pytest.mark.parametrize("solver", SOLVER_NAMES)
@pytest.mark.parametrize("where", ["P", "q", "G", "h", "A", "b"])
def test_nan_never_reaches_a_back_end(solver, where, monkeypatch):
    def must_not_run(problem, **kwargs):
        raise AssertionError("the back-end was called with NaN data")

    monkeypatch.setitem(qpsolvers.solvers.solve_function, solver, must_not_run)
    data = dict(zip("P q G h A b".split(), (a.copy() for a in _random_qp(6)), strict=True))
    data[where].flat[1] = np.nan
    with pytest.raises(NonFiniteError, match=rf"QP data {where} .*nan at index"):
        solve_qp(**data, solver=solver)


def test_infinite_bounds_are_allowed_but_not_infinite_matrices():
    P, q, G, h, *_ = _random_qp(7)
    x = solve_qp(P, q, G, h, lb=np.full(6, -np.inf), ub=np.full(6, 10.0)).x
    np.testing.assert_allclose(x, solve_qp(P, q, G, h).x, atol=1e-6)
    G[0, 0] = np.inf
    with pytest.raises(NonFiniteError, match="QP data G"):
        solve_qp(P, q, G, h)


@pytest.mark.parametrize("bad", ["gurobix", None, 3, "PROXQP"])
def test_check_solver_is_the_one_name_check(bad):
    with pytest.raises(UnknownSolverError, match="available"):
        check_solver(bad)
    assert check_solver("proxqp") == "proxqp"


def test_every_iterative_back_end_has_an_iteration_limit():
    limits = {"proxqp": "max_iter", "osqp": "max_iter", "daqp": "iter_limit", "clarabel": "max_iter",
              "piqp": "max_iter"}
    for name, key in limits.items():
        assert 0 < rq.DEFAULT_SETTINGS[name][key] <= 100000
    assert set(SOLVERS) - set(limits) == {"quadprog"}  # finite active-set method


def test_iteration_limit_is_passed_to_the_back_end():
    P, q, G, h, A, b = _random_qp(8)
    sol = solve_qp(P, q, G, h, A, b, solver="proxqp")
    assert sol.iterations is not None and sol.iterations >= 1
    with pytest.raises(SolverError):  # one iteration cannot reach 1e-9
        solve_qp(P, q, G, h, A, b, solver="proxqp", max_iter=1)


# ------------------------------------------------ ProxQP's loose infeasibility certificates
def _false_infeasible():
    """An hqp level (7 variables, 102 inequalities scaled by 1/dt, 4 equalities) that is strictly
    feasible (by 2e-4) and that ``proxqp.dense.solve`` calls primal infeasible (bench cons-56, step 4272)."""
    data = np.load(Path(__file__).parent / "data" / "proxqp_false_infeasible.npz")
    return tuple(data[k] for k in ("P", "q", "G", "h", "A", "b"))


def test_proxqp_is_made_to_confirm_an_infeasibility_before_a_failure():
    from proxsuite import proxqp

    P, q, G, h, A, b = _false_infeasible()
    raw = proxqp.dense.solve(P, q, A, b, G, np.full(h.shape, -np.inf), h, verbose=False, **rq._PROXQP_DENSE)
    if raw.info.status != proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE:
        pytest.skip(f"this ProxQP solves the problem at once ({raw.info.status}): nothing to confirm")
    sol = solve_qp(P, q, G, h, A, b, solver="proxqp")
    assert sol.status == "solved"
    assert np.max(G @ sol.x - h) <= 1e-8 and np.max(np.abs(A @ sol.x - b)) <= 1e-8
    for other in ("daqp", "quadprog"):  # the exact active-set back-ends, independently
        if other in SOLVER_NAMES:
            ref = solve_qp(P, q, G, h, A, b, solver=other)
            np.testing.assert_allclose(sol.x, ref.x, atol=CROSS_CHECK_TOLERANCE["proxqp"])


@pytest.mark.parametrize("problem", ["inequalities", "equalities"])
def test_a_truly_infeasible_problem_is_still_an_error_for_proxqp(problem):
    if problem == "inequalities":  # x ≤ −1 and x ≥ 1
        args = (np.eye(1), np.zeros(1), np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]))
    else:  # x₁ = 1 and x₁ = 2
        args = (np.eye(2), np.zeros(2), None, None, np.array([[1.0, 0.0], [1.0, 0.0]]), np.array([1.0, 2.0]))
    with pytest.raises(SolverError, match="INFEASIBLE"):
        solve_qp(*args, solver="proxqp")
