"""User constraints from callables.

:class:`PositionConstraint` takes f(q) through Proposition 1 and
:class:`FunctionConstraint` the general form (34).

Derivatives the user does not give are central differences
(:mod:`redres.constraints.fd`; on a robot with continuous joints, in the
tangent space: q is then Pinocchio's configuration (nq,) and every
gradient (size, n)). A user's callable that raises, or returns the
wrong shape, is reported as a redres :class:`~redres.errors.InputError` /
:class:`~redres.errors.ShapeError` naming the callable.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import InputError, ShapeError
from ..validation import MAX_ROWS, check_callable, positive_integer
from .base import Constraint, ConstraintKind, ConstraintTerms, proposition1_gain, thresholds
from .fd import central_difference, central_jacobian, tangent_difference, tangent_jacobian

__all__ = ["PositionConstraint", "FunctionConstraint"]


def _call_vector(fn, args, size, what):
    try:
        value = np.asarray(fn(*args), dtype=float).reshape(-1)
    except Exception as exc:  # a user's callable: report it as ours
        raise InputError(f"{what} raised {type(exc).__name__}: {exc}") from exc
    if value.shape != (size,):
        raise ShapeError(f"{what} must return shape ({size},), got {value.shape}")
    return value


def _call_matrix(fn, args, shape, what):
    try:
        value = np.asarray(fn(*args), dtype=float)
    except Exception as exc:  # a user's callable: report it as ours
        raise InputError(f"{what} raised {type(exc).__name__}: {exc}") from exc
    if value.shape != shape:
        raise ShapeError(f"{what} must return shape {shape}, got {value.shape}")
    return value


class _Callables(Constraint):
    """Shared part: the robot whose tangent space the differences step in (None: q is a vector)."""

    _manifold = None

    def bind(self, robot) -> None:
        super().bind(robot)
        self._manifold = None if robot.vector_space else robot

    def _q_jacobian(self, fn, q):
        """∂fn/∂q (size, n) by central differences."""
        if self._manifold is None:
            return central_jacobian(fn, q, self.size)
        return tangent_jacobian(fn, q, self.size, self._manifold)

    def _width(self, q) -> int:
        return q.size if self._manifold is None else self._manifold.n


def _name(name) -> str:
    if not isinstance(name, str):
        raise InputError(f"a constraint name must be a string, got {name!r}")
    return name


class PositionConstraint(_Callables):
    """User constraint on positions, ``lower ≤ f(q) ≤ upper``, via Proposition 1.

    ``f(q) -> (r,)``; ``gradient(q) -> (r, n)`` (central differences if None).
    ``k_c = (∂∇f/∂q q̇) q̇`` is a directional difference of the gradient.
    The robot is not used: f must be a function of q alone.

    Parameters
    ----------
    f : callable, q (n,) -> (size,).
    lower, upper : scalars or (size,), ±inf or None for a missing side.
    size : number of rows r (an int >= 1).
    gradient : callable q -> (size, n), or None.
    gain : Proposition-1 gain k > 0 [1/s].
    name : the block's name.

    Raises
    ------
    InputError, ThresholdError
        For a non-callable f, a bad size, gain or thresholds.
    """

    family = "position"
    kind = ConstraintKind.POSITION

    def __init__(self, f: Callable, lower=None, upper=None, *, size: int, gradient=None,
                 gain: float = 1.0, name: str = "position-function"):
        name = _name(name)
        self.f = check_callable(f, f"{name}: f")
        self.gradient = check_callable(gradient, f"{name}: gradient", optional=True)
        self.gain, self.name = proposition1_gain(gain, name), name
        self.size = positive_integer(size, f"{name}: size", maximum=MAX_ROWS)
        self.bounds = thresholds(lower, upper, self.size, name)
        self.lower, self.upper = self.gain * self.bounds[0], self.gain * self.bounds[1]

    def value(self, q):
        """f(q) (size,)."""
        return _call_vector(self.f, (q,), self.size, f"{self.name}: f(q)")

    def grad(self, q):
        """∇f(q) (size, n): the user's gradient, or central differences of f."""
        if self.gradient is not None:
            return _call_matrix(self.gradient, (q,), (self.size, self._width(q)), f"{self.name}: gradient(q)")
        return self._q_jacobian(self.value, q)

    def evaluate(self, robot, q, dq, t):
        """Terms (34)–(38) at (q, q̇, t): ``c = ∇f q̇``, ``A = ∇f`` (size, n), ``τ = k f``, ``τ̇ = k ḟ``."""
        G = self.grad(q)
        c = G @ dq
        kc = (central_difference(self.grad, q, dq) if self._manifold is None else
              tangent_difference(self.grad, q, dq, self._manifold)) @ dq
        return ConstraintTerms(c, G, kc, self.gain * self.value(q), self.gain * c)

    def margin(self, robot, q, dq, t):
        """``f(q) − lower`` and ``upper − f(q)``, the smaller per row (size,), in f's units."""
        f = self.value(q)
        return np.minimum(f - self.bounds[0], self.bounds[1] - f)


class FunctionConstraint(_Callables):
    """The general form (34) from user callables: ``lower ≤ c(q, q̇) + τ(t) ≤ upper``.

    - ``c(q, dq) -> (r,)``; ``dc_ddq(q, dq) -> (r, n)`` and ``dc_dq(q, dq) -> (r, n)``
      by central differences when not given;
    - ``tau(t) -> (r,)`` a time-varying threshold term (zero if None) and
      ``dtau(t)`` its derivative (central difference in t if None).
    ``margin`` is ``v − lower`` / ``upper − v``.

    Raises
    ------
    InputError, ThresholdError
        For non-callables, a bad size or thresholds.
    """

    def __init__(self, c: Callable, lower=None, upper=None, *, size: int, dc_ddq=None,
                 dc_dq=None, tau=None, dtau=None, name: str = "function"):
        name = _name(name)
        self.c_fn = check_callable(c, f"{name}: c")
        self.dc_ddq_fn = check_callable(dc_ddq, f"{name}: dc_ddq", optional=True)
        self.dc_dq_fn = check_callable(dc_dq, f"{name}: dc_dq", optional=True)
        self.tau_fn = check_callable(tau, f"{name}: tau", optional=True)
        self.dtau_fn = check_callable(dtau, f"{name}: dtau", optional=True)
        self.name, self.size = name, positive_integer(size, f"{name}: size", maximum=MAX_ROWS)
        self.lower, self.upper = thresholds(lower, upper, self.size, name)

    def _c(self, q, dq):
        return _call_vector(self.c_fn, (q, dq), self.size, f"{self.name}: c(q, dq)")

    def _jac(self, fn, q, dq, wrt_velocity: bool):
        if fn is not None:
            return _call_matrix(fn, (q, dq), (self.size, self._width(q)), f"{self.name}: derivative")
        if wrt_velocity:
            return central_jacobian(lambda x: self._c(q, x), dq, self.size)
        return self._q_jacobian(lambda x: self._c(x, dq), q)

    def _tau(self, t):
        if self.tau_fn is None:
            return np.zeros(self.size)
        return _call_vector(self.tau_fn, (t,), self.size, f"{self.name}: tau(t)")

    def _dtau(self, t):
        if self.tau_fn is None:
            return np.zeros(self.size)
        if self.dtau_fn is not None:
            return _call_vector(self.dtau_fn, (t,), self.size, f"{self.name}: dtau(t)")
        return central_difference(self._tau, t, 1.0)

    def evaluate(self, robot, q, dq, t):
        """Terms at (q, q̇, t) from the user's callables, differentiated numerically where not given."""
        A = self._jac(self.dc_ddq_fn, q, dq, True)
        kc = self._jac(self.dc_dq_fn, q, dq, False) @ dq
        return ConstraintTerms(self._c(q, dq), A, kc, self._tau(t), self._dtau(t))

    def dc_dq(self, robot, q, dq, t):
        """∂c/∂q (size, n): the user's ``dc_dq``, or central differences of c in q."""
        return self._jac(self.dc_dq_fn, q, dq, False)

    def margin(self, robot, q, dq, t):
        """``v − lower`` and ``upper − v`` with ``v = c + τ``, the smaller per row (size,)."""
        v = self._c(q, dq) + self._tau(t)
        return np.minimum(v - self.lower, self.upper - v)
