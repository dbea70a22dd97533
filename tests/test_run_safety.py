"""Run safety: divergence stopped at once, NaN terms named, plugin bugs recorded, bad times refused."""

import math

import numpy as np
import pytest

import redres
from redres.constraints import ConstraintSet, FunctionConstraint, JointPositionLimits, PositionConstraint
from redres.errors import (
    DivergenceError,
    InputError,
    NonFiniteError,
    PluginError,
    SimulationError,
    SolverError,
    UnsupportedConstraintError,
)
from redres.loop import DivergenceBounds
from redres.resolver import Command, RedundancyResolver, clik_acceleration, make_resolver, register
from redres.simulate import simulate
from redres.study import MethodSpec, Scenario, ScenarioInstance, Study, run_method, run_study
from redres.tasks import FramePositionTask, Task
from redres.trajectories import QuinticCircle, Trajectory

Q0 = np.array([0.1, -0.8, -1.0, 1.7, 0.5, 0.9, -0.3])
BOX = (np.full(7, -3.0), np.full(7, 3.0))


def _setup(duration=1.0, radius=0.05):
    robot = redres.paper_arm()
    task = FramePositionTask(robot, "tool")
    traj = QuinticCircle.through(task.value(Q0), radius, duration=duration)
    return robot, task, traj


def _run(resolver, duration=0.2, constraints=None, **kwargs):
    robot, task, traj = _setup(max(duration, 1.0))
    return simulate(robot, task, traj, resolver, Q0, constraints=constraints, duration=duration, **kwargs)


class _Feedback(RedundancyResolver):
    """q̈ = gain·q̇ + push: exponential growth of the velocity for gain > 0."""

    name, order, description = "test-feedback", 2, "test: unstable velocity feedback"

    def __init__(self, *, gain: float = 40.0, push: float = 1.0):
        self.gain, self.push = gain, push

    def step(self, s):
        return Command(self.gain * s.dq + self.push)


class _Velocity(RedundancyResolver):
    name, order, description = "test-velocity", 1, "test: constant joint velocity"

    def __init__(self, *, value: float = 1.0):
        self.value = value

    def step(self, s):
        return Command(np.full(s.q.size, self.value))


class _NegativeGainCLIK(RedundancyResolver):
    """Second-order CLIK through the pseudo-inverse, with gains of the wrong sign."""

    name, order, description = "test-negative-clik", 2, "test: CLIK with kp, kd < 0"

    def __init__(self, *, kp: float = -15.0, kd: float = -7.0):
        self.kp, self.kd = kp, kd

    def step(self, s):
        ref = clik_acceleration(s, np.full(3, self.kp), np.full(3, self.kd))
        return Command(np.linalg.pinv(s.J) @ ref)


# ---------------------------------------------------------------- divergence
@pytest.mark.parametrize("resolver, quantity, bound", [
    (_Feedback(gain=40.0), "max_velocity", 50.0),                       # q̇ grows like e^{40 t}
    (_Feedback(gain=0.0, push=2e4), "max_acceleration", 1e4),            # q̈ beyond at step 0
    (_Velocity(value=60.0), "max_velocity", 50.0),                       # first-order command
    (_Velocity(value=45.0), "max_displacement", 50.0),                   # |q − q0| > 50 rad at t ≈ 1.11 s
])
def test_divergence_stops_the_run_at_the_first_step_beyond_a_bound(resolver, quantity, bound):
    bounds = DivergenceBounds(max_task_error=math.inf)  # the tool may leave the circle first
    log = _run(resolver, duration=2.0, bounds=bounds)
    assert log.status == "diverged" and quantity in log.error
    k = log.failed_step
    assert log.t.size == k + 1 and log.failed_time == pytest.approx(k * 1e-3)
    assert np.isnan(log.ddq[k]).all()  # the command of the last sample was not applied
    # nothing beyond any bound in the log
    assert np.abs(log.dq).max() <= 50.0 and np.abs(log.q - Q0).max() <= 50.0
    if resolver.order == 2:  # a first-order log's q̈ is a difference quotient, not a command
        assert np.nanmax(np.abs(log.ddq), initial=0.0) <= 1e4
    assert log.n_steps == k
    with pytest.raises(DivergenceError, match=quantity) as info:
        _run(resolver, duration=2.0, bounds=bounds, record_failure=False)
    assert info.value.step == k


def test_displacement_divergence_happens_where_the_arithmetic_says():
    log = _run(_Velocity(value=45.0), duration=2.0, bounds=DivergenceBounds(max_task_error=math.inf))
    # q_k − q0 = 45·k·dt: the first state beyond 50 rad is k = 1112; the log stops one sample before
    assert log.failed_step == 1111 and "after this step" in log.error


def test_negative_gains_are_reported_diverged_not_completed():
    robot, task, traj = _setup(duration=5.0, radius=0.1)
    log = simulate(robot, task, traj, _NegativeGainCLIK(), Q0, constraints=[JointPositionLimits(*BOX)],
                   duration=5.0, bounds=DivergenceBounds(max_task_error=0.2))
    assert log.status == "diverged" and "max_task_error" in log.error
    assert log.error_norm.max() <= 0.2
    assert not redres.metrics.run_metrics(log)["satisfied"]


def test_custom_bounds_stop_earlier_and_are_validated():
    free = math.inf
    default = _run(_Feedback(gain=5.0), duration=1.0, bounds=DivergenceBounds(max_task_error=free))
    tight = _run(_Feedback(gain=5.0), duration=1.0, bounds=DivergenceBounds(max_velocity=0.5, max_task_error=free))
    assert default.status == "completed" and tight.status == "diverged"
    assert np.abs(tight.dq).max() <= 0.5 < np.abs(default.dq).max()
    off = DivergenceBounds(max_velocity=free, max_acceleration=free, max_displacement=free, max_task_error=free)
    assert _run(_Velocity(value=60.0), duration=0.1, bounds=off).status == "completed"
    for bad in ("50", True, None, -1.0, 0.0, float("nan")):
        with pytest.raises(InputError, match="max_velocity"):
            DivergenceBounds(max_velocity=bad)
    with pytest.raises(InputError, match="DivergenceBounds"):
        _run(_Velocity(), bounds={"max_velocity": 1.0})


def test_a_start_beyond_the_task_error_bound_is_refused_before_the_run():
    robot, task, _ = _setup()
    far = QuinticCircle(task.value(Q0) + np.array([1.5, 0.0, 0.0]), 0.05, duration=1.0)
    with pytest.raises(InputError, match="max_task_error"):
        simulate(robot, task, far, _Velocity(value=0.0), Q0)


def test_a_nan_command_is_divergence_naming_the_joint():
    class NanAt(_Velocity):
        order = 2

        def step(self, s):
            u = np.zeros(s.q.size)
            if s.t >= 0.05:
                u[2] = np.nan
            return Command(u)

    log = _run(NanAt(), duration=0.1)
    assert log.status == "diverged" and log.failed_step == 50
    assert "joint3" in log.error and "not finite" in log.error and np.isfinite(log.q).all()


# ---------------------------------------------------------------- non-finite terms
def test_a_threshold_turning_nan_mid_run_is_an_error_naming_the_row_and_term():
    cons = FunctionConstraint(lambda q, dq: dq[:1], -1.0, 1.0, size=1, name="moving",
                              tau=lambda t: [np.nan if t > 0.03 else 0.0], dtau=lambda t: [0.0])
    for method in ("ln", "vjwln", "hqp"):
        log = _run(make_resolver(method), duration=0.1, constraints=[cons])
        assert log.status == "failed", method
        assert "tau of moving" in log.error and "NonFiniteError" in log.error
        assert log.failed_step == 31 and log.t.size == 31 and np.isfinite(log.margins).all()
        assert not redres.metrics.run_metrics(log)["satisfied"]


def test_a_threshold_set_to_nan_after_construction_is_refused_before_the_run():
    cons = FunctionConstraint(lambda q, dq: q[:2], [-3.0, -3.0], [3.0, 3.0], size=2, name="pair")
    cons.upper = np.array([3.0, np.nan])
    with pytest.raises(NonFiniteError, match=r"upper threshold of pair\[1\] is NaN"):
        _run(make_resolver("ln"), constraints=[cons])


def test_a_nan_gradient_is_named():
    calls = [0]

    def gradient(q):
        calls[0] += 1
        G = np.zeros((1, 7))
        G[0, 1] = np.nan if calls[0] > 40 else 1.0
        return G

    cons = PositionConstraint(lambda q: q[1:2], -3.0, 3.0, size=1, gradient=gradient, name="q2-fn")
    log = _run(make_resolver("vjwln"), duration=0.1, constraints=[cons])
    assert log.status == "failed" and "constraint term" in log.error and "q2-fn" in log.error


def test_non_finite_task_and_trajectory_terms_are_named():
    robot, task, traj = _setup()

    class BadTask(Task):
        dim = 3

        def __init__(self, inner):
            super().__init__(inner.robot)
            self.inner, self.calls = inner, 0

        def evaluate(self):
            x, J, drift = self.inner.evaluate()
            self.calls += 1
            if self.calls > 20:
                J = J.copy()
                J[1, 4] = np.inf
            return x, J, drift

    log = simulate(robot, BadTask(task), traj, make_resolver("ln"), Q0, duration=0.05)
    assert log.status == "failed" and "task Jacobian J is inf at index (1, 4)" in log.error
    assert log.failed_step == 20

    class BadTrajectory(Trajectory):
        dim, duration = 3, 1.0

        def __call__(self, t):
            x, dx, ddx = traj(t)
            return x, dx, ddx * (np.nan if t > 0.01 else 1.0)

    log = simulate(robot, task, BadTrajectory(), make_resolver("ln"), Q0, duration=0.05)
    assert log.status == "failed" and "trajectory ddx_d is nan" in log.error


# ---------------------------------------------------------------- plugins that raise or return garbage
class _Raises(RedundancyResolver):
    name, order, description = "test-raises", 2, "test: raises a chosen exception at t = 0.02 s"

    def __init__(self, *, kind: str = "RuntimeError"):
        self.kind = kind

    def step(self, s):
        if s.t >= 0.02:
            exc = {"RuntimeError": RuntimeError("boom"), "KeyError": KeyError("gain"),
                   "ValueError": ValueError("bad value"), "LinAlgError": np.linalg.LinAlgError("Singular matrix"),
                   "ZeroDivisionError": ZeroDivisionError("division by zero"),
                   "SolverError": SolverError("the back-end found no solution")}[self.kind]
            raise exc  # the line the report must point at
        return Command(np.zeros(s.q.size))


class _Returns(RedundancyResolver):
    name, order, description = "test-returns", 2, "test: returns a chosen bad value"

    def __init__(self, *, kind: str = "list"):
        self.kind = kind

    def step(self, s):
        n = s.q.size
        return {"list": lambda: [0.0] * n, "short": lambda: Command(np.zeros(n - 1)),
                "int": lambda: Command(np.zeros(n, dtype=int)), "array": lambda: np.zeros(n),
                "listvalue": lambda: Command([0.0] * n),
                "diagnostics": lambda: Command(np.zeros(n), [("a", 1)]),
                "diag2d": lambda: Command(np.zeros(n), {"M": np.eye(2)})}[self.kind]()


@pytest.mark.parametrize("kind", ["RuntimeError", "KeyError", "ValueError", "LinAlgError", "ZeroDivisionError"])
def test_a_plugin_exception_is_a_redres_error_naming_the_resolver_and_the_line(kind):
    with pytest.raises(PluginError) as info:
        _run(_Raises(kind=kind), duration=0.05)
    text = str(info.value)
    assert "'test-raises'" in text and kind in text and "test_run_safety.py:" in text
    assert "step 20 (t = 0.020 s)" in text
    assert type(info.value.__cause__).__name__ == kind


@pytest.mark.parametrize("kind, message", [
    ("list", "returned a list, expected a redres.resolver.Command"),
    ("array", "returned a ndarray, expected"),
    ("short", r"shape \(6,\) and dtype float64, expected a float array of shape \(7,\)"),
    ("int", "dtype int"),
    ("listvalue", "command value that is a list"),
    ("diagnostics", "diagnostics of type list"),
    ("diag2d", "diagnostic 'M'"),
])
def test_a_bad_return_value_is_a_redres_error(kind, message):
    with pytest.raises(PluginError, match=message):
        _run(_Returns(kind=kind), duration=0.01)


def test_a_solver_error_is_still_a_recorded_failure():
    log = _run(_Raises(kind="SolverError"), duration=0.05)
    assert log.status == "failed" and log.failed_step == 20 and "no solution" in log.error
    with pytest.raises(SimulationError) as info:
        _run(_Raises(kind="SolverError"), duration=0.05, record_failure=False)
    assert isinstance(info.value.__cause__, SolverError)


def test_an_exception_in_reset_is_a_plugin_error():
    class BadReset(_Velocity):
        def reset(self, problem):
            raise AttributeError("no attribute 'weights'")

    with pytest.raises(PluginError, match="AttributeError in reset"):
        _run(BadReset())


def _study(methods):
    def build():
        robot, task, traj = _setup(duration=1.0)
        return ScenarioInstance(robot, task, traj, [JointPositionLimits(*BOX)], Q0.copy(), duration=0.2)

    return Study("safety", "run safety", Scenario("safety", "paper arm, small circle", build), tuple(methods))


def test_every_exception_of_a_method_is_a_row_and_the_study_goes_on():
    for cls in (_Raises, _Returns, _Feedback):
        register(cls)

    class Refuses(_Velocity):
        name = "test-refuses"

        def supports(self, constraint):
            return False

    register(Refuses)
    specs = [MethodSpec("ln", "ln")]
    specs += [MethodSpec(f"raise-{k}", "test-raises", {"kind": k})
              for k in ("RuntimeError", "KeyError", "ValueError", "LinAlgError", "SolverError")]
    specs += [MethodSpec("list", "test-returns", {"kind": "list"}),
              MethodSpec("diverges", "test-feedback", {"gain": 0.0, "push": 2e4}),
              MethodSpec("refuses", "test-refuses"), MethodSpec("vjwln", "vjwln")]
    table = run_study(_study(specs)).table.set_index("method")
    assert table.loc["ln", "status"] == "completed" and table.loc["vjwln", "status"] == "completed"
    for kind in ("RuntimeError", "KeyError", "ValueError", "LinAlgError"):
        row = table.loc[f"raise-{kind}"]
        assert row["status"] == "error" and kind in row["error"] and "test_run_safety.py:" in row["error"]
    assert table.loc["raise-SolverError", "status"] == "failed"
    assert table.loc["list", "status"] == "error" and "returned a list" in table.loc["list", "error"]
    assert table.loc["diverges", "status"] == "diverged" and not table.loc["diverges", "satisfied"]
    assert table.loc["refuses", "status"] == "unsupported"


def test_run_method_records_a_broken_scenario_builder_as_an_error():
    def build():
        raise KeyError("robot")

    log, status, message = run_method(build, MethodSpec("ln", "ln"))
    assert log is None and status == "error" and "KeyError" in message and "test_run_safety.py:" in message


# ---------------------------------------------------------------- times and step counts
@pytest.mark.parametrize("kwargs, message", [
    ({"dt": "1e-3"}, "dt must be a number of seconds, got '1e-3'"),
    ({"dt": None}, "dt must be a number of seconds, got None"),
    ({"dt": True}, "dt must be a number of seconds, got True"),
    ({"duration": "1"}, "duration must be a number of seconds"),
    ({"duration": False}, "duration must be a number of seconds"),
    ({"dt": -1e-3}, "dt must be a positive finite time"),
    ({"dt": np.inf}, "dt must be a positive finite time"),
    ({"dt": 0.5, "duration": 0.2}, "makes 0 steps; expected between 1 and max_steps"),
    ({"dt": 1e-12}, "makes 1000000000000 steps"),
    ({"duration": 1.0, "max_steps": 100}, "makes 1000 steps; expected between 1 and max_steps = 100"),
    ({"max_steps": 0}, "max_steps must be a positive integer"),
    ({"max_steps": True}, "max_steps must be a positive integer"),
    ({"max_steps": 1e3}, "max_steps must be a positive integer"),
])
def test_bad_times_and_step_counts_are_refused_before_the_run(kwargs, message):
    robot, task, traj = _setup()
    with pytest.raises(InputError, match=message):
        simulate(robot, task, traj, _Velocity(), Q0, **kwargs)


def test_numpy_numbers_are_accepted_as_times():
    log = _run(_Velocity(value=0.0), duration=np.float32(0.01), dt=np.float64(1e-3))
    assert log.status == "completed" and log.n_steps == 10


# ---------------------------------------------------------------- read-only inputs
@pytest.mark.parametrize("target", ["s.q", "s.dq", "s.x", "s.J", "s.Jdot_dq", "s.x_d", "s.dx_d", "s.ddx_d",
                                    "s.constraints.A", "s.constraints.c", "s.constraints.kc",
                                    "s.constraints.tau", "s.constraints.dtau", "s.constraints.v",
                                    "s.constraints.lower", "s.constraints.upper"])
def test_a_resolver_cannot_write_into_its_inputs(target):
    class Writer(_Velocity):
        order = 2

        def step(self, s):
            array = eval(target, {"s": s})
            array[...] = 0.0
            return Command(np.zeros(s.q.size))

    with pytest.raises(PluginError, match="read-only") as info:
        _run(Writer(), duration=0.01, constraints=[JointPositionLimits(*BOX)])
    assert "'test-velocity'" in str(info.value) and "ValueError" in str(info.value)


def test_the_constraint_set_still_evaluates_into_its_own_buffers():
    robot = redres.paper_arm()
    cs = ConstraintSet([JointPositionLimits(*BOX)]).bind(robot)
    robot.update(Q0, np.full(7, 0.1))
    cs.evaluate(Q0, np.full(7, 0.1), 0.0)
    np.testing.assert_array_equal(cs.c, np.full(7, 0.1))
    np.testing.assert_array_equal(cs.v, cs.c + cs.tau)
    assert cs.terms_finite() and cs.nonfinite_term() is None
    with pytest.raises(ValueError, match="read-only"):
        cs.A[0, 0] = 1.0


def test_unsupported_is_still_raised_by_reset():
    class Refuses(_Velocity):
        def supports(self, constraint):
            return False

    with pytest.raises(UnsupportedConstraintError):
        _run(Refuses(), constraints=[JointPositionLimits(*BOX)])
