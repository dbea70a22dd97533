"""Case III (ours): the distance constraints hold for the constraint-keeping methods, LN collides,
and Pink's one step with the distance row as its own limit equals an independent QP solution."""

import numpy as np
import pytest

from redres.constraints import ConstraintSet
from redres.resolver import Problem, StepInput, make_resolver
from redres.study import run_study
from redres_studies.paper import case3


@pytest.fixture(scope="module")
def case3_result():
    return case3.distance_columns(run_study(case3.STUDIES["case3"], ["ln", "vjwln", "hqp-constraints-first"]))


def test_vjwln_and_constraints_first_keep_the_distance_and_the_joint_limits(case3_result):
    table = case3_result.table.set_index("method")
    for method in ("vjwln", "hqp-constraints-first"):
        log = case3_result.logs[method]
        assert table.loc[method, "status"] == "completed"
        assert np.nanmin(log.margins) >= -1e-6  # every row: the joint limits and the distance
        assert table.loc[method, "min_distance"] >= case3.D_SAFE - 1e-6
        assert bool(table.loc[method, "satisfied"])


def test_ln_collides_and_the_time_and_pair_are_reported(case3_result):
    rec = case3_result.table.set_index("method").loc["ln"]
    assert rec["min_distance"] < 0  # the capsule goes into the ball
    assert 6.0 < rec["min_distance_time"] < 9.0
    assert rec["min_distance_pair"] == "joint3_link0–ball"
    assert "distance[arm-ball][0]" in rec["violated"]
    lines = case3.report_section([case3_result])
    assert any("LN (`ln`): breaks" in line and "joint3_link0–ball" in line for line in lines)


def test_the_distance_figure_is_written(case3_result, tmp_path):
    path = case3.write_distance_figure(case3_result, tmp_path)
    assert path.exists() and path.stat().st_size > 10_000


def test_pinks_step_with_the_distance_limit_equals_cvxpy_and_the_row_is_the_barrier(case3_result):
    """Near the ball (vjwln's nearest state): the QP Pink builds, solved by cvxpy, gives Pink's command;
    its distance row is ``−∇d Δq ≤ g (d − d_safe)`` with d and ∇d from central differences of coal's distance."""
    import cvxpy as cp
    import pink

    log = case3_result.logs["vjwln"]
    k = int(round(case3_result.table.set_index("method").loc["vjwln", "min_distance_time"] / 1e-3))
    inst = case3.case_three()
    robot, task, dt = inst.robot, inst.task, inst.dt
    cs = ConstraintSet(inst.constraints).bind(robot)
    q, dq, t = log.q[k], log.dq[k], log.t[k]
    robot.update(q, dq)
    cs.evaluate(q, dq, t)
    x, J, drift = (np.array(a) for a in task.evaluate())
    res = make_resolver("pink", solver="quadprog", damping=1e-3)
    res.reset(Problem(robot, task, cs, dt))
    v = res.step(StepInput(t, q, dq, x, J, drift, *inst.trajectory(t), cs)).value
    qp = pink.build_ik(res._configuration, res._tasks, dt, damping=res.damping, limits=res._limits)
    vel = cp.Variable(7)
    cp.Problem(cp.Minimize(0.5 * cp.quad_form(vel, cp.psd_wrap(qp.P)) + (qp.q / dt) @ vel),
               [qp.G @ vel <= qp.h / dt]).solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12,
                                                 tol_feas=1e-12)
    np.testing.assert_allclose(v, vel.value, atol=1e-6)

    block = inst.constraints[-1]

    def d(x):
        robot.update(x, np.zeros(7))
        return block.margin(robot, x, np.zeros(7), t)[0] + block.d_safe

    grad = np.array([(d(q + 1e-6 * e) - d(q - 1e-6 * e)) / 2e-6 for e in np.eye(7)])
    assert d(q) < case3.D_SAFE + 0.05  # near the ball
    np.testing.assert_allclose(qp.G[-1], -grad, atol=1e-6)
    assert qp.h[-1] == pytest.approx(res.config_limit_gain * (d(q) - block.d_safe), abs=1e-12)


def test_the_nearest_pair_label_breaks_ties_by_name():
    names = [("B_link1", "A_link2"), ("A_link7", "B_link7"), ("A_link3", "B_link3")]
    d = [0.05 + 5e-7, 0.05, 0.05 + 2e-6]  # the first two tie (within 1 µm), the third does not
    label = case3.tied_pairs(names, d)
    assert label == "A_link7–B_link7, B_link1–A_link2"
    order = [2, 0, 1]
    assert case3.tied_pairs([names[i] for i in order], [d[i] for i in order]) == label
