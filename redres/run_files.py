"""Run logs on disk: a :class:`~redres.run_log.SimulationLog` written as Parquet (default) or CSV, and read back.

A run log holds one row per sample (the columns of :func:`log_frame`, named
in :mod:`redres.columns`: ``t, q1…, dq1…, xd1…, x1…, ddq1…, margin:<row>…``
and the resolver's diagnostics), without the wall-clock column, so that
identical runs write identical files. Its record (:mod:`redres.run_record`)
is the sidecar ``<run>.json`` beside it.

- ``.parquet`` (the default): columnar, zstd-compressed; the state (``t``,
  ``q*``, ``dq*``) as the exact doubles, every other column (the command
  ``ddq*``, the task values, margins and diagnostics) rounded to single
  precision (float32: 7 significant digits, read back as doubles), which
  makes it about a sixth of the CSV's size (a 10 s run of a 7-joint arm at
  1 kHz: about 1.2 MB);
- ``.csv`` (on request): every number in the shortest form that reads back
  to the same double; a first ``#`` line names the continuous joints' columns.

:func:`read_run_log` reads either back (the frame and the record): it is
what ``redres replay`` calls, and what users call to analyse a run.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .errors import InputError
from .run_record import read_record, record_path

if TYPE_CHECKING:
    import pandas as pd


class _Log(Protocol):
    """What this module reads of a :class:`redres.run_log.SimulationLog`.

    The module does not import the log's class: the log's methods hand over to it.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    margins: np.ndarray
    step_time: np.ndarray
    diagnostics: dict[str, np.ndarray]
    constraint_names: list[str]
    continuous: list[int]

__all__ = ["RUN_LOG_FORMATS", "DEFAULT_FORMAT", "RunFile", "log_frame", "csv_header", "write_run_log",
           "read_run_log", "run_log_format", "check_format", "stored_as"]

#: The formats of a run log, by file suffix.
RUN_LOG_FORMATS = ("parquet", "csv")
#: The format written when none is asked for.
DEFAULT_FORMAT = "parquet"
#: The Parquet schema metadata key naming the continuous joints' columns (JSON list).
_CONTINUOUS_KEY = b"redres.continuous"
#: The columns a Parquet run log keeps as doubles (the state); the others are stored as float32.
_EXACT = re.compile(r"t|q\d+|dq\d+")
#: zstd's level for Parquet run logs: level 9 writes fast and within 2 % of the smallest files.
_ZSTD_LEVEL = 9


def log_frame(log: _Log, *, timing: bool = True) -> pd.DataFrame:
    """The log as a pandas DataFrame, one row per sample.

    Columns (1-based names): t, q1…qn, dq1…dqn, xd1…xdm, x1…xm, ddq1…ddqn,
    ``margin:<row>`` per constraint row, the diagnostics (a vector one as
    ``name1``, ``name2``, …), and ``step_time_us`` unless ``timing`` is False
    (it is the only column that differs between identical runs).
    """
    import pandas as pd

    cols: dict[str, np.ndarray] = {"t": log.t}
    measured = getattr(log, "q_measured", np.zeros((0, 0))), getattr(log, "dq_measured", np.zeros((0, 0)))
    for name, arr in (("q", log.q), ("dq", log.dq), ("xd", log.x_d), ("x", log.x), ("ddq", log.ddq),
                      ("q_measured", measured[0]), ("dq_measured", measured[1]),
                      *getattr(log, "plant_outputs", {}).items()):
        for j in range(arr.shape[1]):
            cols[f"{name}{j + 1}"] = arr[:, j]
    for j, cname in enumerate(log.constraint_names):
        cols[f"margin:{cname}"] = log.margins[:, j]
    for key, arr in log.diagnostics.items():
        if arr.ndim == 1:
            cols[key] = arr
        else:
            for j in range(arr.shape[1]):
                cols[f"{key}{j + 1}"] = arr[:, j]
    if timing:
        cols["step_time_us"] = log.step_time * 1e6
    return pd.DataFrame(cols)


def _continuous_note(log: _Log) -> str:
    angles = ", ".join(f"q{j + 1}" for j in log.continuous)
    return (f"{angles}: continuous joints, written as the angle atan2(sin, cos) in (-pi, pi] rad "
            "(Pinocchio's configuration holds (cos, sin))")


def csv_header(log: _Log, columns) -> str:
    """The header of a run's CSV: the column names.

    When the robot has continuous joints, a first ``#`` line names their
    columns, written as the angle atan2(sin θ, cos θ) ∈ (−π, π].
    """
    names = ",".join(columns)
    return f"# {_continuous_note(log)}\n{names}" if log.continuous else names


def stored_as(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` (of :func:`log_frame`) as a Parquet run log holds it: the state exact, the rest as float32."""
    return frame.astype({c: "float32" for c in frame.columns if not _EXACT.fullmatch(str(c))}).astype("float64")


def run_log_format(path: str | Path) -> str:
    """The format of a run log file from its suffix: "parquet" or "csv".

    Raises
    ------
    InputError
        Any other suffix.
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in RUN_LOG_FORMATS:
        raise InputError(f"run log {str(path)!r}: expected a .parquet or .csv file, got suffix {suffix!r}")
    return suffix


def check_format(format: str | None) -> str:
    """``format`` checked ("parquet" or "csv"; None: the default)."""
    if format is None:
        return DEFAULT_FORMAT
    if format not in RUN_LOG_FORMATS:
        raise InputError(f"run log format {format!r}: expected one of {list(RUN_LOG_FORMATS)}")
    return format


def write_run_log(log: _Log, path: str | Path, *, format: str | None = None) -> Path:
    """Write ``log`` (:func:`log_frame` without the timing column) to ``path``, atomically.

    CSV holds every double exactly; Parquet the state exactly and the other
    columns in single precision (see the module docstring).

    Parameters
    ----------
    log : the run's log.
    path : the file; its suffix must name the format (``.parquet`` or ``.csv``).
    format : "parquet" or "csv"; None: the one ``path``'s suffix names.

    Returns
    -------
    ``path``.

    Raises
    ------
    InputError
        An unknown format, or a suffix that does not match it.
    """
    import pyarrow as pa

    from .atomic import atomic_path

    path = Path(path)
    format = run_log_format(path) if format is None else check_format(format)
    if path.suffix.lower() != f".{format}":
        raise InputError(f"run log {str(path)!r}: a {format} log needs the suffix .{format}")
    frame = log_frame(log, timing=False)
    table = pa.Table.from_arrays([pa.array(frame[c].to_numpy()) for c in frame.columns],
                                 names=[str(c) for c in frame.columns])
    with atomic_path(path) as tmp:
        if format == "parquet":
            import pyarrow.parquet as pq

            table = pa.table({name: column if _EXACT.fullmatch(name) else column.cast(pa.float32())
                              for name, column in zip(table.column_names, table.columns, strict=True)})
            if log.continuous:
                note = [f"q{j + 1}" for j in log.continuous]
                table = table.replace_schema_metadata({_CONTINUOUS_KEY: json.dumps(note).encode()})
            # byte-stream split: the bytes of the numbers grouped by position, which zstd compresses
            pq.write_table(table, tmp, compression="zstd", compression_level=_ZSTD_LEVEL, use_dictionary=False,
                           use_byte_stream_split=True)
        else:
            import pyarrow.csv as pacsv

            with open(tmp, "wb") as stream:
                stream.write((csv_header(log, frame.columns) + "\n").encode())
                pacsv.write_csv(table, stream, pacsv.WriteOptions(include_header=False))
    return path


@dataclass
class RunFile:
    """A run log read back by :func:`read_run_log`.

    ``frame``: one row per sample, the columns of :func:`log_frame`;
    ``record``: its sidecar (:mod:`redres.run_record`), empty when there is
    none; ``path``; ``format``: "parquet" or "csv"; ``continuous``: the
    continuous joints' columns.
    """

    frame: pd.DataFrame
    record: dict[str, Any]
    path: Path
    format: str
    continuous: list[str] = field(default_factory=list)


def read_run_log(path: str | Path, *, record: bool = True) -> RunFile:
    """Read a run log written by redres (Parquet or CSV) and its record.

    Parameters
    ----------
    path : ``<run>.parquet`` or ``<run>.csv`` (e.g. ``reports/runs/table3/vjwln.parquet``).
    record : read the sidecar ``<run>.json`` too when it exists (a bad one raises).

    Raises
    ------
    InputError
        A missing file, a suffix other than .parquet/.csv, a file that cannot
        be read in its format, or a sidecar that is not a run record.
    """
    path = Path(path)
    format = run_log_format(path)
    if not path.is_file():
        raise InputError(f"run log {str(path)!r} does not exist; expected a run log such as "
                         "reports/runs/table3/vjwln.parquet")
    continuous: list[str] = []
    try:
        if format == "parquet":
            import pyarrow.parquet as pq

            table = pq.read_table(path)
            meta = table.schema.metadata or {}
            continuous = json.loads(meta[_CONTINUOUS_KEY]) if _CONTINUOUS_KEY in meta else []
            frame = table.to_pandas().astype("float64")  # the float32 columns as doubles
        else:
            import pandas as pd

            with open(path, encoding="utf-8") as stream:
                first = stream.readline()
            if first.startswith("#"):
                continuous = [c.strip() for c in first[1:].split(":")[0].split(",")]
            frame = pd.read_csv(path, comment="#")  # a "#" line names continuous joints
    except Exception as exc:  # pyarrow's ArrowInvalid, pandas' ParserError, UnicodeDecodeError...
        raise InputError(f"run log {str(path)!r} cannot be read as {format} ({type(exc).__name__}: {exc})") from exc
    columns = [str(c) for c in frame.columns]
    if "t" not in columns or "q1" not in columns:  # e.g. a study table given for a run log
        raise InputError(f"{str(path)!r} is not a run log: it has no columns t and q1…qn (found "
                         f"{columns[:6]}{'…' if len(columns) > 6 else ''}); expected a run log such as "
                         "reports/runs/table3/vjwln.parquet")
    sidecar = record_path(path)
    found = read_record(sidecar) if record and sidecar.is_file() else {}
    return RunFile(frame, found, path, format, continuous)
