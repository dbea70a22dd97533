"""Compiled steps of the ``gpm`` and ``sns`` baselines (numba); ``hqp``'s are in :mod:`.hqp.kernels`.

Both baselines spent most of a step in chains of numpy calls on 7-entry
vectors (about a µs each). Each kernel here does the same element-wise
arithmetic in the same order, in one compiled loop:

- :func:`null_acceleration_into`: gpm's q̈₀ (the index (10), Flacco's velocity
  bounds, the clip), whose plain form is
  :meth:`~redres_baselines.gpm.GPMResolver.null_acceleration`;
- :func:`acceleration_bounds_into`: sns's shaped acceleration box, whose plain
  form is :func:`~redres_baselines.sns.acceleration_bounds`; :func:`inside_box`,
  the test of an SNS iterate against it;
- :func:`sns_solve_into`: the whole SNS iteration (one small Gram matrix, its
  smallest eigenvalue and one solve per saturated joint), whose plain form is
  :func:`~redres_baselines.sns.sns_solve` (with :func:`~redres_baselines.sns.task_scaling`):
  the same products, the same LAPACK routines, the same decisions.

The plain forms stay the reference (``tests/test_gpm.py``, ``tests/test_sns.py``
check the kernels against them). They validate nothing: the resolvers call
them with arrays built once per run. Compiled once per machine (numba's
on-disk cache).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["null_acceleration_into", "acceleration_bounds_into", "inside_box", "sns_solve_into"]


@njit(cache=True)
def null_acceleration_into(q, dq, iq, qlo, qhi, iv, vlo, vhi, vqlo, vqhi, null_damping, gain, velocity_gain,
                           horizon, max_acceleration, floor, out):
    """Write q̈₀ (n,) into ``out``; return the indices (H, H_v).

    ``q`` [rad], ``dq`` [rad/s] (n,); ``iq`` the joints with a position box
    ``qlo``..``qhi``; ``iv`` those with a velocity box ``vlo``..``vhi`` and their
    position limits ``vqlo``..``vqhi`` (±inf allowed); the gains, the horizon
    [s], the acceleration bound [rad/s²] and the distance floor as in
    :class:`~redres_baselines.gpm.GPMResolver`:

        q̈₀ = −K_N q̇ − K_GPM ∇_q H − clip(K_V ∇_q̇ H_v, ±a),
        H = Σ r² / (d_lo d_hi),  ∂H/∂x = r² (d_lo − d_hi) / (d_lo d_hi)²,  r² = (upper − lower)² / 4.
    """
    for j in range(dq.shape[0]):
        out[j] = -null_damping * dq[j]
    H = 0.0
    for i in range(iq.shape[0]):
        j = iq[i]
        d_lo = max(q[j] - qlo[i], floor)
        d_hi = max(qhi[i] - q[j], floor)
        r2 = 0.25 * (qhi[i] - qlo[i]) ** 2
        prod = d_lo * d_hi
        H += r2 / prod
        out[j] -= gain * (r2 * (d_lo - d_hi) / (prod * prod))
    Hv = 0.0
    a = max_acceleration
    for i in range(iv.shape[0]):
        j = iv[i]
        x = q[j]
        lo_room = max(x - vqlo[i], 0.0)
        hi_room = max(vqhi[i] - x, 0.0)
        lo = max(max((vqlo[i] - x) / horizon, vlo[i]), -math.sqrt(2.0 * a * lo_room))
        hi = min(min((vqhi[i] - x) / horizon, vhi[i]), math.sqrt(2.0 * a * hi_room))
        d_lo = max(dq[j] - lo, floor)
        d_hi = max(hi - dq[j], floor)
        r2 = 0.25 * (hi - lo) ** 2
        prod = d_lo * d_hi
        Hv += r2 / prod
        out[j] -= min(max(velocity_gain * (r2 * (d_lo - d_hi) / (prod * prod)), -a), a)
    return H, Hv


@njit(cache=True)
def acceleration_bounds_into(q, dq, q_min, q_max, dq_min, dq_max, dt, max_acceleration, lower, upper, conflict):
    """sns's box ``lower ≤ q̈ ≤ upper`` (n,) into the buffers, and ``conflict`` (n,) bool: the plain form's
    arithmetic (:func:`~redres_baselines.sns.acceleration_bounds`), joint by joint; ±inf limits allowed."""
    A = max_acceleration
    dt2 = dt ** 2
    for j in range(q.shape[0]):
        x, v = q[j], dq[j]
        pos_lo = 2.0 * (q_min[j] - x - dt * v) / dt2
        pos_hi = 2.0 * (q_max[j] - x - dt * v) / dt2
        v_lo = _maximum(dq_min[j], -math.sqrt(2.0 * A * _maximum(x - q_min[j], 0.0)))
        v_hi = _minimum(dq_max[j], math.sqrt(2.0 * A * _maximum(q_max[j] - x, 0.0)))
        vel_lo = (v_lo - v) / dt
        vel_hi = (v_hi - v) / dt
        lo = _minimum(_maximum(vel_lo, pos_lo), pos_hi)
        hi = _minimum(_maximum(vel_hi, pos_lo), pos_hi)
        conflict[j] = (vel_lo > pos_hi) or (vel_hi < pos_lo) or (-A > hi) or (A < lo)
        lower[j] = _minimum(_maximum(-A, lo), hi)
        upper[j] = _minimum(_maximum(A, lo), hi)


@njit(cache=True)
def inside_box(u, lower, upper, tol):
    """``(u >= lower − tol).all() and (u <= upper + tol).all()`` for (n,) arrays (False where NaN)."""
    for j in range(u.shape[0]):
        if not (u[j] >= lower[j] - tol and u[j] <= upper[j] + tol):
            return False
    return True


@njit(cache=True, inline="always")
def _maximum(a, b):
    """numpy's maximum: NaN if either is NaN."""
    if a != a or b != b:
        return a + b
    return a if a >= b else b


@njit(cache=True, inline="always")
def _minimum(a, b):
    """numpy's minimum: NaN if either is NaN."""
    if a != a or b != b:
        return a + b
    return a if a <= b else b


@njit(cache=True)
def _task_scaling(a, c, lower, upper, free):
    """:func:`~redres_baselines.sns.task_scaling` (its tolerance 1e-12), joint by joint: ``(s, j)``."""
    smin, smax, j, any_free = -math.inf, math.inf, -1, False
    for i in range(a.shape[0]):
        if not free[i]:
            continue
        if abs(a[i]) > 1e-12:
            s1, s2 = (lower[i] - c[i]) / a[i], (upper[i] - c[i]) / a[i]
            s_lo, s_hi = min(s1, s2), max(s1, s2)
        else:  # a joint the task does not move: no limit on s if it is inside, no s at all otherwise
            inside = c[i] >= lower[i] - 1e-9 and c[i] <= upper[i] + 1e-9
            s_lo, s_hi = (-math.inf, math.inf) if inside else (math.inf, -math.inf)
        smin = max(smin, s_lo)
        if not any_free or s_hi < smax:  # the first smallest, as np.argmin
            smax, j = s_hi, i
        any_free = True
    smin = max(0.0, smin) if any_free else 0.0
    smax = min(smax, 1.0)
    if smin > smax + 1e-12:
        return -1.0, j
    return smax, j


@njit(cache=True)
def sns_solve_into(J, b, offset, lower, upper, ddq0, rank_tol, tol, u_out, saturated):
    """:func:`~redres_baselines.sns.sns_solve` compiled: u (n,) into ``u_out``, the saturated mask into ``saturated``.

    ``ddq0`` (n,) the secondary vector (zeros for none). Returns ``(scale,
    iterations, feasible, sigma, lost)``, ``lost`` True when the task was lost
    at the first iteration (the plain form's ``sigma_min`` None).
    """
    m, n = J.shape
    free = np.ones(n, dtype=np.bool_)
    uN = ddq0.copy()  # saturated values / secondary term
    JW = np.empty((m, n))
    rhs = np.empty((m, 2))
    a, c = np.empty(n), np.empty(n)
    best_s, best_free, best_a, best_c, best_sigma = -1.0, np.empty(n, dtype=np.bool_), np.empty(n), np.empty(n), 0.0
    last_c, last_sigma, have_last = np.empty(n), 0.0, False
    it = 0
    for it in range(1, n + 2):
        for i in range(m):
            for j in range(n):
                JW[i, j] = J[i, j] * (1.0 if free[j] else 0.0)
        M = JW @ JW.T
        sigma = np.linalg.eigvalsh(M)[0] if m else 0.0
        if sigma < rank_tol:
            break
        Ju = J @ uN
        for i in range(m):
            rhs[i, 0] = b[i]
            rhs[i, 1] = offset[i] - Ju[i]
        P = JW.T @ np.linalg.solve(M, rhs)  # (n, 2): (J W)⁺ b, (J W)⁺ (offset − J u_N)
        inside = True
        for j in range(n):
            a[j] = P[j, 0]
            c[j] = uN[j] + P[j, 1]  # saturated rows of (J W)⁺ are zero: they keep u_N
            u = a[j] + c[j]
            u_out[j] = u
            if not (u >= lower[j] - tol and u <= upper[j] + tol):
                inside = False
        last_c[:] = c
        last_sigma, have_last = sigma, True
        if inside:
            for j in range(n):
                saturated[j] = not free[j]
            return 1.0, it, True, sigma, False
        s, jc = _task_scaling(a, c, lower, upper, free)
        if s >= 0.0 and s > best_s:  # (best_s starts below every s ≥ 0)
            best_s, best_sigma = s, sigma
            best_free[:] = free
            best_a[:] = a
            best_c[:] = c
        if jc < 0 or not free[jc]:
            break
        free[jc] = False
        uN[jc] = upper[jc] if a[jc] > 0 else lower[jc]
    if best_s >= 0.0:
        for j in range(n):
            u_out[j] = best_s * best_a[j] + best_c[j]
            saturated[j] = not best_free[j]
        return best_s, it, True, best_sigma, False
    for j in range(n):
        saturated[j] = not free[j]
    if not have_last:  # the task was lost at the first iteration
        u_out[:] = ddq0
        return 0.0, it, False, 0.0, True
    u_out[:] = last_c
    return 0.0, it, False, last_sigma, False
