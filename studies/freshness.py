"""How fresh the committed reports are: stamps of the sources that compute them, and ``redres freshness``.

Every report writer (``redres reproduce``, ``campaign``, ``robustness``,
``bench``) ends by writing a *stamp* beside its files, ``<kind>.stamp.json``:

- ``files``: the report files it wrote (paths relative to the stamp);
- ``sources``: SHA-256 of every source file of redres, its baselines and its
  studies loaded in the writing process (the code that computed them), keyed
  by checkout path (``redres/metrics.py``);
- ``rows_code`` (campaigns): the code of every session that computed rows
  (a campaign's rows may be older than its report, which is re-rendered
  from them).

Rows are stale when a source that computes rows changed since their
commit. The sources of :data:`RENDER_ONLY` only render reports from stored
rows (tables, pages, headlines, quotes, these stamps) or replays from run
logs (:mod:`redres.replay`), and those under :data:`OUTSIDE_ROWS` (the
benchmark) measure speed: no function of theirs
runs while a worker computes a row (``tests/test_freshness.py`` traces a
batch of every family and method to check it), so a change to one of them
leaves the rows fresh (a rendered report stale until it is re-rendered,
``redres campaign --report-only``).

:func:`check_freshness` compares a directory's stamps with the sources as
they are now: a report is *stale* when a stamped source changed or vanished,
or when its rows come from a commit whose sources differ from the current
ones (``git diff`` in a checkout), and *unstamped* when no stamp covers it.
``redres freshness`` prints that list (``--check``: exit 1 if any report is
stale or unstamped). Run logs, a campaign store's parts and a tune's store
(:data:`TUNE_STORE_MARK`) are data, not reports: they need no stamp.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from redres.atomic import write_text
from redres.errors import InputError

from .provenance import SOURCE_PACKAGES, file_hash, source_commit, source_files, sources_hash

__all__ = ["STAMP_SUFFIX", "REPORT_SUFFIXES", "TUNE_STORE_MARK", "RENDER_ONLY", "OUTSIDE_ROWS", "MEASURES_SPEED",
           "loaded_sources", "write_stamp", "Freshness", "check_freshness", "stale_stamps", "rows_current", "register"]

STAMP_SUFFIX = ".stamp.json"
#: The files a stamp must cover for a directory to count as stamped (figures and data beside them are listed
#: in the stamps that write them, but only these are reported as unstamped).
REPORT_SUFFIXES = (".md", ".csv", ".tex", ".parquet")


#: The file that, beside a ``runs/`` folder of trial runs, marks a directory as a tune's store (``redres tune
#: --out``): its trials and parameters are not a report of their own; a tuned campaign copies them into its
#: ``tuning/`` and stamps the copy.
TUNE_STORE_MARK = "tune.json"


#: Checkout paths of the sources that only render reports from stored rows (module docstring).
RENDER_ONLY = frozenset({
    "studies/freshness.py", "studies/machine.py", "studies/pages.py", "studies/quotes.py",
    "studies/campaign/cells.py", "studies/campaign/deploy_report.py", "studies/campaign/figures.py",
    "studies/campaign/headline.py",
    "studies/campaign/page.py", "studies/campaign/plant_headline.py", "studies/campaign/report.py",
    "studies/campaign/report_sections.py", "studies/campaign/tuned_headline.py", "studies/campaign/tuned_report.py",
    # the 3D replays, drawn from run logs (no worker imports redres.replay)
    "redres/replay/__init__.py", "redres/replay/command.py", "redres/replay/geometry.py",
    "redres/replay/overlay.py", "redres/replay/record.py", "redres/replay/viewer.py", "redres/replay/witness.py",
})

#: Folders of sources that never run while a worker computes a row either: the benchmark
#: (``redres bench``, with its own stamp); a change there leaves a campaign's rows fresh.
OUTSIDE_ROWS = ("studies/bench/",)

#: The stamp kinds whose reports time code with the benchmark (``bench.md``, ``ROBUSTNESS.md``'s tracking
#: section): their stamps list the benchmark's sources. Every process imports the benchmark with the CLI,
#: but no other report uses it, so the others leave it out and an edit to it stales only these.
MEASURES_SPEED = frozenset({"bench", "robustness"})


def loaded_sources() -> list[str]:
    """Checkout paths of the source files of :data:`SOURCE_PACKAGES` this process has imported."""
    out = []
    for name, module in list(sys.modules.items()):
        top = name.split(".")[0]
        path = getattr(module, "__file__", None)
        if top not in SOURCE_PACKAGES or not path:
            continue
        import importlib

        base = Path(importlib.import_module(top).__file__).resolve().parent  # type: ignore[arg-type]
        try:
            rel = Path(path).resolve().relative_to(base).as_posix()
        except ValueError:
            continue
        out.append(f"{SOURCE_PACKAGES[top]}/{rel}")
    return sorted(set(out))


def write_stamp(out: str | Path, kind: str, files: Iterable[str | Path], *, sources: Iterable[str] | None = None,
                root: str | Path | None = None, rows_code: Iterable[str] = ()) -> Path:
    """Write ``out/<kind>.stamp.json`` for the report ``files`` (see the module docstring).

    ``files``: absolute paths, or relative to the working directory, or else to ``out``;
    ``sources``: checkout paths of the computing sources (default :func:`loaded_sources`);
    ``root``: the checkout to hash them in (default: the installed packages);
    ``rows_code``: code identities of the sessions that computed the report's rows.
    The default sources leave out :data:`OUTSIDE_ROWS` unless ``kind`` is one of :data:`MEASURES_SPEED`.
    """
    out = Path(out)
    available = source_files(root)
    if sources is None:
        sources = [s for s in loaded_sources() if kind in MEASURES_SPEED or not s.startswith(OUTSIDE_ROWS)]
    chosen = sorted(set(sources))
    missing = [s for s in chosen if s not in available]
    if missing:
        raise InputError(f"stamp of {kind!r}: no source file {missing[0]!r} (sources are under "
                         f"{', '.join(f'{d}/' for d in SOURCE_PACKAGES.values())})")
    listed, base = [], out.resolve()
    for f in files:
        path = Path(f).resolve()  # absolute, or relative to the working directory (as the writers pass them) ...
        if not path.is_relative_to(base):
            path = (out / f).resolve()  # ... else relative to ``out``
        listed.append(path.relative_to(base).as_posix())
    stamp = {"kind": kind, "code": source_commit(), "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
             "files": sorted(set(listed)), "sources": {s: file_hash(available[s]) for s in chosen},
             "rows_code": list(dict.fromkeys(rows_code))}
    path = out / f"{kind}{STAMP_SUFFIX}"
    write_text(path, json.dumps(stamp, indent=2, sort_keys=True) + "\n")
    return path


@dataclass
class Freshness:
    """One stamp's verdict: ``fresh``, or why not (``changed`` sources, ``rows`` from older code)."""

    stamp: Path
    kind: str
    files: list[str]
    changed: list[str] = field(default_factory=list)
    rows: list[str] = field(default_factory=list)

    @property
    def fresh(self) -> bool:
        return not self.changed and not self.rows


def _rows_stale(code: str, root: Path | None, current_sources: str) -> str | None:
    """Why rows computed by ``code`` are not the current code's (None when they are)."""
    if not code:
        return "unrecorded code (cannot be compared)"
    if code.startswith("sources:"):
        return None if current_sources.startswith(code.split(":", 1)[1]) else f"{code} (other sources)"
    if "+dirty:" in code:
        return None if current_sources.startswith(code.split("+dirty:", 1)[1]) else f"{code} (uncommitted)"
    commit = code.removesuffix("+changes")
    if commit.startswith("redres ") or root is None:
        return f"{code} (not a commit: cannot be compared)"
    diff = subprocess.run(["git", "-C", str(root), "diff", "--name-only", commit, "--", *SOURCE_PACKAGES.values()],
                          capture_output=True, text=True, timeout=30)
    if diff.returncode != 0:
        return f"{code} (unknown to this checkout)"
    changed = [f for f in diff.stdout.splitlines() if f and f not in RENDER_ONLY and not f.startswith(OUTSIDE_ROWS)]
    if code.endswith("+changes"):
        return f"{code} (uncommitted changes)"
    if not changed:
        return None
    return f"{code} (sources changed since: {', '.join(changed[:3])}{' …' if len(changed) > 3 else ''})"


def _guess_checkout() -> Path | None:
    """The checkout the installed redres runs from, or None (an installed copy)."""
    import redres

    guess = Path(redres.__file__).resolve().parents[1]
    return guess if (guess / ".git").exists() else None


def rows_current(code: str, root: str | Path | None = None) -> bool:
    """Whether rows computed by ``code`` (a row's ``code_hash``) are what the current sources compute.

    True when the sources that compute rows are the same, though the commit may differ (only sources of
    :data:`RENDER_ONLY` changed since); ``root``: the checkout (default: the installed redres's, if any).
    """
    checkout = Path(root) if root is not None else _guess_checkout()
    return _rows_stale(code, checkout, sources_hash(root)) is None


def check_freshness(reports: str | Path, root: str | Path | None = None) -> tuple[list[Freshness], list[str]]:
    """Every stamp under ``reports`` against the sources now (at ``root``, a checkout, or installed).

    Returns (one :class:`Freshness` per stamp, the report files no stamp covers, relative to ``reports``).
    """
    reports = Path(reports)
    if not reports.is_dir():
        raise InputError(f"--reports {str(reports)!r} is not a directory")
    checkout = Path(root) if root is not None else _guess_checkout()
    sources_now = source_files(root)
    current = sources_hash(root)
    results, covered = [], set()
    for path in sorted(reports.rglob(f"*{STAMP_SUFFIX}")):
        try:
            stamp = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"{str(path)!r} is not a readable stamp ({exc})") from exc
        changed = [s for s, digest in sorted(stamp.get("sources", {}).items())
                   if s not in sources_now or file_hash(sources_now[s]) != digest]
        rows = [why for code in stamp.get("rows_code", []) if (why := _rows_stale(code, checkout, current))]
        files = [(path.parent / f).relative_to(reports).as_posix() for f in stamp.get("files", [])]
        covered.update(files)
        results.append(Freshness(path, stamp.get("kind", "?"), files, changed, rows))
    tunes = {p.parent for p in reports.rglob(TUNE_STORE_MARK) if (p.parent / "runs").is_dir()}  # a tune's store
    unstamped = sorted(p.relative_to(reports).as_posix() for p in reports.rglob("*")
                       if p.is_file() and p.suffix in REPORT_SUFFIXES
                       and not {"runs", "parts"} & set(p.relative_to(reports).parts)  # run logs, a store's parts
                       and not tunes & set(p.parents)
                       and p.relative_to(reports).as_posix() not in covered)
    return results, unstamped


def stale_stamps(reports: str | Path, root: str | Path | None = None) -> list[str]:
    """The stale stamps under ``reports``, as paths ``<reports>/<dir>/<kind>.stamp.json`` (the README lists them)."""
    results, _ = check_freshness(reports, root)
    return [(Path(reports) / r.stamp.relative_to(reports)).as_posix() for r in results if not r.fresh]


def _handler(args: argparse.Namespace) -> int:
    if args.list_stale:
        for path in stale_stamps(args.reports, args.root):
            print(f"- `{path}`")
        for f in check_freshness(args.reports, args.root)[1]:
            print(f"- `{(Path(args.reports) / f).as_posix()}` (no stamp covers it)")
        return 0
    results, unstamped = check_freshness(args.reports, args.root)
    for r in results:
        where = r.stamp.relative_to(args.reports).as_posix()
        if r.fresh:
            print(f"fresh  {where} ({len(r.files)} files)")
            continue
        print(f"STALE  {where} ({len(r.files)} files)")
        for s in r.changed:
            print(f"         source changed: {s}")
        for why in r.rows:
            print(f"         rows computed by {why}")
    for f in unstamped:
        print(f"UNSTAMPED {f}")
    stale = sum(not r.fresh for r in results)
    print(f"redres freshness: {len(results) - stale} fresh, {stale} stale, {len(unstamped)} unstamped report files",
          file=sys.stderr)
    return 1 if args.check and (stale or unstamped) else 0


def register(subparsers) -> None:
    """Add ``redres freshness`` (an entry point of ``redres.commands``)."""
    p = subparsers.add_parser(
        "freshness", help="list the committed reports whose computing sources changed since they were made",
        description="Compare every report stamp (<kind>.stamp.json) under --reports with the sources as they "
                    "are now; list the stale reports (with the sources that changed) and the unstamped ones.")
    p.add_argument("--reports", default="reports", metavar="DIR", help="the reports directory (default: reports/)")
    p.add_argument("--root", metavar="CHECKOUT",
                   help="the checkout whose sources to compare (default: the installed redres)")
    p.add_argument("--check", action="store_true", help="exit 1 if any report is stale or unstamped")
    p.add_argument("--list-stale", action="store_true",
                   help="print only the stale stamps and the unstamped report files, one Markdown item each "
                        "(the README's list of stale reports)")
    p.set_defaults(func=_handler)
