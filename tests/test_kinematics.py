import numpy as np
import pytest

from redres.errors import InputError, UnknownFrameError, UnknownRobotError
from redres.kinematics import Robot
from redres.robots import DHJoint, build_dh_robot, example_robot, load_urdf, paper_arm, paper_dual_arm
from redres.tasks import FramePositionTask, RelativePositionTask
from redres_studies.paper import Q0_CASE_I, Q0_CASE_II_A, Q0_CASE_II_B


def test_table2_case_one_position_within_1mm():
    robot = paper_arm("left")
    p = robot.forward_position(Q0_CASE_I, "tool")
    np.testing.assert_allclose(p, [0.5709, 0.1808, 0.2705], atol=1e-3)


def test_table2_case_two_positions_within_rounding():
    robot = paper_dual_arm()
    q = np.concatenate((Q0_CASE_II_A, Q0_CASE_II_B))
    np.testing.assert_allclose(robot.forward_position(q, "A_tool"), [0.587, 0.257, 0.268], atol=6e-3)
    np.testing.assert_allclose(robot.forward_position(q, "B_tool"), [0.592, -0.243, 0.265], atol=7e-3)
    rel = RelativePositionTask(robot, "A_tool", "B_tool").value(q)
    np.testing.assert_allclose(rel, [0.0, -0.5, 0.0], atol=6e-3)


def test_dh_transform_of_single_joint_matches_textbook():
    # one joint: Rz(θ+off) Tz(d) Tx(a) Rx(α): the origin is at (a cos θ', a sin θ', d)
    robot = build_dh_robot([DHJoint(0.3, 0.2, 0.5, 0.1)])
    p = robot.forward_position(np.array([0.4]), "tool")
    np.testing.assert_allclose(p, [0.2 * np.cos(0.5), 0.2 * np.sin(0.5), 0.3], atol=1e-12)


def _fd_check(robot, task, rng, h=1e-6):
    n = robot.n
    q, dq = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    robot.update(q, dq)
    x, J, drift = (np.array(a) for a in task.evaluate())

    def value(qq):
        return task.value(qq)

    def jac(qq):
        robot.update(qq, np.zeros(n))
        return np.array(task.evaluate()[1])

    J_fd = np.column_stack([(value(q + h * e) - value(q - h * e)) / (2 * h) for e in np.eye(n)])
    np.testing.assert_allclose(J, J_fd, atol=1e-7)
    drift_fd = (jac(q + h * dq) - jac(q - h * dq)) / (2 * h) @ dq
    np.testing.assert_allclose(drift, drift_fd, atol=1e-6)
    # and x is the value at q
    np.testing.assert_allclose(x, value(q), atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_frame_position_jacobian_and_drift_match_finite_differences(seed):
    robot = paper_arm()
    _fd_check(robot, FramePositionTask(robot, "tool"), np.random.default_rng(seed))


@pytest.mark.parametrize("seed", range(3))
def test_relative_position_jacobian_and_drift_match_finite_differences(seed):
    robot = paper_dual_arm()
    _fd_check(robot, RelativePositionTask(robot, "A_tool", "B_tool"), np.random.default_rng(seed))


def test_relative_jacobian_has_the_notes_block_structure(rng):
    robot = paper_dual_arm()
    task = RelativePositionTask(robot, "A_tool", "B_tool")
    q = rng.uniform(-1, 1, 14)
    robot.update(q, np.zeros(14))
    _, J, _ = task.evaluate()
    ida, idb = robot.frame_id("A_tool"), robot.frame_id("B_tool")
    R = robot.frame_rotation(ida)
    d = robot.frame_position(idb) - robot.frame_position(ida)
    Ja, Jb = robot.frame_jacobian(ida), robot.frame_jacobian(idb)
    S = np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
    np.testing.assert_allclose(J[:, :7], R.T @ (-Ja[:3, :7] + S @ Ja[3:, :7]), atol=1e-12)
    np.testing.assert_allclose(J[:, 7:], R.T @ Jb[:3, 7:], atol=1e-12)


@pytest.mark.parametrize("name, frame", [("panda", "panda_hand_tcp"), ("baxter", "left_gripper_base_link")])
def test_urdf_robot_task_matches_finite_differences(name, frame, rng):
    robot = example_robot(name)
    _fd_check(robot, FramePositionTask(robot, frame), rng)


def test_unknown_frame_lists_the_valid_ones():
    robot = paper_arm()
    with pytest.raises(UnknownFrameError, match="'tool'") as info:
        FramePositionTask(robot, "tol")
    assert "tol" in str(info.value)


def test_unknown_example_robot_and_bad_side():
    with pytest.raises(UnknownRobotError, match="panda"):
        example_robot("pandas")
    with pytest.raises(InputError, match="left"):
        paper_arm("middle")


def test_joint_seven_does_not_move_the_tool():
    robot = paper_arm()
    q = Q0_CASE_I.copy()
    p0 = robot.forward_position(q, "tool")
    q[6] += 1.0
    np.testing.assert_allclose(robot.forward_position(q, "tool"), p0, atol=1e-12)


def test_task_value_checks_its_input():
    robot = paper_arm()
    with pytest.raises(InputError, match=r"q must have shape \(7,\), got shape \(6,\)"):
        FramePositionTask(robot, "tool").value(np.zeros(6))


@pytest.mark.parametrize("text", [
    "",  # empty file
    "<robot name='x'><link name='a'/>",  # truncated XML
    "not xml at all {",
    "<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='revolute'>"
    "<parent link='a'/><child link='nowhere'/><axis xyz='0 0 1'/></joint></robot>",
])
def test_malformed_urdf_is_a_redres_error(tmp_path, text):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(InputError, match="bad.urdf"):
        load_urdf(path)


def test_urdf_without_joints_is_refused_not_a_segfault(tmp_path):
    path = tmp_path / "static.urdf"
    path.write_text("<robot name='static'><link name='base'/></robot>")
    with pytest.raises(InputError, match="no joints"):
        load_urdf(path)
    with pytest.raises(InputError, match="URDF path"):
        load_urdf(None)


def test_robot_without_joints_is_refused():
    import pinocchio as pin

    with pytest.raises(InputError, match="no joints"):
        Robot(pin.Model())
    with pytest.raises(InputError, match="pinocchio.Model"):
        Robot("panda")
    with pytest.raises(InputError, match="at least one joint"):
        build_dh_robot([])


@pytest.mark.parametrize("rows", ["abc", [DHJoint(0.1, 0.0, 0.0), (0.1, 0.0, 0.0)],
                                  [DHJoint("0.1", 0.0, 0.0)], [DHJoint(0.1, float("nan"), 0.0)], None])
def test_dh_rows_are_checked(rows):
    with pytest.raises(InputError, match="DH"):
        build_dh_robot(rows)


@pytest.mark.parametrize("frame", [None, 3, ["tool"]])
def test_task_frames_must_be_names(frame):
    with pytest.raises(InputError, match="frame"):
        FramePositionTask(paper_arm(), frame)
    with pytest.raises(InputError, match="Robot"):
        FramePositionTask("robot", "tool")
