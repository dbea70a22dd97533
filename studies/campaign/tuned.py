"""Tuned campaigns: the parameter file of ``redres tune`` and the tuned variants of methods.

``redres tune --out DIR`` writes ``DIR/params.json`` (:func:`params_document`)::

    {"params": {method: {family: {parameter: value}}},   # the best trial of each (method, family)
     "best": {method: {family: {"trial", "objective", "success_rate", "iae_median"}}},
     "resolvers": {method: resolver}, "tunables": {method: [Tunable.to_json(), ...]},
     "training_seeds": [...], "robots": {family: [...]}, "trials": N, "batch": B,
     "sampler": {"name": "TPESampler", "seed": S}, "objective": "...", "duration": s, "tolerance": "..."}

and nothing that differs between two identical tunes (no path, time, host or
command line: those are in ``DIR/tune.json``). ``redres campaign --params
DIR/params.json`` runs, beside each method ``M`` of the file, its tuned
variant ``M@tuned`` (:func:`tuned_id`) on every family: ``M``'s parameters
updated by that family's tuned ones (:func:`tuned_methods`). It refuses, before
anything runs, a test seed among the training seeds (:func:`check_held_out`),
a value outside its tunable's declared range, a family the file has no
parameters for (:func:`read_params`).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from redres.errors import InputError
from redres.resolver import get_resolver_class
from redres.study import MethodSpec
from redres.tunables import check_values

__all__ = ["PARAMS_FILE", "TRIALS_FILE", "TUNE_FILE", "TUNED", "tuned_id", "params_document", "read_params",
           "check_held_out", "tuned_methods", "tuned_campaign", "copy_tuning"]

PARAMS_FILE = "params.json"
#: Every trial of a tune, one row each (``redres_studies.tune``); the report's sensitivity table reads it.
TRIALS_FILE = "trials.parquet"
#: A tune's settings and the provenance of its sessions (commands, code, machine).
TUNE_FILE = "tune.json"
#: The suffix of a method's tuned variant.
TUNED = "@tuned"


def tuned_id(method: str) -> str:
    """The method id of ``method``'s tuned variant (``sns`` → ``sns@tuned``)."""
    return method + TUNED


def params_document(fields: dict) -> str:
    """``fields`` as params.json's text: sorted keys, two-space indents, a final newline (byte-stable)."""
    return json.dumps(fields, indent=2, sort_keys=True, allow_nan=False) + "\n"


def _is_seed(s) -> bool:
    return isinstance(s, int) and not isinstance(s, bool) and s >= 0


def read_params(path: str | os.PathLike) -> dict:
    """The document of a params.json written by ``redres tune``, every value checked.

    Raises
    ------
    InputError
        A file that cannot be read or is not such a document, an unknown
        resolver, a parameter that is not a tunable of its method, or a value
        outside its declared range.
    """
    where = str(path)
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"--params {where!r}: cannot read a JSON parameter file ({exc})") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("params"), dict) \
            or not isinstance(doc.get("resolvers"), dict):
        raise InputError(f"--params {where!r} is not a parameter file of `redres tune` (expected an object with "
                         "'params': {method: {family: {parameter: value}}} and 'resolvers')")
    seeds = doc.get("training_seeds")
    if not isinstance(seeds, list) or not seeds or not all(_is_seed(s) for s in seeds):
        raise InputError(f"--params {where!r}: 'training_seeds' must be a non-empty list of seeds, got {seeds!r}")
    for method, families in doc["params"].items():
        resolver = doc["resolvers"].get(method)
        if not isinstance(resolver, str):
            raise InputError(f"--params {where!r}: method {method!r} has no resolver in 'resolvers'")
        if not isinstance(families, dict) or not families:
            raise InputError(f"--params {where!r}: method {method!r} must map families to parameters, "
                             f"got {families!r}")
        cls = get_resolver_class(resolver)
        for family, values in families.items():
            check_values(cls, values, f"--params {where!r}: {method}, family {family}")
    return doc


def check_held_out(doc: dict, seeds: list[int], path: str | os.PathLike) -> None:
    """Raise :class:`InputError` when a test seed of ``seeds`` is among the training seeds of ``doc``."""
    common = sorted(set(seeds) & set(doc["training_seeds"]))
    if common:
        shown = ", ".join(map(str, common[:10])) + (" …" if len(common) > 10 else "")
        raise InputError(f"the test seeds must be held out from the training seeds of {str(path)!r}: "
                         f"{len(common)} are among them ({shown}); give seeds disjoint from "
                         f"{min(doc['training_seeds'])}…{max(doc['training_seeds'])} (e.g. --seed-range)")


def tuned_methods(doc: dict, specs: list[MethodSpec], families: list[str],
                  path: str | os.PathLike) -> tuple[list[MethodSpec], dict[str, dict[str, dict]]]:
    """The tuned variants of the ``specs`` that ``doc`` tunes, and their parameters per family.

    Returns ``(variants, family_params)``: one :class:`MethodSpec` ``M@tuned``
    per method ``M`` of ``specs`` found in ``doc`` (its default parameters), and
    ``{"M@tuned": {family: {**M's parameters, **tuned}}}``, what each run uses.

    Raises
    ------
    InputError
        No method of ``specs`` in ``doc``, a method tuned as another resolver,
        or a family of the campaign without tuned parameters for a method.
    """
    variants, family_params = [], {}
    for spec in specs:
        tuned = doc["params"].get(spec.method)
        if tuned is None:
            continue
        if doc["resolvers"][spec.method] != spec.resolver:
            raise InputError(f"--params {str(path)!r} tuned {spec.method!r} as resolver "
                             f"{doc['resolvers'][spec.method]!r}, but this campaign's {spec.method!r} is "
                             f"{spec.resolver!r}")
        missing = [f for f in families if f not in tuned]
        if missing:
            raise InputError(f"--params {str(path)!r} has no tuned parameters of {spec.method!r} for the "
                             f"families {missing} (it has {sorted(tuned)}); tune them, or run other --family")
        label = tuned_id(spec.method)
        variants.append(MethodSpec(label, spec.resolver, dict(spec.params), label))
        family_params[label] = {f: {**spec.params, **tuned[f]} for f in families}
    if not variants:
        raise InputError(f"--params {str(path)!r} tunes none of this campaign's methods "
                         f"{[s.method for s in specs]} (it tunes {sorted(doc['params'])})")
    return variants, family_params


def tuned_campaign(doc: dict, path: str | os.PathLike, specs: list[MethodSpec], seeds: list[int],
                   families: list[str]) -> tuple[list[MethodSpec], dict[str, dict[str, dict]]]:
    """``specs`` followed by their tuned variants, and the variants' parameters per family
    (:func:`tuned_methods`), once the seeds are checked to be held out (:func:`check_held_out`)."""
    check_held_out(doc, seeds, path)
    variants, family_params = tuned_methods(doc, specs, families, path)
    return [*specs, *variants], family_params


def copy_tuning(path: str | os.PathLike, folder: Path) -> None:
    """Copy ``path`` (a params.json) and the trials and tune.json beside it into ``folder`` (the
    campaign's own copy, which its report reads)."""
    folder.mkdir(parents=True, exist_ok=True)
    source = Path(path)
    shutil.copyfile(source, folder / PARAMS_FILE)
    for name in (TRIALS_FILE, TUNE_FILE):
        if (source.parent / name).exists():
            shutil.copyfile(source.parent / name, folder / name)
