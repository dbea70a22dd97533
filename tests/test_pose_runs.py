"""Closed-loop pose tracking: position and orientation errors reported apart, verdicts as for positions."""

import numpy as np
import pinocchio as pin
import pytest

from redres.constraints import JointPositionLimits
from redres.metrics import run_metrics
from redres.pose_trajectories import HeldOrientation, pose_trajectory
from redres.resolver import make_resolver
from redres.robots import paper_arm
from redres.simulate import simulate
from redres.tasks import FramePoseTask
from redres.trajectories import QuinticCircle
from redres_studies.paper import Q0_CASE_I, Q_MAX, Q_MIN


@pytest.fixture(scope="module")
def pose_logs():
    robot = paper_arm()
    task = FramePoseTask(robot, "tool")
    x0 = task.value(Q0_CASE_I)
    traj = pose_trajectory(QuinticCircle.through(x0[:3], 0.1, duration=4.0), HeldOrientation(x0[3:], duration=4.0))
    limits = [JointPositionLimits(Q_MIN, Q_MAX, gain=1.0)]
    return {name: simulate(robot, task, traj, make_resolver(name), Q0_CASE_I, constraints=limits)
            for name in ("ln", "vjwln", "hqp", "pink")}


@pytest.mark.parametrize("name", ["ln", "vjwln", "hqp", "pink"])
def test_pose_circle_reports_position_and_orientation_iae_apart(pose_logs, name):
    log = pose_logs[name]
    m = run_metrics(log)
    assert m["status"] == "completed"
    # independent recomputation from the logged x and x_d: metres for the position, the angle of R_d Rᵀ
    pos = np.linalg.norm(log.x_d[:, :3] - log.x[:, :3], axis=1)
    ang = np.array([np.linalg.norm(pin.log3(pin.exp3(xd[3:]) @ pin.exp3(x[3:]).T))
                    for x, xd in zip(log.x, log.x_d, strict=True)])
    assert m["iae"] == pytest.approx(np.trapezoid(pos, log.t), rel=1e-9)
    assert m["iae_orientation"] == pytest.approx(np.trapezoid(ang, log.t), rel=1e-6)
    assert m["max_error_orientation"] == pytest.approx(ang.max(), rel=1e-6)
    # tracking: a few mm and mrad over the run (hqp's ρ² damps the task, as in the position studies)
    assert 0 < m["iae"] < 0.02 and 0 < m["iae_orientation"] < 0.02
    # the verdicts come from the margins, as for a position task
    worst = np.nanmin(log.margins, axis=0)
    assert m["satisfied"] == bool(np.all(worst >= -1e-9))


def test_position_task_runs_keep_their_columns(table3_logs):
    for rec in table3_logs.table.to_dict("records"):
        assert "iae_orientation" not in rec or np.isnan(rec["iae_orientation"])
    assert "iae_orientation" not in table3_logs.table.columns


def test_a_stack_records_the_frames_of_its_tasks():
    from redres.replay.record import run_record
    from redres.tasks import PostureTask, TaskStack

    robot = paper_arm()
    stack = TaskStack([FramePoseTask(robot, "tool"), PostureTask(robot)])
    assert run_record(robot, stack, None)["task"] == {"type": "TaskStack", "frames": ["tool"]}
