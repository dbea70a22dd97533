"""The one closed loop (redres.loop.run_loop): observers, the simulator and the benchmark on it."""

import numpy as np
import pytest

import redres
from redres.constraints import ConstraintSet, JointPositionLimits, JointVelocityLimits
from redres.errors import SimulationError, SolverError
from redres.loop import LoopObserver, run_loop
from redres.resolver import Command, RedundancyResolver, make_resolver
from redres.simulate import simulate
from redres.tasks import FramePositionTask
from redres.trajectories import QuinticCircle

Q0 = np.array([-0.3, -0.6, 0.4, 1.2, -0.2, 0.8, 0.1])


def _parts(duration=0.5):
    robot = redres.paper_arm("right")
    task = FramePositionTask(robot, "tool")
    traj = QuinticCircle.through(task.value(Q0), 0.04, duration=duration, axes=((0, 1, 0), (0, 0, 1)))
    cs = ConstraintSet([JointPositionLimits(np.full(7, -2.9), np.full(7, 2.9)),
                        JointVelocityLimits(np.full(7, -1.5), np.full(7, 1.5))]).bind(robot)
    return robot, task, traj, cs


class _Record(LoopObserver):
    def __init__(self):
        self.events, self.q = [], []

    def on_start(self, problem, steps):
        self.events.append(("start", steps))

    def on_sample(self, k, s):
        self.events.append(("sample", k))
        self.q.append(s.q.copy())

    def on_step(self, k, command, wall):
        assert wall >= 0.0 and command.value.shape == (7,)
        self.events.append(("step", k))

    def on_end(self, k, error):
        self.events.append(("end", k, error))


class _OnlySteps(LoopObserver):
    """Overrides one hook; the loop must never call the others."""

    def __init__(self):
        self.count = 0

    def on_step(self, k, command, wall):
        self.count += 1


def test_observers_see_every_sample_and_step_in_order():
    robot, task, traj, cs = _parts()
    rec, steps_only = _Record(), _OnlySteps()
    run_loop(robot, task, traj, make_resolver("vjwln"), cs, Q0, np.zeros(7), 1e-3, 5, observers=(rec, steps_only))
    expected = [("start", 5)]
    for k in range(5):
        expected += [("sample", k), ("step", k)]
    expected += [("sample", 5), ("end", 5, None)]
    assert rec.events == expected and steps_only.count == 5


def test_a_hook_left_as_the_base_no_op_is_not_called(monkeypatch):
    calls = []
    monkeypatch.setattr(LoopObserver, "on_sample", lambda self, k, s: calls.append(k))
    robot, task, traj, cs = _parts()
    run_loop(robot, task, traj, make_resolver("ln"), cs, Q0, np.zeros(7), 1e-3, 3, observers=(_OnlySteps(),))
    # the patched base method is still the base: a subclass that does not override it is skipped
    assert calls == []


def test_on_end_runs_with_the_error_when_the_resolver_fails():
    class FailsAt2(RedundancyResolver):
        name, order, description = "test-fails-at-2", 2, "test"

        def __init__(self):
            pass

        def step(self, s):
            if s.t > 1.5e-3:
                raise SolverError("gave up")
            return Command(np.zeros(7))

    robot, task, traj, cs = _parts()
    rec = _Record()
    with pytest.raises(SimulationError, match="step 2") as info:
        run_loop(robot, task, traj, FailsAt2(), cs, Q0, np.zeros(7), 1e-3, 10, observers=(rec,))
    assert rec.events[-1] == ("end", 2, info.value) and isinstance(info.value.__cause__, SolverError)


def test_simulate_is_the_loop_plus_its_log():
    robot, task, traj, cs = _parts()
    log = simulate(robot, task, traj, make_resolver("vjwln"), Q0, constraints=cs, duration=0.3)
    rec = _Record()
    run_loop(robot, task, traj, make_resolver("vjwln"), cs, Q0, np.zeros(7), 1e-3, 300, observers=(rec,))
    np.testing.assert_array_equal(np.array(rec.q), log.q)  # bit for bit
    # extra observers of simulate see the same run
    extra = _Record()
    again = simulate(robot, task, traj, make_resolver("vjwln"), Q0, constraints=cs, duration=0.3,
                     observers=(extra,))
    np.testing.assert_array_equal(np.array(extra.q), again.q)


def test_euler_and_zoh_differ_by_the_half_dt2_term():
    robot, task, traj, cs = _parts()

    class Const(RedundancyResolver):
        name, order, description = "test-const", 2, "test"

        def __init__(self):
            pass

        def step(self, s):
            return Command(np.full(7, 0.2))

    zoh = simulate(robot, task, traj, Const(), Q0, duration=0.1)
    euler = simulate(robot, task, traj, Const(), Q0, duration=0.1, integrator="euler")
    t = np.broadcast_to(zoh.t[:, None], zoh.q.shape)
    np.testing.assert_allclose(zoh.q - Q0, 0.1 * t**2, atol=1e-13)           # ½ a t²
    np.testing.assert_allclose(euler.q - Q0, 0.1 * t * (t - 1e-3), atol=1e-13)  # Σ dt² a k


def test_the_benchmark_times_the_same_loop(monkeypatch):
    """Both benchmark loops (timing, profile by parts) are runs of redres.loop.run_loop."""
    import redres_studies.bench.profile as profile
    import redres_studies.bench.timing as timing
    from redres_studies.bench import SCENARIOS, BenchSettings, time_resolver

    seen = []

    def spy(*args, **kwargs):
        seen.append([type(o).__name__ for o in kwargs.get("observers", ())])
        return run_loop(*args, **kwargs)

    monkeypatch.setattr(timing, "run_loop", spy)
    monkeypatch.setattr(profile, "run_loop", spy)
    settings = BenchSettings(warmup=5, blocks=3, block_steps=4, study_cost=False, profile_steps=20)
    row = time_resolver("ln", SCENARIOS["table3"], settings)
    assert row["status"] == "completed" and seen == [["BlockTimer"]]
    assert np.isfinite(row["loop_us_median"]) and row["loop_us_min"] <= row["loop_us_median"]
    from redres_studies import paper

    parts, inputs, _ = profile.loop_parts(paper.case_one(True), "ln", 20)
    assert seen[-1] == ["_PartRecorder"] and len(inputs) == 20
    assert set(parts) == set(profile.PART_NAMES) and all(v > 0 for v in parts.values())
    # the recorded inputs are frozen copies: read-only and distinct per step
    assert not inputs[3].J.flags.writeable and not np.array_equal(inputs[3].x, inputs[15].x)


def test_bench_rows_take_their_status_from_the_exception_type(monkeypatch, tmp_path):
    from importlib import metadata

    from redres import resolver as registry
    from redres_studies.bench import SCENARIOS, BenchSettings, run_bench, time_resolver

    class Diverges(RedundancyResolver):
        name, order, description = "test-bench-diverges", 2, "test: q̈ beyond the bound"

        def __init__(self):
            pass

        def step(self, s):
            return Command(np.full(7, 2e4))

    registry.register(Diverges)
    settings = BenchSettings(warmup=2, blocks=2, block_steps=2, study_cost=False, profile_steps=10)
    row = time_resolver("test-bench-diverges", SCENARIOS["table3"], settings)
    assert row["status"] == "diverged" and "max_acceleration" in row["message"]
    # a plugin whose module cannot be imported is unavailable, whatever its message says
    broken = metadata.EntryPoint("test-broken", "no_such_module_anywhere:Resolver", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "_entry_points", {**registry._discover(), "test-broken": broken})
    result = run_bench(tmp_path, quick=True, scenarios=["table3"], methods=["ln", "test-broken"], profile=False,
                       progress=lambda msg: None)
    table = result["table"].set_index("method")
    assert table.loc["test-broken", "status"] == "unavailable"
    assert "ResolverUnavailableError" in table.loc["test-broken", "message"]
    assert table.loc["ln", "status"] == "completed"
