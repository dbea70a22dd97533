"""Compiled form of :func:`redres.command_bounds.viable_box` (numba): the box on q̈, one joint at a time.

The same arithmetic as the numpy form, whose docstring holds the equations;
through numpy the box is some forty calls on 7-vectors (about 200 µs a step
with their error-state contexts), here one loop. ``tests/test_command_bounds.py``
checks it against the numpy form.
"""

from __future__ import annotations

from math import isfinite, sqrt

from numba import njit

__all__ = ["viable_box_into"]


@njit(cache=True, inline="always")
def _upper(q: float, dq: float, q_hi: float, q_viable: float, dq_hi: float, a: float, dt: float) -> float:
    """The upper bound on q̈ of one joint from position, velocity and viability (up to ``q_viable``)."""
    bound = min(2.0 * (q_hi - q - dt * dq) / (dt * dt), (dq_hi - dq) / dt)
    if isfinite(a) and isfinite(q_viable):
        disc = a * a * dt * dt - 4.0 * a * dt * dq + 8.0 * a * (q_viable - q)
        stop = -dq / dt
        via = max(stop - 0.5 * a + sqrt(disc) / (2.0 * dt), stop) if disc >= 0.0 else stop
        bound = min(bound, via)
    return bound


@njit(cache=True)
def viable_box_into(q, dq, q_lo, q_hi, dq_lo, dq_hi, ddq_max, jerk_max, ddq_prev, has_prev, dt, lower, upper):
    """Fill ``lower``, ``upper`` (n,) with the box of :func:`redres.command_bounds.viable_box`; return the conflicts.

    ``ddq_prev`` (n,) is read only when ``has_prev`` (no jerk bound at the first step).
    """
    conflicts = 0
    for i in range(q.shape[0]):
        a, j = ddq_max[i], jerk_max[i]
        shift = 0.0
        if has_prev and isfinite(j) and isfinite(a):
            ramp = 2.0 * a / j
            shift = abs(dq[i]) * ramp + a * ramp * ramp
        hi = _upper(q[i], dq[i], q_hi[i], q_hi[i] - shift, dq_hi[i], a, dt)
        lo = -_upper(-q[i], -dq[i], -q_lo[i], -(q_lo[i] + shift), -dq_lo[i], a, dt)
        crossed = lo > hi
        if crossed:  # a state that is not viable: the bound of the side the joint heads for
            keep = hi if dq[i] >= 0.0 else lo
            lo = keep
            hi = keep
        a_lo, a_hi = -a, a
        if has_prev:
            a_lo = max(a_lo, ddq_prev[i] - j * dt)
            a_hi = min(a_hi, ddq_prev[i] + j * dt)
        if crossed or lo > a_hi or hi < a_lo:
            conflicts += 1
        lower[i] = min(max(lo, a_lo), a_hi)
        upper[i] = min(max(hi, a_lo), a_hi)
    return conflicts
