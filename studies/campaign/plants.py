"""The plants of a campaign: ``--plant NAME[:JSON]`` specs, their labels, and one fresh plant per run.

A run's plant is recorded as two columns: ``plant`` (the name) and
``plant_params`` (the parameters given, JSON with sorted keys: ``{}`` for a
name alone, its defaults). A plant with a ``seed`` parameter (``sensed``)
takes the run's scenario seed unless the parameters name one, so each
scenario has its own noise and a run is the same wherever it is computed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from redres.errors import InputError
from redres.plants import Plant, get_plant_class, make_plant, parse_plant

__all__ = ["PlantSpec", "DEFAULT_PLANT", "resolve_plants", "plant_label", "build_plant", "check_plants",
           "SENSED_REALISTIC", "PLANTS_CAMPAIGN", "plants_campaign_args"]


@dataclass(frozen=True)
class PlantSpec:
    """One plant of a campaign: its registered ``name`` and the ``params`` given (JSON, sorted keys)."""

    name: str
    params: str = "{}"

    @property
    def label(self) -> str:
        """How the report names it: ``exact``, ``sensed(delay=1, noise_q=0.0001)``."""
        return plant_label(self.name, self.params)


DEFAULT_PLANT = PlantSpec("exact")


def plant_label(name: str, params: str) -> str:
    """``name`` alone, or ``name(key=value, ...)`` with the parameters given."""
    given = json.loads(params) if params else {}
    return name if not given else f"{name}({', '.join(f'{k}={v}' for k, v in sorted(given.items()))})"


def resolve_plants(specs) -> list[PlantSpec]:
    """The campaign's plants from ``NAME[:JSON]`` texts (None or empty: ``exact``), each checked now.

    Raises
    ------
    InputError
        An unknown plant, an unknown parameter or a bad value (naming it), or a plant given twice.
    """
    if specs is None or isinstance(specs, str):
        specs = [] if specs is None else [specs]
    out: list[PlantSpec] = []
    for text in specs:
        if not isinstance(text, str):
            raise InputError(f"a plant is NAME or NAME:JSON, got {text!r} ({type(text).__name__})")
        parse_plant(text)  # every parameter checked here, before any run
        name, _, raw = text.partition(":")
        given: dict[str, Any] = json.loads(raw) if raw else {}
        spec = PlantSpec(name.strip(), json.dumps(given, sort_keys=True))
        if spec in out:
            raise InputError(f"plant {spec.label!r} is given twice")
        out.append(spec)
    return out or [DEFAULT_PLANT]


def build_plant(name: str, params: str, seed: int) -> Plant:
    """A fresh plant for one run (``seed``: the scenario's, unless ``params`` names one)."""
    given = json.loads(params) if params else {}
    if "seed" in get_plant_class(name).defaults and "seed" not in given:
        given["seed"] = int(seed)
    return make_plant(name, **given)


def check_plants(pairs, seed: int, specs) -> None:
    """Refuse (InputError naming the robot) a plant that cannot move a (family, robot) pair's robot, before any run.

    Each pair's scenario for ``seed`` is built once (a family that fails to build is left to its rows).
    """
    for spec in specs:
        plant = build_plant(spec.name, spec.params, seed)
        for family, robot in pairs:
            try:
                inst, _ = family.build(seed, robot)
            except Exception:  # a family's bug: every row will say so
                continue
            try:
                plant.check_robot(inst.robot)
            except InputError as exc:
                raise InputError(f"plant {spec.label!r} cannot run {family.name} / {robot}: {exc} "
                                 "(nothing was computed)") from None


#: ``sensed`` as a real arm's joint sensing: σ 1e-4 rad on q (encoder and elasticity noise, about 0.006°),
#: σ 1e-3 rad/s on q̇ (a filtered velocity estimate) and one period of delay on the command.
SENSED_REALISTIC = 'sensed:{"delay": 1, "noise_dq": 0.001, "noise_q": 0.0001}'

#: The committed campaign across plants, ``reports/campaign-plants/``: Case I and the Panda under the
#: perfect robot, realistic sensing and rigid-body dynamics (the ``dynamic`` plant's defaults), every
#: method that accepts each family, 25 seeds. Run it with ``redres campaign`` and these arguments
#: (:func:`plants_campaign_args`).
PLANTS_CAMPAIGN = ("--family", "case1", "urdf", "--robot", "panda", "--plant", "exact", SENSED_REALISTIC,
                   "dynamic")


def plants_campaign_args(out: str = "reports/campaign-plants", seeds: int = 25) -> list[str]:
    """The ``redres campaign`` arguments of :data:`PLANTS_CAMPAIGN` into ``out`` with ``seeds`` seeds."""
    return [*PLANTS_CAMPAIGN, "--seeds", str(seeds), "--out", out]
