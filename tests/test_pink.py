"""Tests of the ``pink`` baseline (Pink's QP differential IK as a first-order resolver)."""

import numpy as np
import pytest

from redres.constraints import JointPositionLimits, JointVelocityLimits
from redres.errors import InputError, UnknownSolverError, UnsupportedConstraintError
from redres.metrics import run_metrics
from redres.resolver import make_resolver
from redres.simulate import simulate
from redres.tasks import Task
from redres_studies import paper

pytest.importorskip("pink")


def _run(inst, resolver, **kwargs):
    return simulate(inst.robot, inst.task, inst.trajectory, resolver, inst.q0,
                    constraints=inst.constraints, dt=inst.dt, **kwargs)


def test_registry_and_params():
    from redres_baselines.pink import PinkResolver

    res = make_resolver("pink", solver="quadprog", damping=1e-10)
    assert isinstance(res, PinkResolver)
    assert res.order == 1
    params = res.get_params()
    assert params["solver"] == "quadprog" and params["damping"] == 1e-10 and params["kp"] == 15.0


def test_bad_parameters_are_named():
    with pytest.raises(UnknownSolverError, match="no-such-solver"):
        make_resolver("pink", solver="no-such-solver")
    with pytest.raises(InputError, match="config_limit_gain"):
        make_resolver("pink", config_limit_gain=2.0)
    with pytest.raises(InputError, match="asymmetric_velocity"):
        make_resolver("pink", asymmetric_velocity="maybe")


def test_table3_runs_to_the_end_and_tracks():
    """Table 3's scenario (r = 7): completes; position limits reported, not asserted."""
    inst = paper.case_one(False)
    log = _run(inst, make_resolver("pink"))
    metrics = run_metrics(log)
    assert log.status == "completed" and log.n_steps == 10_000
    # first-order CLIK with K_P = 15: the paper arm tracks the 0.3 m circle to the mm
    assert metrics["max_error"] < 5e-3
    print(f"pink table3: IAE {metrics['iae']:.4g}, position limits satisfied: {metrics['satisfied']}, "
          f"max violation {metrics['max_violation']:.3g} rad")


def test_table4_runs():
    """Table 4's scenario (r = 14, asymmetric velocity box): completes."""
    inst = paper.case_one(True)
    log = _run(inst, make_resolver("pink"))
    metrics = run_metrics(log)
    assert log.status == "completed"
    assert metrics["max_error"] < 5e-3
    assert "n_active_velocity" in log.diagnostics
    print(f"pink table4: IAE {metrics['iae']:.4g}, satisfied: {metrics['satisfied']}, "
          f"max violation {metrics['max_violation']:.3g} ({metrics['violated']})")


def test_exact_active_set_backend_respects_the_boxes():
    """With an exact back-end the translated limits hold (checks the translation)."""
    inst = paper.case_one(True)
    log = _run(inst, make_resolver("pink", solver="quadprog"), duration=3.0)
    assert log.status == "completed"
    assert np.nanmin(log.margins) > -1e-9


def test_the_general_form_is_refused_by_name():
    from redres.constraints import FunctionConstraint

    inst = paper.case_one()
    rate = FunctionConstraint(lambda q, dq: dq[:1], -1.0, 1.0, size=1, name="rate")
    with pytest.raises(UnsupportedConstraintError, match="'rate' .FunctionConstraint."):
        simulate(inst.robot, inst.task, inst.trajectory, make_resolver("pink"), inst.q0,
                 constraints=[rate], dt=inst.dt, duration=0.01)


def test_table5_sphere_runs_as_pinks_own_limit_and_matches_cvxpy_at_an_active_step():
    """Table 5 (tool A in its sphere) with Pink: (1) the run completes inside the sphere up to the
    linearization of f over one step; (2) at a step where the sphere row binds, the QP Pink builds,
    solved by cvxpy, gives Pink's command, and its sphere row is the documented barrier
    ``−∇f Δq ≤ g f`` with f and ∇f computed here from the tool's position (central differences)."""
    import cvxpy as cp
    import pink

    from redres.constraints import ConstraintSet
    from redres.resolver import Problem, StepInput

    inst = paper.case_two()
    res = make_resolver("pink", solver="quadprog", damping=1e-3)  # a unique solution for cvxpy to find
    log = _run(inst, res, duration=6.0)
    assert log.status == "completed"
    assert np.nanmin(log.margins) > -1e-7  # m: second order in the step's displacement
    margin = log.margins[:-1, 0]
    k = int(np.argmin(margin))
    assert margin[k] < 1e-4  # the sphere is reached: the row binds there

    inst = paper.case_two()
    robot, task, dt = inst.robot, inst.task, inst.dt
    cs = ConstraintSet(inst.constraints).bind(robot)
    q, dq, t = log.q[k], log.dq[k], log.t[k]
    robot.update(q, dq)
    cs.evaluate(q, dq, t)
    x, J, drift = (np.array(a) for a in task.evaluate())
    res.reset(Problem(robot, task, cs, dt))
    v = res.step(StepInput(t, q, dq, x, J, drift, *inst.trajectory(t), cs)).value

    qp = pink.build_ik(res._configuration, res._tasks, dt, damping=res.damping, limits=res._limits)
    vel = cp.Variable(14)
    cp.Problem(cp.Minimize(0.5 * cp.quad_form(vel, cp.psd_wrap(qp.P)) + (qp.q / dt) @ vel),
               [qp.G @ vel <= qp.h / dt]).solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12,
                                                 tol_feas=1e-12)
    np.testing.assert_allclose(v, vel.value, atol=1e-6)

    sphere = inst.constraints[0]

    def f(x):
        return sphere.radius - np.linalg.norm(robot.forward_position(x, "A_tool") - sphere.center)

    grad = np.array([(f(q + 1e-6 * e) - f(q - 1e-6 * e)) / 2e-6 for e in np.eye(14)])
    g = res.config_limit_gain
    np.testing.assert_allclose(qp.G[-1], -grad, atol=1e-8)
    np.testing.assert_allclose(qp.h[-1], g * f(q), atol=1e-12)
    assert qp.G[-1] @ (dt * v) == pytest.approx(qp.h[-1], abs=1e-9)  # active


def test_relative_task_without_sphere():
    inst = paper.case_two()
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("pink"), inst.q0,
                   dt=inst.dt, duration=0.5)
    assert log.status == "completed"
    assert log.error_norm.max() < 1e-3


def test_symmetric_velocity_box_uses_pinks_velocity_limit():
    inst = paper.case_one(False)
    constraints = [JointPositionLimits(paper.Q_MIN, paper.Q_MAX), JointVelocityLimits(-0.4, 0.4)]
    res = make_resolver("pink")
    log = simulate(inst.robot, inst.task, inst.trajectory, res, inst.q0, constraints=constraints,
                   dt=inst.dt, duration=0.5)
    assert log.status == "completed"
    assert res._velocity_mode == "pink-symmetric"
    assert np.nanmax(np.abs(log.dq)) <= 0.4 + 1e-4


def test_unknown_task_type_is_refused():
    class Weird(Task):
        dim = 3

        def evaluate(self):
            return np.zeros(3), np.zeros((3, self.robot.n)), np.zeros(3)

    inst = paper.case_one(False)
    with pytest.raises(InputError, match="Weird"):
        simulate(inst.robot, Weird(inst.robot), inst.trajectory, make_resolver("pink"), inst.q0,
                 constraints=inst.constraints, dt=inst.dt, duration=0.01)


def test_conformance():
    from redres.testing import check_resolver
    from redres_baselines.pink import PinkResolver

    check_resolver(PinkResolver)
    check_resolver(PinkResolver, {"solver": "quadprog", "feedforward": False})


def test_step_equals_an_independent_solution_of_pinks_qp_with_active_limits():
    """At a step on a velocity limit: (1) the QP Pink builds, solved by cvxpy, gives
    Pink's command; (2) its inequalities are exactly our documented boxes on Δq."""
    import cvxpy as cp
    import pink

    from redres.constraints import ConstraintSet
    from redres.resolver import Problem, StepInput

    inst = paper.case_one(with_velocity_limits=True)
    res = make_resolver("pink", solver="quadprog", damping=1e-3)
    log = _run(inst, res, duration=7.0)
    k = int(np.flatnonzero(log.diagnostics["n_active_velocity"][:-1] > 0)[-1])
    inst = paper.case_one(with_velocity_limits=True)
    robot, task, dt = inst.robot, inst.task, inst.dt
    cs = ConstraintSet(inst.constraints).bind(robot)
    q, dq, t = log.q[k], log.dq[k], log.t[k]
    robot.update(q, dq)
    cs.evaluate(q, dq, t)
    x, J, drift = (np.array(a) for a in task.evaluate())
    res.reset(Problem(robot, task, cs, dt))
    v = res.step(StepInput(t, q, dq, x, J, drift, *inst.trajectory(t), cs)).value
    assert np.any(np.isclose(v, paper.DQ_MIN) | np.isclose(v, paper.DQ_MAX))  # a box is active

    qp = pink.build_ik(res._configuration, res._tasks, dt, damping=res.damping, limits=res._limits)
    # in the velocity v = Δq/dt, so that the data are O(1) for cvxpy's tolerances
    vel = cp.Variable(7)
    cp.Problem(cp.Minimize(0.5 * cp.quad_form(vel, cp.psd_wrap(qp.P)) + (qp.q / dt) @ vel),
               [qp.G @ vel <= qp.h / dt]).solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12,
                                                 tol_feas=1e-12)
    np.testing.assert_allclose(v, vel.value, atol=1e-6)

    # the inequality rows are ±e_j: read the per-joint interval they allow
    lower, upper = np.full(7, -np.inf), np.full(7, np.inf)
    for row, h in zip(qp.G, qp.h, strict=True):
        j = int(np.argmax(np.abs(row)))
        assert np.count_nonzero(row) == 1
        if row[j] > 0:
            upper[j] = min(upper[j], h / row[j])
        else:
            lower[j] = max(lower[j], h / row[j])
    g = res.config_limit_gain
    np.testing.assert_allclose(lower, np.maximum(dt * paper.DQ_MIN, g * (paper.Q_MIN - q)), atol=1e-12)
    np.testing.assert_allclose(upper, np.minimum(dt * paper.DQ_MAX, g * (paper.Q_MAX - q)), atol=1e-12)


@pytest.mark.parametrize("bad_value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("where", ["q", "x_d", "dx_d"])
def test_nan_input_never_reaches_pinks_back_end(where, bad_value):
    import dataclasses

    from redres.constraints import ConstraintSet
    from redres.errors import NonFiniteError
    from redres.resolver import Problem, StepInput

    inst = paper.case_one()
    robot, task = inst.robot, inst.task
    cs = ConstraintSet(inst.constraints).bind(robot)
    res = make_resolver("pink")
    res.reset(Problem(robot, task, cs, 1e-3))
    q, dq = np.array(inst.q0, dtype=float), np.zeros(robot.n)
    robot.update(q, dq)
    cs.evaluate(q, dq, 0.0)
    x, J, drift = task.evaluate()
    s = StepInput(0.0, q, dq, x.copy(), J.copy(), drift.copy(), x.copy(), np.zeros(3), np.zeros(3), cs)
    assert np.all(np.isfinite(res.step(s).value))
    bad = getattr(s, where).copy()
    bad[1] = bad_value
    with pytest.raises(NonFiniteError, match="pink: non-finite input"):
        res.step(dataclasses.replace(s, **{where: bad}))
