"""The levels of the ``hqp`` cascade: :class:`Level` (equalities and/or inequalities) and their slack.

Split from :mod:`redres_baselines.hqp.cascade` (which re-exports them): a level's
data, its validation (:meth:`Level.check`, once per run), the per-step NaN
check of the data (:func:`check_finite_levels`, one sum per array) and the
slack ``w(x) = [A x − b ; C x − Π_[lower, upper](C x)]`` (:func:`level_slack`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from redres.errors import InputError, NonFiniteError, ShapeError, ThresholdError

__all__ = ["Level", "level_slack", "check_finite_levels"]

_sum = np.add.reduce  # a sum without the method-call overhead of ndarray.sum (per-step checks)

@dataclass
class Level:
    """One priority level: equalities ``A x = b`` and/or inequalities ``lower ≤ C x ≤ upper``.

    ``A`` (m_e, n), ``b`` (m_e,); ``C`` (m_i, n), ``lower``/``upper`` (m_i,)
    with ±inf for a missing side (``lower=None``: −inf, ``upper=None``: +inf).
    Either part may be ``None``. Arrays are used as given (no copies): a
    resolver may refill them in place every step.
    """

    A: np.ndarray | None = None
    b: np.ndarray | None = None
    C: np.ndarray | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    name: str = ""
    # filled by check(): sizes and the rows with a finite upper / lower bound
    m_eq: int = field(default=0, init=False, repr=False)
    m_in: int = field(default=0, init=False, repr=False)
    iu: np.ndarray | None = field(default=None, init=False, repr=False)
    il: np.ndarray | None = field(default=None, init=False, repr=False)

    @classmethod
    def equality(cls, A, b, name: str = "") -> Level:
        return cls(A=A, b=b, name=name)

    @classmethod
    def inequality(cls, C, lower=None, upper=None, name: str = "") -> Level:
        return cls(C=C, lower=lower, upper=upper, name=name)

    def check(self, n: int) -> Level:
        """Validate against ``n`` variables; fill missing bounds with ±inf.

        Also records which bounds are finite: call it again after changing
        shapes or the finiteness of a bound (values may change freely).
        """
        label = f"level {self.name!r}" if self.name else "level"
        if (self.A is None) != (self.b is None):
            raise InputError(f"{label}: give both A and b (or neither)")
        if self.A is not None and self.b is not None:
            if self.A.ndim != 2 or self.A.shape[1] != n or self.b.shape != (self.A.shape[0],):
                raise ShapeError(
                    f"{label}: A must be (m, {n}) and b (m,), got A {self.A.shape}, b {self.b.shape}"
                )
            self.m_eq = self.A.shape[0]
        if self.C is not None:
            if self.C.ndim != 2 or self.C.shape[1] != n:
                raise ShapeError(f"{label}: C must be (m, {n}), got {self.C.shape}")
            m = self.C.shape[0]
            if self.lower is None:
                self.lower = np.full(m, -np.inf)
            if self.upper is None:
                self.upper = np.full(m, np.inf)
            if self.lower.shape != (m,) or self.upper.shape != (m,):
                raise ShapeError(
                    f"{label}: lower and upper must be ({m},), got {self.lower.shape}, {self.upper.shape}"
                )
            bad = np.flatnonzero(~(self.lower <= self.upper))
            if bad.size:
                i = int(bad[0])
                raise ThresholdError(
                    f"{label}: row {i} has lower {self.lower[i]} > upper {self.upper[i]} "
                    f"(or NaN); expected lower <= upper"
                )
            self.m_in = m
            self.iu = np.flatnonzero(self.upper < np.inf)
            self.il = np.flatnonzero(self.lower > -np.inf)
        elif self.lower is not None or self.upper is not None:
            raise InputError(f"{label}: bounds given without C")
        return self

    def equalities(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A (m_eq, n), b (m_eq,))`` of a level with equality rows.

        Raises
        ------
        InputError
            When the level has no equality rows.
        """
        if self.A is None or self.b is None:
            raise InputError(f"level {self.name!r} has no equality rows (A, b)")
        return self.A, self.b

    def inequalities(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(C (m_in, n), lower, upper (m_in,), iu, il)`` of a checked level with inequality rows.

        ``iu`` / ``il``: indices of the rows with a finite upper / lower bound.

        Raises
        ------
        InputError
            When the level has no inequality rows or :meth:`check` has not run.
        """
        C, lower, upper, iu, il = self.C, self.lower, self.upper, self.iu, self.il
        if C is None or lower is None or upper is None or iu is None or il is None:
            raise InputError(f"level {self.name!r} has no checked inequality rows (C, lower, upper)")
        return C, lower, upper, iu, il


def level_slack(level: Level, x: np.ndarray) -> np.ndarray:
    """w(x) = [A x − b ; C x − Π_[lower, upper](C x)] of one level, shape (m_e + m_i,)."""
    parts = []
    if level.A is not None:
        parts.append(level.A @ x - level.b)
    if level.C is not None:
        r = level.C @ x
        lower = -np.inf if level.lower is None else level.lower  # (None before Level.check: no bound)
        upper = np.inf if level.upper is None else level.upper
        parts.append(r - np.minimum(np.maximum(r, lower), upper))  # (np.clip, without its wrapper)
    return parts[0] if len(parts) == 1 else np.concatenate(parts) if parts else np.zeros(0)


def check_finite_levels(levels: Sequence[Level]) -> None:
    """NaN (or inf outside the bounds) in a level's data raises :class:`NonFiniteError` naming it.

    One sum per array (NaN and inf propagate through a sum); the entry is
    looked for only when a sum is not finite.
    """
    for k, level in enumerate(levels):
        total = 0.0
        bounds = 0.0
        if level.A is not None and level.b is not None:  # both or neither (Level.check)
            total += float(_sum(level.A, None)) + float(_sum(level.b))
        if level.C is not None:
            total += float(_sum(level.C, None))
            if level.lower is not None and level.upper is not None:  # filled by Level.check
                bounds = float(_sum(level.lower)) + float(_sum(level.upper))
        if math.isfinite(total) and not math.isnan(bounds):
            continue
        for what, M, inf_ok in (("A", level.A, False), ("b", level.b, False), ("C", level.C, False),
                                ("lower", level.lower, True), ("upper", level.upper, True)):
            if M is None:
                continue
            bad = np.isnan(M) if inf_ok else ~np.isfinite(M)
            if bad.any():
                where = tuple(int(i) for i in np.argwhere(bad)[0])
                label = level.name or f"level {k}"
                raise NonFiniteError(
                    f"hqp: {label} {what} holds {M[where]} at index {where[0] if len(where) == 1 else where}; "
                    f"a NaN in a task or constraint term never reaches the QP back-end"
                )
