"""``redres``: the command line.

- ``redres list``: every registered resolver with its order and a one-line description
- ``redres reproduce [--study table3|table4|table5|all] [--out DIR] [--method ID ...] [--add SPEC]``
- ``redres bench [--out DIR]``: per-step cost of every resolver (see ``redres_studies.bench``)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

from .errors import InputError, RedresError, UnknownMethodError, UnknownStudyError
from .resolver import available_resolvers, get_resolver_class


def _studies() -> dict:
    from redres_studies.paper import STUDIES  # the application layer, shipped with redres

    return STUDIES


def _cmd_list(args) -> int:
    rows = []
    for name in available_resolvers():
        try:
            cls = get_resolver_class(name)
            order = "q̈ (2nd order)" if cls.order == 2 else "q̇ (1st order)"
            note = "" if cls.enforces_constraints else " [reference: does not enforce constraints]"
            rows.append((name, order, cls.description + note))
        except RedresError as exc:
            rows.append((name, "?", f"unavailable: {exc}"))
    width = max(len(r[0]) for r in rows)
    for name, order, desc in rows:
        print(f"{name:<{width}}  {order:<15} {desc}")
    return 0


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _with_extra(study, extra: tuple):
    """``study`` with the ``--add`` methods appended."""
    return dataclasses.replace(study, methods=study.methods + extra) if extra else study


def _study_job(name: str, methods: list[str] | None, extra: tuple) -> tuple:
    """Run one paper study (in a worker process): its results without the Study object."""
    from .study import run_study

    result = run_study(_with_extra(_studies()[name], extra), methods, progress=_progress)
    return result.table, result.timing, result.logs, result.metadata


def _cmd_reproduce(args) -> int:
    from redres_studies import reproduction

    from .report import write_study
    from .study import StudyResult

    studies = _studies()
    names = list(studies) if args.study == "all" else [args.study]
    for name in names:
        if name not in studies:
            raise UnknownStudyError(name, [*studies, "all"])
    if args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    out = Path(args.out)
    extra = tuple(_parse_added(spec) for spec in args.add or ())
    start = time.perf_counter()
    jobs = []  # (study name, method ids or None)
    for name in names:
        study = studies[name]
        if extra:
            clash = {spec.method for spec in extra} & {spec.method for spec in study.methods}
            if clash:
                raise InputError(f"--add: method id {sorted(clash)[0]!r} is already in {name}; "
                                 "name it with ID=RESOLVER[:JSON]")
        methods = None
        if args.method:
            known = {s.method for st in names for s in studies[st].methods}
            unknown = set(args.method) - known
            if unknown:
                raise UnknownMethodError(sorted(unknown)[0], sorted(known))
            methods = [m for m in args.method if m in {s.method for s in study.methods}]
            methods += [spec.method for spec in extra]
            if not methods:
                continue
        jobs.append((name, methods))
    report = args.study == "all" and not args.method and not extra
    if args.jobs > 1 and len(jobs) > 1:
        # one process per study, the report's extra runs beside them; every run
        # is the same computation as in one process (the CSVs do not change)
        import concurrent.futures
        import multiprocessing

        pool = concurrent.futures.ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn"))
        with pool:
            study_futures = [pool.submit(_study_job, name, methods, extra) for name, methods in jobs]
            sens_futures = {key: pool.submit(reproduction.sensitivity_run, key)
                            for key in (reproduction.SENSITIVITY_RUNS if report else ())}
            outputs = [f.result() for f in study_futures]
            sens = {key: f.result() for key, f in sens_futures.items()}
    else:
        outputs = [_study_job(name, methods, extra) for name, methods in jobs]
        sens = None
    results = []
    for (name, _), (table, timing, logs, meta) in zip(jobs, outputs):
        study = _with_extra(studies[name], extra)
        result = StudyResult(study, table, timing, logs, {**meta, "jobs": args.jobs})
        paths = write_study(result, out)
        figures = reproduction.write_figures(result, out)
        results.append(result)
        print(f"wrote {paths['csv']}, {paths['md']}, {paths['tex']} and {len(figures)} figures",
              file=sys.stderr)
    if report:
        print("writing the reproduction report...", file=sys.stderr)
        path = reproduction.write_reproduction_report(results, out, sens)
        print(f"wrote {path}", file=sys.stderr)
    print(f"done in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return 0


def _parse_added(text: str):
    """``NAME``, ``ID=NAME`` or ``ID=NAME:{json parameters}`` → a MethodSpec."""
    from .resolver import get_resolver_class
    from .study import MethodSpec

    head, sep, tail = text.partition("=")
    method, spec = (head, tail) if sep and ":" not in head else (None, text)
    resolver, _, raw = spec.partition(":")
    method = method or resolver
    try:
        params = json.loads(raw) if raw else {}
    except json.JSONDecodeError as exc:
        raise InputError(f"--add {text!r}: the parameters after ':' must be a JSON object ({exc})") from exc
    if not isinstance(params, dict):
        raise InputError(f"--add {text!r}: the parameters after ':' must be a JSON object, got {raw}")
    get_resolver_class(resolver)  # an unknown name lists the valid ones now, not mid-study
    return MethodSpec(method, resolver, params, method)


def _cmd_bench(args) -> int:
    from redres_studies.bench import run_bench

    run_bench(Path(args.out), quick=args.quick)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="redres",
        description="Kinematic redundancy resolution under inequality constraints: run and compare methods.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list the registered resolvers")
    p.set_defaults(func=_cmd_list)
    p = sub.add_parser("reproduce", help="recompute the paper's Tables 3-5")
    p.add_argument("--study", default="all", help="table3, table4, table5 or all (default)")
    p.add_argument("--out", default="reports", help="output directory (default: reports/)")
    p.add_argument("--method", nargs="+", help="only these method ids (e.g. ln vjwln)")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="studies run in parallel processes (default: up to 2; 1 = in this process, "
                        "which resolvers registered at run time need)")
    p.add_argument("--add", action="append", metavar="[ID=]RESOLVER[:JSON]",
                   help="also run a registered resolver (e.g. a plugin) on the same scenarios, "
                        "e.g. --add mymethod or --add 'slow=vjwln:{\"alpha\": 0.5}' (repeatable)")
    p.set_defaults(func=_cmd_reproduce)
    p = sub.add_parser("bench", help="per-step cost of every resolver beside Pink")
    p.add_argument("--out", default="reports", help="output directory (default: reports/)")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (smoke test)")
    p.set_defaults(func=_cmd_bench)
    from importlib.metadata import entry_points  # TEMPORARY (campaign branch): plugin commands

    for ep in entry_points(group="redres.commands"):
        ep.load()(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except RedresError as exc:
        print(f"redres: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
