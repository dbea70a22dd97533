"""Self-contained 3D replays of runs, and the run records (sidecars) they are built from.

- :mod:`redres.replay.record`: the ``<run>.json`` beside each run log CSV
  (robot, task frames, limits, obstacles, geometry kind) and rebuilding the robot;
- :mod:`redres.replay.geometry`: the visual model (link cylinders for the DH
  arms, simplified URDF meshes);
- :mod:`redres.replay.viewer`: the HTML file (Pinocchio's Meshcat visualizer,
  exported static with an animation);
- :mod:`redres.replay.command`: ``redres replay RUN.csv``.

:func:`replay_log` and :func:`replay_csv` are the entry points.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .record import BUILT_IN_ROBOTS, read_record, record_path, robot_from_source, run_record, write_record

__all__ = ["replay_log", "replay_csv", "run_record", "write_record", "read_record", "record_path",
           "robot_from_source", "BUILT_IN_ROBOTS"]


def replay_log(log, out: str | Path, *, robot=None, title: str = "") -> Path:
    """Write the replay of a :class:`~redres.simulate.SimulationLog` to ``out`` (HTML).

    The robot is rebuilt from the log's record (``log.run``) unless given.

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
    return write_replay(log.to_frame(timing=False), record, robot, out, title=title)


def replay_csv(csv_path: str | Path, out: str | Path | None = None, *, robot=None, title: str = "") -> Path:
    """Write the replay of a run log CSV (default: ``<run>.html`` beside it).

    The record ``<run>.json`` beside the CSV gives the robot, frames, limits and
    obstacles; ``robot`` (a :class:`~redres.kinematics.Robot`) replaces its robot.

    Raises
    ------
    InputError
        A missing or unreadable CSV, a missing record when no robot is given,
        or see :func:`redres.replay.viewer.write_replay`.
    """
    import pandas as pd

    from .viewer import write_replay

    csv_path = Path(csv_path)
    if not csv_path.is_file():
        raise InputError(f"run log {str(csv_path)!r} does not exist; expected a run CSV such as "
                         "reports/runs/table3/vjwln.csv")
    try:
        frame = pd.read_csv(csv_path, comment="#")  # a "#" line names continuous joints
    except Exception as exc:  # pandas raises ParserError, UnicodeDecodeError, EmptyDataError...
        raise InputError(f"run log {str(csv_path)!r} cannot be read as CSV ({type(exc).__name__}: {exc})") from exc
    sidecar = record_path(csv_path)
    if robot is None:
        record = read_record(sidecar)
        robot = robot_from_source(record["robot"]["source"])
    else:
        record = read_record(sidecar) if sidecar.is_file() else {}
        record = {**run_record(robot), **{k: record[k] for k in ("task", "obstacles") if k in record}}
        if len(record["limits"]["lower"]) != robot.n:
            record["limits"] = run_record(robot)["limits"]
    out = csv_path.with_suffix(".html") if out is None else Path(out)
    return write_replay(frame, record, robot, out, title=title or f"{csv_path.parent.name}/{csv_path.stem}")
