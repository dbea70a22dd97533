"""The arrays of :func:`~redres_baselines.hierarchy.solve_hierarchy_detailed`, kept between calls.

A control loop solves the same cascade every step: the shapes of its QPs and
their constant parts (ρ² on the diagonal of P, the identity of the slack block,
the ±1 slack columns of G) do not change, only the data rows do. A
:class:`CascadeBuffers` (one per resolver run) allocates each array once per
level and shape and writes its constant part once; the cascade then fills in
the rows that change. The QPs handed to the back-end hold exactly the numbers
they would hold if built from scratch (tested), so the answers are the same.
An entry that depends on a level's rows with finite bounds (``iu``, ``il``)
keeps those index arrays alive, so that their ``id`` in its key is never reused.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["CascadeBuffers"]

#: Distinct shapes kept before the store is emptied (a cascade of a run uses a handful).
_MAX_ENTRIES = 64


class CascadeBuffers:
    """Arrays of the cascade by level and shape; see the module docstring."""

    def __init__(self) -> None:
        self._store: dict[tuple, tuple[np.ndarray, Any]] = {}  # (array, what it keeps alive or holds)

    def _get(self, key: tuple, shape: tuple[int, ...], dtype=float, keep: object = None) -> tuple[np.ndarray, bool]:
        """The array for ``key`` and whether it is new (zeros, its constant part still to write)."""
        entry = self._store.get(key)
        if entry is not None:
            return entry[0], False
        if len(self._store) >= _MAX_ENTRIES:
            self._store.clear()
        out = np.zeros(shape, dtype=dtype)
        self._store[key] = (out, keep)
        return out, True

    def cost(self, k: int, n: int, nz: int, rho2: float, nw: int, has_eq: bool) -> tuple[np.ndarray, np.ndarray]:
        """``(P (nz, nz), q (nz,))`` of level k: 1 on the slack diagonal; ρ² I as x block when constant.

        With equality rows (``has_eq``) the caller writes ``P[:n, :n]``
        (AᵀA + ρ²I) and ``q[:n]`` every call; without, both are constant.
        """
        P, new = self._get(("P", k, nz, has_eq, rho2), (nz, nz))
        qv, _ = self._get(("q", k, nz, has_eq), (nz,))
        if new:
            if nw:
                P.flat[n * nz + n :: nz + 1] = 1.0
            if not has_eq:
                P.flat[: n * nz : nz + 1] = rho2
        return P, qv

    def gram(self, k: int, n: int) -> np.ndarray:
        """An (n, n) array for level k's AᵀA + ρ²I (the caller writes all of it)."""
        return self._get(("gram", k, n), (n, n))[0]

    def ridge(self, n: int, rho2: float) -> np.ndarray:
        """ρ² I (n, n), constant."""
        R, new = self._get(("ridge", n, rho2), (n, n))
        if new:
            R.flat[:: n + 1] = rho2
        return R

    def kkt(self, k: int, n: int, p: int) -> tuple[np.ndarray, np.ndarray]:
        """``(K (n + p, n + p), B (n + p,))``: level k's KKT matrix (``K[n:, n:]`` stays 0) and right-hand side."""
        return self._get(("kkt", k, n, p), (n + p, n + p))[0], self._get(("kkt-rhs", k, n + p), (n + p,))[0]

    def inequalities(self, k: int, n: int, nz: int, nf: int, iu: np.ndarray, il: np.ndarray) -> np.ndarray:
        """G (nu + nl + nf, nz) of level k with its slack columns; the caller writes the x columns."""
        nu, nb = iu.size, iu.size + il.size
        G, new = self._get(("G", k, nz, nf, id(iu), id(il)), (nb + nf, nz), keep=(iu, il))
        if new:
            G[np.arange(nu), n + iu] = -1.0
            G[np.arange(nu, nb), n + il] = 1.0
        return G

    def bounds(self, k: int, size: int) -> np.ndarray:
        """An h (size,) of level k (its own rows' bounds first, then the inherited ones; the caller writes it)."""
        return self._get(("h", k, size), (size,))[0]

    def equalities(self, k: int, rows: int, nz: int) -> np.ndarray:
        """``[N, 0]`` (rows, nz) of level k, zeros; the caller writes ``[:, :n]``."""
        return self._get(("Aeq", k, rows, nz), (rows, nz))[0]

    def passed_on(self, k: int, m: int, nb: int, n: int) -> tuple[np.ndarray, ...]:
        """``(violated (m,) bool, Gk (nb, n), hk (nb,), owners (nb,) intp, E (m, n))``: level k's rows passed below.

        Written by :func:`~redres_baselines.cascade_kernels.keep_rows` (its leading rows).
        """
        key = ("passed", k, m, nb, n)
        entry = self._store.get(key)
        if entry is not None:
            return entry[1]  # (the arrays are the entry's second item)
        arrays = (np.zeros(m, dtype=bool), np.zeros((nb, n)), np.zeros(nb), np.zeros(nb, dtype=np.intp),
                  np.zeros((m, n)))
        if len(self._store) >= _MAX_ENTRIES:
            self._store.clear()
        self._store[key] = (arrays[0], arrays)
        return arrays
