"""One run's data: :class:`SimulationLog`, the arrays the simulator fills, apart from their files and metrics.

Writing and reading run logs is :mod:`redres.run_files` (Parquet by
default, CSV on request), the scalar metrics of a run :mod:`redres.metrics`,
its 3D replay :mod:`redres.replay`; the methods below of those names
(``to_frame``, ``write``, ``write_csv``, ``replay``) hand over to them. The
log keeps the per-sample views of its own data (the task error and its
norms). The columns are those registered in :mod:`redres.columns`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["SimulationLog"]


@dataclass
class SimulationLog:
    """Arrays over the samples of one run (``N + 1`` rows unless it failed early).

    ``diagnostics`` maps each diagnostic name to an array whose first axis is
    the sample. ``status`` is "completed", "failed" (a redres error during the
    run: a back-end failure the method reports, a non-finite term the loop
    found) or "diverged" (a command or state beyond the divergence bounds, or
    a non-finite command); then ``error`` holds the message, ``failed_step``
    the sample at which the run ended and ``failed_time`` its time [s]. The
    arrays keep the samples 0..failed_step (its q̈ NaN when the run diverged),
    or 0..failed_step − 1 when that sample could not be evaluated (a
    non-finite task, trajectory or constraint term).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    margins: np.ndarray
    c: np.ndarray
    tau: np.ndarray
    step_time: np.ndarray
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    lower: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (r,) thresholds τ_c
    upper: np.ndarray = field(default_factory=lambda: np.zeros(0))
    constraint_names: list[str] = field(default_factory=list)
    constraint_families: list[str] = field(default_factory=list)
    status: str = "completed"
    error: str | None = None
    failed_step: int | None = None
    failed_time: float | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    run: dict[str, Any] = field(default_factory=dict)  # what the run was of (redres.run_record)
    #: (N + 1, m) the task-defined error ``task.error(x, x_d)`` per sample (empty: x_d − x)
    e: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    #: what each task row measures ("position" [m], "orientation" [rad], "joint" [rad]); empty: all positions
    row_kinds: list[str] = field(default_factory=list)
    #: rows 0..primary_dim − 1 are the main task (level 1 of a stack); None: every row
    primary_dim: int | None = None
    continuous: list[int] = field(default_factory=list)  # columns j of q that are continuous joints' angles
    #: (N + 1, n) the joint positions and velocities the controller measured (a plant that does not
    #: measure the true state, e.g. ``sensed``); empty (0, 0) when it saw the true state
    q_measured: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    dq_measured: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    #: the plant's own per-period outputs (:attr:`redres.plants.Plant.outputs`), each (N + 1, n):
    #: row k for the period from sample k (NaN at the last); e.g. ``dynamic``'s ``tau_applied``
    plant_outputs: dict[str, np.ndarray] = field(default_factory=dict)
    #: wall-clock time [s] of the closed loop that made the log (:func:`redres.loop.drive` with the
    #: logging, not the set-up); a measurement, not written to run files; NaN when not measured
    loop_s: float = float("nan")

    def csv_header(self, columns) -> str:
        """The header of the run's CSV (see :func:`redres.run_files.csv_header`)."""
        from .run_files import csv_header

        return csv_header(self, columns)

    def to_frame(self, *, timing: bool = True):
        """The log as a pandas DataFrame, one row per sample (see :func:`redres.run_files.log_frame`)."""
        from .run_files import log_frame

        return log_frame(self, timing=timing)

    def write(self, path, *, format: str | None = None):
        """Write the run log to ``path``, Parquet or CSV (see :func:`redres.run_files.write_run_log`)."""
        from .run_files import write_run_log

        return write_run_log(self, path, format=format)

    def write_csv(self, path) -> None:
        """Write the run log to ``path`` as CSV (:meth:`write` with ``format="csv"``)."""
        self.write(path, format="csv")

    def replay(self, path, *, robot=None, title: str = ""):
        """Write a self-contained 3D replay of this run to ``path`` (HTML); see :mod:`redres.replay`."""
        from .replay import replay_log

        return replay_log(self, path, robot=robot, title=title)

    @property
    def task_error(self) -> np.ndarray:
        """The task error (N + 1, m): the logged ``e``, or ``x_d − x`` for a log without it."""
        return self.e if self.e.shape == self.x.shape else self.x_d - self.x

    def _main_rows(self, kind: str) -> list[int]:
        m = self.x.shape[1]
        kinds = self.row_kinds or ["position"] * m
        return [i for i in range(m if self.primary_dim is None else self.primary_dim) if kinds[i] == kind]

    def _error_norm(self, kind: str) -> np.ndarray:
        rows, e = self._main_rows(kind), self.task_error
        if len(rows) == e.shape[1]:
            return np.linalg.norm(e, axis=1)
        return np.linalg.norm(e[:, rows], axis=1) if rows else np.full(self.t.size, np.nan)

    @property
    def error_norm(self) -> np.ndarray:
        """Position error per sample [m]: ‖e‖ over the main task's position rows.

        ‖x_d − x‖ for a position task; NaN when the main task has no position row.
        """
        return self._error_norm("position")

    @property
    def orientation_error_norm(self) -> np.ndarray:
        """Orientation error per sample [rad]: ‖e‖ over the main task's orientation rows.

        For one frame, the angle of the rotation R_d Rᵀ; NaN when there is no orientation row.
        """
        return self._error_norm("orientation")

    @property
    def has_orientation(self) -> bool:
        """Whether the main task has orientation rows."""
        return bool(self._main_rows("orientation"))

    @property
    def n_steps(self) -> int:
        """Number of steps with a finite command q̈ (fewer when a run ended early)."""
        return int(np.isfinite(self.ddq[:, 0]).sum()) if self.ddq.size else 0
