"""Task stacks: strict priority in hqp and in LN's nested projection, weights in Pink, refusals elsewhere."""

import numpy as np
import pytest

from redres.constraints import ConstraintSet, JointPositionLimits
from redres.errors import InputError, UnsupportedTaskError
from redres.pose_trajectories import HeldOrientation, HeldTrajectory, StackedTrajectory, pose_trajectory
from redres.resolver import Problem, StepInput, make_resolver
from redres.robots import paper_arm
from redres.simulate import simulate
from redres.tasks import FramePoseTask, FramePositionTask, PostureTask, TaskStack
from redres.trajectories import QuinticCircle
from redres_studies.paper import Q0_CASE_I, Q_MAX, Q_MIN

POSTURE = np.array([0.3, -0.6, -1.0, 1.6, 0.5, 1.2, -0.2])


def _scene(rho_levels=True):
    robot = paper_arm()
    pose = FramePoseTask(robot, "tool")
    x0 = pose.value(Q0_CASE_I)
    ref = pose_trajectory(QuinticCircle.through(x0[:3], 0.1, duration=4.0), HeldOrientation(x0[3:], duration=4.0))
    stack = TaskStack([pose, PostureTask(robot)])
    stack_ref = StackedTrajectory([ref, HeldTrajectory(POSTURE, duration=4.0)])
    return robot, pose, ref, stack, stack_ref


def _step_input(robot, task, traj, cs, q, dq, t):
    robot.update(q, dq)
    x, J, drift = (np.array(a) for a in task.evaluate())
    x_d, dx_d, ddx_d = traj(t)
    cs.evaluate(q, dq, t)
    return StepInput(t, q, dq, x, J, drift, x_d, dx_d, ddx_d, cs, task.error(x, x_d), dx_d - J @ dq)


def _command(name, robot, task, traj, cs, q, dq, t, **params):
    res = make_resolver(name, **params)
    res.reset(Problem(robot, task, cs, 1e-3))
    return res.step(_step_input(robot, task, traj, cs, q, dq, t)).value


def _states(rng, count=4):
    return [(Q0_CASE_I + rng.uniform(-0.3, 0.3, 7), rng.uniform(-0.5, 0.5, 7), rng.uniform(0.5, 3.5))
            for _ in range(count)]


@pytest.mark.parametrize("priority", ["task-first", "constraints-first"])
def test_hqp_never_degrades_the_pose_for_the_posture(priority, rng):
    robot, pose, ref, stack, stack_ref = _scene()
    limits = [JointPositionLimits(Q_MIN, Q_MAX, gain=1.0)]
    for q, dq, t in _states(rng):
        cs1, cs2 = ConstraintSet(limits).bind(robot), ConstraintSet(limits).bind(robot)
        single = _command("hqp", robot, pose, ref, cs1, q, dq, t, priority=priority)
        both = _command("hqp", robot, stack, stack_ref, cs2, q, dq, t, priority=priority)
        robot.update(q, dq)
        J1 = pose.evaluate()[1]
        np.testing.assert_allclose(J1 @ both, J1 @ single, atol=1e-6)  # level 1 as without level 2
        assert np.linalg.norm(both - single) > 1e-3  # and the posture did act, in level 1's null space


def test_ln_nested_projection_matches_hqp_without_inequality_rows(rng):
    robot, pose, ref, stack, stack_ref = _scene()
    for q, dq, t in _states(rng):
        cs = ConstraintSet([]).bind(robot)
        ln = _command("ln", robot, stack, stack_ref, cs, q, dq, t)
        hqp = _command("hqp", robot, stack, stack_ref, cs, q, dq, t, rho2=0.0)
        np.testing.assert_allclose(ln, hqp, atol=1e-6)
        robot.update(q, dq)
        J1 = pose.evaluate()[1]
        single = _command("ln", robot, pose, ref, cs, q, dq, t)
        np.testing.assert_allclose(J1 @ ln, J1 @ single, atol=1e-9)
        # DLS damps each level's inverse; the lower level still moves only in level 1's null space
        dls = _command("dls", robot, stack, stack_ref, cs, q, dq, t)
        dls_single = _command("dls", robot, pose, ref, cs, q, dq, t)
        np.testing.assert_allclose(J1 @ dls, J1 @ dls_single, atol=1e-9)
        assert np.linalg.norm(dls - dls_single) > 1e-3


def test_weights_within_a_level_are_a_weighted_least_squares(rng):
    """Two position tasks that cannot both hold (one level, weights 1 and 4): LN solves the weighted problem."""
    robot = paper_arm()
    a = FramePositionTask(robot, "tool")
    b = PostureTask(robot)
    stack = TaskStack([[(a, 1.0), (b, 4.0)]])
    traj = StackedTrajectory([HeldTrajectory([0.5, 0.2, 0.3]), HeldTrajectory(POSTURE)])
    cs = ConstraintSet([]).bind(robot)
    q, dq = Q0_CASE_I.copy(), np.zeros(7)
    s = _step_input(robot, stack, traj, cs, q, dq, 0.0)
    got = _command("ln", robot, stack, traj, cs, q, dq, 0.0)
    b_ref = s.ddx_d - s.Jdot_dq + 7.0 * s.de + 15.0 * s.e
    sw = np.sqrt(stack.row_weights)
    want = np.linalg.lstsq(s.J * sw[:, None], b_ref * sw, rcond=None)[0]
    np.testing.assert_allclose(got, want, atol=1e-9)


@pytest.mark.parametrize("name", ["vjwln", "vjwln-robust", "sns", "gpm", "gwln"])
def test_methods_without_priorities_refuse_a_stack_by_name(name):
    robot, pose, ref, stack, stack_ref = _scene()
    res = make_resolver(name)
    with pytest.raises(UnsupportedTaskError, match=f"resolver '{name}' cannot take a task stack of 2 level"):
        res.reset(Problem(robot, stack, ConstraintSet([]).bind(robot), 1e-3))
    flat = TaskStack([[pose]])
    res.reset(Problem(robot, flat, ConstraintSet([]).bind(robot), 1e-3))  # one level, unit weights: accepted


def test_pink_takes_a_stack_by_weights(rng):
    robot, pose, ref, stack, stack_ref = _scene()
    cs = ConstraintSet([]).bind(robot)
    q, dq, t = Q0_CASE_I.copy(), np.zeros(7), 1.0
    single = _command("pink", robot, pose, ref, cs, q, dq, t)
    both = _command("pink", robot, stack, stack_ref, cs, q, dq, t)
    stronger = _command("pink", robot, stack, stack_ref, cs, q, dq, t, level_weight=1.0)
    robot.update(q, dq)
    J1 = pose.evaluate()[1]
    # weights, not priorities: the posture changes the pose rate, more when it weighs more
    d_small, d_big = np.linalg.norm(J1 @ (both - single)), np.linalg.norm(J1 @ (stronger - single))
    assert 0.0 < d_small < d_big


def test_stack_input_is_checked():
    robot = paper_arm()
    other = paper_arm()
    with pytest.raises(InputError, match="same Robot"):
        TaskStack([FramePositionTask(robot, "tool"), PostureTask(other)])
    with pytest.raises(InputError, match="weight"):
        TaskStack([[(FramePositionTask(robot, "tool"), -1.0)]])
    with pytest.raises(InputError, match="non-empty"):
        TaskStack([])
def test_ln_tracks_a_pose_with_a_posture_below(rng):
    robot, pose, ref, stack, stack_ref = _scene()
    log = simulate(robot, stack, stack_ref, make_resolver("ln"), Q0_CASE_I, duration=4.0)
    assert log.status == "completed"
    e = log.e[:, :6]
    assert np.abs(e[:, :3]).max() < 1e-3 and np.abs(e[:, 3:]).max() < 1e-3
    # the posture pulled the joints toward POSTURE (in the pose's null space)
    assert np.linalg.norm(log.q[-1] - POSTURE) < np.linalg.norm(Q0_CASE_I - POSTURE)


