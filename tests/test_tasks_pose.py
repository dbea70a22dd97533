"""Orientation, pose and posture tasks: J, J̇q̇ and the task error against finite differences."""

import numpy as np
import pinocchio as pin
import pytest

from redres.errors import InputError
from redres.pose_trajectories import HeldOrientation, SlerpOrientation, StackedTrajectory, pose_trajectory
from redres.robots import example_robot, paper_arm
from redres.tasks import FrameOrientationTask, FramePoseTask, FramePositionTask, PostureTask, rotation_error
from redres.trajectories import QuinticCircle

H = 1e-6

ROBOTS = {"paper": (paper_arm, "tool"), "panda": (lambda: example_robot("panda"), "panda_hand_tcp")}
TASKS = {"orientation": FrameOrientationTask, "pose": FramePoseTask}


def _state(robot, rng):
    return rng.uniform(-1, 1, robot.n), rng.uniform(-1, 1, robot.n)


def _x(task, q):
    return task.value(q)


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("task_name", TASKS)
@pytest.mark.parametrize("seed", range(3))
def test_jacobian_and_drift_match_finite_differences(robot_name, task_name, seed):
    make, frame = ROBOTS[robot_name]
    robot = make()
    task = TASKS[task_name](robot, frame)
    rng = np.random.default_rng(seed)
    q, dq = _state(robot, rng)
    robot.update(q, dq)
    x, J, drift = (np.array(a) for a in task.evaluate())
    n = robot.n
    # J δ is the velocity of the task along δ: the task's own error between q − hδ and q + hδ over 2h
    J_fd = np.column_stack([task.error(_x(task, q - H * d), _x(task, q + H * d)) / (2 * H) for d in np.eye(n)])
    np.testing.assert_allclose(J, J_fd, atol=1e-6)

    def jac(qq):
        robot.update(qq, np.zeros(n))
        return np.array(task.evaluate()[1])

    drift_fd = (jac(q + H * dq) - jac(q - H * dq)) / (2 * H) @ dq
    np.testing.assert_allclose(drift, drift_fd, atol=1e-6)
    np.testing.assert_allclose(x, _x(task, q), atol=1e-12)


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("task_name", TASKS)
def test_error_rate_is_the_velocity_error_at_zero_error(robot_name, task_name, rng):
    """Along q(t) = q0 + t v and a reference through x(q0) with a constant twist, ė(0) = ẋ_d − J v."""
    make, frame = ROBOTS[robot_name]
    robot = make()
    task = TASKS[task_name](robot, frame)
    q0, v = _state(robot, rng)
    robot.update(q0, v)
    x0, J, _ = (np.array(a) for a in task.evaluate())
    twist = rng.normal(size=task.dim)  # ẋ_d: [ṗ_d;] ω_d

    def reference(t):
        r0 = x0[-3:]
        rot = pin.log3(pin.exp3(t * twist[-3:]) @ pin.exp3(r0))
        return np.concatenate((x0[:3] + t * twist[:3], rot)) if task.dim == 6 else rot

    def error(t):
        return task.error(_x(task, q0 + t * v), reference(t))

    np.testing.assert_allclose(error(0.0), 0.0, atol=1e-12)
    de_fd = (error(H) - error(-H)) / (2 * H)
    np.testing.assert_allclose(de_fd, twist - J @ v, atol=1e-6)


def test_orientation_error_is_the_world_rotation_onto_the_target(rng):
    robot = paper_arm()
    task = FrameOrientationTask(robot, "tool")
    x = task.value(rng.uniform(-1, 1, 7))
    turn = rng.normal(size=3) * 0.3
    x_d = pin.log3(pin.exp3(turn) @ pin.exp3(x))
    e = task.error(x, x_d)
    np.testing.assert_allclose(e, turn, atol=1e-12)  # R_d = exp(e) R, in world axes
    # x_d − x is not the error for an orientation: the reason the task defines its own
    assert np.linalg.norm((x_d - x) - e) > 1e-3


def test_pose_task_rows_are_the_position_task_then_the_orientation_task(rng):
    robot = paper_arm()
    pose, pos, ori = FramePoseTask(robot, "tool"), FramePositionTask(robot, "tool"), FrameOrientationTask(robot, "tool")
    robot.update(*_state(robot, rng))
    x, J, drift = (np.array(a) for a in pose.evaluate())
    for task, rows in ((pos, slice(0, 3)), (ori, slice(3, 6))):
        xs, Js, ds = task.evaluate()
        np.testing.assert_array_equal(x[rows], xs)
        np.testing.assert_array_equal(J[rows], Js)
        np.testing.assert_array_equal(drift[rows], ds)
    x_d = x + np.r_[0.01, -0.02, 0.03, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(pose.error(x, x_d)[:3], [0.01, -0.02, 0.03], atol=1e-15)
    assert pose.row_kinds == ("position",) * 3 + ("orientation",) * 3


@pytest.mark.parametrize("t", [0.0, 1.3, 2.5, 4.9, 6.0])
def test_slerp_rates_match_finite_differences(t, rng):
    start, end = rng.normal(size=3), rng.normal(size=3)
    traj = SlerpOrientation(start, end, duration=5.0)

    def rot(tt):
        return pin.exp3(traj(tt)[0])

    x, w, dw = traj(t)
    np.testing.assert_allclose(pin.log3(rot(t + H) @ rot(t - H).T) / (2 * H), w, atol=1e-6)
    np.testing.assert_allclose((traj(t + H)[1] - traj(t - H)[1]) / (2 * H), dw, atol=1e-5)
    np.testing.assert_allclose(rotation_error(traj(0.0)[0], pin.log3(pin.exp3(start))), 0.0, atol=1e-12)
    np.testing.assert_allclose(rotation_error(traj(5.0)[0], pin.log3(pin.exp3(end))), 0.0, atol=1e-12)


def test_pose_trajectory_stacks_a_circle_and_a_held_orientation(rng):
    R = pin.exp3(rng.normal(size=3))
    circle = QuinticCircle.through([0.5, 0.2, 0.3], 0.1, duration=4.0)
    traj = pose_trajectory(circle, HeldOrientation(R, duration=4.0))
    assert traj.dim == 6 and traj.duration == 4.0
    for t in (0.0, 1.0, 3.3):
        x, dx, ddx = traj(t)
        for got, want in zip((x[:3], dx[:3], ddx[:3]), circle(t), strict=True):
            np.testing.assert_array_equal(got, want)
        np.testing.assert_allclose(pin.exp3(x[3:]), R, atol=1e-12)
        np.testing.assert_array_equal(dx[3:], 0.0)


def test_bad_orientations_and_parts_are_refused():
    with pytest.raises(InputError, match="not a rotation"):
        HeldOrientation(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InputError, match="rotation matrix"):
        SlerpOrientation("x", np.eye(3))
    with pytest.raises(InputError, match="dimension 3"):
        pose_trajectory(HeldOrientation(np.eye(3)), StackedTrajectory([HeldOrientation(np.eye(3))] * 2))


def test_posture_task_selects_joints_by_name(rng):
    robot = example_robot("panda")
    task = PostureTask(robot, ["panda_joint2", "panda_joint4"])
    q, dq = _state(robot, rng)
    robot.update(q, dq)
    x, J, drift = task.evaluate()
    cols = [robot.joint_names.index("panda_joint2"), robot.joint_names.index("panda_joint4")]
    np.testing.assert_array_equal(x, q[cols])
    np.testing.assert_array_equal(J @ dq, dq[cols])
    np.testing.assert_array_equal(drift, 0.0)
    assert task.row_kinds == ("joint", "joint")
    with pytest.raises(InputError, match="not a joint"):
        PostureTask(robot, ["elbow"])
    with pytest.raises(InputError, match="repeated"):
        PostureTask(robot, ["panda_joint2", "panda_joint2"])


def test_a_non_finite_task_error_is_named_by_the_loop():
    from redres.resolver import make_resolver
    from redres.simulate import simulate

    class BadError(FramePositionTask):
        def error(self, x, x_d):
            return np.full(3, np.nan)

    robot = paper_arm()
    task = BadError(robot, "tool")
    q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])
    circle = QuinticCircle.through(task.value(q0), 0.1, duration=1.0)
    log = simulate(robot, task, circle, make_resolver("ln"), q0, duration=0.01)
    assert log.status == "failed" and "task error e is nan" in log.error


def test_the_loop_hands_resolvers_the_task_error(rng):
    """s.e is task.error(x, x_d) and s.de = ẋ_d − J q̇, for an orientation task in the closed loop."""
    from redres.loop import LoopObserver
    from redres.resolver import make_resolver
    from redres.simulate import simulate

    seen = []

    class Watch(LoopObserver):
        def on_sample(self, k, s):
            seen.append((s.x.copy(), s.x_d.copy(), s.e.copy(), s.de.copy(), s.dx_d - s.J @ s.dq))

    robot = paper_arm()
    task = FrameOrientationTask(robot, "tool")
    q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])
    r0 = task.value(q0)
    traj = SlerpOrientation(r0, pin.log3(pin.exp3(np.array([0.2, -0.1, 0.3])) @ pin.exp3(r0)), duration=1.0)
    log = simulate(robot, task, traj, make_resolver("ln"), q0, duration=0.5, observers=[Watch()])
    assert log.status == "completed"
    for x, x_d, e, de, de_ref in seen[::50]:
        np.testing.assert_array_equal(e, rotation_error(x, x_d))
        # the loop forms J q̇ in a compiled pass; BLAS may sum in another order
        np.testing.assert_allclose(de, de_ref, rtol=1e-12, atol=1e-15)
    assert log.orientation_error_norm.max() < 1e-3  # ln tracks the slerp
