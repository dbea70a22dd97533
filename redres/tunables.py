"""Tunable parameters: what a method lets an optimizer change, and within which range.

A resolver class declares its tunables beside its constructor parameters, as
the class attribute ``tunables`` (a tuple of :class:`Tunable`; empty by
default), so that a plugin declares its own the same way::

    class MyResolver(RedundancyResolver):
        tunables = (Tunable("kp", 1.0, 100.0, "log"), Tunable("horizon", 0.01, 1.0, "log"))

        def __init__(self, *, kp=15.0, horizon=0.1): ...

Every tunable names a keyword parameter of the constructor
(:func:`check_tunables`); ``redres tune`` draws values in ``[low, high]``
(on a log scale for ``scale="log"``), and a tuned campaign refuses a value
outside that range (:func:`check_values`). A tunable's unit is its
parameter's (see the method's docstring).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .errors import InputError

__all__ = ["Tunable", "CLIK_GAINS", "SCALES", "TYPES", "tunables_of", "check_tunables", "check_values"]

#: How a tunable's range is sampled: uniformly in the value, or in its logarithm.
SCALES = ("linear", "log")
#: A tunable's Python type.
TYPES = ("float", "int")


@dataclass(frozen=True)
class Tunable:
    """One tunable constructor parameter: ``name``, range ``[low, high]``, ``scale`` and ``type``.

    Raises
    ------
    InputError
        An empty name, a range that is not finite with ``low < high``, a log
        scale with ``low ≤ 0``, an unknown scale or type, or integer bounds
        that are not integers for ``type="int"``.
    """

    name: str
    low: float
    high: float
    scale: str = "linear"
    type: str = "float"

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise InputError(f"a tunable's name must be a parameter name, got {self.name!r}")
        if self.scale not in SCALES:
            raise InputError(f"tunable {self.name!r}: scale must be one of {SCALES}, got {self.scale!r}")
        if self.type not in TYPES:
            raise InputError(f"tunable {self.name!r}: type must be one of {TYPES}, got {self.type!r}")
        ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                 for v in (self.low, self.high))
        if not ok or not self.low < self.high:
            raise InputError(f"tunable {self.name!r}: the range must be finite numbers low < high, "
                             f"got [{self.low!r}, {self.high!r}]")
        if self.scale == "log" and self.low <= 0:
            raise InputError(f"tunable {self.name!r}: a log scale needs low > 0, got {self.low!r}")
        if self.type == "int" and not (float(self.low).is_integer() and float(self.high).is_integer()):
            raise InputError(f"tunable {self.name!r}: an int tunable needs integer bounds, "
                             f"got [{self.low!r}, {self.high!r}]")

    def check(self, value: Any, what: str) -> int | float:
        """``value`` if it is of this tunable's type and inside ``[low, high]``, else :class:`InputError`."""
        kinds = (int,) if self.type == "int" else (int, float)
        if isinstance(value, bool) or not isinstance(value, kinds) or not math.isfinite(value):
            raise InputError(f"{what}: {self.name} = {value!r} is not a finite {self.type}")
        if not self.low <= value <= self.high:
            raise InputError(f"{what}: {self.name} = {value!r} is outside its declared range "
                             f"[{self.low!r}, {self.high!r}]")
        return value

    def to_json(self) -> dict:
        """``{"name", "low", "high", "scale", "type"}``."""
        return {"name": self.name, "low": self.low, "high": self.high, "scale": self.scale, "type": self.type}


def tunables_of(cls: type) -> dict[str, Tunable]:
    """The tunables ``cls`` declares (its ``tunables`` attribute), by name, checked by :func:`check_tunables`."""
    check_tunables(cls)
    return {t.name: t for t in getattr(cls, "tunables", ())}


def check_tunables(cls: type) -> None:
    """Raise :class:`InputError` unless every tunable of ``cls`` is a constructor keyword (each once)."""
    declared = getattr(cls, "tunables", ())
    where = getattr(cls, "name", "") or cls.__name__
    if not isinstance(declared, tuple) or not all(isinstance(t, Tunable) for t in declared):
        raise InputError(f"resolver {where!r}: tunables must be a tuple of redres.tunables.Tunable, got {declared!r}")
    names = [t.name for t in declared]
    if len(set(names)) != len(names):
        raise InputError(f"resolver {where!r} declares a tunable twice: {names}")
    accepted = {name for name, p in inspect.signature(cls).parameters.items()
                if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
    missing = [n for n in names if n not in accepted]
    if missing:
        raise InputError(f"resolver {where!r} declares tunables {missing} that are not constructor parameters "
                         f"(accepted: {sorted(accepted)})")


def check_values(cls: type, values: Mapping[str, Any], what: str) -> dict[str, int | float]:
    """``values`` (name → value) if each names a tunable of ``cls`` and lies in its range, else :class:`InputError`.

    ``what`` names where the values come from, for the message (e.g. ``"params.json: sns, case1"``).
    """
    declared = tunables_of(cls)
    if not isinstance(values, Mapping):
        raise InputError(f"{what}: expected an object of parameter values, got {values!r}")
    unknown = sorted(set(values) - set(declared))
    if unknown:
        raise InputError(f"{what}: {unknown} are not tunables of this method (its tunables: {sorted(declared)})")
    return {name: declared[name].check(value, what) for name, value in sorted(values.items())}


#: The CLIK gains K_P [1/s²] and K_D [1/s] (eq. 42) most second-order methods take as ``kp``, ``kd``
#: (the paper's 15 and 7 inside), on a log scale.
CLIK_GAINS = (Tunable("kp", 1.0, 100.0, "log"), Tunable("kd", 1.0, 50.0, "log"))
