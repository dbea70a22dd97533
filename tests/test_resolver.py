import numpy as np
import pytest

from redres.errors import InputError, ResolverConformanceError, UnknownResolverError
from redres.resolver import (
    Command,
    RedundancyResolver,
    available_resolvers,
    get_resolver_class,
    make_resolver,
    register,
)
from redres.testing import check_resolver
from redres.vjwln import VirtualJointWLNResolver


def test_builtins_and_baselines_come_from_the_entry_point_group():
    from importlib import metadata

    names = {ep.name for ep in metadata.entry_points(group="redres.resolvers")}
    assert {"vjwln", "ln"} <= names
    assert {"vjwln", "ln"} <= set(available_resolvers())
    assert get_resolver_class("vjwln") is VirtualJointWLNResolver
    assert get_resolver_class("ln").__module__ == "redres_baselines.ln"


def test_unknown_resolver_lists_the_valid_names():
    with pytest.raises(UnknownResolverError, match=r"'snss' is not a known resolver \(available: \[.*'vjwln'"):
        make_resolver("snss")


def test_unknown_parameter_lists_the_accepted_ones():
    with pytest.raises(InputError, match=r"no parameter\(s\) \['gain'\].*'alpha'"):
        make_resolver("vjwln", gain=3)


def test_get_params_records_every_setting():
    params = make_resolver("vjwln", alpha=0.2).get_params()
    assert params["alpha"] == 0.2 and params["kp"] == 15.0 and params["inverse"] == "auto"


class _Damped(RedundancyResolver):
    """A tiny third-party style resolver: first order, damped pseudoinverse."""

    name = "test-damped"
    order = 1
    description = "test: first-order damped pseudoinverse"
    enforces_constraints = False  # it ignores them: the binding check would (rightly) fail

    def __init__(self, *, gain: float = 5.0):
        self.gain = gain

    def step(self, s):
        J = s.J
        ref = s.dx_d + self.gain * (s.x_d - s.x)
        return Command(J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(3), ref), {"gain": self.gain})


def test_a_plugin_registered_at_run_time_is_found_and_conforms():
    register(_Damped)
    assert "test-damped" in available_resolvers()
    assert isinstance(make_resolver("test-damped", gain=2.0), _Damped)
    check_resolver(_Damped, {"gain": 2.0})


def test_the_conformance_check_names_what_is_wrong():
    class Positional(_Damped):
        def __init__(self, gain=1.0):  # not keyword-only
            self.gain = gain

    with pytest.raises(ResolverConformanceError, match="keyword-only"):
        check_resolver(Positional)

    class Stateful(_Damped):
        calls = 0

        def step(self, s):
            Stateful.calls += 1
            cmd = super().step(s)
            return Command(cmd.value * (1 + 1e-3 * Stateful.calls), {})

    with pytest.raises(ResolverConformanceError, match="reset"):
        check_resolver(Stateful)

    class NoOrder(_Damped):
        order = 3

    with pytest.raises(ResolverConformanceError, match="order"):
        check_resolver(NoOrder)


def test_registering_a_non_resolver_is_refused():
    with pytest.raises(InputError, match="RedundancyResolver subclasses"):
        register(object)

