"""Side by side with an earlier commit: ``redres reproduce`` of Tables 3–5 in two installations.

Absolute times differ by more than 2× between machines of the same kind, so a
speed-up against an earlier commit is only meaningful measured on one machine
in one session. :func:`reproduce_versus` runs ``redres reproduce --study T
--jobs 1`` for T = table3, table4, table5 with the earlier installation's
interpreter (the *baseline*, e.g. a ``git worktree`` of that commit with its
own venv; at 26a4095 ``--study`` took one study and ran it in one process
whatever ``--jobs`` said) and with this one, alternating which goes first in
each round so that a drift of the machine's load hits both alike: the cost of
the same work in one process each. For a like-for-like comparison this
installation runs exactly the methods the baseline completed in the same round
(read back from the baseline's ``T.csv``: a method the baseline refused, such
as Pink on Table 5 before it could express the sphere, costs it nothing and is
left out here too), without the 3D replays (``--no-replays``; the baseline may
predate them). Each command is its own process, so interpreter start-up and
imports are counted on both sides.

Each round then also times the command a user runs for the three tables here,
``redres reproduce --study table3 table4 table5 --method M… --no-replays``
with the default ``--jobs`` (the methods of every study on a local cluster), M
the methods the baseline completed on any of the tables, against the sum of
the baseline's three commands of that round (what a user of 26a4095 ran for
the three tables). (So it runs a method on every table where it exists here,
e.g. Pink on Table 5, which the baseline refused: work the baseline did not
do, counted against this side.)

:func:`pink_versus` times Pink's step on the bench's Table 4 scenario in both
installations the same way (``redres_studies.bench.time_resolver``, 60 blocks
of 50 steps after 200, the window both versions can time; alternating): Pink is the reference of every ratio, so its
set-up must not have grown slower.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from redres.errors import InputError, RedresError

from ..provenance import git_commit

__all__ = ["TABLES", "ONE_COMMAND", "baseline_commit", "reproduce_versus", "pink_versus"]

TABLES = ("table3", "table4", "table5")

#: The ``table`` value of the rows timing one command for the three tables.
ONE_COMMAND = " ".join(TABLES)

#: Every command runs from here: from a checkout's root, ``python -c`` and ``-m``
#: would import that checkout's ``redres`` (the current directory comes first on
#: sys.path), whichever installation the interpreter belongs to.
_NEUTRAL = tempfile.gettempdir()


def _run(command: list[str]) -> float:
    """Wall time [s] of ``command``; a non-zero exit raises, quoting the last error lines."""
    start = time.perf_counter()
    done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=_NEUTRAL)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        tail = " | ".join(done.stderr.strip().splitlines()[-3:])
        raise RedresError(f"`{' '.join(command)}` exited with status {done.returncode}: {tail}")
    return wall


def baseline_commit(python: str | Path) -> str:
    """The git commit the baseline interpreter's ``redres`` is installed from (``unknown`` if not a checkout)."""
    where = "import pathlib, redres; print(pathlib.Path(redres.__file__).parents[1])"
    try:
        probe = subprocess.run([str(python), "-c", where], capture_output=True, text=True, cwd=_NEUTRAL)
    except OSError as exc:
        raise InputError(f"--versus: cannot run {python!r} ({exc}); expected the Python interpreter of an "
                         "installation of an earlier redres commit") from None
    if probe.returncode != 0:
        raise InputError(f"--versus: {python} cannot import redres (expected the Python of an installation of an "
                         f"earlier redres commit): {probe.stderr.strip().splitlines()[-1:] or probe.returncode}")
    return git_commit(probe.stdout.strip()) or "unknown"


def reproduce_versus(python: str | Path, rounds: int = 2,
                     progress: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Wall times of ``redres reproduce`` of Tables 3–5 here and in the baseline, per table and round.

    Parameters
    ----------
    python : the baseline installation's Python interpreter.
    rounds : how many times each (table, side) runs; the sides alternate which goes first.

    Returns
    -------
    One row per (round, table) and one per round with ``table`` =
    :data:`ONE_COMMAND` (the module docstring): ``baseline_s``,
    ``current_s``, ``methods`` (the method ids run here), ``speedup`` =
    baseline / current.

    Raises
    ------
    InputError
        ``python`` cannot import redres.
    RedresError
        A command failed.
    """
    python = str(python)
    baseline_commit(python)  # a clear error before the first long run
    methods: dict[str, list[str]] = {}  # per table: the methods the baseline completed (first round)
    rows: list[dict] = []
    for k in range(rounds):
        with tempfile.TemporaryDirectory() as tmp:
            for table in TABLES:
                base_out, cur_out = Path(tmp) / "baseline" / table, Path(tmp) / "current" / table
                walls = {}
                if k % 2 == 1:  # odd rounds: this installation first
                    walls["current"] = _run(_current_command([table], methods[table], cur_out, jobs=1))
                walls["baseline"] = _run([python, "-m", "redres.cli", "reproduce", "--study", table, "--jobs", "1",
                                          "--out", str(base_out)])
                if table not in methods:
                    done = pd.read_csv(base_out / f"{table}.csv")
                    methods[table] = [str(m) for m in done.loc[done["status"] == "completed", "method"]]
                if k % 2 == 0:
                    walls["current"] = _run(_current_command([table], methods[table], cur_out, jobs=1))
                rows.append({"round": k + 1, "table": table, "baseline_s": walls["baseline"],
                             "current_s": walls["current"], "methods": " ".join(methods[table]),
                             "speedup": walls["baseline"] / walls["current"]})
                if progress:
                    progress(f"versus {table} round {k + 1}: baseline {walls['baseline']:.1f} s, "
                             f"current {walls['current']:.1f} s")
            union = list(dict.fromkeys(m for table in TABLES for m in methods[table]))
            whole = _run(_current_command(list(TABLES), union, Path(tmp) / "current" / "all", jobs=None))
        baseline = float(sum(row["baseline_s"] for row in rows[-len(TABLES):]))
        rows.append({"round": k + 1, "table": ONE_COMMAND, "baseline_s": baseline, "current_s": whole,
                     "methods": " ".join(union), "speedup": baseline / whole})
        if progress:
            progress(f"versus one command, round {k + 1}: baseline {baseline:.1f} s (three), current {whole:.1f} s")
    return pd.DataFrame(rows)


def _current_command(tables: list[str], methods: list[str], out: Path, jobs: int | None) -> list[str]:
    """This installation's ``reproduce`` of ``tables`` with ``methods``, no replays (``jobs`` None: the default)."""
    return [sys.executable, "-m", "redres.cli", "reproduce", "--study", *tables, "--method", *methods,
            *(["--jobs", str(jobs)] if jobs else []), "--no-replays", "--out", str(out)]


_PINK_PROBE = (
    "import json; from redres_studies.bench import BenchSettings, SCENARIOS, time_resolver; "
    "r = time_resolver('pink', SCENARIOS['table4'], BenchSettings(warmup=200, blocks=60, block_steps=50, "
    "study_cost=False, profile_steps=0)); "
    "print(json.dumps({'status': r['status'], 'step': r['us_per_step_median'], 'step_min': r['us_per_step_min'], "
    "'loop': r['loop_us_median']}))"
)


def _pink_times(python: str) -> dict:
    done = subprocess.run([python, "-c", _PINK_PROBE], capture_output=True, text=True, cwd=_NEUTRAL)
    if done.returncode != 0:
        tail = " | ".join(done.stderr.strip().splitlines()[-3:])
        raise RedresError(f"timing Pink with {python} failed (status {done.returncode}): {tail}")
    out = json.loads(done.stdout.strip().splitlines()[-1])
    if out["status"] not in ("completed", "ok"):  # "ok": the name in versions before the status tree
        raise RedresError(f"Pink did not complete the bench's table4 scenario with {python}: {out['status']}")
    return out


def pink_versus(python: str | Path, rounds: int = 5,
                progress: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Pink's median step and loop [µs] on the bench's Table 4 scenario, here and in the baseline, per round.

    Returns one row per round: ``baseline_step_us``, ``current_step_us`` (medians
    over the blocks), ``baseline_step_min_us``, ``current_step_min_us`` (the
    fastest block: a load on the machine only ever adds time),
    ``baseline_loop_us``, ``current_loop_us``; the sides alternate which runs first.
    """
    python = str(python)
    rows = []
    for k in range(rounds):
        sides = ("baseline", "current") if k % 2 == 0 else ("current", "baseline")
        times = {side: _pink_times(python if side == "baseline" else sys.executable) for side in sides}
        rows.append({"round": k + 1, "baseline_step_us": times["baseline"]["step"],
                     "current_step_us": times["current"]["step"],
                     "baseline_step_min_us": times["baseline"]["step_min"],
                     "current_step_min_us": times["current"]["step_min"],
                     "baseline_loop_us": times["baseline"]["loop"], "current_loop_us": times["current"]["loop"]})
        if progress:
            progress(f"Pink side by side, round {k + 1}: step {times['baseline']['step']:.1f} µs (baseline), "
                     f"{times['current']['step']:.1f} µs (current)")
    return pd.DataFrame(rows)
