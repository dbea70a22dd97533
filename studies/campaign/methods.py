"""The methods of a campaign: a catalogue of method ids, ``--add`` specs, validation.

A method is a :class:`redres.study.MethodSpec` (row id, registry name,
keyword parameters). The catalogue holds the method ids of the catalogues
registered in the entry-point group ``redres.methods`` (the paper's studies'
methods: ``ln``, ``vjwln``, ``gpm``, ``hqp-task-first``,
``hqp-constraints-first``, ``sns``, ``gwln``, ``dls``, ``pink``,
``pink-quadprog``) and ``vjwln-robust``; any registered resolver name is a
method id too (with its defaults).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from importlib import metadata

from redres.errors import InputError, RedresError, UnknownMethodError
from redres.resolver import available_resolvers, get_resolver_class, make_resolver
from redres.study import MethodSpec

__all__ = ["catalogue", "default_methods", "parse_method", "resolve_methods", "DEFAULT_METHOD_IDS", "METHODS_GROUP"]

#: The entry-point group of method catalogues (the paper's registers there).
METHODS_GROUP = "redres.methods"

#: The default methods, in report order; those whose resolver is not installed are skipped.
DEFAULT_METHOD_IDS = ("ln", "vjwln", "vjwln-robust", "gpm", "hqp-task-first", "hqp-constraints-first",
                      "sns", "gwln", "dls", "pink", "pink-quadprog")


def catalogue() -> dict[str, MethodSpec]:
    """Method id → spec: the catalogues of the ``redres.methods`` entry points (in name order), then ``vjwln-robust``.

    Raises
    ------
    InputError
        An entry point that fails to load or does not give MethodSpecs.
    """
    out: dict[str, MethodSpec] = {}
    for ep in sorted(metadata.entry_points(group=METHODS_GROUP), key=lambda e: e.name):
        for spec in _catalogue_of(ep):
            out.setdefault(spec.method, spec)
    out.setdefault("vjwln-robust", MethodSpec("vjwln-robust", "vjwln-robust", {}, "vjwln-robust"))
    return out


def _catalogue_of(ep: metadata.EntryPoint) -> list[MethodSpec]:
    try:
        obj = ep.load()
        specs = list(obj() if callable(obj) else obj)
    except Exception as exc:
        raise InputError(f"method catalogue {ep.name!r} ({ep.value}) of {METHODS_GROUP!r} failed to load: "
                         f"{type(exc).__name__}: {exc}") from exc
    bad = [s for s in specs if not isinstance(s, MethodSpec)]
    if bad:
        raise InputError(f"method catalogue {ep.name!r} ({ep.value}) holds {bad[0]!r}; expected MethodSpec objects")
    return specs


def default_methods() -> list[MethodSpec]:
    """The :data:`DEFAULT_METHOD_IDS` whose resolver is installed."""
    installed = set(available_resolvers())
    cat = catalogue()
    return [cat[m] for m in DEFAULT_METHOD_IDS if m in cat and cat[m].resolver in installed]


def parse_method(text: str) -> MethodSpec:
    """``RESOLVER``, ``ID=RESOLVER`` or ``ID=RESOLVER:{json parameters}`` → a MethodSpec.

    Raises
    ------
    InputError
        Parameters that are not a JSON object, or an empty id.
    """
    if not isinstance(text, str) or not text:
        raise InputError(f"a method spec must be a non-empty string, got {text!r}")
    head, sep, tail = text.partition("=")
    method, spec = (head, tail) if sep and ":" not in head else (None, text)
    resolver, _, raw = spec.partition(":")
    method = method if method is not None else resolver
    if not method or not resolver:
        raise InputError(f"method spec {text!r}: expected [ID=]RESOLVER[:JSON]")
    try:
        params = json.loads(raw) if raw else {}
    except json.JSONDecodeError as exc:
        raise InputError(f"method spec {text!r}: the parameters after ':' must be a JSON object ({exc})") from exc
    if not isinstance(params, dict):
        raise InputError(f"method spec {text!r}: the parameters after ':' must be a JSON object, got {raw}")
    return MethodSpec(method, resolver, params, method)


def _lookup(item) -> MethodSpec:
    if isinstance(item, MethodSpec):
        return item
    if not isinstance(item, str):
        raise InputError(f"a method must be a method id, a spec string or a MethodSpec, got {item!r}")
    cat = catalogue()
    if item in cat:
        return cat[item]
    if item in available_resolvers():
        return MethodSpec(item, item, {}, item)
    raise UnknownMethodError(item, set(cat) | set(available_resolvers()))


def resolve_methods(methods: Sequence | None = None, add: Iterable[str] = ()) -> list[MethodSpec]:
    """The campaign's methods: ``methods`` (ids or specs; default :func:`default_methods`)
    plus the ``add`` specs (``[ID=]RESOLVER[:JSON]``).

    Every resolver is looked up and built once with its parameters here, so a
    bad name or parameter is reported before anything runs.

    Raises
    ------
    UnknownMethodError, UnknownResolverError, InputError
        An unknown id or resolver, bad parameters, a repeated id, or no method.
    """
    specs = default_methods() if methods is None else [_lookup(m) for m in methods]
    specs += [parse_method(text) for text in add]
    if not specs:
        raise InputError("a campaign needs at least one method")
    seen: set[str] = set()
    for spec in specs:
        if spec.method in seen:
            raise InputError(f"method id {spec.method!r} is given twice; name one with ID=RESOLVER[:JSON]")
        seen.add(spec.method)
        get_resolver_class(spec.resolver)
        try:
            make_resolver(spec.resolver, **spec.params)
        except RedresError:
            raise
        except (TypeError, ValueError) as exc:
            raise InputError(f"method {spec.method!r}: bad parameters {spec.params}: {exc}") from exc
    return specs
