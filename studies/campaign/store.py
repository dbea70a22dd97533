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
from redres.errors import InputError, RedresError, StoreError
from redres.tolerance import TolerancePolicy

__all__ = ["KEY", "TIMING_COLUMNS", "SCENARIO_COLUMNS", "RESULT_COLUMNS", "CampaignStore", "order_columns",
           "registered_names", "merge_settings", "check_settings", "check_writable", "save_unwritten", "pid_alive"]

KEY = ("family", "robot", "seed", "method", "plant", "plant_params")
#: Columns that differ between identical runs (wall-clock measurements).
TIMING_COLUMNS = ("us_per_step_median", "us_per_step_p95", "run_s", "loop_s", "rerun_loop_s")
#: The run's own columns (besides ``max_violation_<constraint family>``).
#: Names and units: :mod:`redres.columns` (``violated_rows`` and ``min_sigma``
#: are the earlier names of ``n_violated_rows`` and ``sigma_min``, written beside them).
RESULT_COLUMNS = (*KEY, "resolver", "params", "status", "iae", "max_error", "satisfied", "max_violation",
                  "time_violated", "n_violated_rows", "violated_rows", "violated", "sigma_min", "min_sigma",
                  "min_task_scale", "n_steps", "failed_step", "error",
                  "success_tolerance", "fragile", "fragile_reasons", "fragile_verdicts", "rerun_steps", "code_hash")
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


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user's counts)."""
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
        if not isinstance(out, (str, os.PathLike)) or not str(out).strip():
            raise InputError(f"the campaign directory (--out) must be a non-empty path, got {out!r}")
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
        for where in (self.out, self.parts):
            check_writable(where)
        self._lock()
        try:
            for stale in [*self.parts.glob(".*.tmp"), *self.out.glob(".*.tmp")]:
                stale.unlink(missing_ok=True)
            if fresh:
                self._clear()
            previous = self._read_settings()
            if not previous and self.has_rows():
                raise InputError(f"{str(self.out)!r} holds results but no campaign.json, so the settings they "
                                 "were computed with (duration, methods) cannot be verified; start over with "
                                 "--fresh, or give another --out")
            self.settings = merge_settings(previous, settings, self.out)
            write_text(self.settings_path, json.dumps(self.settings, indent=2, sort_keys=True) + "\n")
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Release the lock (idempotent; a lock that cannot be removed is taken over by the next campaign)."""
        with contextlib.suppress(OSError):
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
                if pid and pid != os.getpid() and pid_alive(pid):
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
                     "paired.csv", "unsolved.csv", "tuned.csv", "sensitivity.csv", "CAMPAIGN.md"):
            (self.out / name).unlink(missing_ok=True)
        for name in ("runs", "figures", "tuning"):
            shutil.rmtree(self.out / name, ignore_errors=True)

    def _read_settings(self) -> dict:
        if not self.settings_path.exists():
            return {}
        try:
            settings = json.loads(self.settings_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"{str(self.settings_path)!r} is not readable JSON ({exc}); "
                             "start over with --fresh") from exc
        return check_settings(settings, self.settings_path)

    def has_rows(self) -> bool:
        """Whether the directory holds results (runs.parquet or a part)."""
        return self.runs_path.exists() or bool(self._part_files())

    def record_session(self, session: dict) -> int:
        """Append one invocation's facts (code, machine, runs computed, ...) to campaign.json
        at once (never replacing an earlier session's); return its index."""
        sessions = self.settings.setdefault("sessions", [])
        sessions.append(session)
        self._write_settings()
        return len(sessions) - 1

    def update_session(self, index: int, facts: dict) -> None:
        """Add ``facts`` to session ``index`` (e.g. its status and runs computed, at its end)."""
        self.settings["sessions"][index].update(facts)
        self._write_settings()

    def _write_settings(self) -> None:
        write_text(self.settings_path, json.dumps(self.settings, indent=2, sort_keys=True, default=str) + "\n")

    def drop_stale(self, code_hash: str, keys: set[tuple]) -> int:
        """Delete the rows of ``keys`` computed by another code than ``code_hash`` (or by an
        unrecorded one), so that they are computed again; return how many."""
        frame = self.consolidate()
        if frame.empty:
            return 0
        recorded = frame["code_hash"] if "code_hash" in frame else pd.Series("", index=frame.index)
        key = [(f, r, int(s), m, p, pp) for f, r, s, m, p, pp in frame[list(KEY)].itertuples(index=False)]
        stale = (recorded.fillna("").astype(str) != code_hash) & pd.Series([k in keys for k in key],
                                                                             index=frame.index)
        if stale.any():
            with atomic_path(self.runs_path) as tmp:
                frame[~stale].to_parquet(tmp, index=False)
        return int(stale.sum())

    # -- rows ------------------------------------------------------------------

    def _part_files(self) -> list[Path]:
        return sorted(p for p in self.parts.glob("part-*.parquet"))

    def write_part(self, rows: list[dict]) -> Path:
        """Write one batch's rows atomically as a new part file."""
        path = self.parts / f"part-{uuid.uuid4().hex}.parquet"
        with atomic_path(path) as tmp:
            pd.DataFrame(rows).to_parquet(tmp, index=False)
        return path

    def _read(self, path: Path) -> pd.DataFrame:
        """One Parquet file of the store; :class:`InputError` if it is not a table of runs."""
        try:
            frame = pd.read_parquet(path)
        except FileNotFoundError:
            raise
        except Exception as exc:  # pyarrow's ArrowInvalid, OSError, ...: not a Parquet file
            raise InputError(f"{str(path)!r} is not a Parquet table of runs ({type(exc).__name__}: {exc}); "
                             "move it away, or start over with --fresh") from exc
        if len(frame.columns):
            frame = _with_plant(frame)  # a table from before plants were plugs ran under exact
        missing = [c for c in KEY if c not in frame.columns]
        if missing and len(frame.columns):
            raise InputError(f"{str(path)!r} is a Parquet table without the campaign columns {missing}; "
                             "move it away, or start over with --fresh")
        return frame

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
                frames = [self._read(self.runs_path)] if before is not None else []
                frames += [self._read(p) for p in self._part_files()]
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
        frame = pd.concat([_with_plant(f) for f in frames], ignore_index=True)
        frame = frame.drop_duplicates(subset=list(KEY), keep="first")
        return order_columns(registered_names(frame))

    def done_keys(self) -> set[tuple]:
        """The (family, robot, seed, method, plant, plant_params) keys already computed."""
        frame = self.load()
        return {(f, r, int(s), m, p, pp) for f, r, s, m, p, pp in frame[list(KEY)].itertuples(index=False)}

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


def check_writable(directory: Path) -> None:
    """Raise :class:`InputError` unless a file can be created in ``directory``
    (``os.access`` is blind to read-only mounts: this creates one)."""
    import tempfile

    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as exc:
        raise InputError(f"the campaign directory {str(directory)!r} is not writable: "
                         f"{exc.strerror or exc}") from exc


#: The top-level fields of campaign.json and the JSON types they hold.
_SETTINGS_TYPES: dict[str, tuple[type, ...]] = {
    "duration": (int, float, type(None)), "methods": (dict,), "families": (dict,), "method_order": (list,),
    "plant_order": (list,), "sessions": (list,)}


def check_settings(settings, path: Path) -> dict:
    """``settings`` read from ``path`` if they have campaign.json's shape, else :class:`InputError`."""
    def bad(what: str) -> InputError:
        return InputError(f"{str(path)!r} is not a campaign's settings file ({what}); "
                          "move it away, or start over with --fresh")

    if not isinstance(settings, dict):
        raise bad(f"a JSON {type(settings).__name__}, expected an object")
    for key, types in _SETTINGS_TYPES.items():
        if key in settings and (not isinstance(settings[key], types) or isinstance(settings[key], bool)):
            raise bad(f"{key!r} is {settings[key]!r}")
    for method, spec in settings.get("methods", {}).items():
        if not (isinstance(spec, dict) and isinstance(spec.get("resolver"), str)
                and isinstance(spec.get("params"), dict)):
            raise bad(f"method {method!r} is {spec!r}, expected {{'resolver': str, 'params': {{...}}}}")
    if not all(isinstance(m, str) for m in settings.get("method_order", [])):
        raise bad(f"'method_order' is {settings['method_order']!r}")
    if "methods" not in settings:
        raise bad("no 'methods'")
    return settings


def save_unwritten(rows: list[dict], reason: BaseException) -> Path:
    """Save rows the store could not take to a new file in the temporary directory; its path.

    The last resort that keeps a computed row when the campaign directory
    stopped accepting writes mid-run.
    """
    import tempfile

    fd, name = tempfile.mkstemp(prefix="redres-campaign-unsaved-", suffix=".parquet")
    os.close(fd)
    try:
        pd.DataFrame(rows).to_parquet(name, index=False)
    except Exception as exc:
        raise StoreError(f"could not write {len(rows)} computed rows anywhere ({reason}; then {exc})") from exc
    return Path(name)


def _with_plant(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows of a store written before plants were plugs ran under ``exact``: say so."""
    if "plant" in frame.columns:
        return frame
    return frame.assign(plant="exact", plant_params="{}")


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
    # a directory written before the policy was recorded judged at the defaults
    old_tol = TolerancePolicy.from_json(previous.get("tolerance"))
    new_tol = TolerancePolicy.from_json(new.get("tolerance"))
    if old_tol != new_tol:
        raise InputError(f"{where} judged at the success tolerance {old_tol.label()}, not {new_tol.label()}; "
                         "use the same --tolerance, another --out, or --fresh")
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
    for key in ("method_order", "plant_order"):
        order = list(merged.get(key, []))
        merged[key] = order + [m for m in new.get(key, []) if m not in order]
    for key, value in new.items():
        if key not in ("methods", "families", "sessions", "method_order", "plant_order"):
            merged[key] = value
    return merged

