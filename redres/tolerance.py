"""The success tolerance: the one threshold every verdict of redres uses.

A constraint row is *kept* at a sample when its margin (``c − threshold``, in
the row's units) is ≥ −tol, with tol the tolerance of the row's constraint
family (the ``family`` of its block; the same names as the
``max_violation_<family>`` columns): rad for ``position`` (joint limits),
rad/s for ``velocity``, m for ``task-space`` and ``collision``, N·m for
``torque``. A family not in the table takes the policy's default.

The defaults are 1e-9 in every unit: far below anything physical, above the
round-off of a QP back-end that stops *at* a bound. A method's own declared
tolerance (:attr:`redres.resolver.RedundancyResolver.constraint_tolerance`,
e.g. Pink's 0.01) is reported beside its verdict by the reports, never used
in its place: every method is judged by the same policy.

:data:`SUCCESS_TOLERANCE` is the policy of every report unless one is given
(``redres campaign --tolerance``); :func:`parse_tolerance` reads the command
line's form, ``1e-6`` (every family) or ``position=1e-6,task-space=1e-4``
(the others keep the default).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError

__all__ = ["DEFAULT_TOLERANCE", "FAMILY_UNITS", "TOLERANCE_SWEEP", "TolerancePolicy", "SUCCESS_TOLERANCE",
           "parse_tolerance"]

#: The default tolerance of every constraint family, in its own units.
DEFAULT_TOLERANCE = 1e-9
#: The unit of each constraint family's margins (a plugin's family not listed here: "its units").
FAMILY_UNITS = {"position": "rad", "velocity": "rad/s", "task-space": "m", "collision": "m", "torque": "N·m"}
#: The tolerances of the success-rate-against-tolerance tables of the campaign reports.
TOLERANCE_SWEEP = (1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2)


def _check(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(value) or value < 0:
        raise InputError(f"{what} must be a finite number ≥ 0 (in the family's units), got {value!r}")
    return float(value)


@dataclass(frozen=True)
class TolerancePolicy:
    """Tolerance per constraint family (``by_family``), ``default`` for the others; all ≥ 0."""

    default: float = DEFAULT_TOLERANCE
    by_family: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "default", _check(self.default, "the default success tolerance"))
        if not isinstance(self.by_family, Mapping):
            raise InputError(f"by_family must map constraint families to tolerances, got {self.by_family!r}")
        checked = {}
        for family, value in sorted(self.by_family.items()):
            if not isinstance(family, str) or not family:
                raise InputError(f"a constraint family must be a non-empty name, got {family!r}")
            checked[family] = _check(value, f"the success tolerance of {family!r}")
        object.__setattr__(self, "by_family", checked)

    def of(self, family: str) -> float:
        """The tolerance of one constraint family [its units]."""
        return self.by_family.get(family, self.default)

    def rows(self, families: Sequence[str]) -> np.ndarray:
        """The tolerance of each constraint row (r,), from the rows' families."""
        return np.array([self.of(f) for f in families], dtype=float)

    @property
    def uniform(self) -> bool:
        """True when every family has the default."""
        return all(v == self.default for v in self.by_family.values())

    def label(self) -> str:
        """A compact, parseable form: ``1e-09`` or ``position=1e-06,default=1e-09`` (the runs' column)."""
        if self.uniform:
            return f"{self.default:g}"
        return ",".join([f"{f}={v:g}" for f, v in self.by_family.items()] + [f"default={self.default:g}"])

    def describe(self) -> str:
        """The sentence the reports print: ``1e-09 in every unit (rad, rad/s, m, N·m)``, or per family."""
        if self.uniform:
            return f"{self.default:g} in every unit (rad, rad/s, m, N·m)"
        parts = [f"{f} {v:g} {FAMILY_UNITS.get(f, '(its units)')}" for f, v in self.by_family.items()]
        return ", ".join(parts) + f", {self.default:g} for the other families"

    def to_json(self) -> dict:
        """``{"default": …, "by_family": {…}}`` (campaign.json's ``tolerance``)."""
        return {"default": self.default, "by_family": dict(self.by_family)}

    @classmethod
    def from_json(cls, data: Mapping | None) -> TolerancePolicy:
        """The policy :meth:`to_json` wrote; the defaults for None (a campaign that recorded none)."""
        if data is None:
            return SUCCESS_TOLERANCE
        return cls(data.get("default", DEFAULT_TOLERANCE), data.get("by_family", {}))


#: The policy of every verdict unless another is given: 1e-9 in every unit.
SUCCESS_TOLERANCE = TolerancePolicy()


def parse_tolerance(text: str | float | TolerancePolicy | None) -> TolerancePolicy:
    """The policy of a command-line value.

    ``None`` → the defaults; ``1e-6`` → every family; ``"position=1e-6,task-space=1e-4"`` → those
    (``default=…`` sets the others); a policy as it is. Raises :class:`InputError` naming the bad part.
    """
    if text is None:
        return SUCCESS_TOLERANCE
    if isinstance(text, TolerancePolicy):
        return text
    if not isinstance(text, str):
        return TolerancePolicy(_check(text, "the success tolerance"))
    if "=" not in text:
        try:
            number = float(text)
        except ValueError:
            raise InputError(f"a success tolerance must be a number or FAMILY=VALUE,..., got {text!r}") from None
        return TolerancePolicy(number)
    default, by_family = DEFAULT_TOLERANCE, {}
    for part in text.split(","):
        name, sep, value = part.strip().partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not sep or not name or not math.isfinite(number) or number < 0:
            raise InputError(f"expected FAMILY=VALUE with a number ≥ 0 in the success tolerance, got {part!r} "
                             f"(families: {', '.join(FAMILY_UNITS)}, or default)")
        if name == "default":
            default = number
        else:
            by_family[name] = number
    return TolerancePolicy(default, by_family)

