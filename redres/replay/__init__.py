"""Self-contained 3D replays of runs, and the run records (sidecars) they are built from.

- :mod:`redres.replay.record`: rebuilding the robot from a run's record
  (the ``<run>.json`` beside each run log, :mod:`redres.run_record`);
- :mod:`redres.replay.geometry`: the visual model (link cylinders for the DH
  arms, simplified URDF meshes);
- :mod:`redres.replay.viewer`: the HTML file (Pinocchio's Meshcat visualizer,
  exported static with an animation);
- :mod:`redres.replay.command`: ``redres replay RUN.parquet`` (or ``RUN.csv``).

:func:`replay_log` and :func:`replay_run` are the entry points.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .record import BUILT_IN_ROBOTS, read_record, record_path, robot_from_source, run_record, write_record

__all__ = ["replay_log", "replay_run", "replay_csv", "run_record", "write_record", "read_record",
           "record_path", "robot_from_source", "BUILT_IN_ROBOTS"]


def replay_log(log, out: str | Path, *, robot=None, title: str = "", verdict: str | None = None) -> Path:
    """Write the replay of a :class:`~redres.simulate.SimulationLog` to ``out`` (HTML).

    The robot is rebuilt from the log's record (``log.run``) unless given;
    ``verdict`` (e.g. "success", "violation") is shown on the timeline.

    Raises
    ------
    InputError
        The log has no record and no robot is given, or see :func:`redres.replay.viewer.write_replay`.
    """
    from .viewer import write_replay

    record = getattr(log, "run", None) or {}
    if robot is None:
        if not record:
            raise InputError("this log carries no run record (it was not made by redres.simulate); pass robot=")
        robot = robot_from_source(record["robot"]["source"])
    elif not record:
        record = run_record(robot)
    return write_replay(log.to_frame(timing=False), record, robot, out, title=title, verdict=verdict)


def replay_run(log_path: str | Path, out: str | Path | None = None, *, robot=None, title: str = "") -> Path:
    """Write the replay of a run log, Parquet or CSV (default: ``<run>.html`` beside it).

    The log is read by :func:`redres.run_files.read_run_log`; the record
    ``<run>.json`` beside it gives the robot, frames, limits and obstacles;
    ``robot`` (a :class:`~redres.kinematics.Robot`) replaces its robot.

    Raises
    ------
    InputError
        A missing or unreadable log, a missing record when no robot is given,
        or see :func:`redres.replay.viewer.write_replay`.
    """
    from ..run_files import read_run_log
    from .viewer import write_replay

    log_path = Path(log_path)
    run = read_run_log(log_path)
    if robot is None:
        record = run.record or read_record(record_path(log_path))  # a missing sidecar: its clear error
        robot = robot_from_source(record["robot"]["source"])
    else:
        record = {**run_record(robot), **{k: run.record[k] for k in ("task", "obstacles") if k in run.record}}
        if len(record["limits"]["lower"]) != robot.n:
            record["limits"] = run_record(robot)["limits"]
    out = log_path.with_suffix(".html") if out is None else Path(out)
    return write_replay(run.frame, record, robot, out, title=title or f"{log_path.parent.name} · {log_path.stem}")


#: The earlier name of :func:`replay_run` (it reads Parquet logs too).
replay_csv = replay_run
