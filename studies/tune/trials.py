"""A tune's directory: the trials told so far, its settings and provenance, the parameter file.

Layout of ``DIR``:

- ``trials.parquet``: one row per trial told, (method, family, trial) sorted,
  with its parameters (JSON, sorted keys) and :func:`~.objective.score`'s
  columns; rewritten atomically after every batch;
- ``runs/<family>/``: the campaign directory of that family's training runs
  (:mod:`redres_studies.campaign.store`; method id ``M#<trial>``), so that an
  interrupted batch resumes run by run;
- ``params.json``: the result (:func:`redres_studies.campaign.tuned.params_document`);
- ``tune.json``: the settings a resumed tune must share, and each session's
  provenance (code, machine, command line, times, Optuna's version);
- ``.tune.lock``: the process id of the tune writing into ``DIR``.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
from pathlib import Path

import pandas as pd

from redres.atomic import atomic_path, write_text
from redres.errors import InputError

from ..campaign.store import check_writable, pid_alive
from ..campaign.tuned import PARAMS_FILE, TRIALS_FILE, TUNE_FILE

__all__ = ["TRIAL_COLUMNS", "TuneStore"]

TRIAL_COLUMNS = ("method", "family", "trial", "params", "n_runs", "n_accepted", "n_success", "success_rate",
                 "iae_median", "objective")


class TuneStore:
    """The files of one tune directory (see the module docstring)."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.trials_path = self.out / TRIALS_FILE
        self.params_path = self.out / PARAMS_FILE
        self.tune_path = self.out / TUNE_FILE
        self.lock_path = self.out / ".tune.lock"
        self.record: dict = {}

    def open(self, settings: dict, session: dict, *, fresh: bool = False) -> None:
        """Create or reopen the directory for a tune of ``settings``; record ``session``.

        Raises :class:`InputError` when the directory cannot be written or holds a tune of other settings.
        """
        if self.out.exists() and not self.out.is_dir():
            raise InputError(f"--out {str(self.out)!r} is a file, expected a directory")
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the tune directory {str(self.out)!r}: {exc}") from exc
        check_writable(self.out)
        self._lock()
        try:
            self._open(settings, session, fresh)
        except BaseException:
            self.close()
            raise

    def _lock(self) -> None:
        try:
            pid = int(self.lock_path.read_text().strip() or 0)
        except (OSError, ValueError):
            pid = 0
        if pid and pid != os.getpid() and pid_alive(pid):
            raise InputError(f"another tune (process {pid}) is writing into {str(self.out)!r}")
        write_text(self.lock_path, str(os.getpid()))

    def close(self) -> None:
        """Release the lock (idempotent)."""
        with contextlib.suppress(OSError):
            if self.lock_path.read_text().strip() == str(os.getpid()):
                self.lock_path.unlink()

    def _open(self, settings: dict, session: dict, fresh: bool) -> None:
        if fresh:
            for path in (self.trials_path, self.params_path, self.tune_path):
                path.unlink(missing_ok=True)
            shutil.rmtree(self.out / "runs", ignore_errors=True)
        previous = self._read_record()
        if previous and previous.get("settings") != settings:
            old = previous.get("settings", {})
            diff = sorted(k for k in set(old) | set(settings) if old.get(k) != settings.get(k))
            raise InputError(f"{str(self.out)!r} holds a tune with other settings ({', '.join(diff)}); give the "
                             "same arguments (only --trials may change), another --out, or --fresh")
        if not previous and self.trials_path.exists():
            raise InputError(f"{str(self.out)!r} holds trials but no tune.json; start over with --fresh")
        self.record = {"settings": settings, "sessions": [*previous.get("sessions", []),
                                                          {**session, "started": time.time()}]}
        self._write_record()

    def _read_record(self) -> dict:
        if not self.tune_path.exists():
            return {}
        try:
            record = json.loads(self.tune_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"{str(self.tune_path)!r} is not readable JSON ({exc}); start over with --fresh") \
                from exc
        if not isinstance(record, dict) or not isinstance(record.get("settings"), dict):
            raise InputError(f"{str(self.tune_path)!r} is not a tune's record; start over with --fresh")
        return record

    def _write_record(self) -> None:
        write_text(self.tune_path, json.dumps(self.record, indent=2, sort_keys=True, default=str) + "\n")

    def end_session(self, facts: dict) -> None:
        """Add ``facts`` (status, trials computed, end time) to this session's record."""
        self.record["sessions"][-1].update(facts, ended=time.time())
        self._write_record()

    def trials(self) -> pd.DataFrame:
        """Every trial told so far (an empty table with :data:`TRIAL_COLUMNS` before the first)."""
        if not self.trials_path.exists():
            return pd.DataFrame(columns=list(TRIAL_COLUMNS))
        try:
            frame = pd.read_parquet(self.trials_path)
        except Exception as exc:  # pyarrow's ArrowInvalid, OSError: not a Parquet file
            raise InputError(f"{str(self.trials_path)!r} is not a Parquet table of trials ({exc}); "
                             "start over with --fresh") from exc
        missing = [c for c in TRIAL_COLUMNS if c not in frame.columns]
        if missing:
            raise InputError(f"{str(self.trials_path)!r} lacks the trial columns {missing}; start over with --fresh")
        return frame

    def write_trials(self, frame: pd.DataFrame) -> None:
        """Replace trials.parquet by ``frame`` (sorted by method, family, trial) atomically."""
        frame = frame[list(TRIAL_COLUMNS)].sort_values(["method", "family", "trial"], kind="stable")
        with atomic_path(self.trials_path) as tmp:
            frame.reset_index(drop=True).to_parquet(tmp, index=False)

    def write_params(self, text: str) -> Path:
        """Write params.json (``text``, from :func:`~redres_studies.campaign.tuned.params_document`)."""
        write_text(self.params_path, text)
        return self.params_path
