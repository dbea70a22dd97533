"""The arrays of :func:`~redres_baselines.hqp.cascade.solve_hierarchy_detailed`, kept between calls.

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
        self._store: dict[tuple, tuple[Any, Any]] = {}  # key: (what the key's ids name, kept alive; value)

    def _get(self, key: tuple, shape: tuple[int, ...]) -> tuple[np.ndarray, bool]:
        """The array for ``key`` and whether it is new (zeros, its constant part still to write)."""
        entry = self._store.get(key)
        if entry is not None:
            return entry[1], False
        out = np.zeros(shape)
        self._put(key, out, None)
        return out, True

    def _put(self, key: tuple, value: Any, keep: object) -> None:
        """Store ``value`` under ``key``, with ``keep`` (objects whose ids the key names, kept alive)."""
        if len(self._store) >= _MAX_ENTRIES:
            self._store.clear()
        self._store[key] = (keep, value)

    def qp(self, k: int, n: int, nz: int, nf: int, p: int, rho2: float, has_eq: bool,
           iu: np.ndarray | None, il: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """``(P (nz, nz), q (nz,), G, h, Aeq)`` of level k's QP with nf inherited rows and p kept equalities.

        P: 1 on the slack diagonal and, without equality rows (``has_eq``
        False), ρ² I as its constant x block (else the caller writes
        ``P[:n, :n]`` = AᵀA + ρ²I and ``q[:n]`` every call; q is 0 otherwise).
        With inequality rows of its own (``iu`` / ``il``: the rows with a finite
        upper / lower bound, nb in all): G (nb + nf, nz) with its slack columns
        (the caller writes the x columns), h (nb + nf,) and Aeq = ``[N, 0]``
        (p, nz) (the caller writes ``[:, :n]``); else G, h, Aeq are empty.
        """
        key = ("qp", k, nz, nf, p, rho2, has_eq, id(iu), id(il))
        entry = self._store.get(key)
        if entry is not None:
            return entry[1]
        P, qv = np.zeros((nz, nz)), np.zeros(nz)
        P.flat[n * nz + n :: nz + 1] = 1.0
        if not has_eq:
            P.flat[: n * nz : nz + 1] = rho2
        G = h = Aeq = np.zeros(0)
        if iu is not None and il is not None:
            nu, nb = iu.size, iu.size + il.size
            G, h, Aeq = np.zeros((nb + nf, nz)), np.zeros(nb + nf), np.zeros((p, nz))
            G[np.arange(nu), n + iu] = -1.0
            G[np.arange(nu, nb), n + il] = 1.0
        arrays = (P, qv, G, h, Aeq)
        self._put(key, arrays, (iu, il))
        return arrays

    def gram(self, k: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(M (n, n), its diagonal (n,) as a view)``: level k's AᵀA + ρ²I (the caller writes all of it)."""
        key = ("gram", k, n)
        entry = self._store.get(key)
        if entry is not None:
            return entry[1]
        M = np.zeros((n, n))
        pair = (M, M.reshape(-1)[:: n + 1])
        self._put(key, pair, None)
        return pair

    def kkt(self, k: int, n: int, p: int) -> tuple[np.ndarray, np.ndarray]:
        """``(K (n + p, n + p), B (n + p,))``: level k's KKT matrix (``K[n:, n:]`` stays 0) and right-hand side."""
        return self._get(("kkt", k, n, p), (n + p, n + p))[0], self._get(("kkt-rhs", k, n + p), (n + p,))[0]

    def passed_on(self, k: int, m: int, nb: int, n: int) -> tuple[np.ndarray, ...]:
        """``(violated (m,) bool, Gk (nb, n), hk (nb,), owners (nb,) intp, E (m, n))``: level k's rows passed below.

        Written by :func:`~redres_baselines.hqp.kernels.keep_rows` (its leading rows).
        """
        key = ("passed", k, m, nb, n)
        entry = self._store.get(key)
        if entry is not None:
            return entry[1]
        arrays = (np.zeros(m, dtype=bool), np.zeros((nb, n)), np.zeros(nb), np.zeros(nb, dtype=np.intp),
                  np.zeros((m, n)))
        self._put(key, arrays, None)
        return arrays

    def guess(self, k: int, shape: tuple[int, int, int]) -> np.ndarray | None:
        """The active rows of level k's last back-end QP of this ``shape`` (nz, G rows, Aeq rows), or None."""
        entry = self._store.get(("active", k, shape))
        return None if entry is None else entry[1]

    def remember(self, k: int, shape: tuple[int, int, int], rows: np.ndarray) -> None:
        """Keep ``rows`` (indices into G) as level k's guess for its next QP of this ``shape``."""
        self._put(("active", k, shape), rows, None)
