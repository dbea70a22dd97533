"""The one finite-difference helper of redres: central differences of a vector function.

Used wherever a derivative is not known in closed form (a user's callable
without its gradient, :meth:`~redres.constraints.Constraint.dc_dq` of a block
that does not know its ∂c/∂q). Central differences have an O(h²) truncation
error and an O(ε/h) round-off error; ``FD_STEP`` = 1e-6 balances them for
O(1) functions of O(1) arguments (errors ~1e-10). Slow by design (two calls
per coordinate): for set-up, analysis and user constraints, not built-in ones.
On a robot whose configuration is not a vector (continuous joints, nq ≠ nv)
the steps are taken in the tangent space with ``pin.integrate``
(:func:`tangent_difference`, :func:`tangent_jacobian`): derivatives (…, n).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["FD_STEP", "central_difference", "central_jacobian", "tangent_difference", "tangent_jacobian"]

#: Step of the central differences [units of the differentiated argument].
FD_STEP = 1e-6


def central_difference(fn: Callable, x, direction, h: float = FD_STEP):
    """``(fn(x + h·d) − fn(x − h·d)) / (2h)``: the derivative of ``fn`` at ``x`` along ``d``.

    Parameters
    ----------
    fn : a function of one argument (scalar or array) returning a scalar or an array.
    x : the point (a float, or an array of the shape ``fn`` takes).
    direction : d, same shape as ``x`` (a float for a scalar ``x``); not normalized.
    h : the step.

    Returns
    -------
    The directional derivative, shaped like ``fn``'s output.
    """
    return (fn(x + h * direction) - fn(x - h * direction)) / (2 * h)


def central_jacobian(fn: Callable, x: np.ndarray, size: int, h: float = FD_STEP) -> np.ndarray:
    """∂fn/∂x (size, n) by central differences along each coordinate of ``x`` (n,).

    ``fn(x) -> (size,)``. Column j is ``(fn(x + h e_j) − fn(x − h e_j)) / (2h)``.
    """
    n = x.size
    out = np.empty((size, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        out[:, j] = (fn(x + e) - fn(x - e)) / (2 * h)
    return out


def tangent_difference(fn: Callable, q: np.ndarray, v: np.ndarray, robot, h: float = FD_STEP):
    """``(fn(q ⊕ h v) − fn(q ⊕ −h v)) / (2h)``: the derivative of ``fn`` at q along v.

    ``q`` is a configuration (nq,), ``v`` a tangent (n,), ``⊕`` ``robot.integrate`` (``pin.integrate``).
    """
    return (fn(robot.integrate(q, h * v)) - fn(robot.integrate(q, -h * v))) / (2 * h)


def tangent_jacobian(fn: Callable, q: np.ndarray, size: int, robot, h: float = FD_STEP) -> np.ndarray:
    """∂fn/∂q (size, n) at the configuration q (nq,): column j along the tangent basis vector e_j."""
    n = robot.n
    out = np.empty((size, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        out[:, j] = (fn(robot.integrate(q, e)) - fn(robot.integrate(q, -e))) / (2 * h)
    return out
