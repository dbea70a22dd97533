"""Tunable parameters (redres.tunables): declared by every built-in, each a constructor parameter."""

import inspect

import pytest

from redres.errors import InputError
from redres.resolver import RedundancyResolver, available_resolvers, get_resolver_class, make_resolver
from redres.tunables import Tunable, check_tunables, check_values, tunables_of

BUILTINS = ("vjwln", "vjwln-robust", "ln", "dls", "gpm", "sns", "gwln", "hqp", "pink")


@pytest.mark.parametrize("name", BUILTINS)
def test_every_builtin_declares_tunables_that_are_constructor_parameters(name):
    cls = get_resolver_class(name)
    declared = tunables_of(cls)
    assert declared, f"{name} declares no tunable"
    params = inspect.signature(cls.__init__).parameters
    for tunable in declared.values():
        assert tunable.name in params and params[tunable.name].kind == inspect.Parameter.KEYWORD_ONLY


@pytest.mark.parametrize("name", BUILTINS)
def test_every_builtin_accepts_the_ends_of_its_ranges(name):
    """The constructor takes each tunable at both ends of its declared range."""
    for tunable in tunables_of(get_resolver_class(name)).values():
        for value in (tunable.low, tunable.high):
            make_resolver(name, **{tunable.name: value})


def test_every_registered_resolver_declares_valid_tunables():
    for name in available_resolvers():
        check_tunables(get_resolver_class(name))


def test_a_tunable_that_is_no_constructor_parameter_is_refused():
    class Bad(RedundancyResolver):
        name = "bad-tunables"
        tunables = (Tunable("gain", 0.1, 1.0),)

        def __init__(self, *, kp=1.0):
            self.kp = kp

        def step(self, s):  # pragma: no cover - never run
            raise AssertionError

    with pytest.raises(InputError, match=r"\['gain'\].*not constructor parameters"):
        check_tunables(Bad)


@pytest.mark.parametrize("kwargs, match", [
    ({"name": "kp", "low": 1.0, "high": 1.0}, "low < high"),
    ({"name": "kp", "low": 0.0, "high": 1.0, "scale": "log"}, "log scale needs low > 0"),
    ({"name": "kp", "low": 0.0, "high": 1.0, "scale": "cubic"}, "scale must be one of"),
    ({"name": "kp", "low": 0.0, "high": 1.5, "type": "int"}, "integer bounds"),
    ({"name": "kp", "low": 0.0, "high": float("inf")}, "finite"),
    ({"name": "not a name", "low": 0.0, "high": 1.0}, "parameter name"),
])
def test_a_bad_tunable_is_refused(kwargs, match):
    with pytest.raises(InputError, match=match):
        Tunable(**kwargs)


def test_values_are_checked_against_the_declared_ranges():
    cls = get_resolver_class("sns")
    assert check_values(cls, {"kp": 20.0, "null_damping": 0}, "here") == {"kp": 20.0, "null_damping": 0}
    with pytest.raises(InputError, match=r"here: kp = 1000.0 is outside its declared range \[1.0, 100.0\]"):
        check_values(cls, {"kp": 1000.0}, "here")
    with pytest.raises(InputError, match=r"\['rank_tol'\] are not tunables"):
        check_values(cls, {"rank_tol": 1e-9}, "here")
    with pytest.raises(InputError, match="not a finite float"):
        check_values(cls, {"kp": "15"}, "here")
    with pytest.raises(InputError, match="not a finite int"):
        Tunable("n", 1, 5, type="int").check(2.5, "here")
