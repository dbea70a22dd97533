"""``redres``: the command line, a small core that application layers extend.

The core has two commands of its own: ``redres list`` (every registered
resolver, its order, a one-line description, how it takes a task stack, and whether it enforces
constraints) and ``redres warm-up`` (compile the numba kernels now, :mod:`redres.warmup`).
Every other command is a plugin: an entry point in the group
``redres.commands`` whose object is a callable ``register(subparsers)`` that
adds one subparser and sets ``func=handler`` with ``handler(args) -> int``.
The paper's ``redres reproduce`` and ``redres bench`` are registered that
way by ``redres_studies.commands``; a command that fails to load is listed
with its error instead of stopping the others.

Exit status: 0 on success, 2 on a redres error (bad arguments, a bad output
directory, ...), 130 on an interrupt (Ctrl-C), one line on stderr each time.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from importlib import metadata
from pathlib import Path

from .errors import InputError, RedresError
from .resolver import available_resolvers, get_resolver_class

__all__ = ["COMMAND_GROUP", "build_parser", "main", "output_directory", "registry_help", "HelpFormatter",
           "RawEpilogFormatter"]

#: Entry-point group of the commands that application layers add.
COMMAND_GROUP = "redres.commands"


def output_directory(path: str | os.PathLike) -> Path:
    """Check (and create) a command's output directory before any work is done.

    Parameters
    ----------
    path : the directory; created with its parents when missing.

    Returns
    -------
    The directory as a :class:`~pathlib.Path`.

    Raises
    ------
    InputError
        ``path`` is empty, is a file, cannot be created, or is not writable.
    """
    if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        raise InputError(f"--out must name a directory, got {path!r} (an empty name would be the current "
                         "directory; give '.' for that)")
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} is not a directory (it is a file); give a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass  # the real test of writability (os.access is blind to read-only mounts)
    except OSError as exc:
        raise InputError(f"--out {str(out)!r} is not a writable directory: {exc.strerror or exc}") from exc
    return out


class _Listed:
    """A text computed when printed: the names of a registry, read only when ``--help`` is shown."""

    def __init__(self, names: Callable[[], Iterable[str]]):
        self._names = names

    def __str__(self) -> str:
        return ", ".join(self._names())


class HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter that never breaks a name at its hyphen (``dual-arm``, ``hqp-task-first``)."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        import textwrap

        return textwrap.wrap(" ".join(text.split()), width, break_on_hyphens=False)


class RawEpilogFormatter(HelpFormatter):
    """:class:`HelpFormatter` that prints a text of several lines (an epilog's list) as it is."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def registry_help(action: argparse.Action, **lists: Callable[[], Iterable[str]]) -> argparse.Action:
    """Let ``action``'s help name registries: ``%(NAME)s`` expands to ``", ".join(lists[NAME]())``.

    The registries are read when the help is printed (argparse formats the help
    with the action's attributes), never when the parser is built, so help lists
    stay exactly what is registered without loading plugins on every command.
    """
    for name, names in lists.items():
        setattr(action, name, _Listed(names))
    return action


def _cmd_list(args: argparse.Namespace) -> int:
    rows = []
    for name in available_resolvers():
        try:
            cls = get_resolver_class(name)
        except RedresError as exc:
            rows.append((name, "?", f"unavailable: {exc}"))
            continue
        order = "q̈ (2nd order)" if cls.order == 2 else "q̇ (1st order)"
        # the declared tolerance is the method's own claim; verdicts use the success tolerance (redres.tolerance)
        note = (f" [enforces constraints, declared tolerance {cls.constraint_tolerance:g}]"
                if cls.enforces_constraints else " [no guarantee: does not enforce constraints]")
        stacks = getattr(cls, "task_stacks", "none")
        if stacks != "none":
            note += f" [task stacks: {'strict priority' if stacks == 'priority' else 'by weights, not strict'}]"
        rows.append((name, order, cls.description + note))
    width = max((len(r[0]) for r in rows), default=0)
    for name, order, desc in rows:
        print(f"{name:<{width}}  {order:<15} {desc}")
    return 0


def _cmd_warm_up(args: argparse.Namespace) -> int:
    from .warmup import warm_up

    done = warm_up(lambda line: print(line, file=sys.stderr, flush=True))
    print(f"redres warm-up: {done['compiled']} of {done['kernels']} kernels compiled or loaded from numba's "
          f"cache in {done['seconds']:.1f} s (the rest serve rare branches)", file=sys.stderr)
    return 0


def _add_plugin_commands(sub: argparse._SubParsersAction) -> list[str]:
    """Load every entry point of :data:`COMMAND_GROUP`; returns one line per broken one."""
    broken = []
    for ep in sorted(metadata.entry_points(group=COMMAND_GROUP), key=lambda e: e.name):
        try:
            register: Callable[[argparse._SubParsersAction], None] = ep.load()
            register(sub)
        except Exception as exc:  # a plugin's bug must not take the other commands down
            broken.append(f"command plugin {ep.name!r} ({ep.value}) failed to load: "
                          f"{type(exc).__name__}: {exc}")
    return broken


def build_parser() -> tuple[argparse.ArgumentParser, list[str]]:
    """The argument parser with ``list`` and every plugin command.

    Returns
    -------
    (parser, broken): the parser, and one message per command plugin that
    could not be loaded (shown by ``main``, never raised).
    """
    parser = argparse.ArgumentParser(
        prog="redres",
        description="Kinematic redundancy resolution under inequality constraints: run and compare methods.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list the registered resolvers")
    p.set_defaults(func=_cmd_list)
    p = sub.add_parser("warm-up", help="compile the numba kernels now (once per install, about 25 s; "
                                       "later processes load them from the cache)")
    p.set_defaults(func=_cmd_warm_up)
    broken = _add_plugin_commands(sub)
    if broken:
        parser.epilog = "unavailable commands:\n  " + "\n  ".join(broken)
        parser.formatter_class = argparse.RawDescriptionHelpFormatter
    return parser, broken


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : the arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    The exit status: 0 on success, 2 on a redres error, 130 on an interrupt.
    """
    try:
        parser, broken = build_parser()
        for line in broken:
            print(f"redres: warning: {line}", file=sys.stderr)
        args = parser.parse_args(argv)
        status: int = args.func(args)
        return status
    except RedresError as exc:
        print(f"redres: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("redres: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
