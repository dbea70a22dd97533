"""Every fast path of the control step against the straightforward form it replaces.

- :mod:`redres.numerics.lapack` and the compiled damped least norm against ``numpy.linalg``;
- vjwln's step (direct LAPACK, no separate drift, weights from the nearer
  heading threshold) against the textbook form of (40)–(47) with numpy.linalg;
- :meth:`ConstraintSet.evaluate` (joint boxes at once, constant A written
  once) against each block's own ``evaluate``;
- ProxQP and DAQP called directly (:mod:`redres.qp`) against qpsolvers' front door;
- the hqp cascade with reused arrays (:class:`CascadeBuffers`) against the
  cascade built from scratch.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
import scipy.linalg
from test_hqp import random_hierarchy  # tests/ is on sys.path (rootdir conftest)

from redres.constraints import (
    ConstraintSet,
    JointPositionLimits,
    JointVelocityLimits,
    PositionConstraint,
    SphereConstraint,
)
from redres.errors import SolverError
from redres.numerics import lapack
from redres.numerics.kernels import (
    binding_and_residual,
    exact_inverse,
    exact_pinv,
    spanning_rows_into,
    wln_exact,
    wln_exact_rows,
)
from redres.qp import DEFAULT_SETTINGS, solve_qp
from redres.resolver import Problem, StepInput, clik_acceleration, make_resolver
from redres.robots import paper_arm
from redres.tasks import FramePositionTask
from redres.vjwln import virtual_weights
from redres_baselines.hqp.buffers import CascadeBuffers
from redres_baselines.hqp.cascade import solve_hierarchy_detailed
from redres_studies import paper

# ------------------------------------------------------------ LAPACK


@pytest.mark.parametrize("seed", range(20))
def test_lapack_solve_and_smallest_eigenvalue_match_numpy(seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 15))
    M = rng.standard_normal((k, k)) + k * np.eye(k)
    B = rng.standard_normal((k, int(rng.integers(1, 15))))
    np.testing.assert_allclose(lapack.solve(M, B), np.linalg.solve(M, B), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lapack.solve(M, B[:, 0]), np.linalg.solve(M, B[:, 0]), rtol=1e-12, atol=1e-12)
    J = rng.standard_normal((k, k + 3)) * rng.uniform(0.01, 1.0, (k, 1))
    S = J @ J.T
    assert lapack.eigmin_sym(S) == np.linalg.eigvalsh(S)[0]  # the same LAPACK routine and triangle
    E = rng.standard_normal((int(rng.integers(1, 9)), 7))
    U, sv, Vt = lapack.svd(E)
    U_np, sv_np, Vt_np = np.linalg.svd(E)
    np.testing.assert_allclose(sv, sv_np, rtol=1e-12)
    np.testing.assert_allclose(U[:, : sv.size] * sv @ Vt[: sv.size], E, atol=1e-12)
    np.testing.assert_allclose(Vt @ Vt.T, np.eye(7), atol=1e-12)
    sv_rows, Vt_rows = lapack.svd_rows(E)  # the thin form: the same singular values, Vᵀ's leading rows
    np.testing.assert_allclose(sv_rows, sv_np, rtol=1e-12)
    np.testing.assert_allclose(np.abs(Vt_rows @ Vt_np[: sv.size].T), np.eye(sv.size), atol=1e-9)


@pytest.mark.parametrize("seed", range(8))
def test_compiled_damped_least_norm_equals_the_numpy_form(seed):
    from redres.numerics.linalg import damped_least_norm

    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(1, 7)), int(rng.integers(7, 15))
    J = rng.standard_normal((m, n)) * rng.uniform(0.01, 1.0, (m, 1))
    y = rng.standard_normal(m)
    winv = rng.uniform(0.0, 1.0, n) if seed % 2 else None
    JW = J if winv is None else J * winv
    M = JW @ J.T
    sigma = np.linalg.eigvalsh(M)[0]
    eps = 2.0 * sigma if seed % 4 < 2 else 0.5 * sigma  # damped, or not
    lam2 = (1.0 - sigma / eps) * 0.1**2 if sigma < eps else 0.0
    x, s, l2 = damped_least_norm(J, y, winv=winv, threshold=eps, damping_max=0.1)
    np.testing.assert_allclose(x, JW.T @ np.linalg.solve(M + lam2 * np.eye(m), y), rtol=1e-10, atol=1e-12)
    assert s == pytest.approx(sigma, rel=1e-12) and l2 == pytest.approx(lam2, rel=1e-12, abs=0.0)


@pytest.mark.parametrize("seed", range(4))
def test_vjwln_robust_diagnostics_kernel_equals_the_numpy_form(seed):
    rng = np.random.default_rng(seed)
    weights = rng.uniform(0.0, 0.2, 9)
    weights[seed] = np.nan  # an unset weight is not binding
    weights[(seed + 1) % 9] = 0.1  # on the threshold: not below it
    J, ddq, reference = rng.normal(size=(3, 7)), rng.normal(size=7), rng.normal(size=3)
    binding = np.full(9, -1.0)
    residual = binding_and_residual(weights, 0.1, J, ddq, reference, binding)
    np.testing.assert_array_equal(binding, (weights < 0.1).astype(float))
    assert residual == pytest.approx(np.linalg.norm(J @ ddq - reference), rel=1e-13)


def test_lapack_solve_of_a_singular_matrix_raises_like_numpy():
    with pytest.raises(np.linalg.LinAlgError, match="(?i)singular"):
        lapack.solve(np.zeros((3, 3)), np.ones(3))


@pytest.mark.parametrize("call", ["solve", "eigmin_sym", "svd", "svd_rows"])
def test_lapack_calls_refuse_a_non_finite_matrix_before_lapack_runs(call):
    M = np.eye(3)
    M[1, 2] = np.nan
    args = (M, np.ones(3)) if call == "solve" else (M,)
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        getattr(lapack, call)(*args)


# ------------------------------------------------------------ vjwln


def test_virtual_weights_equal_the_formula_with_the_at_rest_case():
    rng = np.random.default_rng(3)
    v = rng.uniform(-0.2, 1.2, 200)
    dv = rng.choice([-1.0, 0.0, 1.0], 200) * rng.random(200)
    lower, upper = np.zeros(200), np.ones(200)
    upper[::7] = np.inf
    d = np.where(dv < 0.0, v - lower, upper - v)
    straightforward = np.where(dv == 0.0, 1.0, 2.0 / np.pi * np.arctan(np.maximum(d, 0.0) / 0.1))
    np.testing.assert_allclose(virtual_weights(v, dv, lower, upper, 0.1), straightforward, rtol=1e-15, atol=0)


def _reference_solve(res, s, w):
    """(40)–(47) as written, numpy.linalg, T_c with an explicit null-space basis K_c (no set-aside rows)."""
    cs = s.constraints
    A = cs.A
    K = scipy.linalg.null_space(A)
    k = cs.kc + cs.dtau
    winv = np.concatenate((w, np.ones(K.shape[1])))
    if not res._weighted:
        T_map = np.concatenate((np.linalg.pinv(A), K), axis=1)  # T_c⁻¹ = [A⁺, K_c]
    else:
        T = np.concatenate((A, K.T), axis=0)
        wc = np.maximum(w, 1e-13)  # (46), capped: written out, independent of the code under test
        wp46 = np.minimum((1.0 - wc) ** 2 / (0.1 * (wc * wc + 8.0 * wc)), 1e12)
        wp = np.concatenate((wp46, np.zeros(K.shape[1]))) + res.wp_regularization
        TW = T.T * wp
        T_map = np.linalg.solve(TW @ T, TW)
    J_v = s.J @ T_map
    drift = T_map[:, : cs.size] @ k
    e, de = s.x_d - s.x, s.dx_d - s.J @ s.dq
    b = s.ddx_d - s.Jdot_dq + res._kd * de + res._kp * e + s.J @ drift
    JW = J_v * winv
    nu = J_v.T @ np.linalg.solve(JW @ J_v.T, b)
    return T_map @ (winv * nu) - drift


def _step_input(rng, constraints):
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    cs = ConstraintSet(constraints).bind(robot)
    q = paper.Q0_CASE_I + rng.uniform(-0.1, 0.1, 7)
    dq = rng.uniform(-0.005, 0.005, 7)
    robot.update(q, dq)
    cs.evaluate(q, dq, 0.0)
    x, J, drift = (np.array(a) for a in task.evaluate())
    s = StepInput(0.0, q, dq, x, J, drift, x + rng.normal(0, 1e-3, 3), rng.normal(0, 0.1, 3),
                  rng.normal(0, 0.5, 3), cs)
    return Problem(robot, task, cs, 1e-3), s


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("case", ["exact", "exact-partial", "exact-sphere", "exact-ill-conditioned", "weighted",
                                  "weighted-completed", "weighted-sphere"])
def test_vjwln_solve_equals_the_straightforward_form(seed, case):
    rng = np.random.default_rng(seed)
    lo = paper.Q0_CASE_I - rng.uniform(0.11, 0.3, 7)
    hi = paper.Q0_CASE_I + rng.uniform(0.11, 0.3, 7)
    constraints = {
        "exact": [JointPositionLimits(lo, hi)],
        # r = 4 < n: T_c⁻¹ = [A⁺, K_c] with a 3-dimensional completion (the projector form)
        "exact-partial": [JointPositionLimits(lo[:4], hi[:4], joints=range(4))],
        # a task-space row: A changes every step (no cached structure)
        "exact-sphere": [JointPositionLimits(lo[:3], hi[:3], joints=range(3)),
                         SphereConstraint("tool", [0.0, 0.0, 0.5], 2.0)],
        # two nearly parallel rows: the Gram screen refuses them, the SVD decides (independent)
        "exact-ill-conditioned": [JointPositionLimits(lo[:1], hi[:1], joints=[0], gain=1.0),
                                  PositionConstraint(lambda q: q[:1] + 1e-5 * q[1:2], -9.0, 9.0, size=1,
                                                     gradient=lambda q: np.array([[1.0, 1e-5, 0, 0, 0, 0, 0]]))],
        "weighted": [JointPositionLimits(lo, hi), JointVelocityLimits(-0.3, 0.3)],
        # r = 8 > n rows spanning only 4 joints: T_c completed by the null space of A
        "weighted-completed": [JointPositionLimits(lo[:4], hi[:4], joints=range(4)),
                               JointVelocityLimits(-0.3, 0.3, joints=range(4))],
        # r = 15 > n with a row that changes every step: T = A, no SVD
        "weighted-sphere": [JointPositionLimits(lo, hi), JointVelocityLimits(-0.3, 0.3),
                            SphereConstraint("tool", [0.0, 0.0, 0.5], 2.0)],
    }[case]
    problem, s = _step_input(rng, constraints)
    res = make_resolver("vjwln", inverse="weighted" if case.startswith("weighted") else "auto")
    res.reset(problem)
    w = rng.uniform(0.05, 1.0, problem.constraints.size)
    tc = res._inverse.prepare(s.constraints.A, s.constraints.row_names)
    assert not tc.aside.size
    assert type(tc).__name__ == {"exact": "ExactProjector", "exact-partial": "ExactProjector",
                                 "exact-sphere": "ExactRows", "exact-ill-conditioned": "ExactProjector"}.get(case,
                                                                                                             "Weighted")
    ddq = res._wln(s, tc, s.constraints.kc + s.constraints.dtau, clik_acceleration(s, res._kp, res._kd), w)[0]
    # nearly parallel rows (cond(A) ≈ 2e5): both forms lose about cond(A)² ε ≈ 4e-6 of relative accuracy
    rtol = 2e-5 if case == "exact-ill-conditioned" else 1e-10
    np.testing.assert_allclose(ddq, _reference_solve(res, s, w), rtol=rtol, atol=1e-12)


def test_the_gram_screen_passes_independent_rows_and_leaves_near_dependent_ones_to_the_svd():
    rng = np.random.default_rng(4)
    for r in (1, 3, 7):
        A = rng.standard_normal((r, 7))
        pinv, proj, ok = exact_inverse(A, 1e-8)
        assert ok
        np.testing.assert_allclose(pinv, np.linalg.pinv(A), rtol=1e-10, atol=1e-12)
        K = scipy.linalg.null_space(A)
        np.testing.assert_allclose(proj, K @ K.T, atol=1e-12)
    near = np.array([[1.0, 0, 0, 0, 0, 0, 0], [1.0, 1e-5, 0, 0, 0, 0, 0]])
    assert not exact_inverse(near, 1e-8)[2]


@pytest.mark.parametrize("bad", ["overflow", "nan"])
def test_a_command_that_is_not_finite_is_a_solver_error_naming_sigma(bad):
    rng = np.random.default_rng(2)
    problem, s = _step_input(rng, [JointPositionLimits(paper.Q0_CASE_I - 0.2, paper.Q0_CASE_I + 0.2)])
    res = make_resolver("vjwln")
    res.reset(problem)
    value = 1e308 if bad == "overflow" else np.nan
    s = StepInput(s.t, s.q, s.dq, s.x, s.J, s.Jdot_dq, s.x_d, s.dx_d, np.full(3, value), s.constraints)
    with pytest.raises(SolverError, match="not finite at t = 0 s.*σ_min") as info:
        res.step(s)
    assert "weights" in info.value.problem


@pytest.mark.parametrize("at_rest", [True, False])
def test_vjwln_weights_take_the_smaller_of_the_two_directions(at_rest):
    rng = np.random.default_rng(8)
    problem, s = _step_input(rng, [JointPositionLimits(paper.Q0_CASE_I - 0.2, paper.Q0_CASE_I + 0.2),
                                   JointVelocityLimits(-0.3, 0.3)])
    res = make_resolver("vjwln")
    res.reset(problem)
    cs = s.constraints
    signs = [-1.0, 0.0, 1.0] if at_rest else [-1.0, 1.0]
    res._remember(rng.choice(signs, cs.size) * rng.uniform(0.5, 2.0, cs.size),
                  rng.choice(signs, cs.size) * rng.uniform(0.5, 2.0, cs.size))
    expected = np.minimum(virtual_weights(cs.v, res._nu_prev, cs.lower, cs.upper, res.alpha),
                          virtual_weights(cs.v, res._real_prev, cs.lower, cs.upper, res.alpha))
    np.testing.assert_allclose(res._direction_weights(cs), expected, rtol=1e-15, atol=0)


# ------------------------------------------------------------ constraint evaluation


@pytest.mark.parametrize("layout", ["boxes", "interleaved", "subsets"])
def test_constraint_set_evaluation_equals_each_blocks_own(layout):
    robot = paper_arm()
    blocks = {
        "boxes": [JointPositionLimits(paper.Q_MIN, paper.Q_MAX, gain=2.0), JointVelocityLimits(-1.0, 1.0)],
        "interleaved": [JointPositionLimits(paper.Q_MIN, paper.Q_MAX), SphereConstraint("tool", [0.6, 0.3, 0.4], 0.5),
                        JointVelocityLimits(-1.0, 1.0)],
        "subsets": [JointVelocityLimits(-1.0, 1.0, joints=[4, 1]), JointPositionLimits(
            paper.Q_MIN[[0, 6]], paper.Q_MAX[[0, 6]], joints=[6, 0], gain=3.0)],
    }[layout]
    cs = ConstraintSet(blocks).bind(robot)
    rng = np.random.default_rng(1)
    for _ in range(3):  # repeated: constant terms written once must stay right
        q = paper.Q0_CASE_I + rng.uniform(-0.2, 0.2, 7)
        dq = rng.uniform(-0.5, 0.5, 7)
        robot.update(q, dq)
        cs.evaluate(q, dq, 0.3)
        for block, sl in zip(cs.blocks, cs.slices, strict=True):
            terms = block.evaluate(robot, q, dq, 0.3)
            for name in ("c", "A", "kc", "tau", "dtau"):
                np.testing.assert_array_equal(getattr(cs, name)[sl], getattr(terms, name), err_msg=name)
        np.testing.assert_array_equal(cs.v, cs.c + cs.tau)


# ------------------------------------------------------------ QP back-end


def _random_qp(rng, n=7, p=14, me=3):
    M = rng.standard_normal((n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    G, A, x0 = rng.standard_normal((p, n)), rng.standard_normal((me, n)), rng.standard_normal(n)
    h = G @ x0 + rng.uniform(0.0, 1.0, p)  # feasible at x0, some rows active at the optimum
    return P, 3.0 * rng.standard_normal(n), G, h, A, A @ x0


@pytest.mark.parametrize("seed", range(10))
def test_direct_proxqp_equals_qpsolvers_front_door(seed):
    P, q, G, h, A, b = _random_qp(np.random.default_rng(seed))
    direct = solve_qp(P, q, G, h, A, b, solver="proxqp")
    front = qpsolvers.solve_problem(qpsolvers.Problem(P, q, G, h, A, b), "proxqp", **DEFAULT_SETTINGS["proxqp"])
    # the same call; ProxQP's own results vary at round-off from run to run (memory alignment)
    np.testing.assert_allclose(direct.x, front.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(direct.z, front.z, rtol=0, atol=1e-12)
    np.testing.assert_allclose(direct.y, front.y, rtol=0, atol=1e-12)


def test_direct_proxqp_wraps_an_exception_and_a_non_finite_answer(monkeypatch):
    from proxsuite import proxqp

    solve = proxqp.dense.solve
    P, q, G, h, A, b = _random_qp(np.random.default_rng(5))

    def raising(*args, **kwargs):
        raise RuntimeError("segfault avoided")

    monkeypatch.setattr(proxqp.dense, "solve", raising)
    with pytest.raises(SolverError, match="RuntimeError: segfault avoided") as info:
        solve_qp(P, q, G, h, A, b)
    assert isinstance(info.value.__cause__, RuntimeError) and isinstance(info.value.problem, qpsolvers.Problem)

    def nan_answer(*args, **kwargs):
        result = solve(*args, **kwargs)
        result.x[:] = np.nan
        return result

    monkeypatch.setattr(proxqp.dense, "solve", nan_answer)
    with pytest.raises(SolverError, match="non-finite"):
        solve_qp(P, q, G, h, A, b)


def test_direct_proxqp_reports_an_infeasible_problem():
    G = np.array([[1.0], [-1.0]])
    with pytest.raises(SolverError, match="found no solution") as info:
        solve_qp(np.eye(1), np.zeros(1), G, np.array([-1.0, -1.0]))
    assert isinstance(info.value.problem, qpsolvers.Problem)


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("blocks", ["G, A", "G", "A"])
def test_direct_daqp_equals_qpsolvers_front_door(seed, blocks):
    """Bit for bit: the same DAQP call (deterministic), with both row blocks or one of them."""
    P, q, G, h, A, b = _random_qp(np.random.default_rng(seed))
    if blocks == "G":
        A = b = None
    elif blocks == "A":
        G = h = None
    direct = solve_qp(P, q, G, h, A, b, solver="daqp")
    front = qpsolvers.solve_problem(qpsolvers.Problem(P, q, G, h, A, b), "daqp", **DEFAULT_SETTINGS["daqp"])
    assert front.found and direct.solver == "daqp" and direct.iterations >= 1
    np.testing.assert_array_equal(direct.x, front.x)
    for mine, theirs in ((direct.z, front.z), (direct.y, front.y)):
        if mine is None:
            assert theirs is None or theirs.size == 0
        else:
            np.testing.assert_array_equal(mine, theirs)
    if G is not None:
        assert np.count_nonzero(direct.z > 1e-9) >= 1  # some row active: the duals are read


def test_direct_daqp_wraps_an_exception_an_infeasible_problem_and_a_non_finite_answer(monkeypatch):
    import daqp

    solve = daqp.solve
    G = np.array([[1.0], [-1.0]])
    with pytest.raises(SolverError, match="daqp' found no solution") as info:
        solve_qp(np.eye(1), np.zeros(1), G, np.array([-1.0, -1.0]), solver="daqp")
    assert isinstance(info.value.problem, qpsolvers.Problem)
    assert isinstance(info.value.detail, qpsolvers.Solution)
    P, q, G, h, A, b = _random_qp(np.random.default_rng(5))

    def raising(*args, **kwargs):
        raise RuntimeError("segfault avoided")

    monkeypatch.setattr(daqp, "solve", raising)
    with pytest.raises(SolverError, match="RuntimeError: segfault avoided") as info:
        solve_qp(P, q, G, h, A, b, solver="daqp")
    assert isinstance(info.value.__cause__, RuntimeError) and isinstance(info.value.problem, qpsolvers.Problem)

    def nan_answer(*args, **kwargs):
        x, obj, flag, info = solve(*args, **kwargs)
        return np.full_like(x, np.nan), obj, flag, info

    monkeypatch.setattr(daqp, "solve", nan_answer)
    with pytest.raises(SolverError, match="non-finite"):
        solve_qp(P, q, G, h, A, b, solver="daqp")


# ------------------------------------------------------------ hqp cascade


@pytest.mark.parametrize("seed", range(30))
def test_cascade_with_reused_arrays_equals_the_cascade_from_scratch(seed):
    levels, n = random_hierarchy(seed)
    buffers = CascadeBuffers()
    rng = np.random.default_rng(seed)
    for _ in range(3):  # new data in the same levels, as in a control loop
        for level in levels:
            if level.b is not None:
                level.b[...] = rng.standard_normal(level.b.size)
        for level in levels:
            level.check(n)
        try:
            plain = solve_hierarchy_detailed(levels, n)
        except SolverError:
            with pytest.raises(SolverError):
                solve_hierarchy_detailed(levels, n, workspace=buffers)
            continue
        fast = solve_hierarchy_detailed(levels, n, workspace=buffers)
        # same QPs; from the second call on, a level whose previous active set is still optimal is solved
        # exactly from its KKT system (hqp.warm), the plain cascade by ProxQP to its tolerance (~1e-8 relative)
        np.testing.assert_allclose(fast.x, plain.x, rtol=1e-7, atol=1e-9)
        for a, b in zip(fast.active, plain.active, strict=True):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("priority", ["task-first", "constraints-first"])
def test_hqp_steps_with_reused_arrays_equal_those_from_scratch(priority):
    from redres.simulate import simulate

    inst = paper.case_one(True)
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("hqp", priority=priority), inst.q0,
                   constraints=inst.constraints, duration=0.1)
    cs = ConstraintSet(inst.constraints).bind(inst.robot)
    reused, fresh = make_resolver("hqp", priority=priority), make_resolver("hqp", priority=priority)
    for res in (reused, fresh):
        res.reset(Problem(inst.robot, inst.task, cs, inst.dt))
    fresh._workspace = None  # the cascade built from scratch every step
    for k in range(0, 100, 3):
        q, dq, t = log.q[k], log.dq[k], float(log.t[k])
        inst.robot.update(q, dq)
        x, J, drift = (np.array(a) for a in inst.task.evaluate())
        cs.evaluate(q, dq, t)
        s = StepInput(t, q, dq, x, J, drift, *inst.trajectory(t), cs)
        np.testing.assert_allclose(reused.step(s).value, fresh.step(s).value, rtol=0, atol=1e-9)


def test_vjwln_counts_the_rows_outside_their_virtual_bounds():
    """Theorem 1 assumes none; the diagnostic tells such a row from a failure of the scheme."""
    rng = np.random.default_rng(5)
    lo, hi = paper.Q0_CASE_I - 0.2, paper.Q0_CASE_I + 0.2
    lo[2] = paper.Q0_CASE_I[2] + 0.15  # joint 3 starts below its lower limit
    problem, s = _step_input(rng, [JointPositionLimits(lo, hi)])
    res = make_resolver("vjwln")
    res.reset(problem)
    diag = res.step(s).diagnostics
    assert diag["n_outside"] == 1 and s.constraints.v[2] < s.constraints.lower[2]


@pytest.mark.parametrize("seed", range(4))
def test_the_per_step_exact_path_equals_the_projector_form(seed):
    """exact_pinv + wln_exact_rows (J P = J − (J A⁺) A) against exact_inverse + wln_exact (P formed)."""
    rng = np.random.default_rng(seed)
    for r, n in ((1, 14), (3, 7), (7, 7)):
        A, J = rng.standard_normal((r, n)), rng.standard_normal((3, n))
        w, k, ref = rng.uniform(0.05, 1.0, r), rng.standard_normal(r), rng.standard_normal(3)
        pinv = np.full((n, r), np.nan)
        assert exact_pinv(A, 1e-18, 1e-8, pinv) == 0
        np.testing.assert_allclose(pinv, np.linalg.pinv(A), rtol=1e-10, atol=1e-12)
        p_ref, proj, ok = exact_inverse(A, 1e-8)
        assert ok
        got, want = _into(wln_exact_rows, J, A, pinv, w, k, ref, 1e-6, 1e-6), \
            _into(wln_exact, J, p_ref, proj, w, k, ref, 1e-6, 1e-6)
        for value, expected in zip(got, want, strict=True):
            np.testing.assert_allclose(value, expected, rtol=1e-10, atol=1e-12)


def _into(kernel, J, *args):
    """A WLN kernel's (q̈, ν, v̇, σ, λ²), its vectors written into arrays of NaN (every entry must be written)."""
    w = args[2]
    ddq, nu, dv = np.full(J.shape[1], np.nan), np.full(w.size, np.nan), np.full(w.size, np.nan)
    sigma, lam2 = kernel(J, *args, ddq, nu, dv)
    return ddq, nu, dv, sigma, lam2


def _plain_exact_step(J, A, w, k, ref, eps, damping_max):
    """(40)/(42) written out: T_c⁻¹ = [A⁺, K_c] from numpy and scipy, the damping (13), W⁻¹ = diag(w, I)."""
    K = scipy.linalg.null_space(A) if A.shape[0] else np.eye(J.shape[1])
    T_inv = np.concatenate((np.linalg.pinv(A) if A.shape[0] else np.zeros((J.shape[1], 0)), K), axis=1)
    winv, kk = np.concatenate((w, np.ones(K.shape[1]))), np.concatenate((k, np.zeros(K.shape[1])))
    J_v = J @ T_inv
    gram = (J_v * winv) @ J_v.T
    sigma = np.linalg.eigvalsh(gram)[0]
    lam2 = (1.0 - max(sigma, 0.0) / eps) * damping_max**2 if sigma < eps else 0.0
    nu = J_v.T @ np.linalg.solve(gram + lam2 * np.eye(J.shape[0]), ref + J_v @ kk)
    dv = winv * nu
    return T_inv @ (dv - kk), nu[: A.shape[0]], dv[: A.shape[0]], sigma, lam2


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("eps", [1e-6, 50.0])  # undamped, and damped by (13)
def test_wln_exact_rows_equals_the_equations_written_in_numpy(seed, eps):
    """The hand-unrolled per-step kernel against (40)/(42) in numpy, not only against wln_exact."""
    rng = np.random.default_rng(seed)
    for r, n in ((1, 14), (3, 7), (7, 7)):
        A, J = rng.standard_normal((r, n)), rng.standard_normal((3, n))
        w, k, ref = rng.uniform(0.05, 1.0, r), rng.standard_normal(r), rng.standard_normal(3)
        pinv = np.empty((n, r))
        assert exact_pinv(A, 1e-18, 1e-8, pinv) == 0
        got = _into(wln_exact_rows, J, A, pinv, w, k, ref, eps, 0.3)
        want = _plain_exact_step(J, A, w, k, ref, eps, 0.3)
        assert (got[4] > 0.0) == (eps > 1.0)
        for value, expected in zip(got, want, strict=True):
            np.testing.assert_allclose(value, expected, rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("rows", ["near-dependent", "vanishing"])
def test_the_per_step_form_falls_back_to_the_projector_form_and_still_equals_the_equations(rows):
    """ExactRows on a step whose Gram screen fails, or whose row vanishes: the projector form, same equations."""
    from redres.tc_inverse import ExactProjector, ExactRows

    rng = np.random.default_rng(5)
    n = 7
    A = rng.standard_normal((3, n))
    if rows == "near-dependent":
        A[1] = A[0] + 1e-5 * rng.standard_normal(n)
    else:
        A[2] = 0.0
    J, w = rng.standard_normal((3, n)), rng.uniform(0.05, 1.0, 3)
    k, ref = rng.standard_normal(3), rng.standard_normal(3)
    form = ExactRows(A, 1e-18, ExactProjector(n, 1e-18))
    tc = form.prepare(A, ["a", "b", "c"])
    assert isinstance(tc, ExactProjector)
    ddq, nu, dv, sigma, lam2 = tc.solve(J, w, k, ref, 1e-6, 1e-6)
    keep = [0, 1, 2] if rows == "near-dependent" else [0, 1]
    want = _plain_exact_step(J, A[keep], w[keep], k[keep], ref, 1e-6, 1e-6)
    tol = 1e-5 if rows == "near-dependent" else 1e-10  # cond(A) ≈ 1e5: about cond(A)² ε of relative accuracy
    np.testing.assert_allclose(ddq, want[0], rtol=tol, atol=tol)
    np.testing.assert_allclose(nu[keep], want[1], rtol=tol, atol=tol)
    assert list(tc.aside) == ([] if rows == "near-dependent" else [2]) and (nu[tc.aside] == 0).all()
    A_ok = rng.standard_normal((3, n))
    assert form.prepare(A_ok, ["a", "b", "c"]) is form  # the next step's rows are fine: the per-step form again


def test_exact_pinv_reports_a_vanishing_row_and_a_failed_screen_and_leaves_its_output():
    pinv = np.full((7, 2), 5.0)
    assert exact_pinv(np.array([[1.0, 0, 0, 0, 0, 0, 0], [0.0, 1e-10, 0, 0, 0, 0, 0]]), 1e-18, 1e-8, pinv) == 1
    assert exact_pinv(np.array([[1.0, 0, 0, 0, 0, 0, 0], [1.0, 1e-5, 0, 0, 0, 0, 0]]), 1e-18, 1e-8, pinv) == 2
    assert (pinv == 5.0).all()


def test_vjwln_with_every_row_set_aside_reuses_one_form_and_equals_a_fresh_resolver():
    """A sphere row at its centre (A = 0) for several steps: one form of T_c^# for the run."""
    rng = np.random.default_rng(3)
    robot = paper_arm()
    robot.update(paper.Q0_CASE_I, np.zeros(7))
    centre = robot.frame_position(robot.frame_id("tool")).copy()
    problem, s = _step_input(rng, [SphereConstraint("tool", centre, 0.5, center_tolerance=0.4)])
    assert not s.constraints.A.any()
    res, fresh = make_resolver("vjwln"), make_resolver("vjwln")
    res.reset(problem)
    first = res._inverse.prepare(s.constraints.A, s.constraints.row_names)
    assert res._inverse.prepare(s.constraints.A, s.constraints.row_names) is first and first.rk == 0
    assert list(first.aside) == [0]
    for _ in range(3):
        fresh.reset(problem)
        np.testing.assert_array_equal(res.step(s).value, fresh.step(s).value)
    # every row aside: T_c⁻¹ = K_c = I and (40) is the least norm q̈ = J⁺ (reference)
    reference = clik_acceleration(s, res._kp, res._kd)
    ddq = res._wln(s, first, s.constraints.kc + s.constraints.dtau, reference, np.ones(1))[0]
    np.testing.assert_allclose(ddq, np.linalg.pinv(s.J) @ reference, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_the_cholesky_solve_of_the_weighted_path_equals_lapack_and_falls_back_to_lu(seed):
    """(45)'s Tᵀ W_p T X = Tᵀ W_p: Cholesky in loops against LAPACK, also with weights spanning 1e12."""
    from redres.numerics.kernels import _spd_solve

    rng = np.random.default_rng(seed)
    T = rng.standard_normal((14, 7))
    wp = rng.uniform(0.1, 2.0, 14)  # well conditioned: the same solution
    G, B = (T.T * wp) @ T, T.T * wp
    np.testing.assert_allclose(_spd_solve(G, B), np.linalg.solve(G, B), rtol=1e-11, atol=1e-13)
    wp = 10.0 ** rng.uniform(-6, 12, 14)  # W_p as (46) makes it near a limit: backward stable as LAPACK's LU
    G, B = (T.T * wp) @ T, T.T * wp
    X, X_lu = _spd_solve(G, B), np.linalg.solve(G, B)
    scale = np.finfo(float).eps * np.linalg.norm(G) * np.linalg.norm(X)
    assert np.linalg.norm(G @ X - B) <= 10.0 * max(np.linalg.norm(G @ X_lu - B), scale)
    indefinite = np.diag([1.0, -2.0, 3.0])  # not positive definite: LU's answer
    np.testing.assert_array_equal(_spd_solve(indefinite, np.eye(3)), np.linalg.solve(indefinite, np.eye(3)))
    with pytest.raises(np.linalg.LinAlgError):
        _spd_solve(np.zeros((3, 3)), np.eye(3))


def test_spanning_rows_copies_rows_that_span_and_reports_a_vanishing_row_or_a_failed_screen():
    """The weighted path's per-step set-up: T = A exactly (0), else T left as it was (1: a row ≤ tol2, 2: no span)."""
    rng = np.random.default_rng(8)
    A = rng.normal(size=(9, 7))
    T = np.full((9, 7), 7.0)
    assert spanning_rows_into(A, 1e-18, 1e-8, T) == 0
    np.testing.assert_array_equal(T, A)
    vanishing, T = A.copy(), np.full((9, 7), 7.0)
    vanishing[4] = 1e-10
    assert spanning_rows_into(vanishing, 1e-18, 1e-8, T) == 1
    flat = A.copy()
    flat[:, 6] = flat[:, 5]  # rank 6 < n: the rows leave a joint direction free
    assert spanning_rows_into(flat, 1e-18, 1e-8, T) == 2
    np.testing.assert_array_equal(T, 7.0)


def test_the_weighted_form_sets_a_vanishing_row_aside_after_a_step_that_kept_every_row():
    """A row that vanishes on a later step leaves the fast set-up for the plain one (set aside, T completed)."""
    from redres.tc_inverse import Weighted

    rng = np.random.default_rng(9)
    form = Weighted(7, 1e-18, 1e-9)
    A = rng.normal(size=(8, 7))
    assert form.prepare(A, [f"r{i}" for i in range(8)]) is form and not form.aside.size and form.rk == 8
    np.testing.assert_array_equal(form._T, A)
    A[2] = 0.0
    form.prepare(A, [f"r{i}" for i in range(8)])
    np.testing.assert_array_equal(form.aside, [2])
    assert form.rk == 7 and form._n_free == 0
    np.testing.assert_array_equal(form._T, np.delete(A, 2, axis=0))
