"""redres.OnlineController: a hand-written loop gives simulate's log; checks at construction and reset."""

import numpy as np
import pytest

import redres
from redres import OnlineController
from redres.errors import DivergenceError, InfeasibleStartError, InputError, PluginError
from redres.resolver import Command, RedundancyResolver, make_resolver
from redres.simulate import simulate
from redres_studies import paper
from redres_studies.campaign.families import get_family


def _hand_loop(inst, resolver, steps):
    """The controller driven as a robot's loop would: q, q̇ in, the integrated command fed back."""
    robot = inst.robot
    ctrl = OnlineController(robot, inst.task, inst.trajectory, resolver, constraints=inst.constraints,
                            dt=inst.dt)
    ctrl.reset(inst.q0, inst.dq0)
    q = robot.as_configuration(inst.q0)
    dq = np.zeros(robot.n) if inst.dq0 is None else np.array(inst.dq0, dtype=float)
    rows_q, rows_dq, rows_ddq, diags = [], [], [], []
    for k in range(steps):
        out = ctrl.step(k * inst.dt, q, dq)
        rows_q.append(robot.joint_positions(q).copy())
        rows_dq.append(dq.copy())
        rows_ddq.append(out.ddq.copy())
        diags.append(dict(out.diagnostics))
        q, dq = out.q, out.dq
    rows_q.append(robot.joint_positions(q).copy())
    rows_dq.append(dq.copy())
    return np.array(rows_q), np.array(rows_dq), np.array(rows_ddq), diags


@pytest.mark.parametrize("case, method", [
    ("table4", "vjwln"),   # Table 4's scenario, second order, velocity and position boxes
    ("kinova", "vjwln"),   # continuous joints: nq ≠ nv, pin.integrate
    ("table3", "pink"),    # a first-order resolver (q̇ commands)
])
def test_hand_written_loop_gives_the_simulate_log(case, method):
    def build():
        if case == "kinova":
            inst, _ = get_family("urdf").build(0, "kinova")
            return inst
        return paper.case_one(case == "table4")

    steps = 300
    inst = build()
    log = simulate(inst.robot, inst.task, inst.trajectory, make_resolver(method), inst.q0,
                   constraints=inst.constraints, dq0=inst.dq0, dt=inst.dt, duration=steps * inst.dt)
    assert log.status == "completed"
    q, dq, ddq, diags = _hand_loop(build(), make_resolver(method), steps)
    assert np.array_equal(q, log.q) and np.array_equal(dq, log.dq)
    assert np.array_equal(ddq, log.ddq[:steps])
    for key, column in log.diagnostics.items():
        assert np.array_equal(np.array([d[key] for d in diags], dtype=float), column[:steps], equal_nan=True), key


def test_output_integrates_the_command_over_one_period():
    inst = paper.case_one(True)
    ctrl = OnlineController(inst.robot, inst.task, inst.trajectory, make_resolver("vjwln"),
                            constraints=inst.constraints, dt=inst.dt)
    ctrl.reset(inst.q0)
    q, dq = np.array(inst.q0, dtype=float), np.full(7, 0.01)
    out = ctrl.step(0.0, q, dq)
    dt = inst.dt
    np.testing.assert_allclose(out.dq, dq + dt * out.ddq, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out.q, q + dt * dq + 0.5 * dt**2 * out.ddq, rtol=0, atol=1e-15)
    assert out.wall > 0 and "sigma_min" in out.diagnostics
    assert out is ctrl.step(dt, out.q, out.dq)  # one output object per controller


class _Raises(RedundancyResolver):
    name, order, description = "test-raises", 2, "test: raises a KeyError"

    def step(self, s):
        raise KeyError("gain")


def test_controller_checks_once_and_names_the_failing_part():
    inst = paper.case_one(True)
    with pytest.raises(InputError, match="integrator"):
        OnlineController(inst.robot, inst.task, inst.trajectory, make_resolver("ln"), integrator="rk4")
    with pytest.raises(InputError, match="dt"):
        OnlineController(inst.robot, inst.task, inst.trajectory, make_resolver("ln"), dt=-1.0)
    ctrl = OnlineController(inst.robot, inst.task, inst.trajectory, make_resolver("ln"),
                            constraints=inst.constraints)
    outside = np.array(paper.Q_MAX) + 0.1
    with pytest.raises(InfeasibleStartError):
        ctrl.reset(outside)
    ctrl = OnlineController(inst.robot, inst.task, inst.trajectory, _Raises(), constraints=inst.constraints)
    ctrl.reset(inst.q0)
    with pytest.raises(PluginError, match="test-raises.*KeyError"):
        ctrl.step(0.0, np.array(inst.q0, dtype=float), np.zeros(7))


def test_controller_refuses_a_command_beyond_the_bounds():
    class Huge(RedundancyResolver):
        name, order, description = "test-huge", 2, "test: a huge acceleration"

        def step(self, s):
            return Command(np.full(s.q.size, 1e6))

    inst = paper.case_one(False)
    ctrl = OnlineController(inst.robot, inst.task, inst.trajectory, Huge())
    ctrl.reset(inst.q0)
    with pytest.raises(DivergenceError, match="max_acceleration"):
        ctrl.step(0.0, np.array(inst.q0, dtype=float), np.zeros(7))


def test_online_controller_is_the_only_controller_exported():
    assert "OnlineController" in redres.__all__ and redres.OnlineController is OnlineController
    assert [name for name in redres.__all__ if name.endswith("Controller")] == ["OnlineController"]
