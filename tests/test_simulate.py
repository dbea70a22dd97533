import numpy as np
import pytest

from redres.constraints import JointPositionLimits
from redres.errors import InputError, NonFiniteError, ShapeError, SimulationError, SolverError
from redres.resolver import Command, RedundancyResolver, make_resolver
from redres.simulate import simulate
from redres.trajectories import CallableTrajectory, QuinticCircle, quintic
from redres_studies import paper


def _setup():
    inst = paper.case_one()
    return inst.robot, inst.task, inst.trajectory, inst.q0


class _Constant(RedundancyResolver):
    name, order, description = "test-constant", 2, "test: constant acceleration"

    def __init__(self, *, value: float = 1.0, fail_at: float = np.inf):
        self.value, self.fail_at = value, fail_at

    def step(self, s):
        if s.t >= self.fail_at:
            raise SolverError("back-end gave up", problem={"t": s.t})
        return Command(np.full(s.q.size, self.value), {"scalar": 1.0, "vector": np.arange(2.0)})


def test_double_integrator_is_exact_for_constant_acceleration():
    robot, task, traj, q0 = _setup()
    log = simulate(robot, task, traj, _Constant(value=0.5), q0, duration=0.2)
    t = log.t[:, None]
    np.testing.assert_allclose(log.q, q0 + 0.25 * t**2, atol=1e-12)
    np.testing.assert_allclose(log.dq, np.broadcast_to(0.5 * t, log.dq.shape), atol=1e-12)
    assert log.diagnostics["vector"].shape == (201, 2)


def test_first_order_resolver_commands_the_velocity():
    class Vel(_Constant):
        order = 1

    robot, task, traj, q0 = _setup()
    log = simulate(robot, task, traj, Vel(value=0.1), q0, duration=0.01)
    np.testing.assert_allclose(log.dq[1:], 0.1)
    np.testing.assert_allclose(log.q[-1], q0 + 0.1 * 0.01)


def test_a_failing_step_is_recorded_not_lost():
    robot, task, traj, q0 = _setup()
    log = simulate(robot, task, traj, _Constant(value=0.0, fail_at=0.05), q0, duration=0.1)
    assert log.status == "failed" and log.failed_step == 50
    assert "back-end gave up" in log.error
    assert log.q.shape[0] == 51
    with pytest.raises(SimulationError, match=r"step 50 \(t = 0.050 s\)"):
        simulate(robot, task, traj, _Constant(value=0.0, fail_at=0.05), q0, duration=0.1,
                 record_failure=False)


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        ({"q0": np.zeros(6)}, ShapeError, r"q0 must have shape \(7,\), got shape \(6,\)"),
        ({"q0": np.r_[np.nan, np.zeros(6)]}, NonFiniteError, "q0 must be finite, got nan at index 0"),
        ({"dq0": np.full(7, np.inf)}, NonFiniteError, "dq0 must be finite"),
        ({"dt": 0.0}, InputError, "dt must be a positive finite time"),
        ({"duration": -1.0}, InputError, "duration must be a positive finite time"),
    ],
)
def test_bad_input_is_named(kwargs, error, message):
    robot, task, traj, q0 = _setup()
    args = {"q0": q0, **kwargs}
    with pytest.raises(error, match=message):
        simulate(robot, task, traj, make_resolver("ln"), args.pop("q0"), **args)


def test_non_finite_trajectory_is_named_with_its_time():
    robot, task, _, q0 = _setup()
    bad = CallableTrajectory(lambda t: (np.full(3, np.nan if t > 0.01 else 0.0), np.zeros(3), np.zeros(3)),
                             dim=3, duration=0.1)
    log = simulate(robot, task, bad, make_resolver("ln"), q0)
    assert log.status == "failed" and "trajectory x_d at t=0.011 must be finite" in log.error


def test_trajectory_of_the_wrong_dimension():
    robot, task, _, q0 = _setup()
    with pytest.raises(InputError, match="dimension 2 but the task has 3"):
        simulate(robot, task, QuinticCircle([0, 0], 0.1, axes=((1, 0), (0, 1))), make_resolver("ln"), q0)


def test_start_outside_the_limits_names_the_joint():
    robot, task, traj, q0 = _setup()
    q_min = paper.Q_MIN.copy()
    q_min[1] = -0.5  # q2 starts at -1.0
    with pytest.raises(Exception, match=r"position\[joint2\]"):
        simulate(robot, task, traj, make_resolver("vjwln"), q0,
                 constraints=[JointPositionLimits(q_min, paper.Q_MAX)])


def test_quintic_circle_derivatives_match_finite_differences():
    traj = QuinticCircle([0.1, 0.2, 0.3], 0.3, duration=10.0)
    for t in (0.5, 3.0, 7.7):
        x, dx, ddx = traj(t)
        h = 1e-5
        np.testing.assert_allclose((traj(t + h)[0] - traj(t - h)[0]) / (2 * h), dx, atol=1e-8)
        np.testing.assert_allclose((traj(t + h)[1] - traj(t - h)[1]) / (2 * h), ddx, atol=1e-7)
    assert quintic(0.0, 10.0) == (0.0, 0.0, 0.0) and quintic(10.0, 10.0)[0] == 1.0
    # starts at angle π/2: the centre is start − [0, r, 0]
    np.testing.assert_allclose(traj(0.0)[0], [0.1, 0.5, 0.3])
    np.testing.assert_allclose(traj(10.0)[0], traj(0.0)[0], atol=1e-12)
