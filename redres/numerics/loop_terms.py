"""Compiled kernels of the closed loop outside the resolver: the circle, the joint boxes, a sample's terms.

A loop step around a resolver reads a desired trajectory, evaluates the
constraints' terms (34)–(38), packs what the resolver reads into one buffer
and logs the margins. For the common parts (the paper's quintic circle, the
joint boxes (48)–(49), a vector task's error) each of these was a chain of
small numpy calls (about a µs each) on 3 to 14 entries; these kernels do the
same arithmetic in one compiled pass, into buffers their callers own, and
validate nothing. The formulas are in the docstrings of
:class:`redres.trajectories.QuinticCircle`,
:meth:`redres.constraints.ConstraintSet.evaluate` and
:class:`redres.controller.OnlineController`; ``tests/test_loop_fast_paths.py``
checks each kernel against the plain numpy form of the same equations.
"""

from __future__ import annotations

from math import cos, sin

from numba import njit

__all__ = ["quintic_circle_into", "joint_box_terms_into", "joint_box_margins_into", "pack_step_terms"]


@njit(cache=True)
def quintic_circle_into(t, duration, start_angle, sweep, radius, basis, out):
    """The circle's ``(x_d, ẋ_d, ẍ_d)`` at ``t`` [s] written into the rows of ``out`` (3, dim).

    ``basis`` (3, dim) holds the centre, u and w. With the quintic timing
    law ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``, τ = t/T clamped to [0, 1], the angle
    θ = start_angle + sweep·s and its rates θ̇ = sweep·ṡ, θ̈ = sweep·s̈:

        x_d = centre + r (cos θ u + sin θ w)
        ẋ_d = r θ̇ (−sin θ u + cos θ w)
        ẍ_d = r (θ̈ (−sin θ u + cos θ w) − θ̇² (cos θ u + sin θ w))
    """
    tau = min(max(t / duration, 0.0), 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2 / duration
    dds = 60 * tau * (1 - 3 * tau + 2 * tau**2) / duration**2
    theta = start_angle + sweep * s
    dtheta, ddtheta = sweep * ds, sweep * dds
    c, sn = cos(theta), sin(theta)
    x0, x1 = radius * c, radius * sn
    v0, v1 = -radius * dtheta * sn, radius * dtheta * c
    a0, a1 = -radius * (ddtheta * sn + dtheta * dtheta * c), radius * (ddtheta * c - dtheta * dtheta * sn)
    for i in range(basis.shape[1]):
        ci, ui, wi = basis[0, i], basis[1, i], basis[2, i]
        out[0, i] = (x0 * ui + x1 * wi) + ci
        out[1, i] = v0 * ui + v1 * wi
        out[2, i] = a0 * ui + a1 * wi


@njit(cache=True)
def joint_box_terms_into(q, dq, joints, q_entries, gain, c, tau, dtau):
    """The joint boxes' rows of (48)–(49): ``c = q̇_s``, ``τ = g q_s``, ``τ̇ = g q̇_s`` (row by row).

    ``joints`` (b,) the rows' velocity coordinates s, ``q_entries`` (b,) their
    entries of the configuration q, ``gain`` (b,) the Proposition-1 gain g of
    each row (0 for a velocity box); ``c``, ``tau``, ``dtau`` (b,) are written.
    """
    for i in range(joints.shape[0]):
        v = dq[joints[i]]
        g = gain[i]
        c[i] = v
        tau[i] = q[q_entries[i]] * g
        dtau[i] = v * g


@njit(cache=True)
def joint_box_margins_into(q, dq, joints, q_entries, on_position, lower, upper, out):
    """The joint boxes' margins: ``min(x − lower, upper − x)`` per row, x = q_s or q̇_s (``on_position``).

    ``lower``, ``upper`` (b,) the rows' raw bounds (rad or rad/s, no gain);
    ``out`` (b,) is written; a NaN state gives a NaN margin, as ``np.minimum`` does.
    """
    for i in range(joints.shape[0]):
        x = q[q_entries[i]] if on_position[i] else dq[joints[i]]
        below, above = x - lower[i], upper[i] - x
        out[i] = below if below < above or below != below else above  # NaN propagates, as np.minimum



@njit(cache=True)
def pack_step_terms(J, x, drift, x_d, dx_d, ddx_d, e, dq, vector_error, primary, terms):
    """The task's and the trajectory's terms of one sample, copied into the controller's buffer.

    ``terms`` (m (n + 7),) receives J (m, n) row by row, then x, J̇q̇, x_d,
    ẋ_d, ẍ_d, e and ė (m,) each, with ė = ẋ_d − J q̇ (``dq`` (n,)); with
    ``vector_error`` e is computed here as x_d − x (the vector tasks' error)
    and the ``e`` passed is not read. Returns ``(e₁ᵀe₁, sᵀs)``: the squared
    norm of the first ``primary`` rows of e (the divergence bound) and of
    everything copied but ė (a non-finite or huge term makes it non-finite).
    """
    m, n = J.shape
    total = 0.0
    for i in range(m):
        for j in range(n):
            value = J[i, j]
            terms[i * n + j] = value
            total += value * value
    base = m * n
    primary_norm = 0.0
    for i in range(m):
        error = x_d[i] - x[i] if vector_error else e[i]
        values = (x[i], drift[i], x_d[i], dx_d[i], ddx_d[i], error)
        for h in range(6):
            terms[base + h * m + i] = values[h]
            total += values[h] * values[h]
        if i < primary:
            primary_norm += error * error
        velocity = 0.0  # (J q̇)_i, then ẋ_d − J q̇ as numpy subtracts the product
        for j in range(n):
            velocity += J[i, j] * dq[j]
        terms[base + 6 * m + i] = dx_d[i] - velocity
    return primary_norm, total

