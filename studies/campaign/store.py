"""A campaign's directory: results written as they arrive, resumable, never truncated.

Layout of ``DIR``:

- ``campaign.json``: the settings every row depends on (simulated duration,
  each method's resolver and parameters, the families), merged over runs;
- ``parts/part-*.parquet``: one file per finished batch, written atomically
  (temporary name, then rename) the moment it arrives;
- ``runs.parquet``: every row, one per (family, robot, seed, method), sorted
  by that key; rebuilt atomically from itself and the parts, after which the
  parts it holds are deleted. A row found in both is kept once.
- ``.campaign.lock``: the process id of the campaign writing into ``DIR``.

Whatever the moment a campaign is killed, ``DIR`` holds complete files only,
and the rows they hold are exactly the runs that finished.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import uuid
from pathlib import Path

import pandas as pd

from redres.atomic import atomic_path, write_text
from redres.columns import COLUMNS
from redres.errors import InputError, RedresError

__all__ = ["KEY", "TIMING_COLUMNS", "SCENARIO_COLUMNS", "RESULT_COLUMNS", "CampaignStore", "order_columns",
           "registered_names", "merge_settings"]

KEY = ("family", "robot", "seed", "method")
#: Columns that differ between identical runs (wall-clock measurements).
TIMING_COLUMNS = ("us_per_step_median", "us_per_step_p95", "run_s")
#: The run's own columns (besides ``max_violation_<constraint family>``).
#: Names and units: :mod:`redres.columns` (``violated_rows`` and ``min_sigma``
#: are the earlier names of ``n_violated_rows`` and ``sigma_min``, written beside them).
RESULT_COLUMNS = (*KEY, "resolver", "params", "status", "iae", "max_error", "satisfied", "max_violation",
                  "time_violated", "n_violated_rows", "violated_rows", "violated", "sigma_min", "min_sigma",
                  "min_task_scale", "n_steps", "failed_step", "error")
#: Scenario parameters every family records (a family adds its own after them).
SCENARIO_COLUMNS = ("q0", "duration", "sim_duration", "dt", "radius")
_FIRST = RESULT_COLUMNS + SCENARIO_COLUMNS


def registered_names(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with each registered column filled from its older name (:mod:`redres.columns`' aliases).

    Rows written before a rename (e.g. ``min_sigma`` before ``sigma_min``)
    get the registered column too, so that a resumed campaign's rows all
    carry both names.
    """
    for entry in COLUMNS.values():
        for alias in entry.aliases:
            if alias in frame.columns and "campaign" in entry.places:
                frame[entry.name] = frame[alias] if entry.name not in frame else frame[entry.name].fillna(frame[alias])
    return frame


def order_columns(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows sorted by :data:`KEY`, columns in a fixed order (timings last)."""
    first = [c for c in _FIRST if c in frame.columns]
    timing = [c for c in TIMING_COLUMNS if c in frame.columns]
    rest = sorted(c for c in frame.columns if c not in first and c not in timing)
    frame = frame[first + rest + timing]
    return frame.sort_values(list(KEY), kind="stable").reset_index(drop=True)


#: How many times :meth:`CampaignStore.load` starts again when the directory changes under it.
_LOAD_ATTEMPTS = 10


def _file_stamp(path: Path) -> tuple[int, int, int] | None:
    """(inode, mtime [ns], size) of ``path``, None if it does not exist: changes when it is replaced."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class CampaignStore:
    """The files of one campaign directory (see the module docstring)."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.parts = self.out / "parts"
        self.runs_path = self.out / "runs.parquet"
        self.settings_path = self.out / "campaign.json"
        self.lock_path = self.out / ".campaign.lock"
        self.settings: dict = {}

    # -- lifecycle -------------------------------------------------------------

    def open(self, settings: dict, *, fresh: bool = False) -> None:
        """Create or reopen the directory for a campaign with ``settings``.

        Takes the lock, removes the leftovers of an interrupted write, and (on
        ``fresh``) the previous results. Raises :class:`InputError` when the
        directory cannot be written, another campaign holds it, or it holds
        results computed with other settings.
        """
        if self.out.exists() and not self.out.is_dir():
            raise InputError(f"--out {str(self.out)!r} is a file, expected a directory")
        try:
            self.parts.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the campaign directory {str(self.out)!r}: {exc}") from exc
        if not os.access(self.out, os.W_OK | os.X_OK):
            raise InputError(f"the campaign directory {str(self.out)!r} is not writable")
        self._lock()
        try:
            for stale in [*self.parts.glob(".*.tmp"), *self.out.glob(".*.tmp")]:
                stale.unlink(missing_ok=True)
            if fresh:
                self._clear()
            previous = self._read_settings()
            self.settings = merge_settings(previous, settings, self.out)
            write_text(self.settings_path, json.dumps(self.settings, indent=2, sort_keys=True) + "\n")
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Release the lock (idempotent)."""
        with contextlib.suppress(FileNotFoundError):
            if self.lock_path.read_text().strip() == str(os.getpid()):
                self.lock_path.unlink()

    def _lock(self) -> None:
        for _ in range(2):
            try:
                fd = os.open(self.lock_path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                try:
                    pid = int(self.lock_path.read_text().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and pid != os.getpid() and _pid_alive(pid):
                    raise InputError(f"another campaign (process {pid}) is writing into {str(self.out)!r}") from None
                self.lock_path.unlink(missing_ok=True)  # left by a killed campaign
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(str(os.getpid()))
            return
        raise InputError(f"could not lock {str(self.out)!r}")  # pragma: no cover - a race

    def _clear(self) -> None:
        for path in self.parts.glob("*.parquet"):
            path.unlink()
        for name in ("runs.parquet", "campaign.json", "summary.csv", "summary.md", "summary.tex",
                     "paired.csv", "unsolved.csv", "CAMPAIGN.md"):
            (self.out / name).unlink(missing_ok=True)
        for name in ("runs", "figures"):
            shutil.rmtree(self.out / name, ignore_errors=True)

    def _read_settings(self) -> dict:
        if not self.settings_path.exists():
            return {}
        try:
            return json.loads(self.settings_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"{str(self.settings_path)!r} is not readable JSON ({exc}); "
                             "start over with --fresh") from exc

    def record_session(self, session: dict) -> None:
        """Append one invocation's facts (workers, runs computed, wall time) to campaign.json."""
        self.settings.setdefault("sessions", []).append(session)
        write_text(self.settings_path, json.dumps(self.settings, indent=2, sort_keys=True) + "\n")

    # -- rows ------------------------------------------------------------------

    def _part_files(self) -> list[Path]:
        return sorted(p for p in self.parts.glob("part-*.parquet"))

    def write_part(self, rows: list[dict]) -> Path:
        """Write one batch's rows atomically as a new part file."""
        path = self.parts / f"part-{uuid.uuid4().hex}.parquet"
        with atomic_path(path) as tmp:
            pd.DataFrame(rows).to_parquet(tmp, index=False)
        return path

    def load(self) -> pd.DataFrame:
        """Every row in the directory (runs.parquet and the parts), once per key.

        Safe while the campaign writing into the directory consolidates (from
        another process, e.g. to watch a campaign run): a consolidation
        replaces runs.parquet, then deletes the parts it folded in. A read
        that saw runs.parquet change, or a part vanish, under it may have
        missed those parts' rows and starts again. Raises
        :class:`~redres.errors.RedresError` if that happens :data:`_LOAD_ATTEMPTS` times in a row.
        """
        for _ in range(_LOAD_ATTEMPTS):
            before = _file_stamp(self.runs_path)
            try:
                frames = [pd.read_parquet(self.runs_path)] if before is not None else []
                frames += [pd.read_parquet(p) for p in self._part_files()]
            except FileNotFoundError:  # a consolidation deleted a part, or replaced runs.parquet, under the read
                continue
            if _file_stamp(self.runs_path) == before:
                break
        else:
            raise RedresError(f"{str(self.out)!r} changed under {_LOAD_ATTEMPTS} reads in a row "
                              "(a campaign consolidating faster than it can be read?); try again")
        frames = [f for f in frames if len(f)]
        if not frames:
            return pd.DataFrame(columns=list(KEY))
        frame = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
        frame = frame.drop_duplicates(subset=list(KEY), keep="first")
        return order_columns(registered_names(frame))

    def done_keys(self) -> set[tuple]:
        """The (family, robot, seed, method) keys already computed."""
        frame = self.load()
        return {(f, r, int(s), m) for f, r, s, m in frame[list(KEY)].itertuples(index=False)}

    def consolidate(self) -> pd.DataFrame:
        """Fold the parts into runs.parquet (atomically), delete them, return every row."""
        parts = self._part_files()
        frame = self.load()
        if parts or not self.runs_path.exists():
            with atomic_path(self.runs_path) as tmp:
                frame.to_parquet(tmp, index=False)
            for path in parts:
                path.unlink(missing_ok=True)
        return frame


def merge_settings(previous: dict, new: dict, out: Path) -> dict:
    """``previous`` settings of a directory extended by ``new``; raise if they disagree.

    A row's values depend on the simulated duration and on each method's
    resolver and parameters: a directory holds results of one set of them.
    """
    if not previous:
        return json.loads(json.dumps(new))
    where = f"{str(out)!r} holds results"
    if previous.get("duration") != new.get("duration"):
        raise InputError(f"{where} simulated with --duration {previous.get('duration')}, not "
                         f"{new.get('duration')}; use the same, another --out, or --fresh")
    merged = json.loads(json.dumps(previous))
    for method, spec in new.get("methods", {}).items():
        old = merged.setdefault("methods", {}).get(method)
        if old is not None and old != spec:
            raise InputError(f"{where} of method {method!r} = {old}, not {spec}; "
                             "give this one another id (ID=RESOLVER:JSON), another --out, or --fresh")
        merged["methods"][method] = spec
    for name, family in new.get("families", {}).items():
        merged.setdefault("families", {})[name] = family
    # the report lists methods in the order they were first asked for: a later session
    # with fewer methods (or others) keeps that order and appends its new ones
    order = list(merged.get("method_order", []))
    merged["method_order"] = order + [m for m in new.get("method_order", []) if m not in order]
    for key, value in new.items():
        if key not in ("methods", "families", "sessions", "method_order"):
            merged[key] = value
    return merged

