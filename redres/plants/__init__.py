"""Plants: what a closed loop runs its controller against, as plugins.

A plant holds the robot's true state, says what the controller measures of
it, and moves it under each command (:class:`Plant`). Plants are found like
resolvers: every entry point of the group ``redres.plants`` (an object that
is a :class:`Plant` subclass), plus those registered at run time with
:func:`register_plant`. Built in:

- ``exact`` (:class:`ExactPlant`, the default): today's perfect robot;
- ``sensed`` (:class:`SensedPlant`): noise and quantization on the measured
  state, a delay of whole periods on the command;
- ``model-error`` (:class:`ModelErrorPlant`): the true robot's joint
  placements perturbed (a calibration error), the verdicts on the true robot;
- ``dynamic`` (:class:`DynamicPlant`): rigid-body dynamics (Pinocchio's ABA)
  under a computed-torque joint controller, saturated torques, friction;
- ``mujoco`` (:class:`~redres.plants.mujoco.MujocoPlant`, the optional extra
  ``redres[mujoco]``): the same joint controller on the robot in MuJoCo.

Each plant has defaults (a name alone runs) and takes parameters as
``NAME:JSON`` (:func:`parse_plant`), e.g. ``sensed:{"noise_q": 1e-4, "delay": 1}``.
"""

from __future__ import annotations

import inspect
import json
from importlib import metadata
from typing import Any

from ..errors import InputError
from .base import Plant
from .dynamic import DynamicPlant
from .exact import ExactPlant
from .model_error import ModelErrorPlant
from .sensed import SensedPlant

__all__ = ["PLANT_GROUP", "Plant", "ExactPlant", "SensedPlant", "ModelErrorPlant", "DynamicPlant",
           "available_plants", "get_plant_class",
           "make_plant", "parse_plant", "register_plant"]

#: Entry-point group of the plants.
PLANT_GROUP = "redres.plants"

_registered: dict[str, type[Plant]] = {}
_entry_points: dict[str, metadata.EntryPoint] | None = None


def _discover() -> dict[str, metadata.EntryPoint]:
    global _entry_points
    if _entry_points is None:
        _entry_points = {ep.name: ep for ep in metadata.entry_points(group=PLANT_GROUP)}
    return _entry_points


def register_plant(cls: type[Plant], name: str | None = None) -> type[Plant]:
    """Register a plant class at run time (usable as a decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Plant)):
        raise InputError(f"only redres.plants.Plant subclasses can be registered, got {cls!r}")
    _registered[name or cls.name] = cls
    return cls


def available_plants() -> list[str]:
    """Names of every plant: entry points and run-time registrations, sorted."""
    return sorted(set(_discover()) | set(_registered))


def get_plant_class(name: str) -> type[Plant]:
    """The class registered under ``name``; an unknown name lists the valid ones."""
    if name in _registered:
        return _registered[name]
    eps = _discover()
    if name not in eps:
        raise InputError(f"unknown plant {name!r} (available: {', '.join(available_plants())})")
    try:
        cls = eps[name].load()
    except Exception as exc:
        raise InputError(f"plant plugin {name!r} ({eps[name].value}) failed to load: "
                         f"{type(exc).__name__}: {exc}") from exc
    if not (isinstance(cls, type) and issubclass(cls, Plant)):
        raise InputError(f"entry point {name!r} ({eps[name].value}) is not a redres.plants.Plant subclass")
    _registered[name] = cls
    return cls


def make_plant(name: str, **params: Any) -> Plant:
    """The plant ``name`` with ``params`` (the others at their defaults), every parameter checked.

    Raises
    ------
    InputError
        An unknown plant, an unknown parameter (the accepted ones listed) or a bad value.
    """
    cls = get_plant_class(name)
    accepted = [p for p in inspect.signature(cls.__init__).parameters if p != "self"] if cls.defaults else []
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise InputError(f"plant {name!r} has no parameter {unknown[0]!r} "
                         f"(accepted: {', '.join(accepted) if accepted else 'none'})")
    return cls(**params)


def parse_plant(spec: str | Plant | None) -> Plant:
    """A plant from ``NAME`` or ``NAME:JSON`` (a JSON object of parameters); None is ``exact``.

    Raises
    ------
    InputError
        Bad JSON, parameters that are not an object, or what :func:`make_plant` refuses.
    """
    if spec is None:
        return ExactPlant()
    if isinstance(spec, Plant):
        return spec
    if not isinstance(spec, str):
        raise InputError(f"a plant is a name or NAME:JSON, got {spec!r} ({type(spec).__name__})")
    name, sep, text = spec.partition(":")
    params: Any = {}
    if sep:
        try:
            params = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"plant {name!r}: the parameters {text!r} are not JSON ({exc})") from None
        if not isinstance(params, dict):
            raise InputError(f"plant {name!r}: the parameters must be a JSON object, got {text!r}")
    return make_plant(name.strip(), **params)
