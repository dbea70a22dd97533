import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg

from redres.constraints import ConstraintSet, JointPositionLimits, JointVelocityLimits
from redres.errors import DependentConstraintsError, InputError
from redres.metrics import run_metrics
from redres.resolver import Problem, StepInput, make_resolver
from redres.robots import paper_arm
from redres.simulate import simulate
from redres.tasks import FramePositionTask
from redres.trajectories import QuinticCircle
from redres.vjwln import projection_weights, virtual_weights
from redres_studies import paper


def test_table3_ln_exceeds_exactly_q4_q5_q6_and_vjwln_keeps_every_box(table3_logs):
    table = table3_logs.table.set_index("method")
    assert table.loc["ln", "violated"].split() == ["position[joint4]", "position[joint5]", "position[joint6]"]
    assert not table.loc["ln", "satisfied"]
    assert table.loc["vjwln", "satisfied"]
    assert table.loc["vjwln", "max_violation"] == 0.0
    assert table.loc["vjwln", "iae"] < 0.005
    log = table3_logs.logs["vjwln"]
    assert np.all(log.q >= paper.Q_MIN) and np.all(log.q <= paper.Q_MAX)  # every sample


def test_table4_velocity_limits_added_keeps_all_fourteen_boxes():
    inst = paper.case_one(with_velocity_limits=True)
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("vjwln"), inst.q0,
                   constraints=inst.constraints)
    assert log.margins.shape[1] == 14
    metrics = run_metrics(log)
    assert metrics["satisfied"], metrics["violated"]
    assert np.all(log.dq >= paper.DQ_MIN) and np.all(log.dq <= paper.DQ_MAX)
    assert metrics["iae"] < 0.005


def test_table5_sphere_starting_at_its_centre_is_kept():
    inst = paper.case_two()
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("vjwln"), inst.q0,
                   constraints=inst.constraints)
    metrics = run_metrics(log)
    assert log.status == "completed"
    assert metrics["satisfied"]
    set_aside = log.diagnostics["n_set_aside"]
    assert set_aside[0] == 1  # at the centre the row cannot be steered: set aside (documented)
    assert np.all(set_aside[-100:-1] == 0)  # ... and steered again once tool A has moved
    inside_tolerance = log.margins[:-1, 0] > 0.05 - 0.02 * 0.05
    np.testing.assert_array_equal(set_aside[:-1] == 1, inside_tolerance)


def _random_step(rng, constraints, resolver_params=None):
    """A vjwln step at a random state of the paper arm; returns (resolver, step input, command)."""
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    cs = ConstraintSet(constraints).bind(robot)
    q = paper.Q0_CASE_I + rng.uniform(-0.1, 0.1, 7)
    dq = rng.uniform(-0.005, 0.005, 7)  # keeps v = q̇ + q inside the boxes
    robot.update(q, dq)
    cs.evaluate(q, dq, 0.0)
    x, J, drift = (np.array(a) for a in task.evaluate())
    s = StepInput(0.0, q, dq, x, J, drift, x + rng.normal(0, 1e-3, 3), rng.normal(0, 0.1, 3),
                  rng.normal(0, 0.5, 3), cs)
    res = make_resolver("vjwln", **(resolver_params or {}))
    res.reset(Problem(robot, task, cs, 1e-3))
    res._remember(rng.normal(0, 1, cs.size))  # directions for the weights (43)
    return res, s, res.step(s)


def _tight_box(rng):
    lo = paper.Q0_CASE_I - rng.uniform(0.11, 0.3, 7)
    hi = paper.Q0_CASE_I + rng.uniform(0.11, 0.3, 7)
    return lo, hi


@pytest.mark.parametrize("seed", range(5))
def test_exact_inverse_step_equals_the_weighted_least_norm_qp(seed):
    """(42) equals min Σ v̇_i²/w_i s.t. J q̈ = reference, with v̇ = T_c q̈ + k (r ≤ n)."""
    rng = np.random.default_rng(seed)
    lo, hi = _tight_box(rng)
    res, s, cmd = _random_step(rng, [JointPositionLimits(lo, hi, joints=range(7))])
    w = cmd.diagnostics["weights"]
    assert np.any(w < 0.999)
    cs = s.constraints
    A, k = cs.A, cs.kc + cs.dtau
    K = scipy.linalg.null_space(A).T
    e, de = s.x_d - s.x, s.dx_d - s.J @ s.dq
    ref = s.ddx_d - s.Jdot_dq + 7 * de + 15 * e
    ddq = cp.Variable(7)
    cost = cp.sum_squares(cp.multiply(1 / np.sqrt(w), A @ ddq + k)) + cp.sum_squares(K @ ddq)
    cp.Problem(cp.Minimize(cost), [s.J @ ddq == ref]).solve(solver=cp.CLARABEL)
    np.testing.assert_allclose(cmd.value, ddq.value, atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_weighted_inverse_step_equals_its_qp_in_virtual_space(seed):
    """(47): v̇ = argmin ½ v̇ᵀ W v̇ s.t. J T_c^# v̇ = b, then q̈ = T_c^# (v̇ − k)."""
    rng = np.random.default_rng(100 + seed)
    lo, hi = _tight_box(rng)
    cons = [JointPositionLimits(lo, hi), JointVelocityLimits(-0.3, 0.3)]
    res, s, cmd = _random_step(rng, cons)
    w = cmd.diagnostics["weights"]
    cs = s.constraints
    A, k = cs.A, cs.kc + cs.dtau
    wp = np.minimum(projection_weights(w), 1e12) + res.wp_regularization
    T_sharp = np.linalg.inv(A.T @ np.diag(wp) @ A) @ A.T @ np.diag(wp)
    e, de = s.x_d - s.x, s.dx_d - s.J @ s.dq
    ref = s.ddx_d - s.Jdot_dq + 7 * de + 15 * e
    J_v = s.J @ T_sharp
    dv = cp.Variable(14)
    cp.Problem(cp.Minimize(cp.sum_squares(cp.multiply(1 / np.sqrt(w), dv))),
               [J_v @ dv == ref + J_v @ k]).solve(solver=cp.CLARABEL)
    np.testing.assert_allclose(cmd.value, T_sharp @ (dv.value - k), atol=1e-6)


def test_the_step_tracks_the_clik_reference_exactly(rng):
    res, s, cmd = _random_step(rng, [JointPositionLimits(*_tight_box(rng))])
    e, de = s.x_d - s.x, s.dx_d - s.J @ s.dq
    np.testing.assert_allclose(s.J @ cmd.value, s.ddx_d - s.Jdot_dq + 7 * de + 15 * e, atol=1e-9)


def test_weights_follow_43_44_on_both_sides():
    v = np.array([0.05, 0.05, 0.95, 0.95, 0.5])
    dv = np.array([-1.0, 1.0, 1.0, -1.0, 0.0])
    w = virtual_weights(v, dv, np.zeros(5), np.ones(5), 0.1)
    expected_toward = 1 - np.arctan(0.1 / 0.05) * 2 / np.pi
    far = np.arctan(0.95 / 0.1) * 2 / np.pi  # heading for the far threshold
    np.testing.assert_allclose(w, [expected_toward, far, expected_toward, far, 1])
    assert virtual_weights(np.array([0.0]), np.array([-1.0]), np.zeros(1), np.ones(1), 0.1)[0] == 0.0
    np.testing.assert_allclose(projection_weights(np.array([1.0, 0.5])), [0.0, 0.25 / (0.1 * 4.25)])


def test_dependent_gradients_with_r_le_n_are_refused_naming_the_rows():
    inst = paper.case_one()
    cons = [JointPositionLimits(paper.Q_MIN[:2], paper.Q_MAX[:2], joints=[0, 1]),
            JointVelocityLimits([-1.0], [1.0], joints=[0])]
    with pytest.raises(DependentConstraintsError, match=r"position\[joint1\].*velocity\[joint1\]"):
        simulate(inst.robot, inst.task, inst.trajectory, make_resolver("vjwln"), inst.q0, constraints=cons)
    # ... and the weighted inverse (45) accepts them
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("vjwln", inverse="weighted"),
                   inst.q0, constraints=cons, duration=0.5)
    assert log.status == "completed"


def test_bad_parameters_are_named():
    with pytest.raises(InputError, match="alpha must be a positive finite number, got -1"):
        make_resolver("vjwln", alpha=-1)
    with pytest.raises(InputError, match="inverse must be"):
        make_resolver("vjwln", inverse="pinv")
    for bad, match in (({"step_fraction": 1.0}, "step_fraction must be in"),
                       ({"step_fraction": "0.5"}, "step_fraction must be a positive"),
                       ({"step_guard": "yes"}, "step_guard must be True or False")):
        with pytest.raises(InputError, match=match):
            make_resolver("vjwln", **bad)
    with pytest.raises(InputError, match="realized_direction must be True or False"):
        make_resolver("vjwln", realized_direction=1)


def _random_case(seed):
    """A reachable random circle from a random start, with random tight limits.

    The limits are 0.1–0.8 rad from the start and the velocity limits (odd
    seeds) 0.3–1.2 rad/s: in about half of the runs some weights fall below 0.1.
    """
    rng = np.random.default_rng(seed)
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    q0 = paper.Q0_CASE_I + rng.uniform(-0.3, 0.3, 7)
    normal = rng.normal(size=3)
    u = np.cross(normal, [0, 0, 1.0])
    u /= np.linalg.norm(u)
    w = np.cross(normal / np.linalg.norm(normal), u)
    traj = QuinticCircle.through(task.value(q0), rng.uniform(0.04, 0.1), duration=5.0, axes=(u, w))
    lo = q0 - rng.uniform(0.1, 0.8, 7)
    hi = q0 + rng.uniform(0.1, 0.8, 7)
    cons = [JointPositionLimits(lo, hi)]
    if seed % 2:
        cons.append(JointVelocityLimits(-rng.uniform(0.3, 1.2, 7), rng.uniform(0.3, 1.2, 7)))
    return robot, task, traj, q0, cons


def test_theorem_one_property_no_violation_while_sigma_stays_above_the_threshold():
    """Theorem 1 (discrete form): while σ_min of J_v W⁻¹ J_vᵀ stays above the damping
    threshold, every constraint holds at every sample, also right at the boundaries."""
    premise_held = near_boundary = 0
    for seed in range(12):
        robot, task, traj, q0, cons = _random_case(seed)
        res = make_resolver("vjwln")
        log = simulate(robot, task, traj, res, q0, constraints=cons)
        if log.status != "completed" or np.nanmin(log.diagnostics["sigma_min"]) <= res.damping:
            continue  # Theorem 1's hypothesis failed: nothing to check
        premise_held += 1
        near_boundary += np.nanmin(log.diagnostics["weights"]) < 0.1
        assert np.nanmin(log.margins) >= 0.0, (seed, run_metrics(log)["violated"])
    # the property was exercised, not vacuously true: the premise held and rows came to their limits
    assert premise_held >= 6 and near_boundary >= 4, (premise_held, near_boundary)


def _virtual_room_used(s, cmd, dt):
    """Per row, the fraction of its room to the threshold it heads for used by one step."""
    cs = s.constraints
    rate = cs.A @ cmd.value + cs.kc + cs.dtau
    room = np.where(rate < 0, cs.v - cs.lower, cs.upper - cs.v)
    return dt * np.abs(rate) / np.maximum(room, 1e-300)


def test_step_guard_no_row_uses_more_than_its_share_of_the_room_in_one_step():
    """The discrete form of (43): with a demanding reference a row would cross its
    threshold within one step (|ν| > πα/(2 dt)); the guard keeps it at ≤ 1/2 of its room."""
    crossed_without = 0
    for seed in range(20):
        for guard in (True, False):
            rng = np.random.default_rng(700 + seed)
            lo, hi = _tight_box(rng)
            cons = [JointPositionLimits(lo, hi), JointVelocityLimits(-0.3, 0.3)] if seed % 2 else \
                [JointPositionLimits(lo, hi)]
            res, s, cmd = _random_step(rng, cons, {"step_guard": guard})
            s.ddx_d[:] = rng.normal(0, 300.0, 3)  # far beyond what the limits allow in one step
            res.reset(res.problem)
            cmd = res.step(s)
            used = _virtual_room_used(s, cmd, 1e-3)
            if guard:
                assert used.max() <= 0.5 + 1e-9, (seed, used.max())
                np.testing.assert_array_less(cmd.diagnostics["weights"], 1 + 1e-12)
            else:
                crossed_without += used.max() > 1.0
    assert crossed_without >= 5  # the situation is real: without the guard rows cross in one step


def test_a_crossing_with_a_healthy_sigma_is_a_discretization_defect_that_the_guard_removes():
    from redres_studies.robustness import classify_run, discrete_rate_bound, reproducer_discretization

    inst = reproducer_discretization()
    logs = {}
    for guard in (False, True):
        logs[guard] = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("vjwln", step_guard=guard),
                               inst.q0, constraints=inst.constraints, duration=3.5)
    unguarded = classify_run(logs[False], 1e-6)
    assert unguarded.verdict == "healthy-violation" and unguarded.sigma_before > 1e-5
    assert unguarded.violated_rows == ["velocity[joint1]", "velocity[joint3]"]
    k = unguarded.first_virtual_crossing - 1  # the step that crossed: |ν| beyond the discrete bound
    nu = logs[False].diagnostics["dv_virtual"][k] / np.maximum(logs[False].diagnostics["weights"][k], 1e-300)
    assert np.nanmax(np.abs(nu)) > discrete_rate_bound(0.1, 1e-3)
    assert np.nanmin(logs[True].margins) >= -1e-9
    assert np.nanmax(logs[True].diagnostics["guard_passes"]) >= 1


def test_solver_error_names_the_binding_rows_and_sigma_min():
    from redres_studies.robustness import classify_run, reproducer_case1

    inst = reproducer_case1()
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("vjwln", step_guard=False), inst.q0,
                   constraints=inst.constraints)
    # the command blows up as σ_min → 0: stopped at the first beyond-bound q̈
    assert log.status == "diverged" and "max_acceleration" in log.error
    cls = classify_run(log, 1e-6)
    assert cls.verdict == "failed" and cls.sigma_min < 1e-12 and len(cls.low_weight_rows) >= 2
    assert cls.min_sigma == cls.sigma_min  # the earlier name
    # σ_min falls fast, and ν passes the discrete bound before it reaches 1e-6: the
    # first crossing is within one step, while σ_min is still "healthy"
    assert cls.healthy_crossing and cls.first_virtual_crossing < cls.first_low_sigma


def test_r_above_n_direction_reads_the_realized_rate_and_keeps_the_sphere():
    """Dual arm, limits on both arms plus the sphere (r = 15 > n = 14, eq. 45–47): the
    WLN's desired rate of the sphere row points inward while the realized one points
    out; reading the desired one alone gives w = 1, W_p ≈ 0 and the sphere is left."""
    from redres_studies.robustness import direction_mismatch, reproducer_dual_arm

    inst = reproducer_dual_arm()
    paper_reading = simulate(inst.robot, inst.task, inst.trajectory,
                             make_resolver("vjwln", step_guard=False, realized_direction=False), inst.q0,
                             constraints=inst.constraints, duration=2.7)
    assert np.nanmin(paper_reading.margins[:, -1]) < -1e-3
    mismatch = direction_mismatch(paper_reading, "sphere[A_tool]", (1700, 1850))  # t = 1.70–1.85 s
    assert mismatch["fraction_opposite_while_free"] > 0.9
    assert mismatch["median_desired"] > 0 > mismatch["median_realized"]
    fixed = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("vjwln", step_guard=False), inst.q0,
                     constraints=inst.constraints, duration=2.7)
    assert np.nanmin(fixed.margins) >= 0.0


def test_mixed_and_time_varying_constraints_take_the_same_path():
    """A mixed c(q, q̇) and a time-varying threshold, from user callables (FD gradients)."""
    from redres.constraints import FunctionConstraint

    inst = paper.case_one()
    mixed = FunctionConstraint(lambda q, dq: np.array([dq[3] + 0.5 * (q[3] - 1.94)]), lower=-0.8,
                               size=1, name="mixed")
    moving = FunctionConstraint(lambda q, dq: dq[[4]], lower=-0.4, size=1, name="moving-threshold",
                                tau=lambda t: np.array([-0.2 * np.sin(t)]))
    cons = inst.constraints + [mixed, moving]
    ln = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("ln"), inst.q0, constraints=cons)
    assert np.nanmin(ln.margins[:, -2:]) < -0.05  # both bite without enforcement
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver("vjwln"), inst.q0, constraints=cons)
    metrics = run_metrics(log)
    assert metrics["satisfied"], metrics["violated"]
    # the moving threshold: q̇5 ≥ −0.4 + 0.2 sin t at every sample
    assert np.all(log.dq[:, 4] >= -0.4 + 0.2 * np.sin(log.t) - 1e-12)


def test_urdf_robot_with_tight_limits_fails_clearly_or_degrades_the_task_with_damping():
    """Panda from its URDF, limits ±0.25 rad about the start: too tight for the circle."""
    from redres.robots import example_robot

    robot = example_robot("panda")
    lo, hi = robot.position_limits()
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8, 0.02, 0.02])
    lo[:7], hi[:7] = np.maximum(lo, q0 - 0.25)[:7], np.minimum(hi, q0 + 0.25)[:7]
    task = FramePositionTask(robot, "panda_hand_tcp")
    circle = QuinticCircle.through(task.value(q0), 0.15, duration=5.0)
    ln = simulate(robot, task, circle, make_resolver("ln"), q0, constraints=[JointPositionLimits(lo, hi)])
    assert not run_metrics(ln)["satisfied"]
    no_guard = simulate(robot, task, circle, make_resolver("vjwln", step_guard=False), q0,
                        constraints=[JointPositionLimits(lo, hi)])
    # without the guard the command blows up as J_v W⁻¹ J_vᵀ turns singular: stopped at the
    # first beyond-bound q̈ (diverged) or at a non-finite solve naming the binding rows (failed)
    assert (no_guard.status == "diverged" and "max_acceleration" in no_guard.error) or (
        no_guard.status == "failed" and "Rows that bind: position[" in no_guard.error)
    # the step guard keeps the boxes with the paper's damping, but by bang-bang weights
    paper_damping = simulate(robot, task, circle, make_resolver("vjwln"), q0, constraints=[JointPositionLimits(lo, hi)])
    assert run_metrics(paper_damping)["satisfied"] and np.nanmax(np.abs(paper_damping.ddq)) > 100  # [rad/s²]
    damped = simulate(robot, task, circle, make_resolver("vjwln", damping=0.05, damping_threshold=1e-3), q0,
                      constraints=[JointPositionLimits(lo, hi)])
    metrics = run_metrics(damped)
    assert metrics["satisfied"] and metrics["iae"] > 10 * run_metrics(ln)["iae"]  # the task gives way


@pytest.mark.parametrize("table", ["table3", "table4", "table5"])
def test_the_step_guard_never_acts_on_the_papers_tables(reproduced, table):
    """The report states it: on Tables 3–5 the guard never rescales a weight."""
    from redres.run_files import read_run_log

    log = read_run_log(reproduced / "runs" / table / "vjwln.parquet").frame
    assert (log["guard_passes"].dropna() == 0).all()


def test_the_step_reads_as_the_papers_equations_in_order():
    """step(): (43) → (40) with (42)/(47) → (37) → guard, and no path chosen by which fields are None."""
    import inspect

    from redres.vjwln import VirtualJointWLNResolver

    body = inspect.getsource(VirtualJointWLNResolver.step).split('"""', 2)[2]  # the code, not the docstring
    positions = [body.index(mark) for mark in ("(43)", "(40)", "(42) / (47)", "(37)", "guard")]
    assert positions == sorted(positions)
    assert "is None" not in body and "is not None" not in body
