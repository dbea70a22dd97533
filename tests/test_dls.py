"""Tests of the ``dls`` baseline (second-order damped least squares)."""

import numpy as np
import pytest

from redres.constraints import ConstraintSet, JointPositionLimits
from redres.errors import InputError
from redres.resolver import Problem, StepInput, make_resolver
from redres.robots import paper_arm
from redres.simulate import simulate
from redres.tasks import FramePositionTask
from redres.trajectories import QuinticCircle
from redres_baselines.dls import DLSResolver

QMIN = np.array([-2.50, -1.70, -3.05, -1.57, -1.57, -1.05, -3.05])
QMAX = np.array([2.50, 1.70, 3.05, 2.61, 1.57, 3.05, 3.05])
Q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])


def _step_input(robot, task, q, dq, x_d, dx_d, ddx_d, cs):
    robot.update(q, dq)
    x, J, drift = task.evaluate()
    cs.evaluate(q, dq, 0.0)
    return StepInput(0.0, q, dq, x.copy(), J.copy(), drift.copy(), x_d, dx_d, ddx_d, cs)


@pytest.fixture(scope="module")
def arm():
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    cs = ConstraintSet([JointPositionLimits(QMIN, QMAX)]).bind(robot)
    return robot, task, cs


def test_registry_and_params():
    res = make_resolver("dls", damping=0.1)
    assert isinstance(res, DLSResolver)
    assert res.get_params() == {"kp": 15.0, "kd": 7.0, "damping": 0.1, "damping_threshold": 0.0025}
    assert res.enforces_constraints is False


def test_table3_runs_to_the_end(arm):
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    traj = QuinticCircle.through(task.value(Q0), 0.3, duration=10.0)
    log = simulate(robot, task, traj, make_resolver("dls"), Q0, constraints=[JointPositionLimits(QMIN, QMAX)])
    assert log.status == "completed", log.error
    assert np.all(np.isfinite(log.q)) and np.all(np.isfinite(log.ddq[:-1]))
    assert {"sigma_min", "sigma_min_J", "damping"} <= set(log.diagnostics)


def _kkt_least_norm(J, b):
    """min ½‖u‖² s.t. J u = b by its KKT system [[I, Jᵀ], [J, 0]] solved with lstsq."""
    m, n = J.shape
    K = np.block([[np.eye(n), J.T], [J, np.zeros((m, m))]])
    sol = np.linalg.lstsq(K, np.concatenate([np.zeros(n), b]), rcond=None)[0]
    return sol[:n]


def test_resolver_step_matches_ln_when_undamped(arm):
    robot, task, cs = arm
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = Q0 + 0.2 * rng.normal(size=7)
        dq = 0.1 * rng.normal(size=7)
        x_d, dx_d, ddx_d = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        s = _step_input(robot, task, q, dq, x_d, dx_d, ddx_d, cs)
        dls = DLSResolver(damping=0.0)
        ln = make_resolver("ln")
        for res in (dls, ln):
            res.reset(Problem(robot, task, cs, 1e-3))
        a, b = dls.step(s), ln.step(s)
        np.testing.assert_allclose(a.value, b.value, atol=1e-10)
        ref = _kkt_least_norm(s.J, 15 * (x_d - s.x) + 7 * (dx_d - s.J @ dq) + ddx_d - s.Jdot_dq)
        np.testing.assert_allclose(a.value, ref, atol=1e-9)


def test_variable_damping_follows_eq13(arm):
    robot, task, cs = arm
    s = _step_input(robot, task, Q0, np.zeros(7), np.zeros(3), np.zeros(3), np.zeros(3), cs)
    sig = np.linalg.svd(s.J, compute_uv=False)[-1]
    # threshold below σ_min: no damping
    res = DLSResolver(damping=0.2, damping_threshold=(0.5 * sig) ** 2)
    res.reset(Problem(robot, task, cs, 1e-3))
    out = res.step(s)
    assert out.diagnostics["damping"] == 0.0
    assert out.diagnostics["sigma_min_J"] == pytest.approx(sig, rel=1e-9)
    # threshold above σ_min: λ² = (1 − (σ/ε)²) λ_max²
    eps = 2.0 * sig
    res = DLSResolver(damping=0.2, damping_threshold=eps**2)
    res.reset(Problem(robot, task, cs, 1e-3))
    out = res.step(s)
    assert out.diagnostics["damping"] == pytest.approx((1 - (sig / eps) ** 2) * 0.04, rel=1e-8)
    b = 15 * (np.zeros(3) - s.x) + 0 - s.Jdot_dq
    lam = np.sqrt(out.diagnostics["damping"])  # min ‖J q̈ − b‖² + λ²‖q̈‖² (5), solved independently
    ref = np.linalg.lstsq(np.vstack([s.J, lam * np.eye(7)]), np.concatenate([b, np.zeros(7)]), rcond=None)[0]
    np.testing.assert_allclose(out.value, ref, atol=1e-10)


@pytest.mark.parametrize(
    "kwargs, text",
    [({"damping": -0.1}, "-0.1"), ({"damping": float("nan")}, "nan"),
     ({"damping_threshold": 0.0}, "0.0"), ({"damping_threshold": "abc"}, "abc"),
     ({"damping": None}, "None"), ({"damping": True}, "True"), ({"kp": "15"}, "'15'"), ({"kp": -15.0}, "-15"),
     ({"kd": [1.0, float("nan"), 1.0]}, "nan")],
)
def test_bad_parameters(kwargs, text):
    with pytest.raises(InputError, match=text):
        DLSResolver(**kwargs)


def test_bad_gain_shape(arm):
    robot, task, cs = arm
    res = DLSResolver(kp=[1.0, 2.0])
    with pytest.raises(InputError, match="kp"):
        res.reset(Problem(robot, task, cs, 1e-3))
