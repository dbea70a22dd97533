"""The application layer's commands, ``redres reproduce`` and ``redres bench``.

Registered in the entry-point group ``redres.commands`` (see
:mod:`redres.cli`). Both check every argument and the output directory
before computing anything: a bad ``--add`` (unknown resolver, parameters
that are not a JSON object or that the resolver refuses) or two methods
with the same id end the command with exit status 2 before the first run.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import sys
import time
from collections.abc import Callable
from typing import Any

from redres.cli import RawEpilogFormatter, output_directory
from redres.errors import InputError, RedresError, UnknownMethodError, UnknownStudyError
from redres.interrupt import DeferredInterrupt, check_interrupt, wait_result
from redres.resolver import make_resolver
from redres.study import MethodSpec, Study, StudyResult

from .freshness import write_stamp

__all__ = ["register_reproduce", "register_bench", "parse_added", "DEFAULT_WORKERS"]

#: ``reproduce``'s default ``--workers``: up to 2 processes.
DEFAULT_WORKERS = min(2, os.cpu_count() or 1)


def _load_resolver(name: str) -> None:
    """Import a resolver's module (a missing plugin is skipped: its rows say so)."""
    from redres.resolver import get_resolver_class

    try:
        get_resolver_class(name)
    except RedresError:
        pass


#: ``reproduce``'s progress bar while its runs go (:func:`redres_studies.progress.progress_bar`), else None.
_BAR: Any = None


def _progress(msg: str) -> None:
    """A progress line on stderr (above the bar while there is one)."""
    check_interrupt()
    if _BAR is not None:
        _BAR.write(msg, file=sys.stderr)
    else:
        print(msg, file=sys.stderr, flush=True)


def _finished(msg: str) -> None:
    """One run finished (a line per method from :func:`redres.study.run_studies`): its line, one step of the bar."""
    _progress(msg)
    if _BAR is not None:
        _BAR.update(1)


def _studies() -> dict[str, Study]:
    from . import paper
    from .paper import case3

    return {**paper.STUDIES, **case3.STUDIES}


def parse_added(text: str) -> MethodSpec:
    """``RESOLVER``, ``ID=RESOLVER`` or ``ID=RESOLVER:{json}`` → a :class:`MethodSpec`.

    The resolver is constructed once with the parameters, so that an unknown
    name or a parameter it refuses is reported now, not mid-study.

    Raises
    ------
    InputError
        The parameters are not a JSON object, or the resolver is unknown or
        refuses them (the message names the ``--add`` value).
    """
    from .campaign.methods import parse_method  # one grammar for every command's --add

    try:
        spec = parse_method(text)
    except InputError as exc:
        raise InputError(f"--add {text!r}: {exc}") from exc
    resolver, params = spec.resolver, spec.params
    try:
        make_resolver(resolver, **params)
    except RedresError as exc:
        raise InputError(f"--add {text!r}: {exc}") from exc
    except Exception as exc:  # a plugin constructor's own error, reported before any run
        raise InputError(f"--add {text!r}: resolver {resolver!r} refused {params}: "
                         f"{type(exc).__name__}: {exc}") from exc
    return spec


def _with_extra(study: Study, extra: tuple[MethodSpec, ...]) -> Study:
    """``study`` with the ``--add`` methods appended."""
    return dataclasses.replace(study, methods=study.methods + extra) if extra else study


def _studies_to_run(jobs: list[tuple[str, list[str] | None]], extra: tuple[MethodSpec, ...]) -> list:
    """The (study with the added methods, method ids) pairs of ``jobs`` for :func:`redres.study.run_studies`."""
    studies = _studies()
    return [(_with_extra(studies[name], extra), methods) for name, methods in jobs]


def _plan(args: argparse.Namespace) -> tuple[list[tuple[str, list[str] | None]], tuple[MethodSpec, ...]]:
    """Check every argument; the (study, method ids) jobs to run and the added methods."""
    studies = _studies()
    names = list(studies) if "all" in args.study else list(dict.fromkeys(args.study))
    for name in names:
        if name not in studies:
            raise UnknownStudyError(name, [*studies, "all"])
    if args.jobs is not None:  # the earlier name of --workers
        if args.workers is not None and args.workers != args.jobs:
            raise InputError(f"--jobs {args.jobs} and --workers {args.workers} disagree; --jobs is an alias "
                             "of --workers: give --workers only")
        _progress(f"note: --jobs is an alias of --workers (kept for old scripts); use --workers {args.jobs}")
        args.workers = args.jobs
    if args.workers is None:
        args.workers = DEFAULT_WORKERS
    if args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    extra = tuple(parse_added(spec) for spec in args.add or ())
    ids = [spec.method for spec in extra]
    twice = sorted({m for m in ids if ids.count(m) > 1})
    if twice:
        raise InputError(f"--add: method id {twice[0]!r} given twice; name each with ID=RESOLVER[:JSON]")
    known = {s.method for st in names for s in studies[st].methods}
    if args.method:
        unknown = set(args.method) - known
        if unknown:
            raise UnknownMethodError(sorted(unknown)[0], sorted(known))
    jobs = []
    for name in names:
        study = studies[name]
        clash = set(ids) & {spec.method for spec in study.methods}
        if clash:
            raise InputError(f"--add: method id {sorted(clash)[0]!r} is already in {name}; "
                             "name it with ID=RESOLVER[:JSON]")
        methods = None
        if args.method:
            methods = [m for m in args.method if m in {s.method for s in study.methods}] + ids
            if not methods:
                continue
        jobs.append((name, methods))
    _check_added_setup(jobs, extra, studies)
    return jobs, extra


def _check_added_setup(jobs, extra: tuple[MethodSpec, ...], studies: dict[str, Study]) -> None:
    """Refuse an ``--add`` whose parameters construct but cannot start on a study's scenario
    (:func:`redres_studies.campaign.setup.setup_error`: no step is taken)."""
    from .campaign.setup import setup_error

    for name, _ in jobs if extra else ():
        inst = studies[name].scenario.build()
        for spec in extra:
            why = setup_error(spec, inst)
            if why is not None:
                raise InputError(f"--add {spec.method!r} ({spec.resolver} with {spec.params}) cannot start on "
                                 f"{name}'s scenario: {why}; nothing was computed")


#: Methods whose runs get a 3D replay beside each table's figures.
REPLAY_METHODS = ("ln", "vjwln")


def _write_replays(result: StudyResult, out) -> list:
    """``figures/<table>_<method>.html`` for the replayed methods that have a log."""
    from redres.replay import replay_log

    name = result.study.name
    verdicts = {rec["method"]: "success" if rec["satisfied"] else "violation" if rec["status"] == "completed"
                else rec["status"] for rec in result.table.to_dict("records")}
    return [replay_log(result.logs[m], out / "figures" / f"{name}_{m}.html",
                       title=f"{name} · {m} · the paper's scenario", verdict=verdicts.get(m))
            for m in REPLAY_METHODS if m in result.logs]


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from redres.plants import parse_plant
    from redres.report import write_study

    from .paper import paper_latex, paper_layout
    from .paper.case3 import STUDIES as CASE3
    from .paper.case3 import case3_latex, case3_layout, distance_columns, write_distance_figure
    from .paper.figures import write_figures

    plant = parse_plant(args.plant)  # a bad plant exits 2 before anything runs
    jobs, extra = _plan(args)
    out = output_directory(args.out)
    # REPRODUCTION.md explains the differences with the paper on the paper's plant
    report = "all" in args.study and not args.method and not extra and plant.exact_sensing \
        and plant.name == "exact"
    start = time.perf_counter()

    def write(result: StudyResult) -> StudyResult:
        result.metadata["workers"] = args.workers
        result = distance_columns(result)  # Case III's distance columns (other studies unchanged)
        ours = result.study.name in CASE3
        paths = write_study(result, out, layout=case3_layout if ours else paper_layout,
                            latex=case3_latex if ours else paper_latex, run_format=args.run_format)
        figures = write_figures(result, out) + [p for p in [write_distance_figure(result, out)] if p]
        replays = [] if args.no_replays else _write_replays(result, out)
        for spec in result.study.methods:
            _load_resolver(spec.resolver)  # its sources, loaded here, are in the stamp
        write_stamp(out, result.study.name, [*paths.values(), *figures, *replays])
        _progress(f"wrote {paths['csv']}, {paths['md']}, {paths['tex']}, {len(figures)} figures"
                  f" and {len(replays)} replays")
        return result

    planned = _studies_to_run(jobs, extra)
    # with workers, Ctrl-C is noted and raised at the next wait or progress line, never inside
    # a Dask future's __del__ where it would be dropped (redres.interrupt); in this process
    # the default handler stops the run at once
    with DeferredInterrupt() if args.workers > 1 else contextlib.nullcontext():
        return _reproduce(args, planned, write, report, out, start)


def _reproduce(args: argparse.Namespace, planned: list, write: Callable, report: bool, out, start: float) -> int:
    """Run the planned studies behind a progress bar (runs done, time left), the way ``redres campaign`` does."""
    global _BAR
    from .paper import reproduction
    from .progress import progress_bar

    sensitivity = reproduction.SENSITIVITY_RUNS if report and args.workers > 1 else ()
    runs = sum(len(study.methods) if methods is None else len(methods) for study, methods in planned)
    # on a terminal only: a log or a pipe gets the lines per run alone (as before the bar)
    _BAR = progress_bar(runs + len(sensitivity), "reproduce", enabled=None if not args.no_progress else False)
    try:
        return _reproduce_runs(args, planned, write, report, out, start, sensitivity)
    finally:
        _BAR.close()
        _BAR = None


def _reproduce_runs(args: argparse.Namespace, planned: list, write: Callable, report: bool, out, start: float,
                    sensitivity) -> int:
    from redres.study import run_studies

    from .paper import reproduction
    from .paper.page import write_paper_page

    if args.workers > 1:
        # every method of every study runs on a local Dask cluster (the campaigns'
        # executor), then the report's extra runs, all submitted at once: the
        # workers keep running while this process writes each study's files.
        # Every run is the same computation as in this process: the CSVs do not change
        from .campaign.client import dask_client

        with dask_client(workers=args.workers) as client:
            studies = run_studies(planned, progress=_finished, executor=client, plant=args.plant)
            sens_futures = {key: client.submit(reproduction.sensitivity_run, key, pure=False)
                            for key in sensitivity}
            results = [write(r) for r in studies]
            sens = {}
            for key, f in sens_futures.items():
                sens[key] = wait_result(f)
                _BAR.update(1)
    else:
        results = [write(r) for r in run_studies(planned, progress=_finished, plant=args.plant)]
        sens = None
    if report:
        _progress("writing the reproduction report...")
        path = reproduction.write_reproduction_report(results, out, sens)
        write_stamp(out, "reproduction", [path])
        _progress(f"wrote {path}")
    page = write_paper_page(out)  # every study's table in out, this run's or an earlier one's
    write_stamp(out, "index", [page])
    _progress(f"wrote {page} (the studies' results page)")
    _progress(f"done in {time.perf_counter() - start:.1f} s")
    return 0


def register_reproduce(subparsers: argparse._SubParsersAction) -> None:
    """Add ``redres reproduce`` (the paper's studies, the reproduction report)."""
    names = list(_studies())
    from redres.columns import help_text
    from redres.run_files import DEFAULT_FORMAT, RUN_LOG_FORMATS

    p = subparsers.add_parser(
        "reproduce", help=f"recompute the paper's studies ({', '.join(names)})",
        formatter_class=RawEpilogFormatter,
        epilog="columns of <study>.csv (registered in redres.columns):\n" + help_text("study"))
    p.add_argument("--study", nargs="+", default=["all"],
                   help=f"one or more of {', '.join(names)}, or all (default: the report too)")
    p.add_argument("--out", default="reports", help="output directory (default: reports/)")
    p.add_argument("--method", nargs="+", help="only these method ids (e.g. ln vjwln)")
    p.add_argument("--workers", type=int, default=None,
                   help=f"worker processes of a local Dask cluster that runs the methods (default: "
                        f"{DEFAULT_WORKERS}, up to 2; 1 = everything in this process, which resolvers "
                        "registered at run time need)")
    p.add_argument("--jobs", type=int, default=None, help="alias of --workers (prints a notice)")
    p.add_argument("--run-format", choices=RUN_LOG_FORMATS, default=DEFAULT_FORMAT,
                   help=f"format of the run logs runs/<study>/<method>.<ext> (default: {DEFAULT_FORMAT}; "
                        "both read back by `redres replay` and redres.run_files.read_run_log)")
    p.add_argument("--add", action="append", metavar="[ID=]RESOLVER[:JSON]",
                   help="also run a registered resolver (e.g. a plugin) on the same scenarios, "
                        "e.g. --add mymethod or --add 'slow=vjwln:{\"alpha\": 0.5}' (repeatable)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (the lines per run stay)")
    p.add_argument("--no-replays", action="store_true",
                   help="skip the 3D replays (figures/<table>_ln.html, _vjwln.html)")
    p.add_argument("--plant", metavar="NAME[:JSON]",
                   help="the plant every method runs against (default: exact, the paper's; another plant "
                        "skips REPRODUCTION.md), e.g. 'sensed:{\"noise_q\": 1e-4}'")
    p.set_defaults(func=_cmd_reproduce)


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_bench

    run_bench(output_directory(args.out), quick=args.quick, versus=args.versus)
    return 0


def register_bench(subparsers: argparse._SubParsersAction) -> None:
    """Add ``redres bench`` (per-step cost of every resolver beside Pink)."""
    p = subparsers.add_parser("bench", help="per-step cost of every resolver beside Pink")
    p.add_argument("--out", default="reports", help="output directory (default: reports/)")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (smoke test)")
    p.add_argument("--versus", metavar="PYTHON",
                   help="also time `redres reproduce` of Tables 3-5 side by side with the installation of an "
                        "earlier commit whose interpreter this is (e.g. a worktree's .venv/bin/python)")
    p.set_defaults(func=_cmd_bench)
