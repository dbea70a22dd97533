"""How far a campaign's result columns move under round-off: ``redres agreement``.

Which columns of ``runs.parquet`` are bit-identical from one computation of
the same runs to another, and by how much the others vary. The runs of a
small plan (every family, seed and method asked for) are computed in this
process, four ways, and each is compared with the first, column by column
(:func:`~.stats.column_agreement`):

- ``again``: the same runs once more (a rerun on this machine);
- ``BLAS 2 threads``: with two BLAS threads instead of one (the campaigns'
  workers pin one: :func:`~.worker.run_batch`);
- ``start ±1e-9 rad``: every start moved by at most 1e-9 rad per joint
  (:func:`redres.fragility.perturbed_build`, seed 0), the size of a
  round-off difference between machines (another BLAS, another CPU's
  instructions, another summation order): what another machine may give.

Across worker processes and batchings the rows are bit-identical (tested by
``tests/test_campaign.py``); across machines nothing can be run here, and
the perturbed starts stand for it. Writes ``DIR/AGREEMENT.md``,
``DIR/agreement.csv`` and a freshness stamp.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from redres.atomic import atomic_path, write_text
from redres.cli import output_directory
from redres.fragility import PERTURBATION, perturbed_build
from redres.metrics import campaign_metrics, run_metrics
from redres.study import run_method

from .families import get_family
from .methods import resolve_methods
from .runner import parse_seeds
from .stats import column_agreement
from .store import KEY

__all__ = ["VARIANTS", "agreement_rows", "measure_agreement", "register"]

#: The computations compared with the first: name → (BLAS threads, start perturbation [rad]).
VARIANTS = {"again": (1, 0.0), "BLAS 2 threads": (2, 0.0), f"start ±{PERTURBATION:g} rad": (1, PERTURBATION)}


def agreement_rows(families: Sequence[str], seeds, methods: Sequence[str] | None, duration: float | None,
                   threads: int, perturbation: float) -> pd.DataFrame:
    """The result columns of every (family, robot, seed, method) of the plan, computed here (plant ``exact``)."""
    rows = []
    specs = resolve_methods(methods, ())
    for name in families:
        family = get_family(name)
        robot = family.robots[0]
        for seed in parse_seeds(seeds):
            def build(seed=seed, family=family, robot=robot):
                inst, _ = family.build(seed, robot)
                if duration is not None:
                    inst.duration = duration
                return inst

            for spec in specs:
                start: Callable = perturbed_build(build, 0, perturbation) if perturbation else build
                with threadpool_limits(limits=threads), warnings.catch_warnings(), np.errstate(all="ignore"):
                    warnings.simplefilter("ignore", RuntimeWarning)
                    log, status, _ = run_method(start, spec)
                row = {"family": name, "robot": robot, "seed": seed, "method": spec.method, "plant": "exact",
                       "plant_params": "{}", "status": status}
                if log is not None:
                    row.update(run_metrics(log), **campaign_metrics(log), status=status)
                rows.append(row)
    return pd.DataFrame(rows)


def measure_agreement(out: str | Path, *, families: Sequence[str] = ("case1", "dual-arm"), seeds="0:3",
                      methods: Sequence[str] | None = None, duration: float | None = 3.0,
                      progress: Callable[[str], None] | None = None) -> dict:
    """Compute the plan once per :data:`VARIANTS` (and once as reference), compare, write the report."""
    from ..freshness import write_stamp

    out = Path(out)
    say = progress or (lambda msg: None)
    start = time.perf_counter()
    say("reference computation...")
    reference = agreement_rows(families, seeds, methods, duration, 1, 0.0)
    tables, moved = [], {}
    for name, (threads, perturbation) in VARIANTS.items():
        say(f"{name}...")
        other = agreement_rows(families, seeds, methods, duration, threads, perturbation)
        table = column_agreement(reference, other, KEY).assign(variant=name)
        tables.append(table[table["column"] != "robot"])
        moved[name] = _methods_that_differ(reference, other)
    frame = pd.concat(tables, ignore_index=True)
    with atomic_path(out / "agreement.csv") as tmp:
        frame.to_csv(tmp, index=False, float_format="%.3g")
    md = out / "AGREEMENT.md"
    write_text(md, _markdown(frame, reference, moved, families, seeds, duration, time.perf_counter() - start))
    write_stamp(out, "agreement", [md, out / "agreement.csv"])
    return {"md": md, "csv": out / "agreement.csv", "table": frame}


def _methods_that_differ(a: pd.DataFrame, b: pd.DataFrame) -> dict[str, int]:
    """Method → runs with any column not bit-identical between ``a`` and ``b``."""
    left, right = a.set_index(list(KEY)).sort_index(), b.set_index(list(KEY)).sort_index()
    right = right.loc[left.index, left.columns]
    same = (left == right) | (left.isna() & right.isna())
    differ = ~same.all(axis=1)
    return {str(m): int(n) for m, n in differ[differ].groupby(level="method").size().items()}


def _cell(rec: dict) -> str:
    if rec["identical"] == rec["rows"]:
        return "identical"
    rel = rec["max_rel_diff"]
    moved = f"{rec['rows'] - rec['identical']} differ"
    return moved if np.isnan(rel) else f"{moved}, ≤ {rel:.2g} rel."


def _markdown(frame: pd.DataFrame, reference: pd.DataFrame, moved: dict, families, seeds, duration,
              wall: float) -> str:
    from ..machine import hardware_line

    wide = frame.assign(cell=[_cell(r) for r in frame.to_dict("records")]).pivot(
        index="column", columns="variant", values="cell")[list(VARIANTS)]
    perturbed = frame[frame["variant"] == list(VARIANTS)[-1]].set_index("column")
    flipped = int(perturbed.loc["satisfied", "rows"] - perturbed.loc["satisfied", "identical"]) \
        if "satisfied" in perturbed.index else 0
    identical = [c for c in wide.index if (wide.loc[c] == "identical").all()]
    lines = ["# How the result columns move under round-off", "",
             "Generated by `redres agreement` (nothing typed by hand): the runs of every family, seed and "
             "method below, computed in one process four ways and compared with the first, column by column "
             "(rows bit-identical, else how many differ and the largest relative difference).", "",
             f"Runs: {len(reference)} ({', '.join(families)}; seeds {seeds}; "
             f"{'each scenario its own duration' if duration is None else f'{duration:g} s simulated'}); "
             f"{wall:.0f} s.", "",
             "Across worker processes and batchings the rows of `ln`, `vjwln` and `sns` are bit-identical "
             "(every column but the timings; `tests/test_campaign.py` checks it). The campaigns' workers pin "
             "one BLAS thread. Another machine cannot be run here: a start moved by 1e-9 rad stands for the "
             "round-off difference another CPU or BLAS makes.", "",
             wide.rename_axis("column").reset_index().to_markdown(index=False), "",
             "Runs not bit-identical, per method:", "",
             *(f"- {name}: " + (", ".join(f"`{m}` {n}" for m, n in sorted(got.items())) or "none")
               for name, got in moved.items()), "",
             f"Bit-identical in every variant: {', '.join(f'`{c}`' for c in identical) or 'none'}.", "",
             f"Verdicts (`satisfied`) changed by the perturbed start: {flipped} of {len(reference)} runs; "
             "a campaign re-runs each run whose verdict could flip and marks it `fragile` "
             "(`redres.fragility`).", "",
             "Machine: " + hardware_line(), ""]
    return "\n".join(lines)


def _handler(args: argparse.Namespace) -> int:
    out = output_directory(args.out)
    seeds = args.seed_range if args.seed_range else args.seeds
    paths = measure_agreement(out, families=args.family, seeds=seeds, methods=args.method,
                              duration=args.duration, progress=lambda m: print(m, file=sys.stderr, flush=True))
    print(f"wrote {paths['md']}", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    """Add ``redres agreement`` (an entry point of ``redres.commands``)."""
    p = subparsers.add_parser("agreement", help="which result columns are bit-identical from one computation "
                              "to another, and how much the others move under round-off",
                              description=__doc__.split("\n\n")[1] if __doc__ else None)
    p.add_argument("--family", nargs="+", default=["case1", "dual-arm"], metavar="F", help="families")
    p.add_argument("--seeds", type=int, default=3, metavar="N", help="seeds 0 … N−1 (default: 3)")
    p.add_argument("--seed-range", metavar="A:B", help="seeds A … B−1 instead")
    p.add_argument("--method", nargs="+", metavar="M", help="method ids (default: the campaign's)")
    p.add_argument("--duration", type=float, default=3.0, metavar="S", help="simulated seconds (default: 3)")
    p.add_argument("--out", default="reports/agreement", metavar="DIR", help="default: reports/agreement/")
    p.set_defaults(func=_handler)
