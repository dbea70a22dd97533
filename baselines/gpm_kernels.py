"""The compiled null-space acceleration q̈₀ of ``gpm`` (numba): the index (10) and Flacco's bounds in one pass.

:meth:`~redres_baselines.gpm.GPMResolver.null_acceleration` was a chain of
numpy calls on 7-entry vectors (about a µs each: the floors, the bounds, the
index, its gradient, the clip). :func:`null_acceleration_into` does the same
element-wise arithmetic in one compiled loop per joint set; the plain forms
(:func:`~redres_baselines.gpm.joint_limit_index`,
:func:`~redres_baselines.gpm.shaped_velocity_bounds`) stay the reference
(``tests/test_gpm.py`` checks the kernel against them). It validates
nothing: the resolver calls it with arrays built once per run. Compiled once
per machine (numba's on-disk cache).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["null_acceleration_into"]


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
