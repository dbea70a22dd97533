"""``redres tune``: the command, registered as a ``redres.commands`` plugin.

    redres tune [--family F ...] [--robot R ...] [--seeds N | --seed-range A:B] [--method M ...]
                [--duration S] [--workers K | --scheduler ADDRESS] [--out DIR] [--trials N] [--batch B]
                [--sampler-seed S] [--tolerance TOL] [--fresh] [--no-progress]

Every argument is checked before anything is computed; a bad one exits with
status 2 and one line, an interrupt with 130 (the trials told are kept; the
same command completes the tune).
"""

from __future__ import annotations

import argparse
import shlex
import sys

from redres.cli import RawEpilogFormatter, registry_help
from redres.errors import RedresError
from redres.family import available_families

__all__ = ["register", "handler"]


def register(subparsers) -> None:
    """Add the ``tune`` subcommand to ``subparsers`` (an argparse sub-parsers action)."""
    from ..campaign.methods import catalogue
    from .objective import OBJECTIVE
    from .tuner import DEFAULT_BATCH

    p = subparsers.add_parser(
        "tune", formatter_class=RawEpilogFormatter,
        help="tune every method's declared tunables on training seeds (Optuna TPE, same budget each)",
        description="For each method and family, draw --trials parameter sets of the method's tunables with "
                    "a seeded TPE sampler, run each on every training seed (a campaign on Dask), and write "
                    "the best one to DIR/params.json for `redres campaign --params`.",
        epilog=f"objective: {OBJECTIVE}")
    registry_help(p.add_argument(
        "--family", nargs="+", default=["case1"], metavar="F",
        help="scenario families (entry points redres.families): %(families)s (default: case1)"),
        families=lambda: available_families())
    p.add_argument("--robot", nargs="+", metavar="R", help="robots for the families that take several "
                                                          "(default: each family's first)")
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seeds", type=int, metavar="N", help="training seeds 0 … N−1 (default: 5)")
    seeds.add_argument("--seed-range", metavar="A:B", help="training seeds A … B−1")
    registry_help(p.add_argument(
        "--method", nargs="+", metavar="M",
        help="method ids: %(methods)s (default: every installed default method that declares tunables)"),
        methods=lambda: catalogue())
    p.add_argument("--duration", type=float, metavar="S", help="simulate only the first S seconds of each scenario")
    p.add_argument("--workers", type=int, metavar="K", help="local worker processes (default: the cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="use a running Dask scheduler (tcp://HOST:PORT)")
    p.add_argument("--out", default="tune", metavar="DIR", help="tune directory (default: tune/)")
    p.add_argument("--trials", type=int, default=20, metavar="N",
                   help="trials per method and family: the budget, the same for every method (default: 20)")
    p.add_argument("--batch", type=int, default=DEFAULT_BATCH, metavar="B",
                   help=f"trials asked at a time (a fixed size, so the result does not depend on the workers; "
                        f"default: {DEFAULT_BATCH})")
    p.add_argument("--sampler-seed", type=int, default=0, metavar="S", help="the TPE sampler's seed (default: 0)")
    p.add_argument("--tolerance", metavar="TOL", help="success tolerance, as for `redres campaign`")
    p.add_argument("--fresh", action="store_true", help="delete DIR's previous tune first")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    """Run the tune of ``args``; 0 on success, 2 on bad input, 130 on interrupt."""
    from .tuner import run_tune

    if args.workers is not None and args.scheduler is not None:
        print("redres tune: error: give --workers or --scheduler, not both", file=sys.stderr)
        return 2
    seeds = args.seed_range if args.seed_range is not None else (5 if args.seeds is None else args.seeds)
    argv = [a for a in sys.argv[1:] if a != "--fresh"]
    command = "redres " + " ".join(shlex.quote(a) for a in argv) if argv[:1] == ["tune"] else None
    try:
        result = run_tune(args.out, families=args.family, robots=args.robot, seeds=seeds, methods=args.method,
                          duration=args.duration, trials=args.trials, batch=args.batch,
                          sampler_seed=args.sampler_seed, workers=args.workers, scheduler=args.scheduler,
                          tolerance=args.tolerance, fresh=args.fresh, progress=not args.no_progress,
                          command=command)
    except RedresError as exc:
        print(f"redres tune: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"redres tune: interrupted; the trials told are in {args.out} (run the same command to complete it)",
              file=sys.stderr)
        return 130
    print(f"redres tune: {result.computed} trials computed, {result.replayed} replayed from {args.out}; "
          f"parameters: {result.out / 'params.json'}", file=sys.stderr)
    return 0
