"""``redres replay RUN.parquet|RUN.csv [--robot NAME | --urdf PATH] [--out FILE.html]``.

Registered in the entry-point group ``redres.commands`` (see :mod:`redres.cli`).
The robot comes from the run's record ``RUN.json`` unless ``--robot`` (a
built-in name: the paper's arms or an example robot) or ``--urdf`` is
given. Every argument and the output path are checked before the scene is built.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..cli import HelpFormatter, output_directory, registry_help
from ..errors import InputError

__all__ = ["register"]


def _robot(args: argparse.Namespace):
    from ..robots import load_urdf
    from .record import BUILT_IN_ROBOTS, robot_from_source

    if args.robot is not None and args.urdf is not None:
        raise InputError("give either --robot or --urdf, not both")
    if args.robot is not None:
        if args.robot not in BUILT_IN_ROBOTS:
            raise InputError(f"--robot {args.robot!r} is not a built-in robot; expected one of "
                             f"{sorted(BUILT_IN_ROBOTS)} (or --urdf PATH)")
        return robot_from_source(BUILT_IN_ROBOTS[args.robot])
    if args.urdf is not None:
        return load_urdf(args.urdf)
    return None


def _robot_names() -> list[str]:
    from .record import BUILT_IN_ROBOTS

    return list(BUILT_IN_ROBOTS)


def _handler(args: argparse.Namespace) -> int:
    from . import replay_run

    run = Path(args.run)
    if run.suffix.lower() not in (".parquet", ".csv") or not run.is_file():
        raise InputError(f"run log {args.run!r} is not an existing .parquet or .csv file; expected e.g. "
                         "reports/runs/table3/vjwln.parquet")
    if args.out is not None and not args.out.strip():
        raise InputError(f"--out {args.out!r} is empty; give a file name ending in .html (or leave --out out)")
    out = Path(args.out) if args.out is not None else run.with_suffix(".html")
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"--out {str(out)!r} must name an .html file")
    if out.is_dir():
        raise InputError(f"--out {str(out)!r} is a directory; give a file name ending in .html")
    output_directory(out.parent if str(out.parent) else ".")
    path = replay_run(run, out, robot=_robot(args))
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)", file=sys.stderr)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``redres replay`` (a self-contained 3D replay of one run log)."""
    p = subparsers.add_parser("replay", formatter_class=HelpFormatter,
                              help="write a self-contained 3D replay (HTML) of a run log (Parquet or CSV)")
    p.add_argument("run", metavar="RUN.parquet", help="a run log (.parquet or .csv), e.g. "
                                                     "reports/runs/table3/vjwln.parquet")
    registry_help(p.add_argument("--robot", help="a built-in robot instead of the run record's (%(robots)s)"),
                  robots=_robot_names)
    p.add_argument("--urdf", help="a URDF file instead of the run record's robot")
    p.add_argument("--out", help="the HTML file (default: RUN.html beside the log)")
    p.set_defaults(func=_handler)
