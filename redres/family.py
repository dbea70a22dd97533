"""Scenario families and their registry: a seed turns into one random scenario, deterministically.

A :class:`Family` wraps a *draw* function ``draw(rng, robot) -> ScenarioInstance``
(or ``(ScenarioInstance, extra parameters)``). :meth:`Family.build` gives it
``rng = numpy.random.default_rng(numpy.random.SeedSequence(seed))``, so a
scenario depends only on (family, robot, seed): no global random state, the
same numbers in any process, on any worker, in any order. A study's
:class:`~redres.study.Scenario` is a family at one seed
(:meth:`Family.scenario`).

Families are plugins, like resolvers and commands: each is an entry point of
the group ``redres.families`` naming a :class:`Family` (or a callable of no
arguments returning one), read by :func:`available_families` and by the CLI
(``redres campaign --help`` lists them); :func:`register_family` adds one at
run time. The families the project ships register through the same group.

Units: rad, rad/s, m, s.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np

from .errors import FamilyUnavailableError, InputError, UnknownFamilyError
from .study import Scenario, ScenarioInstance

__all__ = ["Family", "ENTRY_POINT_GROUP", "available_families", "get_family", "register_family"]

ENTRY_POINT_GROUP = "redres.families"


@dataclass(frozen=True)
class Family:
    """A named family of random scenarios.

    Parameters
    ----------
    name : str
        The family's name (``--family``).
    draw : callable ``(rng: numpy.random.Generator, robot: str) -> ScenarioInstance``
        or ``-> (ScenarioInstance, dict)``. It must draw every random number
        from ``rng``; the dict holds extra scenario parameters to record
        (numbers, strings or vectors).
    description : str
        One line for the report.
    robots : tuple of str
        The robots it accepts (``--robot``); the first is the default.
    ranges : mapping
        Parameter name → the range it is drawn from, as text (documentation).
    """

    name: str
    draw: Callable
    description: str = ""
    robots: tuple[str, ...] = ("default",)
    ranges: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self):
        if not (isinstance(self.name, str) and self.name):
            raise InputError(f"a family needs a non-empty name, got {self.name!r}")
        if not callable(self.draw):
            raise InputError(f"family {self.name!r}: draw must be callable, got {self.draw!r}")
        if not self.robots or not all(isinstance(r, str) and r for r in self.robots):
            raise InputError(f"family {self.name!r}: robots must be non-empty names, got {self.robots!r}")

    def build(self, seed: int, robot: str | None = None) -> tuple[ScenarioInstance, dict]:
        """The scenario of ``seed`` and its parameters (JSON-ready scalars and strings).

        Parameters always present: ``q0`` (JSON list [rad]), ``duration`` [s]
        (the trajectory's), ``dt`` [s], ``radius`` [m] (NaN when the
        trajectory has none), then the family's own.

        Raises
        ------
        InputError
            A negative or non-integer seed, a robot the family does not
            accept, or a draw that does not return a ScenarioInstance.
        """
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError(f"a seed must be an integer ≥ 0, got {seed!r}")
        robot = self.robots[0] if robot is None else robot
        if robot not in self.robots:
            raise InputError(f"family {self.name!r} takes the robots {list(self.robots)}, got {robot!r}")
        rng = np.random.default_rng(np.random.SeedSequence(int(seed)))
        out = self.draw(rng, robot)
        inst, extra = out if isinstance(out, tuple) else (out, {})
        if not isinstance(inst, ScenarioInstance):
            raise InputError(f"family {self.name!r} must return a ScenarioInstance, got {type(inst).__name__}")
        described = inst.trajectory.describe()
        params = {
            "q0": _json(inst.q0),
            "duration": float(described.get("duration", np.nan)),
            "dt": float(inst.dt),
            "radius": float(described.get("radius", np.nan)),
        }
        params.update({key: _json(value) for key, value in dict(extra).items()})
        return inst, params

    def scenario(self, seed: int, robot: str | None = None) -> Scenario:
        """The family at one seed as a study's :class:`~redres.study.Scenario` (its parameters as settings)."""
        robot = self.robots[0] if robot is None else robot
        _, params = self.build(seed, robot)
        return Scenario(f"{self.name}-{robot}-{seed}", f"{self.description} (seed {seed}, {robot})",
                        lambda: self.build(seed, robot)[0], {"family": self.name, "robot": robot, "seed": int(seed),
                                                             **params})


def _json(value):
    """A scenario parameter as a scalar (float, int, str) or a JSON list (exact reprs)."""
    if isinstance(value, (str, bool, int, float)):
        return value
    arr = np.asarray(value)
    if arr.ndim == 0:
        return arr.item()
    return json.dumps(arr.tolist())


# ---------------------------------------------------------------- registry

_registered: dict[str, Family] = {}
_loaded: dict[str, Family] | None = None


def _load(ep: metadata.EntryPoint) -> Family:
    try:
        obj = ep.load()
        family = obj() if callable(obj) and not isinstance(obj, Family) else obj
    except Exception as exc:
        raise FamilyUnavailableError(
            f"family plugin {ep.name!r} ({ep.value}) failed to load: {type(exc).__name__}: {exc}") from exc
    if not isinstance(family, Family):
        raise FamilyUnavailableError(f"entry point {ep.name!r} ({ep.value}) of {ENTRY_POINT_GROUP!r} is not a "
                                     f"redres.Family (got {type(family).__name__})")
    if family.name != ep.name:
        raise FamilyUnavailableError(f"entry point {ep.name!r} ({ep.value}) names a family called {family.name!r}; "
                                     "expected the entry point's name")
    return family


def _discovered() -> dict[str, Family]:
    global _loaded
    if _loaded is None:
        _loaded = {ep.name: _load(ep) for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    return _loaded


def register_family(family: Family) -> Family:
    """Add ``family`` under its name at run time (replacing one of the same name); returns it."""
    if not isinstance(family, Family):
        raise InputError(f"register_family takes a redres.Family, got {type(family).__name__}")
    _registered[family.name] = family
    return family


def available_families() -> dict[str, Family]:
    """Name → family: the ``redres.families`` entry points and run-time registrations, sorted by name.

    Raises
    ------
    FamilyUnavailableError
        An entry point that fails to load or does not name a Family.
    """
    found = {**_discovered(), **_registered}
    return {name: found[name] for name in sorted(found)}


def get_family(name: str | Family) -> Family:
    """The family called ``name`` (a Family is returned as is); lists the valid names if unknown."""
    if isinstance(name, Family):
        return name
    families = available_families()
    if name not in families:
        raise UnknownFamilyError(str(name), list(families))
    return families[name]
