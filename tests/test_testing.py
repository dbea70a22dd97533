"""The conformance check: every shipped resolver passes each named check, and
each check fails, with ResolverConformanceError, on a resolver built to break it."""

import numpy as np
import pytest

from redres.constraints import JointVelocityLimits
from redres.errors import ResolverConformanceError
from redres.resolver import Command, RedundancyResolver, available_resolvers, get_resolver_class
from redres.testing import (
    CHECKS,
    check_binding_constraints,
    check_commands,
    check_inputs_unchanged,
    check_parameters,
    check_resolver,
    check_supports_refusal,
    check_tracking,
    parametrize_with_checks,
    resolver_checks,
)
from redres.vjwln import VirtualJointWLNResolver
from redres_baselines.ln import LNResolver

SHIPPED = sorted(n for n in available_resolvers() if not n.startswith("test-"))


@parametrize_with_checks([get_resolver_class(name) for name in SHIPPED])
def test_every_shipped_resolver_passes_every_check(check):
    check()


def test_the_parametrization_covers_every_resolver_and_check():
    assert {"vjwln", "ln", "hqp", "pink", "sns", "gwln", "gpm", "dls"} <= set(SHIPPED)
    names = [name for name, _ in resolver_checks(VirtualJointWLNResolver)]
    assert names == [c.__name__ for c in CHECKS] and len(set(names)) == len(names) == 8


class _Renamed(VirtualJointWLNResolver):
    """Stores its parameter under another name: get_params would report the default."""

    name = "t-renamed"

    def __init__(self, *, speed: float = 1.0):
        super().__init__()
        self.velocity_scale = speed


class _StoresAnotherValue(VirtualJointWLNResolver):
    name = "t-another-value"

    def __init__(self, *, speed: float = 1.0):
        super().__init__()
        self.speed = 1.0  # ignores what it was given


@pytest.mark.parametrize("cls, params, match", [
    (_Renamed, None, "'speed' is not stored"),
    (_StoresAnotherValue, {"speed": 2.0}, r"get_params\(\)\['speed'\] is 1.0, but 2.0 was given"),
])
def test_a_parameter_stored_under_another_name_or_value_fails(cls, params, match):
    with pytest.raises(ResolverConformanceError, match=match):
        check_parameters(cls, params)
    with pytest.raises(ResolverConformanceError, match="check_parameters"):
        check_resolver(cls, params)


def _writer(field: str, write):
    class Writer(VirtualJointWLNResolver):
        name = f"t-writes-{field}"

        def step(self, s):
            cmd = super().step(s)
            write(s)
            return cmd

    return Writer


@pytest.mark.parametrize("field, write", [
    ("s.J", lambda s: s.J.__setitem__((0, 0), s.J[0, 0] + 1e-3)),
    ("s.q", lambda s: s.q.__setitem__(2, s.q[2] + 1e-6)),
    ("s.dq", lambda s: s.dq.__imul__(0.5)),
    ("s.x_d", lambda s: s.x_d.__setitem__(0, 0.0)),
    ("s.constraints.lower", lambda s: s.constraints.lower.__setitem__(0, -1e9)),
    ("s.constraints.A", lambda s: s.constraints.A.__setitem__((0, 0), 7.0)),
])
def test_a_resolver_writing_into_its_inputs_fails(field, write):
    cls = _writer(field, write)
    with pytest.raises(ResolverConformanceError, match="check_inputs_unchanged") as info:
        check_inputs_unchanged(cls)
    # either the comparison names the array, or the array was read-only and the write raised
    assert field in str(info.value) or isinstance(info.value.__cause__, ValueError)


class _IgnoresConstraints(LNResolver):
    name = "t-ignores"
    enforces_constraints = True  # a false promise


def test_ignoring_constraints_while_declaring_to_enforce_them_fails():
    with pytest.raises(ResolverConformanceError, match="exceeded a binding position box"):
        check_binding_constraints(_IgnoresConstraints)
    check_binding_constraints(LNResolver)  # declares no guarantee: nothing to check
    check_tracking(_IgnoresConstraints)  # it tracks well: only the binding check sees the defect


def test_the_binding_box_really_binds():
    """The box vjwln keeps is one its free motion would cross."""
    from redres.testing import Q0, _loose_box, _run, binding_box

    free = _run(VirtualJointWLNResolver(), _loose_box())
    j, box = binding_box(free)
    lo, hi = box.bounds
    assert np.any(free.q[:, j] > hi[0]) or np.any(free.q[:, j] < lo[0])
    assert lo[0] < Q0[j] < hi[0]
    kept = _run(VirtualJointWLNResolver(), [box])
    assert np.min(kept.margins) >= -1e-6 and np.max(kept.error_norm) < 0.02


class _RefusesNothing(VirtualJointWLNResolver):
    """Says it cannot express velocity limits, but its reset accepts them."""

    name = "t-no-refusal"

    def supports(self, constraint):
        return not isinstance(constraint, JointVelocityLimits)

    def reset(self, problem):
        self.problem = problem  # skips the base class's refusal


class _RefusesWrongly(_RefusesNothing):
    name = "t-refuses-wrongly"

    def reset(self, problem):
        if not all(self.supports(b) for b in problem.constraints.blocks):
            raise ValueError("nope")
        super().reset(problem)


def test_the_supports_refusal_path_is_run():
    with pytest.raises(ResolverConformanceError, match="declines JointVelocityLimits but reset"):
        check_supports_refusal(_RefusesNothing)
    with pytest.raises(ResolverConformanceError, match="instead of UnsupportedConstraintError") as info:
        check_supports_refusal(_RefusesWrongly)
    assert isinstance(info.value.__cause__, ValueError)


class _AcceptsEveryKind(VirtualJointWLNResolver):
    """Accepts any block, a kind it never heard of included: it would ignore it."""

    name = "t-accepts-all"

    def supports(self, constraint):
        return True


def test_a_kind_the_class_does_not_declare_must_be_declined():
    with pytest.raises(ResolverConformanceError, match="accepts _UndeclaredBox of kind 'conformance-probe'"):
        check_supports_refusal(_AcceptsEveryKind)
    check_supports_refusal(VirtualJointWLNResolver)  # declines it through the base supports()


class _Raises(VirtualJointWLNResolver):
    name = "t-raises"

    def step(self, s):
        if s.t > 0.05:
            raise KeyError("weights")
        return super().step(s)


class _Nan(VirtualJointWLNResolver):
    name = "t-nan"

    def step(self, s):
        cmd = super().step(s)
        return Command(cmd.value * np.nan, {}) if s.t > 0.05 else cmd


class _WrongShape(VirtualJointWLNResolver):
    name = "t-shape"

    def step(self, s):
        return Command(np.zeros(3), {})


@pytest.mark.parametrize("cls, match", [
    (_Raises, "raised"), (_Nan, "non-finite"), (_WrongShape, r"shape|\(7,\)"),
])
def test_a_failing_check_raises_the_conformance_error_with_the_cause_chained(cls, match):
    with pytest.raises(ResolverConformanceError, match=match) as info:
        check_commands(cls)
    assert "check_commands" in str(info.value)
    if cls is _Raises:
        cause = info.value.__cause__
        while cause is not None and not isinstance(cause, KeyError):
            cause = cause.__cause__
        assert isinstance(cause, KeyError)


def test_a_non_resolver_is_refused():
    with pytest.raises(ResolverConformanceError, match="not a RedundancyResolver subclass"):
        list(resolver_checks(object))


def test_the_binding_check_uses_the_declared_tolerance():
    """LN's overshoot of the box it is given: a tolerance just above passes, just below fails."""
    from redres.testing import _loose_box, _run, binding_box

    _, box = binding_box(_run(LNResolver(), _loose_box()))
    overshoot = -float(np.min(_run(LNResolver(), [box]).margins))
    assert overshoot > 1e-3
    generous = type("Generous", (_IgnoresConstraints,), {"constraint_tolerance": 1.1 * overshoot})
    strict = type("Strict", (_IgnoresConstraints,), {"constraint_tolerance": 0.9 * overshoot})
    check_binding_constraints(generous)
    with pytest.raises(ResolverConformanceError, match=f"declared constraint_tolerance: {0.9 * overshoot:g}"):
        check_binding_constraints(strict)
    assert RedundancyResolver.constraint_tolerance == 1e-6  # the documented default
