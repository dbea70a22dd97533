"""``redres campaign``: the command, registered as a ``redres.commands`` plugin.

    redres campaign [--family F ...] [--robot R ...] [--seeds N | --seed-range A:B]
                    [--method M ...] [--add SPEC ...] [--plant NAME[:JSON] ...] [--duration S] [--workers K]
                    [--scheduler ADDRESS] [--out DIR] [--fresh] [--save-runs] [--run-format F] [--replay-worst K]
                    [--tolerance TOL] [--fragile-seeds K] [--recompute-stale] [--params FILE]
    redres campaign --report-only --out DIR

Every argument (and the output directory) is checked before Dask starts; a
bad one exits with status 2 and one line, an interrupt with 130 (what
finished is kept; the same command completes the campaign).
"""

from __future__ import annotations

import argparse
import shlex
import sys

from redres.cli import RawEpilogFormatter, registry_help
from redres.errors import RedresError
from redres.family import available_families
from redres.fragility import FRAGILE_SEEDS
from redres.plants import available_plants
from redres.resolver import available_resolvers

from .methods import DEFAULT_METHOD_IDS, catalogue

__all__ = ["register", "handler"]


def register(subparsers) -> None:
    """Add the ``campaign`` subcommand to ``subparsers`` (an argparse sub-parsers action)."""
    from redres.columns import help_text
    from redres.run_files import DEFAULT_FORMAT, RUN_LOG_FORMATS

    p = subparsers.add_parser(
        "campaign", formatter_class=RawEpilogFormatter,
        help="seeded Monte-Carlo comparison of methods over random scenarios (Dask)",
        description="Run every method on seeded random scenarios, on a local Dask cluster or an "
                    "existing one; results stream into DIR/runs.parquet and a run already there is "
                    "never computed again.",
        epilog="columns of runs.parquet (registered in redres.columns; a family adds its scenario's "
               "parameters):\n" + help_text("campaign"))
    registry_help(p.add_argument(
        "--family", nargs="+", default=["case1"], metavar="F",
        help="scenario families (entry points redres.families): %(families)s (default: case1)"),
        families=lambda: available_families())
    registry_help(p.add_argument(
        "--robot", nargs="+", metavar="R",
        help="robots for the families that take several (%(robots)s; default: each family's first)"),
        robots=_family_robots)
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seeds", type=int, metavar="N", help="seeds 0 … N−1 (default: 10)")
    seeds.add_argument("--seed-range", metavar="A:B", help="seeds A … B−1")
    registry_help(p.add_argument(
        "--method", nargs="+", metavar="M",
        help="method ids: %(methods)s, or any registered resolver: %(resolvers)s (default: every "
             "installed one of %(defaults)s)"),
        methods=lambda: catalogue(), resolvers=available_resolvers, defaults=lambda: DEFAULT_METHOD_IDS)
    p.add_argument("--add", action="append", default=[], metavar="[ID=]RESOLVER[:JSON]",
                   help="also run a registered resolver, e.g. --add 'slow=vjwln:{\"alpha\": 0.5}' (repeatable)")
    registry_help(p.add_argument(
        "--plant", nargs="+", metavar="NAME[:JSON]",
        help="plants to run every method against (entry points redres.plants): %(plants)s, e.g. --plant exact "
             "'sensed:{\"noise_q\": 1e-4, \"delay\": 1}' (default: exact)"),
        plants=available_plants)
    p.add_argument("--duration", type=float, metavar="S",
                   help="simulate only the first S seconds of every scenario (quick looks)")
    p.add_argument("--workers", type=int, metavar="K", help="local worker processes (default: the cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="use a running Dask scheduler (tcp://HOST:PORT) instead of a local cluster")
    p.add_argument("--out", default="campaign", metavar="DIR", help="results directory (default: campaign/)")
    p.add_argument("--fresh", action="store_true", help="delete DIR's previous results first")
    p.add_argument("--save-runs", action="store_true",
                   help="also write every run's log to DIR/runs/<family>/<robot>/<seed>/<method>.<ext>")
    p.add_argument("--run-format", choices=RUN_LOG_FORMATS, default=DEFAULT_FORMAT,
                   help=f"format of those logs (default: {DEFAULT_FORMAT}; both read by `redres replay`)")
    p.add_argument("--replay-worst", type=int, default=0, metavar="K",
                   help="write 3D replays of each method's K worst runs (largest violation, then IAE) "
                        "to DIR/replays/, linked from CAMPAIGN.md")
    p.add_argument("--tolerance", metavar="TOL",
                   help="success tolerance: a margin below -TOL is a violation; one number for every "
                        "constraint family (in its units) or FAMILY=VALUE,... (default: 1e-9 in every unit)")
    p.add_argument("--fragile-seeds", type=int, default=FRAGILE_SEEDS, metavar="K",
                   help="re-run each run whose verdict could flip from K starts perturbed by 1e-9 rad and "
                        f"mark it fragile when they disagree (default: {FRAGILE_SEEDS}; 0: no check)")
    p.add_argument("--params", metavar="FILE",
                   help="a params.json of `redres tune`: also run each method it tunes as M@tuned with its tuned "
                        "parameters (the methods default to the file's); the seeds must be held out from its "
                        "training seeds; the report compares default and tuned seed by seed")
    p.add_argument("--recompute-stale", action="store_true",
                   help="recompute the rows of DIR that another code version computed")
    p.add_argument("--report-only", action="store_true",
                   help="only re-render DIR's report from its stored rows with the current report code "
                        "(no run computed)")
    p.add_argument("--batch-size", type=int, metavar="B", help="runs per Dask task (default: automatic)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=handler)


def _family_robots() -> list[str]:
    """``family: robot, robot`` for every registered family that takes more than one robot."""
    return [f"{name}: {' '.join(f.robots)}" for name, f in available_families().items() if len(f.robots) > 1]


def handler(args: argparse.Namespace) -> int:
    """Run the campaign of ``args``; 0 on success, 2 on bad input, 130 on interrupt."""
    from .rewrite import rewrite_report
    from .runner import run_campaign

    if args.report_only:
        try:
            paths = rewrite_report(args.out)
        except RedresError as exc:
            print(f"redres campaign: error: {exc}", file=sys.stderr)
            return 2
        print(f"redres campaign: report re-rendered from the stored rows: {paths['CAMPAIGN.md']}", file=sys.stderr)
        return 0
    if args.workers is not None and args.scheduler is not None:
        print("redres campaign: error: give --workers or --scheduler, not both", file=sys.stderr)
        return 2
    seeds = args.seed_range if args.seed_range is not None else (10 if args.seeds is None else args.seeds)
    # the command that completes this campaign
    argv = [a for a in sys.argv[1:] if a not in ("--fresh", "--recompute-stale")]
    command = "redres " + " ".join(shlex.quote(a) for a in argv) if argv[:1] == ["campaign"] else None
    try:
        result = run_campaign(
            args.out, families=args.family, robots=args.robot, seeds=seeds, methods=args.method,
            add=args.add, duration=args.duration, workers=args.workers, scheduler=args.scheduler,
            fresh=args.fresh, save_runs=args.save_runs, run_format=args.run_format, batch_size=args.batch_size,
            progress=not args.no_progress, command=command, replay_worst=args.replay_worst,
            plants=args.plant, tolerance=args.tolerance, fragile_seeds=args.fragile_seeds,
            recompute_stale=args.recompute_stale, params=args.params)
    except RedresError as exc:
        print(f"redres campaign: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"redres campaign: interrupted; the finished runs are in {args.out} "
              "(run the same command to complete it)", file=sys.stderr)
        return 130
    print(f"redres campaign: {result.computed} runs computed, {result.skipped} already in {args.out}; "
          f"{len(result.runs)} rows in {result.out / 'runs.parquet'}; report: {result.out / 'CAMPAIGN.md'}",
          file=sys.stderr)
    return 0
