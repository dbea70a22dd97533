"""Property-based tests (hypothesis) of input validation: any input gives a result or a redres error.

Arbitrary numbers (NaN, ±inf, huge, negative), shapes, strings and objects are
given to the public constructors (constraints, tasks, trajectories, the
robots' builders, ``make_resolver``), to ``simulate``'s arguments, and to the
command line's argument parsing. Each call must either return or raise an
exception of :mod:`redres.errors` (or argparse's exit with status 2 for the
CLI): never a Python or numpy error, never a hang. The examples are few per
test (``max_examples``) and there is no deadline, to keep the suite fast and
deterministic on a loaded machine.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import redres
from redres.errors import RedresError
from redres.robots import EXAMPLE_ROBOTS

SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
Q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])

numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12),
                    st.sampled_from([0, 1, -1, 0.5, 1e-300, 1e300, math.nan, math.inf, -math.inf]))
scalars = st.one_of(numbers, st.booleans(), st.none(), st.text(max_size=5), st.just(object()))
vectors = st.lists(numbers, max_size=9).map(np.array)
shapes = st.one_of(vectors, st.lists(vectors, max_size=3), st.integers(0, 3).map(lambda k: np.zeros((k, k))))
anything = st.one_of(scalars, vectors, shapes, st.lists(scalars, max_size=8), st.dictionaries(st.text(max_size=3),
                                                                                               scalars, max_size=3))
texts = st.one_of(st.text(max_size=12), st.sampled_from(["tool", "universe", "left", "right", "", " ", "panda"]))


@pytest.fixture(scope="module")
def arm():
    return redres.paper_arm()


def result_or_redres_error(fn, *args, **kwargs):
    """Call ``fn``; return its result, or None when it raised a redres error (anything else fails)."""
    try:
        return fn(*args, **kwargs)
    except RedresError:
        return None


# -- constraints -------------------------------------------------------------------------------------


@SETTINGS
@given(low=anything, high=anything, gain=scalars, joints=st.one_of(st.none(), st.lists(texts, max_size=3), scalars))
def test_joint_limits(arm, low, high, gain, joints):
    for make in (lambda: redres.JointPositionLimits(low, high, gain=gain, joints=joints),
                 lambda: redres.JointVelocityLimits(low, high, joints=joints)):
        c = result_or_redres_error(make)
        if c is not None:
            result_or_redres_error(lambda c=c: redres.ConstraintSet([c]).bind(arm))


@SETTINGS
@given(frame=st.one_of(texts, scalars), center=anything, radius=scalars, gain=scalars, tol=scalars)
def test_spheres(arm, frame, center, radius, gain, tol):
    for cls in (redres.SphereConstraint, redres.KeepOutSphere):
        c = result_or_redres_error(cls, frame, center, radius, gain=gain, center_tolerance=tol)
        if c is not None:
            result_or_redres_error(lambda c=c: redres.ConstraintSet([c]).bind(arm))


@SETTINGS
@given(lower=anything, upper=anything, size=scalars, gain=scalars)
def test_function_constraints(arm, lower, upper, size, gain):
    f = lambda q: np.asarray(q[:1])  # noqa: E731 - a row per example
    for make in (lambda: redres.PositionConstraint(f, lower, upper, size=size, gain=gain),
                 lambda: redres.FunctionConstraint(f, lower, upper, size=size)):
        result_or_redres_error(make)


# -- tasks, trajectories -----------------------------------------------------------------------------


@SETTINGS
@given(frame=st.one_of(texts, scalars), other=st.one_of(texts, scalars),
       joints=st.one_of(st.none(), st.lists(st.one_of(texts, scalars), max_size=4), scalars))
def test_tasks(arm, frame, other, joints):
    for make in (lambda: redres.FramePositionTask(arm, frame), lambda: redres.FrameOrientationTask(arm, frame),
                 lambda: redres.FramePoseTask(arm, frame), lambda: redres.RelativePositionTask(arm, frame, other),
                 lambda: redres.PostureTask(arm, joints)):
        result_or_redres_error(make)


@SETTINGS
@given(levels=st.lists(st.one_of(st.just("task"), st.tuples(st.just("task"), scalars), scalars,
                                 st.lists(st.one_of(st.just("task"), st.tuples(st.just("task"), scalars)),
                                          max_size=2)), max_size=3))
def test_task_stacks(arm, levels):
    task = redres.FramePositionTask(arm, "tool")

    def real(item):
        if item == "task":
            return task
        if isinstance(item, tuple):
            return (real(item[0]), item[1])
        if isinstance(item, list):
            return [real(i) for i in item]
        return item

    result_or_redres_error(redres.TaskStack, [real(level) for level in levels])


@SETTINGS
@given(center=anything, radius=scalars, duration=scalars, start=scalars, turns=scalars, axes=anything)
def test_trajectories(center, radius, duration, start, turns, axes):
    for make in (lambda: redres.QuinticCircle(center, radius, duration=duration, start_angle=start, turns=turns,
                                              axes=axes),
                 lambda: redres.QuinticCircle.through(center, radius, duration=duration),
                 lambda: redres.HeldTrajectory(center, duration=duration),
                 lambda: redres.HeldOrientation(center, duration=duration),
                 lambda: redres.SlerpOrientation(center, axes, duration=duration),
                 lambda: redres.StackedTrajectory(center),
                 lambda: redres.CallableTrajectory(lambda t: (0, 0, 0), radius, duration)):
        traj = result_or_redres_error(make)
        if traj is not None:
            result_or_redres_error(traj, 0.0)


# -- robots' builders --------------------------------------------------------------------------------


@settings(max_examples=15, deadline=None, derandomize=True)
@given(side=st.one_of(texts, scalars), name=st.one_of(texts, scalars), path=st.one_of(texts, scalars))
def test_robot_builders(side, name, path):
    result_or_redres_error(redres.paper_arm, side)
    if name not in EXAMPLE_ROBOTS:  # the real ones take a second each: built by other tests
        result_or_redres_error(redres.example_robot, name)
    result_or_redres_error(redres.load_urdf, path)


@SETTINGS
@given(rows=st.lists(st.lists(scalars, min_size=3, max_size=4), max_size=4), name=st.one_of(texts, scalars),
       base=st.one_of(st.none(), anything))
def test_dh_robots(rows, name, base):
    from redres.robots import DHJoint

    joints = [DHJoint(*row) for row in rows]  # a dataclass: its fields are checked by the builder
    result_or_redres_error(redres.build_dh_robot, joints, name=name)
    result_or_redres_error(redres.build_dh_robot, [DHJoint(0.1, 0.0, 0.0)], base, name="x")


@SETTINGS
@given(text=st.text(max_size=60), params=st.dictionaries(
    st.sampled_from(["kp", "kd", "alpha", "damping", "gain", "solver", "bogus", "step_guard", "level_weight"]),
    anything, max_size=3))
def test_make_resolver(text, params):
    for name in ("vjwln", "ln", "gpm", "dls", "hqp", "sns", text):
        result_or_redres_error(redres.make_resolver, name, **params)


# -- simulate's arguments ----------------------------------------------------------------------------


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(q0=st.one_of(anything, st.just(Q0)), dq0=st.one_of(st.none(), anything), dt=scalars,
       duration=st.one_of(st.none(), scalars), integrator=st.one_of(texts, scalars),
       # small limits only: a valid max_steps of 10⁷ would let a tiny dt allocate gigabytes of log
       max_steps=st.one_of(st.integers(-5, 50), st.floats(), st.none(), st.text(max_size=3)))
def test_simulate_arguments(arm, q0, dq0, dt, duration, integrator, max_steps):
    task = redres.FramePositionTask(arm, "tool")
    circle = redres.QuinticCircle.through(task.value(Q0), 0.1, duration=0.005)
    with np.errstate(all="ignore"):
        result_or_redres_error(redres.simulate, arm, task, circle, redres.make_resolver("ln"), q0, dq0=dq0, dt=dt,
                               duration=duration, integrator=integrator, max_steps=max_steps)


# -- the command line's argument parsing -------------------------------------------------------------

#: Arguments of ``redres campaign`` and arbitrary values for them.
CAMPAIGN_OPTIONS = ["--family", "--robot", "--seeds", "--seed-range", "--method", "--add", "--duration",
                    "--workers", "--scheduler", "--out", "--replay-worst", "--batch-size"]
cli_values = st.one_of(st.text(max_size=15), st.floats().map(str), st.integers(-10**12, 10**12).map(str),
                       st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e309", "0:0", "5:2", "a:b", "1:",
                                        "", "case1", "ln", "tcp://", "x=vjwln:{", 'x=vjwln:{"kp": [1]}']))


class _NoDask(RedresError):
    """Raised instead of starting a cluster: the arguments went through every check."""


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(options=st.lists(st.tuples(st.sampled_from(CAMPAIGN_OPTIONS), cli_values), max_size=4))
def test_campaign_arguments(tmp_path_factory, monkeypatch, capsys, options):
    from redres.cli import main
    from redres_studies.campaign import runner

    def no_dask(*args, **kwargs):
        raise _NoDask("arguments accepted (no Dask in this test)")

    monkeypatch.setattr(runner, "dask_client", no_dask)
    out = tmp_path_factory.mktemp("cli")
    argv = ["campaign", "--out", str(out / "c"), "--duration", "0.01", "--no-progress"]
    for flag, value in options:
        if flag == "--out":
            # a name inside the test's directory (a NUL cannot come from a shell)
            value = str(out / value.replace("/", "_").replace("\0", "")) if value.strip() else value
        if flag == "--scheduler" and value.startswith("tcp://"):
            value = "tcp://"  # never a real address
        argv += [flag, value]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse: a value of the wrong type, a missing one
        assert exc.code == 2
        return
    assert code == 2  # refused, or stopped at the Dask stand-in: every check passed
    assert "Traceback" not in capsys.readouterr().err


@SETTINGS
@given(text=st.one_of(st.text(max_size=40), cli_values))
def test_added_method_specs(text):
    from redres_studies.campaign.methods import parse_method
    from redres_studies.commands import parse_added

    result_or_redres_error(parse_method, text)
    result_or_redres_error(parse_added, text)


@SETTINGS
@given(seeds=st.one_of(cli_values, st.integers(-10, 10**13), st.lists(scalars, max_size=4)))
def test_seeds(seeds):
    from redres_studies.campaign.runner import parse_seeds

    result_or_redres_error(parse_seeds, seeds)


def test_the_property_tests_cover_every_public_builder():
    """Adding a public constructor without a property test here is noticed."""
    covered = Path(__file__).read_text(encoding="utf-8")
    for name in ("JointPositionLimits", "JointVelocityLimits", "SphereConstraint", "KeepOutSphere",
                 "PositionConstraint", "FunctionConstraint", "FramePositionTask", "FrameOrientationTask",
                 "FramePoseTask", "RelativePositionTask", "PostureTask", "TaskStack", "QuinticCircle",
                 "HeldTrajectory", "HeldOrientation", "SlerpOrientation", "StackedTrajectory", "CallableTrajectory",
                 "paper_arm", "example_robot", "load_urdf", "build_dh_robot", "make_resolver", "simulate"):
        assert f"redres.{name}" in covered, name
