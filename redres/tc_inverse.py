"""The three forms of ``T_c^#`` in the proposed step (:mod:`redres.vjwln`), each with its set-up and kernel.

``T_c = [A; K_cᵀ]`` stacks the constraint rows A = ∂c/∂q̇ (r, n) and, when
they leave joint directions free, the completion K_c (an orthonormal basis
of ker A, eq. (16)). The step (40) needs ``J_v = J T_c^#`` and maps the
virtual rates back by ``q̈ = T_c^# (v̇ − k)`` (42) / (47). Three forms:

- :class:`ExactProjector` (r ≤ n, (42)): ``T_c⁻¹ = [A⁺, K_c]``, written with
  the projector ``P = K_c K_cᵀ = I − A⁺A`` (any basis K_c gives the same q̈);
  A⁺ and P from the Gram matrix A Aᵀ when it is well conditioned, else from
  an SVD, which also decides the rank (dependent rows: Remark 1, an error).
  Set up once per run when A is constant (joint limits), else at each step
  on which :class:`ExactRows` cannot be used.
- :class:`ExactRows` (r ≤ n, (42), A changing every step, e.g. a task-space
  row): only ``A⁺ = Aᵀ (A Aᵀ)⁻¹`` per step, and the kernel forms
  ``J P = J − (J A⁺) A`` instead of the (n, n) projector. A step on which a
  row's gradient vanishes or the Gram screen fails takes the projector form.
- :class:`Weighted` (r > n, or ``inverse="weighted"``): the weighted left
  inverse (45) ``T_c^# = (T_cᵀ W_p T_c)⁻¹ T_cᵀ W_p`` with the weights (46),
  and (47); T_c = A when the rows clearly span the joint space, else
  completed by K_c from an SVD.

A row with ``‖A_i‖² ≤ tol2`` cannot be steered at this instant: it is set
aside (not in T_c; ν = v̇ = 0 for it). After :meth:`TcInverse.prepare`,
``aside`` lists those rows and ``rk`` counts the rows in T_c. The kernels are
compiled (:mod:`redres.numerics.kernels`); ``tests/test_fast_paths.py``
checks each form against (40)–(47) written out in numpy.
"""

from __future__ import annotations

import numpy as np

from .errors import DependentConstraintsError
from .numerics.kernels import (
    exact_inverse,
    exact_pinv,
    spanning_rows_into,
    spans_joint_space,
    wln_exact,
    wln_exact_rows,
    wln_weighted,
)
from .numerics.linalg import pinv_null

__all__ = ["TcInverse", "ExactProjector", "ExactRows", "Weighted", "SCREEN_RCOND"]

#: Rows whose Gram matrix A Aᵀ has λ_min ≥ this · λ_max are independent without an SVD.
SCREEN_RCOND = 1e-8

_NONE = np.zeros(0, dtype=np.intp)  # no row set aside


def _outputs(J: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fresh (q̈ (n,), ν (r,), v̇ (r,)) for a WLN kernel to write into (they leave the resolver)."""
    empty = np.empty
    return empty(J.shape[1]), empty(w.shape[0]), empty(w.shape[0])


class TcInverse:
    """One form of T_c^#: :meth:`prepare` (its set-up from the rows A), then :meth:`solve` (the WLN (40)).

    ``n`` joints; ``tol2``: the squared gradient norm at or below which a row is set aside.
    """

    def __init__(self, n: int, tol2: float):
        self.n, self._tol2 = n, tol2
        self.aside = _NONE  # rows set aside at this step
        self.rk = 0  # rows in T_c
        self._rows = _NONE  # the rows in T_c, when some are set aside

    def prepare(self, A: np.ndarray, names: list[str]) -> TcInverse:
        """Set up T_c^# for the rows A (r, n) (``names``: theirs, for errors); returns the form that solves it."""
        raise NotImplementedError

    def solve(self, J, w, k, reference, eps, damping_max):
        """``(q̈ (n,), ν (r,), v̇ (r,), σ, λ²)`` of (40) through T_c^#, then (42) / (47).

        ``J`` (m, n); ``w`` (r,) the diagonal of W⁻¹ (43); ``k`` (r,) = k_c + k_t;
        ``reference`` (m,) the CLIK acceleration; ``eps``, ``damping_max``: ε and λ_max
        of (13). The rows set aside take no part (their ν and v̇ are 0).
        """
        if not self.aside.size:
            return self._kernel(J, w, k, reference, eps, damping_max)
        rows = self._rows
        ddq, nu_k, dv_k, sigma, lam2 = self._kernel(J, w[rows], k[rows], reference, eps, damping_max)
        nu, dv = np.zeros(w.size), np.zeros(w.size)
        nu[rows] = nu_k
        dv[rows] = dv_k  # the WLN's virtual velocities of the rows, Fig. 3(g)
        return ddq, nu, dv, sigma, lam2

    def _kernel(self, J, w, k, reference, eps, damping_max):
        raise NotImplementedError

    def _steerable(self, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A_k, keep)``: the rows of A whose gradient does not vanish; sets ``aside``, ``rk``."""
        keep = np.einsum("ij,ij->i", A, A) > self._tol2
        if np.logical_and.reduce(keep):
            self.aside, self._rows, self.rk = _NONE, _NONE, A.shape[0]
            return A, keep
        self._rows, self.aside = np.flatnonzero(keep), np.flatnonzero(~keep)
        Ak = A[keep]
        self.rk = Ak.shape[0]
        return Ak, keep


class ExactProjector(TcInverse):
    """(42) through ``T_c⁻¹ = [A⁺, K_c]`` written with the projector ``K_c K_cᵀ = I − A⁺A`` (r ≤ n)."""

    def __init__(self, n: int, tol2: float):
        super().__init__(n, tol2)
        self._pinv = np.zeros((n, 0))  # A_k⁺ (n, r_k)
        self._proj = np.eye(n)  # K_c K_cᵀ (n, n)
        self._no_rows = (np.zeros((0, n)), np.zeros((n, 0)))  # every row aside: T_c⁻¹ = K_c = I

    def prepare(self, A: np.ndarray, names: list[str]) -> TcInverse:
        """A_k⁺ and the projector on ker A_k, from the Gram matrix or an SVD (dependent rows: an error)."""
        Ak, keep = self._steerable(A)
        if self.rk == 0:
            self._kernel = self._least_norm  # type: ignore[method-assign]
            return self
        pinv, proj, independent = exact_inverse(Ak, SCREEN_RCOND)
        if not independent:
            pinv, null, rank, U = pinv_null(Ak)
            if rank < self.rk:
                kept = [nm for nm, kk in zip(names, keep, strict=True) if kk]
                involved = [kept[i] for i in np.flatnonzero(np.abs(U[:, rank:]).sum(axis=1) > 1e-9)]
                raise DependentConstraintsError(
                    f"vjwln: the gradients ∂c/∂q̇ of {involved} are linearly dependent "
                    f"(rank {rank} < {self.rk} rows); with r ≤ n the scheme needs them independent "
                    f"(Remark 1). Remove the duplicate, or use inverse='weighted' (eq. 45)."
                )
            pinv, proj = np.ascontiguousarray(pinv), null @ null.T
        self._pinv, self._proj = pinv, proj
        self._kernel = self._projector  # type: ignore[method-assign]
        return self

    def _projector(self, J, w, k, reference, eps, damping_max):
        ddq, nu, dv = _outputs(J, w)
        return (ddq, nu, dv, *wln_exact(J, self._pinv, self._proj, w, k, reference, eps, damping_max, ddq, nu, dv))

    def _least_norm(self, J, w, k, reference, eps, damping_max):
        """Every row aside: J_v = J, the least norm of (40) (the per-step kernel with no rows)."""
        ddq, nu, dv = _outputs(J, w)
        return (ddq, nu, dv, *wln_exact_rows(J, *self._no_rows, w, k, reference, eps, damping_max, ddq, nu, dv))


class ExactRows(TcInverse):
    """(42) for rows A that change every step: A⁺ per step, ``J P = J − (J A⁺) A`` in the kernel (r ≤ n).

    ``A``: the constraint set's array of rows (refilled in place each step);
    ``projector``: the form a step takes when a row is set aside or the Gram
    screen fails.
    """

    def __init__(self, A: np.ndarray, tol2: float, projector: ExactProjector):
        r, n = A.shape
        super().__init__(n, tol2)
        self._A, self._pinv = A, np.empty((n, r))
        self._projector_form = projector
        self.rk = r

    def prepare(self, A: np.ndarray, names: list[str]) -> TcInverse:
        """A⁺ into this form's buffer, or the projector form when a row vanishes or the screen fails."""
        if A is not self._A:
            self._A, self._pinv = A, np.empty((A.shape[1], A.shape[0]))
            self.rk = A.shape[0]
        if exact_pinv(A, self._tol2, SCREEN_RCOND, self._pinv) == 0:
            return self
        return self._projector_form.prepare(A, names)

    def _kernel(self, J, w, k, reference, eps, damping_max):
        ddq, nu, dv = _outputs(J, w)
        return (ddq, nu, dv, *wln_exact_rows(J, self._A, self._pinv, w, k, reference, eps, damping_max, ddq, nu, dv))


class Weighted(TcInverse):
    """(45)–(47): ``T_c^# = (T_cᵀ W_p T_c)⁻¹ T_cᵀ W_p`` with ``W_p + ρ_p I`` (ρ_p = ``wp_regularization``)."""

    def __init__(self, n: int, tol2: float, wp_regularization: float):
        super().__init__(n, tol2)
        self._wp_regularization = wp_regularization
        self._T: np.ndarray = np.eye(n)  # [A_k; K_cᵀ] (r_k + n_free, n)
        self._n_free = n  # rows of the completion K_c
        self._rows_copy: np.ndarray = np.empty((0, n))  # T_c = A (r, n), when every row is kept and they span

    def prepare(self, A: np.ndarray, names: list[str]) -> TcInverse:
        """T_c = A_k when its rows clearly span the joint space, else [A_k; K_cᵀ] (an SVD).

        The common case (r ≥ n, no row set aside, the rows spanning) is one
        compiled call (:func:`~redres.numerics.kernels.spanning_rows_into`) that
        copies A into a buffer of this form; any other goes through the steps below.
        """
        if A.shape[0] >= self.n:
            if self._rows_copy.shape != A.shape:
                self._rows_copy = np.empty(A.shape)
            if spanning_rows_into(A, self._tol2, SCREEN_RCOND, self._rows_copy) == 0:
                self.aside, self._rows, self.rk = _NONE, _NONE, A.shape[0]
                self._T, self._n_free = self._rows_copy, 0
                return self
        Ak, _ = self._steerable(A)
        if self.rk >= self.n and spans_joint_space(Ak, SCREEN_RCOND):
            self._T, self._n_free = np.array(Ak), 0
        elif self.rk == 0:
            self._T, self._n_free = np.eye(self.n), self.n
        else:
            null = pinv_null(Ak)[1]
            self._T, self._n_free = np.concatenate((Ak, null.T), axis=0), null.shape[1]
        return self

    def _kernel(self, J, w, k, reference, eps, damping_max):
        ddq, nu, dv = _outputs(J, w)
        return (ddq, nu, dv, *wln_weighted(J, self._T, w, k, self._n_free, reference, self._wp_regularization, eps,
                                           damping_max, ddq, nu, dv))
