"""Limits on the command (acceleration, jerk, torque) and viability: the bounds against brute force,
the torque rows against RNEA, and each method's translation against an independent solution."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pinocchio as pin
import pytest

from redres.command_bounds import CommandBounds, viable_box
from redres.constraints import (
    ConstraintKind,
    ConstraintSet,
    JointAccelerationLimits,
    JointJerkLimits,
    JointPositionLimits,
    JointTorqueLimits,
    JointVelocityLimits,
    ViabilityLimits,
    central_jacobian,
)
from redres.errors import InputError
from redres.robots import example_robot, lock_joints

DT = 1e-3
A, Q_LO, Q_HI, V = 15.0, -1.0, 1.0, 2.0


def _box(q, dq, **kw):
    one = np.ones(1)
    return viable_box(np.array([q]), np.array([dq]), Q_LO * one, Q_HI * one, -V * one, V * one, A * one, DT, **kw)


def _viable(q, dq):
    return (Q_LO <= q <= Q_HI and abs(dq) <= V + 1e-12 and dq <= np.sqrt(2 * A * max(Q_HI - q, 0)) + 1e-9
            and dq >= -np.sqrt(2 * A * max(q - Q_LO, 0)) - 1e-9)


def _peak(q, dq, ddq, dt=DT):
    """The largest position on the exact path over one period under a constant q̈ (closed form)."""
    ends = [q, q + dt * dq + 0.5 * dt * dt * ddq]
    if ddq < 0 and 0 < -dq / ddq < dt:
        ends.append(q - dq * dq / (2 * ddq))
    return max(ends)


def _brakes_in_time(q, dq):
    """Brake at −A until stopped (the last period with the q̈ that stops it, or −A): the path's largest q."""
    top = q
    for _ in range(100000):
        if dq <= 0:
            return top
        ddq = -A
        top = max(top, _peak(q, dq, ddq))
        q, dq = q + DT * dq + 0.5 * DT * DT * ddq, dq + DT * ddq
    raise AssertionError("did not stop")


def test_viable_states_keep_a_command_and_the_next_state_viable():
    rng = np.random.default_rng(0)
    for _ in range(3000):
        q = rng.uniform(Q_LO, Q_HI)
        dq = rng.uniform(max(-np.sqrt(2 * A * (q - Q_LO)), -V), min(np.sqrt(2 * A * (Q_HI - q)), V))
        lo, hi, conflicts = _box(q, dq)
        assert lo[0] <= hi[0] and not conflicts.any(), (q, dq)
        assert -A <= lo[0] and hi[0] <= A
        for ddq in (lo[0], hi[0], rng.uniform(lo[0], hi[0])):  # any admitted command: viable again
            assert _viable(q + DT * dq + 0.5 * DT * DT * ddq, dq + DT * ddq), (q, dq, ddq)


def test_from_an_admitted_state_braking_at_a_max_never_crosses_the_limit():
    rng = np.random.default_rng(1)
    for _ in range(300):
        q = rng.uniform(0.5, Q_HI)
        dq = rng.uniform(0.0, min(np.sqrt(2 * A * (Q_HI - q)), V))
        assert _brakes_in_time(q, dq) <= Q_HI + 1e-12


def test_from_a_rejected_state_no_admissible_sequence_avoids_the_limit():
    # braking at −A gives the smallest position at every instant among |q̈| ≤ A: if it crosses, all do
    rng = np.random.default_rng(2)
    for _ in range(300):
        q = rng.uniform(0.5, Q_HI - 1e-3)
        dq = np.sqrt(2 * A * (Q_HI - q)) * rng.uniform(1.01, 1.5)
        assert _brakes_in_time(q, dq) > Q_HI
        lo, hi, _ = _box(q, dq)
        assert not (lo[0] <= -A + 1e-12 and hi[0] >= -A and _viable(q, dq))  # the state is rejected
        x, v, top = q, dq, q  # a random admissible sequence crosses too
        for _ in range(2000):
            a = rng.uniform(-A, A) if rng.random() < 0.3 else -A
            top = max(top, _peak(x, v, a))
            x, v = x + DT * v + 0.5 * DT * DT * a, v + DT * a
        assert top > Q_HI


def test_jerk_bounds_the_change_and_wins_over_the_state():
    lo, hi, _ = _box(0.0, 0.0, ddq_prev=np.array([5.0]), jerk_max=np.array([1000.0]))
    assert lo[0] == pytest.approx(4.0) and hi[0] == pytest.approx(6.0)
    lo, hi, conflicts = _box(Q_HI - 1e-4, 1.0, ddq_prev=np.array([10.0]), jerk_max=np.array([1000.0]))
    assert conflicts.all() and lo[0] >= 9.0 - 1e-12  # the robot's limits first


@pytest.fixture(scope="module")
def panda():
    return lock_joints(example_robot("panda"), ["panda_finger_joint1", "panda_finger_joint2"])


def test_viability_rows_terms_against_finite_differences(panda):
    lo, hi = panda.position_limits()
    block = ViabilityLimits(lo, hi, 10.0)
    block.bind(panda)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(lo + 0.2, hi - 0.2)
        dq = rng.uniform(-1, 1, panda.n)
        panda.update(q, dq)
        terms = block.evaluate(panda, q, dq, 0.0)
        fd = central_jacobian(lambda x, v=dq: block.evaluate(panda, x, v, 0.0).c.copy(), q, block.size)
        np.testing.assert_allclose(block.dc_dq(panda, q, dq, 0.0), fd, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(terms.kc, fd @ dq, rtol=1e-6, atol=1e-7)
        fd_dq = central_jacobian(lambda v, x=q: block.evaluate(panda, x, v, 0.0).c.copy(), dq, block.size)
        np.testing.assert_allclose(terms.A, fd_dq, atol=1e-7)
        margin = block.margin(panda, q, dq, 0.0)
        np.testing.assert_allclose(margin, np.concatenate([-terms.c[:panda.n], terms.c[panda.n:]]), atol=1e-12)


def test_torque_rows_against_rnea(panda):
    block = JointTorqueLimits(50.0)
    block.bind(panda)
    rng = np.random.default_rng(4)
    data = panda.model.createData()
    lo, hi = panda.position_limits()
    for _ in range(10):
        q, dq, ddq = rng.uniform(lo, hi), rng.uniform(-2, 2, panda.n), rng.uniform(-10, 10, panda.n)
        M, h = block.rows(panda, q, dq)
        np.testing.assert_allclose(M @ ddq + h, pin.rnea(panda.model, data, q, dq, ddq), rtol=1e-10, atol=1e-9)


def test_command_limits_refuse_bad_input(panda):
    with pytest.raises(InputError, match="limit must be a number > 0"):
        JointAccelerationLimits(-1.0)
    with pytest.raises(InputError, match="limit must be a number > 0"):
        JointJerkLimits("fast")
    with pytest.raises(InputError, match="ddq_max"):
        ViabilityLimits(-1.0, 1.0, 0.0).bind(panda)


def _bounds(panda, torque=True):
    lo, hi = panda.position_limits()
    blocks = [JointPositionLimits(lo, hi), JointVelocityLimits(-2.0, 2.0), JointAccelerationLimits(15.0),
              JointJerkLimits(7500.0)]
    if torque:
        blocks.append(JointTorqueLimits(np.array([87.0] * 4 + [12.0] * 3)))
    cs = ConstraintSet(blocks).bind(panda)
    assert [b.kind for b in cs.command_blocks] == [ConstraintKind.JOINT_ACCELERATION, ConstraintKind.JOINT_JERK,
                                                   *([ConstraintKind.JOINT_TORQUE] if torque else [])]
    assert cs.size == 2 * panda.n  # the command limits stack no rows
    return CommandBounds(cs, panda, DT)


def test_projection_against_cvxpy(panda):
    bounds = _bounds(panda)
    rng = np.random.default_rng(5)
    lo_q, hi_q = panda.position_limits()
    checked = 0
    for _ in range(20):
        q, dq = rng.uniform(lo_q + 0.3, hi_q - 0.3), rng.uniform(-0.5, 0.5, panda.n)
        target = rng.uniform(-40, 40, panda.n)
        bounds.previous = None
        box_lo, box_hi, _ = bounds.box(q, dq)
        M, t_lo, t_hi = bounds.torque_rows(q, dq)
        x = cp.Variable(panda.n)
        problem = cp.Problem(cp.Minimize(cp.sum_squares(x - target)),
                             [x >= box_lo, x <= box_hi, M @ x >= t_lo, M @ x <= t_hi])
        problem.solve()
        if problem.status != "optimal":
            continue
        bounds.previous = None
        got, info = bounds.project(q, dq, target)
        np.testing.assert_allclose(got, x.value, atol=1e-5)
        assert not info.infeasible
        checked += 1
    assert checked >= 10


def _deploy_run(method, seed=0, duration=0.4, **params):
    from redres.family import get_family
    from redres.study import MethodSpec, run_method

    inst, _ = get_family("urdf-deploy").build(seed)
    inst.duration = duration
    log, status, message = run_method(lambda: inst, MethodSpec(method, method, params))
    assert status == "completed", message
    return inst, log


@pytest.mark.parametrize("solver", ["quadprog", "proxqp"])
def test_hqp_command_level_against_another_back_end(solver):
    _, reference = _deploy_run("hqp", priority="constraints-first", solver="daqp")
    options = {}
    _, other = _deploy_run("hqp", priority="constraints-first", solver=solver, **options)
    np.testing.assert_allclose(other.ddq[:-1], reference.ddq[:-1], atol=1e-3 if solver == "proxqp" else 1e-6)


@pytest.mark.parametrize("method, params, enforced", [
    ("hqp", {"priority": "constraints-first"}, ("acc_ratio", "jerk_ratio", "torque_ratio")),
    ("hqp", {"priority": "task-first"}, ("acc_ratio", "jerk_ratio", "torque_ratio")),
    ("vjwln", {}, ("acc_ratio", "jerk_ratio", "torque_ratio")),
    ("vjwln-robust", {}, ("acc_ratio", "jerk_ratio", "torque_ratio")),
    ("sns", {}, ("acc_ratio", "jerk_ratio")),
    ("pink", {}, ("acc_ratio",)),
])
def test_no_method_exceeds_a_limit_it_enforces(method, params, enforced):
    from redres.deployability import VERDICT_TOLERANCES, deployability_metrics

    inst, log = _deploy_run(method, seed=0, duration=1.0, **params)
    worst = deployability_metrics(inst.robot, log.t, log.q, log.dq, log.ddq, True)
    for ratio in enforced:
        assert worst[ratio] <= 1.0 + VERDICT_TOLERANCES[ratio], (ratio, worst[ratio])


def test_optional_blocks_a_method_cannot_express_are_left_out_and_named():
    from redres.family import get_family
    from redres.resolver import make_resolver
    from redres.study import enforceable

    inst, _ = get_family("urdf-deploy").build(0)
    kept, dropped = enforceable(inst.constraints, make_resolver("gpm"))
    assert dropped == ["datasheet-acceleration", "datasheet-viability", "datasheet-jerk", "datasheet-torque"]
    assert [b.name for b in kept] == ["position", "velocity"]
    kept, dropped = enforceable(inst.constraints, make_resolver("sns"))
    assert dropped == ["datasheet-torque"]
    kept, dropped = enforceable(inst.constraints, make_resolver("hqp"))
    assert dropped == []


def test_sns_takes_the_shared_box():
    inst, log = _deploy_run("sns", duration=0.2)
    assert np.isfinite(log.ddq[:-1]).all()
    lower, upper = log.diagnostics["ddq_lower"], log.diagnostics["ddq_upper"]
    assert (log.ddq[:-1] >= lower[:-1] - 1e-9).all() and (log.ddq[:-1] <= upper[:-1] + 1e-9).all()


def test_compiled_box_equals_the_plain_form():
    from redres.numerics.command_box import viable_box_into

    rng = np.random.default_rng(6)
    n = 7
    for k in range(400):
        q_lo, q_hi = -rng.uniform(0.5, 3, n), rng.uniform(0.5, 3, n)
        if k % 5 == 0:
            q_lo[0], q_hi[0] = -np.inf, np.inf  # a joint without position limit
        dq_hi = rng.uniform(0.5, 3, n)
        a = rng.uniform(1, 20, n)
        if k % 7 == 0:
            a[1] = np.inf  # no acceleration limit: no viability term
        j = np.where(rng.random(n) < 0.5, rng.uniform(100, 8000, n), np.inf)
        q = rng.uniform(np.maximum(q_lo, -4) - 0.1, np.minimum(q_hi, 4) + 0.1)  # some states outside
        dq = rng.uniform(-1.2, 1.2, n) * dq_hi
        prev = rng.uniform(-10, 10, n) if k % 2 else None
        lo, hi, conflicts = viable_box(q, dq, q_lo, q_hi, -dq_hi, dq_hi, a, DT, ddq_prev=prev, jerk_max=j)
        lo2, hi2 = np.empty(n), np.empty(n)
        count = viable_box_into(q, dq, q_lo, q_hi, -dq_hi, dq_hi, a, j, np.zeros(n) if prev is None else prev,
                                prev is not None, DT, lo2, hi2)
        np.testing.assert_allclose(lo2, lo, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(hi2, hi, rtol=1e-12, atol=1e-9)
        assert count == int(conflicts.sum())


def test_pink_acceleration_limit_holds_with_an_exact_back_end():
    """Pink's own AccelerationLimit on the logged commands, with a limit the motion reaches (0.1 rad/s²):
    within it up to quadprog's rounding."""
    from redres.family import get_family
    from redres.study import MethodSpec, run_method

    inst, _ = get_family("urdf-deploy").build(0)
    inst.duration = 1.0
    inst.constraints = [b for b in inst.constraints if not b.name.startswith("datasheet")]
    inst.constraints.append(JointAccelerationLimits(0.1))
    log, status, message = run_method(lambda: inst, MethodSpec("pink", "pink", {"solver": "quadprog"}))
    assert status == "completed", message
    peak = np.abs(log.ddq[:-1]).max()
    assert 0.1 * 0.99 <= peak <= 0.1 * (1 + 1e-6)
