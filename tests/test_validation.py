"""The shared argument checks, and that every resolver and constraint uses them."""

import inspect

import numpy as np
import pytest

import redres
from redres.constraints import (
    ConstraintSet,
    FunctionConstraint,
    JointPositionLimits,
    JointVelocityLimits,
    PositionConstraint,
    SphereConstraint,
)
from redres.errors import InputError, NonFiniteError, ShapeError
from redres.resolver import get_resolver_class, make_resolver
from redres.validation import as_vector, choice, gain_vector, positive_integer, positive_number, real_number

BAD_NUMBERS = ["1", "0.1", None, True, False, np.bool_(True), float("nan"), [1.0], {"x": 1}, b"1"]


@pytest.mark.parametrize("value", BAD_NUMBERS + [float("inf"), -float("inf")])
def test_positive_number_refuses_what_is_not_a_finite_number(value):
    with pytest.raises(InputError, match="my: alpha must be a positive finite number, got"):
        positive_number(value, "my: alpha")


@pytest.mark.parametrize("value, kwargs, expected", [
    (3, {}, 3.0), (0.25, {}, 0.25), (np.float32(0.5), {}, 0.5), (np.int64(7), {}, 7.0),
    (0, {"allow_zero": True}, 0.0), (float("inf"), {"allow_inf": True}, float("inf")),
])
def test_positive_number_accepts_numbers(value, kwargs, expected):
    out = positive_number(value, "x", **kwargs)
    assert out == expected and type(out) is float


@pytest.mark.parametrize("value, kwargs", [(0, {}), (-1e-300, {"allow_zero": True}), (-2, {}),
                                           (0.0, {"allow_inf": True})])
def test_positive_number_range(value, kwargs):
    with pytest.raises(InputError, match=repr(value).replace("(", r"\(").replace(")", r"\)")):
        positive_number(value, "x", **kwargs)


def test_real_number_and_integers_and_choices():
    assert real_number(-3, "t") == -3.0
    with pytest.raises(InputError, match="'a' \\(str\\)"):
        real_number("a", "t")
    assert positive_integer(np.int32(4), "size") == 4
    for bad in (0, -1, 2.0, "2", True, None):
        with pytest.raises(InputError, match="size must be an integer >= 1"):
            positive_integer(bad, "size")
    assert choice("b", ("a", "b"), "mode") == "b"
    with pytest.raises(InputError, match=r"mode must be one of \['a', 'b'\], got 'B'"):
        choice("B", ("a", "b"), "mode")
    with pytest.raises(InputError, match="got None"):
        choice(None, ("a", "b"), "mode")


@pytest.mark.parametrize("value", [-15, -15.0, 0, [1.0, -1.0, 1.0], [1.0, 0.0, 2.0], "15", None, True,
                                   float("nan"), [1.0, float("inf"), 1.0], ["1", "2", "3"]])
def test_gain_vector_refuses_non_positive_or_non_numeric(value):
    with pytest.raises(InputError, match="kp"):
        gain_vector(value, 3, "kp")


def test_gain_vector_shapes():
    np.testing.assert_array_equal(gain_vector(15, 3, "kp"), [15.0, 15.0, 15.0])
    np.testing.assert_array_equal(gain_vector([1, 2, 3], 3, "kp"), [1.0, 2.0, 3.0])
    with pytest.raises(ShapeError, match=r"kp must have shape \(3,\), got shape \(2,\)"):
        gain_vector([1.0, 2.0], 3, "kp")


@pytest.mark.parametrize("value", [["1", "2"], [True, False], [1.0, None], "12", None, np.array(["a"])])
def test_as_vector_refuses_strings_bools_and_none(value):
    with pytest.raises(ShapeError, match="numeric vector"):
        as_vector(value, 2, "q0")


def test_as_vector_nan_is_named():
    with pytest.raises(NonFiniteError, match="q0 must be finite, got nan at index 1"):
        as_vector([0.0, np.nan], 2, "q0")
    np.testing.assert_array_equal(as_vector([1, np.inf], 2, "lim", allow_inf=True), [1.0, np.inf])


# ---------------------------------------------------------------- every resolver

def _numeric_params(name):
    """(resolver, parameter) pairs whose default is a real number (not a bool)."""
    cls = get_resolver_class(name)
    out = []
    for pname, p in inspect.signature(cls.__init__).parameters.items():
        d = p.default
        if isinstance(d, (int, float)) and not isinstance(d, bool):
            out.append((name, pname))
    return out


BUILT_IN = ["ln", "dls", "gpm", "gwln", "hqp", "sns", "vjwln", "pink"]
NUMERIC = [pair for name in BUILT_IN for pair in _numeric_params(name)]


def test_every_built_in_has_numeric_parameters_under_test():
    assert {name for name, _ in NUMERIC} == set(BUILT_IN)
    assert len(NUMERIC) >= 35


@pytest.mark.parametrize("name, pname", NUMERIC)
@pytest.mark.parametrize("bad", ["1", None, True, float("nan")])
def test_resolvers_refuse_non_numbers_at_construction(name, pname, bad):
    with pytest.raises(InputError, match=pname):
        make_resolver(name, **{pname: bad})


@pytest.mark.parametrize("name", [n for n in BUILT_IN if "kp" in inspect.signature(get_resolver_class(n)).parameters])
@pytest.mark.parametrize("bad", [-15.0, 0.0, [15.0, -15.0, 15.0]])
def test_negative_gains_are_refused(name, bad):
    with pytest.raises(InputError, match="kp"):
        make_resolver(name, kp=bad)


@pytest.mark.parametrize("name, pname, bad", [
    ("vjwln", "inverse", 1), ("hqp", "priority", None), ("hqp", "solver", "nope"), ("pink", "solver", 3),
    ("gwln", "velocity_limits", "clip"), ("pink", "feedforward", "yes"), ("pink", "asymmetric_velocity", None),
])
def test_resolvers_refuse_bad_choices(name, pname, bad):
    with pytest.raises(LookupError if pname == "solver" else InputError):
        make_resolver(name, **{pname: bad})


# ---------------------------------------------------------------- every constraint

@pytest.mark.parametrize("build", [
    lambda: JointPositionLimits(-1.0, 1.0, gain="1"),
    lambda: JointPositionLimits(-1.0, 1.0, gain=None),
    lambda: JointPositionLimits(-1.0, 1.0, gain=True),
    lambda: JointPositionLimits(-1.0, 1.0, gain=-2.0),
    lambda: JointPositionLimits("-1", 1.0),
    lambda: JointPositionLimits([-1.0, "x"], [1.0, 1.0]),
    lambda: JointPositionLimits(-1.0, 1.0, joints="joint1"),
    lambda: JointPositionLimits(-1.0, 1.0, joints=[0, 1.5]),
    lambda: JointPositionLimits(-1.0, 1.0, joints=[True]),
    lambda: JointVelocityLimits(None, "1"),
    lambda: JointVelocityLimits(-1.0, 1.0, name=3),
    lambda: SphereConstraint("tool", [0, 0, 0], "0.2"),
    lambda: SphereConstraint("tool", [0, 0, 0], None),
    lambda: SphereConstraint("tool", [0, 0, 0], 0.2, gain=float("nan")),
    lambda: SphereConstraint("tool", None, 0.2),
    lambda: SphereConstraint("tool", [0, 0, np.nan], 0.2),
    lambda: SphereConstraint(7, [0, 0, 0], 0.2),
    lambda: SphereConstraint("tool", [0, 0, 0], 0.2, center_tolerance="0.01"),
    lambda: PositionConstraint(lambda q: q[:1], -1, 1, size="1"),
    lambda: PositionConstraint(lambda q: q[:1], -1, 1, size=1.0),
    lambda: PositionConstraint(lambda q: q[:1], -1, 1, size=1, gain="2"),
    lambda: PositionConstraint("f", -1, 1, size=1),
    lambda: PositionConstraint(lambda q: q[:1], -1, 1, size=1, gradient=3),
    lambda: FunctionConstraint(lambda q, dq: dq[:1], -1, 1, size=None),
    lambda: FunctionConstraint(lambda q, dq: dq[:1], "a", 1, size=1),
    lambda: FunctionConstraint(None, -1, 1, size=1),
    lambda: FunctionConstraint(lambda q, dq: dq[:1], -1, 1, size=1, tau="sin"),
])
def test_constraint_constructors_refuse_bad_types(build):
    with pytest.raises(InputError):
        build()


@pytest.mark.parametrize("given", [JointPositionLimits(-1.0, 1.0), SphereConstraint("tool", [0, 0, 0], 0.2),
                                   "position", 3, {"a": 1}])
def test_constraint_set_wants_a_list(given):
    with pytest.raises(InputError, match="list of Constraint objects"):
        ConstraintSet(given)


def test_simulate_with_a_single_constraint_object_is_a_clear_error():
    robot = redres.paper_arm()
    task = redres.FramePositionTask(robot, "tool")
    q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])
    circle = redres.QuinticCircle.through(task.value(q0), 0.05, duration=0.01)
    with pytest.raises(InputError, match="single constraint 'position'.*wrap it in a list"):
        redres.simulate(robot, task, circle, make_resolver("ln"), q0,
                        constraints=JointPositionLimits(-3.0, 3.0))
