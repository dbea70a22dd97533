"""Cost of single numpy calls at a step's sizes: the floor that per-call overhead sets."""

from __future__ import annotations

import time

import numpy as np

from redres.numerics import lapack

__all__ = ["kernel_costs"]


def kernel_costs(n: int, m: int, repeat: int = 2000) -> dict[str, float]:
    """µs per call of the numpy primitives a vjwln step makes, at Table 4's sizes (and the direct LAPACK calls)."""
    rng = np.random.default_rng(0)
    X = rng.standard_normal((n, n))
    S = X @ X.T + n * np.eye(n)
    Y = rng.standard_normal((m, n))
    M = Y @ Y.T + np.eye(m)
    b = rng.standard_normal(m)
    w = rng.uniform(0.1, 1.0, 2 * n)
    cases = {
        f"np.linalg.solve ({n}x{n}, {n} RHS)": lambda: np.linalg.solve(S, X),
        f"np.linalg.solve ({m}x{m}, vector)": lambda: np.linalg.solve(M, b),
        f"np.linalg.eigvalsh ({m}x{m})": lambda: np.linalg.eigvalsh(M),
        f"redres.numerics.lapack.solve ({n}x{n}, {n} RHS; LAPACK dgesv)": lambda: lapack.solve(S, X),
        f"redres.numerics.lapack.solve ({m}x{m}, vector)": lambda: lapack.solve(M, b),
        f"redres.numerics.lapack.eigmin_sym ({m}x{m}; LAPACK dsyevd)": lambda: lapack.eigmin_sym(M),
        f"np.linalg.cholesky ({m}x{m})": lambda: np.linalg.cholesky(M),
        f"matmul ({m}x{n}) @ ({n}x{n})": lambda: Y @ S,
        f"np.concatenate (2 x {n})": lambda: np.concatenate((w[:n], w[n:])),
        f"arctan on ({2 * n},)": lambda: np.arctan(w),
    }
    out = {}
    clock = time.perf_counter
    for name, fn in cases.items():
        for _ in range(50):
            fn()
        start = clock()
        for _ in range(repeat):
            fn()
        out[name] = (clock() - start) / repeat * 1e6
    return out
