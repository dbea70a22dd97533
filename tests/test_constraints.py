import numpy as np
import pytest

from redres.collision import Obstacle, add_obstacles, capsule_geometry, link_pairs
from redres.constraints import (
    ConstraintSet,
    DistanceConstraint,
    FunctionConstraint,
    JointPositionLimits,
    JointVelocityLimits,
    KeepOutSphere,
    PositionConstraint,
    SphereConstraint,
)
from redres.errors import InfeasibleStartError, InputError, NonFiniteError, ShapeError, ThresholdError
from redres.robots import paper_arm
from redres_studies.paper import DQ_MAX, DQ_MIN, Q0_CASE_I, Q_MAX, Q_MIN

H = 1e-6


def _terms(block, robot, q, dq, t):
    robot.update(q, dq)
    out = block.evaluate(robot, q, dq, t)
    return tuple(np.array(a, dtype=float) for a in (out.c, out.A, out.kc, out.tau, out.dtau))


def _blocks(robot):
    centre = robot.forward_position(Q0_CASE_I, "tool") + np.array([0.01, -0.02, 0.0])
    return [
        JointPositionLimits(Q_MIN, Q_MAX, gain=2.0),
        JointVelocityLimits(DQ_MIN[[1, 3]], DQ_MAX[[1, 3]], joints=[1, 3]),
        SphereConstraint("tool", centre, 0.2, gain=1.5),
        PositionConstraint(lambda q: np.array([np.sin(q[0]) * q[3], q[1] ** 2]), [-5, -1], [5, 4],
                           size=2, gain=0.7),
        FunctionConstraint(lambda q, dq: np.array([q[2] * dq[2] + dq[4] ** 2]), lower=-10, size=1,
                           tau=lambda t: np.array([np.sin(3 * t)])),
        KeepOutSphere("tool", centre + np.array([0.1, 0.05, -0.1]), 0.05, gain=1.3),
        DistanceConstraint(_geometry(robot, centre), link_pairs(_geometry(robot, centre), "joint", ["ball"]),
                           0.01, rows=2, gain=0.8),
    ]


def _geometry(robot, centre):
    return add_obstacles(capsule_geometry(robot), [Obstacle("ball", "sphere", (0.05,), centre - [0.1, 0.2, 0.3])])


N_BLOCKS = 7


@pytest.mark.parametrize("index", range(N_BLOCKS))
def test_gradients_and_rates_match_finite_differences(index, rng):
    robot = paper_arm()
    block = _blocks(robot)[index]
    block.bind(robot)
    q = Q0_CASE_I + rng.uniform(-0.05, 0.05, 7)
    dq = rng.uniform(-0.5, 0.5, 7)
    t = 0.3
    c, A, kc, tau, dtau = _terms(block, robot, q, dq, t)
    n = q.size
    # A = ∂c/∂q̇
    A_fd = np.column_stack([(_terms(block, robot, q, dq + H * e, t)[0] - _terms(block, robot, q, dq - H * e, t)[0])
                            / (2 * H) for e in np.eye(n)])
    np.testing.assert_allclose(A, A_fd, atol=1e-6)
    # k_c = (∂c/∂q) q̇ along the motion, and the full ∂c/∂q
    kc_fd = (_terms(block, robot, q + H * dq, dq, t)[0] - _terms(block, robot, q - H * dq, dq, t)[0]) / (2 * H)
    np.testing.assert_allclose(kc, kc_fd, atol=1e-5)
    np.testing.assert_allclose(block.dc_dq(robot, q, dq, t) @ dq, kc, atol=1e-5)
    # τ̇ along the motion (τ may depend on q and t)
    tau_fd = (_terms(block, robot, q + H * dq, dq, t + H)[3] - _terms(block, robot, q - H * dq, dq, t - H)[3]) / (2 * H)
    np.testing.assert_allclose(dtau, tau_fd, atol=1e-5)


@pytest.mark.parametrize("index", range(N_BLOCKS))
def test_virtual_rate_is_affine_in_acceleration(index, rng):
    """v̇ = A q̈ + k_c + k_t (37): check against a short exact double-integrator step."""
    robot = paper_arm()
    block = _blocks(robot)[index]
    block.bind(robot)
    q = Q0_CASE_I + rng.uniform(-0.05, 0.05, 7)
    dq, ddq = rng.uniform(-0.5, 0.5, 7), rng.uniform(-2, 2, 7)
    t, h = 0.2, 1e-5

    def v(s):
        qs, dqs = q + s * dq + 0.5 * s * s * ddq, dq + s * ddq
        c, _, _, tau, _ = _terms(block, robot, qs, dqs, t + s)
        return c + tau

    c, A, kc, tau, dtau = _terms(block, robot, q, dq, t)
    np.testing.assert_allclose((v(h) - v(-h)) / (2 * h), A @ ddq + kc + dtau, atol=1e-4)


def test_a_box_over_all_joints_is_one_block_with_two_thresholds():
    robot = paper_arm()
    box = JointPositionLimits(Q_MIN, Q_MAX, gain=1.0)
    cs = ConstraintSet([box]).bind(robot)
    assert len(cs.blocks) == 1 and cs.size == 7
    np.testing.assert_array_equal(cs.lower, Q_MIN)
    np.testing.assert_array_equal(cs.upper, Q_MAX)
    cs.evaluate(Q0_CASE_I, np.full(7, 0.1), 0.0)
    np.testing.assert_allclose(cs.v, 0.1 + Q0_CASE_I)  # v = q̇ + k q (Proposition 1)
    np.testing.assert_array_equal(cs.A, np.eye(7))
    assert cs.row_names[3] == "position[joint4]"


def test_position_margin_is_in_joint_units():
    robot = paper_arm()
    box = JointPositionLimits(Q_MIN, Q_MAX, gain=3.0)
    box.bind(robot)
    q = Q0_CASE_I
    np.testing.assert_allclose(box.margin(robot, q, np.zeros(7), 0.0), np.minimum(q - Q_MIN, Q_MAX - q))


def test_sphere_margin_and_its_set_aside_zone_at_the_centre():
    robot = paper_arm()
    centre = robot.forward_position(Q0_CASE_I, "tool")
    sphere = SphereConstraint("tool", centre, 0.05)
    sphere.bind(robot)
    c, A, kc, tau, dtau = _terms(sphere, robot, Q0_CASE_I, np.full(7, 0.1), 0.0)
    np.testing.assert_array_equal(A, 0.0)  # direction undefined at the centre: not steerable
    assert c[0] == kc[0] == 0.0
    assert sphere.margin(robot, Q0_CASE_I, np.zeros(7), 0.0)[0] == pytest.approx(0.05)
    np.testing.assert_allclose(tau, [0.05])
    with pytest.raises(InputError, match="center_tolerance"):
        SphereConstraint("tool", centre, 0.05, center_tolerance=0.06)


def test_lower_above_upper_names_the_row():
    with pytest.raises(ThresholdError, match=r"lower threshold 2.0 is above upper threshold 1.0 \(row 1\)"):
        JointVelocityLimits([0, 2.0], [1, 1.0], joints=[0, 1])


def test_nan_threshold_is_refused():
    with pytest.raises(NonFiniteError, match="index 2"):
        JointPositionLimits([0, 0, np.nan], [1, 1, 1], joints=[0, 1, 2])


def test_wrong_number_of_limits_for_the_robot():
    cs = ConstraintSet([JointPositionLimits([-1] * 6, [1] * 6)])
    with pytest.raises(ShapeError, match="6 limits given for a robot with 7 joints"):
        cs.bind(paper_arm())


def test_unknown_joint_name():
    cs = ConstraintSet([JointVelocityLimits(-1, 1, joints=["joint9"])])
    with pytest.raises(InputError, match="unknown joint 'joint9'"):
        cs.bind(paper_arm())


def test_start_outside_a_limit_names_the_joint():
    robot = paper_arm()
    q_max = Q_MAX.copy()
    q_max[3] = 1.0  # q4 starts at 1.94
    cs = ConstraintSet([JointPositionLimits(Q_MIN, q_max)]).bind(robot)
    with pytest.raises(InfeasibleStartError, match=r"position\[joint4\] by 0.94"):
        cs.check_start(Q0_CASE_I, np.zeros(7), 0.0)


def test_start_with_a_velocity_that_breaks_proposition_one():
    robot = paper_arm()
    cs = ConstraintSet([JointPositionLimits(Q_MIN, Q_MAX)]).bind(robot)
    dq = np.zeros(7)
    dq[3] = 2.0  # q4 + q̇4 = 3.94 > 2.61
    with pytest.raises(InfeasibleStartError, match=r"virtual variable of position\[joint4\]"):
        cs.check_start(Q0_CASE_I, dq, 0.0)


def test_duplicate_names_and_wrong_objects_are_refused():
    with pytest.raises(InputError, match="unique"):
        ConstraintSet([JointVelocityLimits(-1, 1), JointVelocityLimits(-2, 2)])
    with pytest.raises(InputError, match="Constraint objects"):
        ConstraintSet([object()])


def test_user_callable_errors_are_reported_as_ours():
    robot = paper_arm()
    bad = FunctionConstraint(lambda q, dq: np.ones(3), size=2, lower=0)
    bad.bind(robot)
    with pytest.raises(ShapeError, match=r"must return shape \(2,\)"):
        bad.evaluate(robot, Q0_CASE_I, np.zeros(7), 0.0)


def test_joint_boxes_intersect_every_block_per_joint():
    robot = paper_arm()
    cs = ConstraintSet([
        JointPositionLimits(Q_MIN, Q_MAX, gain=3.0),
        JointPositionLimits([-1.0], [2.0], joints=[3], name="tighter"),
        JointVelocityLimits(DQ_MIN, DQ_MAX),
    ]).bind(robot)
    boxes = cs.joint_boxes()
    assert boxes.q_lower[3] == -1.0 and boxes.q_upper[3] == 2.0  # raw bounds, not k·q
    np.testing.assert_array_equal(boxes.q_lower[:3], Q_MIN[:3])
    np.testing.assert_array_equal(boxes.dq_upper, DQ_MAX)
    assert boxes.has_position.all() and boxes.has_velocity.all()
    empty = ConstraintSet([JointPositionLimits(Q_MIN, Q_MAX),
                           JointPositionLimits([2.8], [2.9], joints=[3], name="apart")]).bind(robot)
    with pytest.raises(ThresholdError, match="joint4"):
        empty.joint_boxes()


def test_finite_difference_helper_against_closed_forms(rng):
    from redres.constraints import central_difference, central_jacobian

    A = rng.normal(size=(3, 4))

    def f(x):
        return np.sin(A @ x) + x[0] * x[1]

    def jac(x):
        J = np.cos(A @ x)[:, None] * A
        J[:, 0] += x[1]
        J[:, 1] += x[0]
        return J

    x, d = rng.normal(size=4), rng.normal(size=4)
    np.testing.assert_allclose(central_jacobian(f, x, 3), jac(x), atol=1e-9)
    np.testing.assert_allclose(central_difference(f, x, d), jac(x) @ d, atol=1e-9)
    assert central_difference(np.exp, 0.3, 1.0) == pytest.approx(np.exp(0.3), rel=1e-9)
    # a matrix-valued function along a direction (k_c of PositionConstraint)
    np.testing.assert_allclose(central_difference(lambda y: np.outer(y, y), x, d),
                               np.outer(d, x) + np.outer(x, d), atol=1e-8)


def test_user_gradient_and_finite_differences_agree(rng):
    robot = paper_arm()
    f = lambda q: np.array([np.sin(q[0]) * q[3], q[1] ** 2])  # noqa: E731
    grad = lambda q: np.array([[np.cos(q[0]) * q[3], 0, 0, np.sin(q[0]), 0, 0, 0],  # noqa: E731
                               [0, 2 * q[1], 0, 0, 0, 0, 0]])
    exact = PositionConstraint(f, -5, 5, size=2, gradient=grad, name="exact")
    fd = PositionConstraint(f, -5, 5, size=2, name="fd")
    q, dq = Q0_CASE_I + rng.uniform(-0.1, 0.1, 7), rng.uniform(-0.5, 0.5, 7)
    # k_c without a gradient is a difference of differences: round-off ~ ε/h² ≈ 1e-4 relative
    for name, a, b in zip(("c", "A", "kc", "tau", "dtau"), _terms(exact, robot, q, dq, 0.0),
                          _terms(fd, robot, q, dq, 0.0), strict=True):
        np.testing.assert_allclose(a, b, atol=5e-5 if name == "kc" else 1e-7, err_msg=name)


def test_user_callables_that_fail_are_named():
    robot = paper_arm()
    broken = PositionConstraint(lambda q: q[:2], -5, 5, size=2, gradient=lambda q: 1 / 0, name="mine")
    with pytest.raises(InputError, match="mine: gradient\\(q\\) raised ZeroDivisionError"):
        _terms(broken, robot, Q0_CASE_I, np.zeros(7), 0.0)
    wrong = FunctionConstraint(lambda q, dq: dq[:1], -1, 1, size=1, dc_ddq=lambda q, dq: np.zeros((2, 7)))
    with pytest.raises(ShapeError, match=r"must return shape \(1, 7\)"):
        _terms(wrong, robot, Q0_CASE_I, np.zeros(7), 0.0)
