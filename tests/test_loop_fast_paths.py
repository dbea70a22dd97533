"""The closed loop's fast paths outside the resolver against the straightforward forms they replace.

- :class:`RelativePositionTask` (world Jacobians, Pinocchio's action matrix,
  float 3-vectors) against ``R_Aᵀ (J_pB − J_pA + S(d) J_ωA)`` and the drift
  written with numpy cross products;
- the sphere (scalar arithmetic, written into the set's buffers) against (50)
  evaluated with numpy arrays;
- :meth:`Robot.frame_acceleration` (read once per update) against Pinocchio;
- :class:`QuinticCircle` (one compiled pass) against the matrix product over its axes;
- :class:`FramePositionTask` (a live view, the Jacobian from the joints' world
  Jacobians) against Pinocchio's frame Jacobian and classical acceleration;
- :meth:`ConstraintSet.margins` (the joint boxes in one compiled pass) against
  each block's own ``margin``;
- :func:`run_loop`'s per-run buffer, filled by one compiled pass (numpy for
  terms of another dtype or layout): read-only views whose values are the
  task's and trajectory's of the sample;
- the double integrator's compiled step against numpy's rounding.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from redres.constraints import (
    Constraint,
    ConstraintSet,
    JointPositionLimits,
    JointVelocityLimits,
    KeepOutSphere,
    SphereConstraint,
)
from redres.constraints.base import ConstraintTerms
from redres.kinematics import Robot
from redres.loop import LoopObserver, run_loop
from redres.numerics.frame_maps import frame_views
from redres.numerics.kernels import double_integrator_step
from redres.resolver import Command, RedundancyResolver
from redres.robots import paper_arm, paper_dual_arm
from redres.tasks import FramePositionTask, RelativePositionTask, Task
from redres.trajectories import QuinticCircle, quintic
from redres_studies import paper

LWA = pin.LOCAL_WORLD_ALIGNED


def _relative_reference(robot, ia, ib):
    """x, J, J̇q̇ of B relative to A in A's frame, as the class docstring writes them."""
    R = robot.frame_rotation(ia)
    d = robot.frame_position(ib) - robot.frame_position(ia)
    Ja, Jb = robot.frame_jacobian(ia), robot.frame_jacobian(ib)
    S = np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])
    va, vb = robot.frame_velocity(ia), robot.frame_velocity(ib)
    aa, ab = robot.frame_drift(ia), robot.frame_drift(ib)
    w, alpha, ddot = va.angular, aa.angular, vb.linear - va.linear
    drift = R.T @ (ab.linear - aa.linear - np.cross(alpha, d) - 2.0 * np.cross(w, ddot)
                   + np.cross(w, np.cross(w, d)))
    return R.T @ d, R.T @ (Jb[:3] - Ja[:3] + S @ Ja[3:]), drift


def _dual_arm_with_a_mid_frame() -> Robot:
    """The dual arm plus a frame "A_mid" on A's fourth joint (off its axis)."""
    model = paper_dual_arm().model
    placement = pin.SE3(pin.utils.rotate("x", 0.4), np.array([0.05, 0.02, 0.1]))
    model.addFrame(pin.Frame("A_mid", model.getJointId("A_joint4"), 0, placement, pin.FrameType.OP_FRAME))
    return Robot(model)


@pytest.mark.parametrize("frames", [("A_tool", "B_tool"), ("B_tool", "A_tool"), ("A_mid", "A_tool")])
def test_relative_task_equals_the_straightforward_form(frames):
    """Two arms, either way round, and two frames of one chain (shared joints cancel in ΔJ)."""
    robot = _dual_arm_with_a_mid_frame()
    task = RelativePositionTask(robot, *frames)
    rng = np.random.default_rng(4)
    for _ in range(50):
        q, dq = rng.uniform(-2.0, 2.0, 14), rng.uniform(-2.0, 2.0, 14)
        robot.update(q, dq)
        got = task.evaluate()
        for value, expected in zip(got, _relative_reference(robot, task.id_a, task.id_b), strict=True):
            np.testing.assert_allclose(value, expected, rtol=0, atol=1e-12 * max(1.0, np.abs(expected).max()))
    if frames[0] == "A_mid":  # one chain: arm B's joints do not enter, A's first four move both rigidly
        J = got[1]
        assert np.abs(J[:, 7:]).max() == 0.0 and np.abs(J[:, :4]).max() < 1e-12 and np.abs(J[:, 4:7]).max() > 0.1


def test_relative_task_value_is_the_numpy_form():
    """x from the kernel is R_Aᵀ d formed in numpy, to round-off."""
    robot = paper_dual_arm()
    task = RelativePositionTask(robot, "A_tool", "B_tool")
    rng = np.random.default_rng(5)
    for _ in range(20):
        robot.update(rng.uniform(-2.0, 2.0, 14), np.zeros(14))
        R = robot.frame_rotation(task.id_a)
        d = robot.frame_position(task.id_b) - robot.frame_position(task.id_a)
        np.testing.assert_allclose(task.evaluate()[0], R.T @ d, rtol=0, atol=1e-15 * max(1.0, np.abs(d).max()))


def test_frame_views_follow_every_update_and_the_task_rebinds_to_new_data():
    robot = paper_dual_arm()
    fid = robot.frame_id("B_tool")
    views = frame_views(robot, fid)
    assert views.support.tolist() == [0.0] * 7 + [1.0] * 7  # arm B's joints move B's tool
    task = RelativePositionTask(robot, "A_tool", "B_tool")
    rng = np.random.default_rng(9)
    for _ in range(3):
        q, dq = rng.uniform(-2.0, 2.0, 14), rng.uniform(-2.0, 2.0, 14)
        robot.update(q, dq)
        np.testing.assert_array_equal(views.position, robot.frame_position(fid))
        np.testing.assert_array_equal(views.rotation, robot.frame_rotation(fid))
        np.testing.assert_array_equal(views.jacobians, robot.data.J)
    task.evaluate()
    sphere = SphereConstraint("A_tool", robot.frame_position(robot.frame_id("A_tool")) + 0.01, 0.5)
    sphere.bind(robot)
    robot.data = robot.model.createData()  # e.g. a copy of the robot: views of the old data are stale
    robot.update(q + 0.1, dq)
    for value, expected in zip(task.evaluate(), _relative_reference(robot, task.id_a, task.id_b), strict=True):
        np.testing.assert_allclose(value, expected, rtol=0, atol=1e-12 * max(1.0, np.abs(expected).max()))
    terms = sphere.evaluate(robot, q + 0.1, dq, 0.0)
    for name, expected in zip(("c", "A", "kc", "tau", "dtau"), _sphere_reference(sphere, robot, dq), strict=True):
        np.testing.assert_allclose(getattr(terms, name), expected, rtol=1e-12, atol=1e-12, err_msg=name)


def _sphere_reference(block, robot, dq):
    """(50) with numpy arrays, as first written: ṗ = J_p q̇."""
    delta = robot.frame_position(block.frame_id) - block.center
    dist = np.sqrt(delta @ delta)
    tau = np.array([block.gain * block._sign * (block.radius - dist)])
    if dist < block.center_tolerance:
        return np.zeros(1), np.zeros((1, robot.n)), np.zeros(1), tau, np.zeros(1)
    u = delta / dist
    Jp = robot.frame_jacobian(block.frame_id)[:3]
    A, pdot = -(u @ Jp), Jp @ dq
    c = -(u @ pdot)
    kc = -(pdot @ pdot - (u @ pdot) ** 2) / dist - u @ robot.frame_drift(block.frame_id).linear
    if block._sign < 0:
        A, c, kc = -A, -c, -kc
    return np.array([c]), A[None, :], np.array([kc]), tau, np.array([block.gain * c])


@pytest.mark.parametrize("kind", ["keep-in", "keep-out", "at-centre"])
def test_sphere_terms_equal_the_straightforward_form(kind):
    robot = paper_dual_arm()
    rng = np.random.default_rng(6)
    q0 = rng.uniform(-1.0, 1.0, 14)
    robot.update(q0, np.zeros(14))
    p0 = robot.frame_position(robot.frame_id("A_tool")).copy()
    block = {"keep-in": SphereConstraint("A_tool", p0 + 0.01, 0.05, gain=2.0),
             "keep-out": KeepOutSphere("A_tool", p0 + 0.3, 0.05, gain=0.5),
             "at-centre": SphereConstraint("A_tool", p0, 0.05)}[kind]
    cs = ConstraintSet([block]).bind(robot)
    for _ in range(30):
        q = q0 if kind == "at-centre" else q0 + rng.uniform(-0.05, 0.05, 14)
        dq = rng.uniform(-1.0, 1.0, 14)
        robot.update(q, dq)
        expected = _sphere_reference(block, robot, dq)
        terms = block.evaluate(robot, q, dq, 0.0)
        cs.evaluate(q, dq, 0.0)
        for name, value in zip(("c", "A", "kc", "tau", "dtau"), expected, strict=True):
            np.testing.assert_allclose(getattr(terms, name), value, rtol=1e-12, atol=1e-12, err_msg=name)
            np.testing.assert_array_equal(getattr(cs, name), getattr(terms, name), err_msg=name)
        # what Pink reads (f = τ/k and ∇f = A) keeps its rounding bit for bit
        np.testing.assert_array_equal(terms.tau, expected[3])
        np.testing.assert_array_equal(terms.A, expected[1])


def test_a_block_without_evaluate_into_is_copied_from_evaluate():
    """The base class's evaluate_into: what a third-party block gets."""

    class Constant(Constraint):
        size, name = 2, "constant"
        lower, upper = np.full(2, -1.0), np.full(2, 1.0)

        def evaluate(self, robot, q, dq, t):
            return ConstraintTerms(np.array([1.0, 2.0]), np.ones((2, robot.n)), np.array([3.0, 4.0]),
                                   np.array([5.0, 6.0]), np.array([7.0, 8.0]))

        def margin(self, robot, q, dq, t):
            return np.ones(2)

    robot = paper_arm()
    block = Constant()
    block.bind(robot)
    c, A, kc, tau, dtau = np.zeros(2), np.zeros((2, 7)), np.zeros(2), np.zeros(2), np.zeros(2)
    block.evaluate_into(robot, np.zeros(7), np.zeros(7), 0.0, c, A, kc, tau, dtau)
    assert c.tolist() == [1.0, 2.0] and kc.tolist() == [3.0, 4.0] and dtau.tolist() == [7.0, 8.0]
    assert A.tolist() == np.ones((2, 7)).tolist() and tau.tolist() == [5.0, 6.0]


def test_frame_acceleration_is_pinocchios_and_is_refreshed_by_update():
    robot = paper_arm()
    fid = robot.frame_id("tool")
    rng = np.random.default_rng(7)
    for _ in range(3):
        dq = rng.uniform(-1.0, 1.0, 7)
        robot.update(rng.uniform(-1.0, 1.0, 7), dq)
        a = robot.frame_acceleration(fid)
        np.testing.assert_array_equal(a, pin.getFrameClassicalAcceleration(robot.model, robot.data, fid, LWA).vector)
        assert robot.frame_acceleration(fid) is a  # read once per update
        assert robot.dq is dq


@pytest.mark.parametrize("axes", [((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)), "random"])
def test_quintic_circle_equals_the_matrix_product_over_its_axes(axes):
    rng = np.random.default_rng(8)
    if axes == "random":
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        w = np.cross(u, rng.normal(size=3))
        axes = (u, w / np.linalg.norm(w))
    circle = QuinticCircle([0.4, -0.1, 0.3], 0.12, duration=4.0, start_angle=0.3, turns=-1.5, axes=axes)
    basis = np.array(axes, dtype=float)
    sweep = 2 * np.pi * -1.5
    for t in np.linspace(-0.5, 5.0, 301):
        s, ds, dds = quintic(t, 4.0)
        theta, dth, ddth = 0.3 + sweep * s, sweep * ds, sweep * dds
        c, sn = np.cos(theta), np.sin(theta)
        coeffs = 0.12 * np.array([[c, sn], [-dth * sn, dth * c],
                                  [-(ddth * sn + dth**2 * c), ddth * c - dth**2 * sn]])
        expected = coeffs @ basis + [[0.4, -0.1, 0.3], [0, 0, 0], [0, 0, 0]]
        got = circle(t)
        for value, row in zip(got, expected, strict=True):
            np.testing.assert_allclose(value, row, rtol=0, atol=1e-14)
            assert value.shape == (3,)


def test_the_written_out_3d_circle_equals_the_general_form_bit_for_bit():
    """dim 3 writes the sums out; a 4-D circle with a zero fourth coordinate takes the general form."""
    rng = np.random.default_rng(10)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    w = np.cross(u, rng.normal(size=3))
    w /= np.linalg.norm(w)
    centre = [0.4, -0.1, 0.3]
    three = QuinticCircle(centre, 0.12, duration=4.0, start_angle=0.3, turns=-1.5, axes=(u, w))
    four = QuinticCircle(centre + [0.0], 0.12, duration=4.0, start_angle=0.3, turns=-1.5,
                         axes=(np.append(u, 0.0), np.append(w, 0.0)))
    for t in np.linspace(-0.5, 5.0, 201):
        for value, general in zip(three(t), four(t), strict=True):
            np.testing.assert_array_equal(value, general[:3])


class _Recorder(LoopObserver):
    def __init__(self, task, trajectory):
        self.task, self.trajectory, self.seen = task, trajectory, []

    def on_sample(self, k, s):
        x, J, drift = self.task.evaluate()
        x_d, dx_d, ddx_d = self.trajectory(s.t)
        for value, expected in ((s.x, x), (s.J, J), (s.Jdot_dq, drift), (s.x_d, x_d), (s.dx_d, dx_d),
                                (s.ddx_d, ddx_d), (s.e, x_d - x)):
            np.testing.assert_array_equal(value, expected)
            assert not value.flags.writeable
        scale = np.abs(dx_d) + np.abs(J) @ np.abs(s.dq)  # the product summed in its own order
        np.testing.assert_array_less(np.abs(s.de - (dx_d - J @ s.dq)), 1e-15 * scale + 1e-300)
        assert not s.de.flags.writeable
        self.seen.append(s.x)


class _Damped(RedundancyResolver):
    """A damped CLIK step: enough to drive the loop in the tests of its buffers."""

    name, order = "damped", 2

    def reset(self, problem):
        pass

    def step(self, s):
        return Command(-5.0 * s.dq + np.linalg.pinv(s.J) @ (s.ddx_d - s.Jdot_dq + 10.0 * s.e))


def test_the_loop_hands_out_the_samples_terms_as_read_only_views():
    robot = paper_arm()
    task = FramePositionTask(robot, "tool")
    q0 = np.array([0.1, -0.5, 0.2, 1.2, 0.1, 0.6, 0.0])
    trajectory = QuinticCircle.through(task.value(q0), 0.05, duration=0.05)
    recorder = _Recorder(task, trajectory)
    run_loop(robot, task, trajectory, _Damped(), ConstraintSet([]).bind(robot), q0, np.zeros(7), 1e-3, 20,
             observers=(recorder,))
    assert len(recorder.seen) == 21
    assert all(x is recorder.seen[0] for x in recorder.seen)  # one view per run, overwritten each sample


@pytest.mark.parametrize("half_dt2", [0.5e-6, 0.0])
def test_the_compiled_double_integrator_step_rounds_as_numpy(half_dt2):
    """q + dt q̇ + ½dt² q̈ and q̇ + dt q̈ bit for bit (zoh and Euler), the squared norms to round-off."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        q, dq, u, start = (rng.normal(0.0, 10.0 ** rng.integers(-3, 3), 14) for _ in range(4))
        q_next, dq_next = np.full(14, np.nan), np.full(14, np.nan)
        vv, dd = double_integrator_step(q, dq, u, 1e-3, half_dt2, start, q_next, dq_next)
        np.testing.assert_array_equal(q_next, q + 1e-3 * dq + half_dt2 * u)
        np.testing.assert_array_equal(dq_next, dq + 1e-3 * u)
        np.testing.assert_allclose([vv, dd], [dq_next @ dq_next, (q_next - start) @ (q_next - start)], rtol=1e-13)
    nan = np.full(3, np.nan)
    assert all(np.isnan(double_integrator_step(nan, nan, nan, 1e-3, half_dt2, nan, np.empty(3), np.empty(3))))


@pytest.mark.parametrize("frame", ["A_tool", "A_mid", "B_tool"])
def test_the_frame_position_task_is_pinocchios_frame_jacobian_and_acceleration(frame):
    """Two arms (the other arm's columns are zero) and a frame part-way along a chain (a partial support)."""
    robot = _dual_arm_with_a_mid_frame()
    task = FramePositionTask(robot, frame)
    fid = robot.frame_id(frame)
    rng = np.random.default_rng(12)
    for _ in range(20):
        q, dq = rng.uniform(-2.0, 2.0, 14), rng.uniform(-2.0, 2.0, 14)
        robot.update(q, dq)
        x, J, drift = task.evaluate()
        np.testing.assert_array_equal(x, robot.data.oMf[fid].translation)
        expected = pin.getFrameJacobian(robot.model, robot.data, fid, LWA)[:3]
        np.testing.assert_allclose(J, expected, rtol=0, atol=1e-14 * max(1.0, np.abs(expected).max()))
        np.testing.assert_array_equal(drift, pin.getFrameClassicalAcceleration(robot.model, robot.data, fid,
                                                                                LWA).linear)
    moved = J.any(axis=0)
    assert moved.sum() == {"A_tool": 7, "A_mid": 4, "B_tool": 7}[frame]
    robot.data = robot.model.createData()  # a new data: the task reads it, not the old views
    robot.update(q + 0.1, dq)
    np.testing.assert_allclose(task.evaluate()[1], pin.getFrameJacobian(robot.model, robot.data, fid, LWA)[:3],
                               rtol=0, atol=1e-13)


class _OwnMargin(JointVelocityLimits):
    """A velocity box whose margin is its own (halved): the set must ask it, not compute the box's."""

    def margin(self, robot, q, dq, t):
        return 0.5 * super().margin(robot, q, dq, t)


@pytest.mark.parametrize("layout", ["boxes", "interleaved", "subsets", "own-margin"])
def test_the_sets_margins_equal_each_blocks_own(layout):
    robot = paper_arm()
    blocks = {
        "boxes": [JointPositionLimits(paper.Q_MIN, paper.Q_MAX, gain=2.0), JointVelocityLimits(-1.0, 1.0)],
        "interleaved": [JointPositionLimits(paper.Q_MIN, paper.Q_MAX), SphereConstraint("tool", [0.6, 0.3, 0.4], 0.5),
                        JointVelocityLimits(-1.0, [1.0, 2.0, 1.0, 1.0, 1.0, 0.5, 1.0])],
        "subsets": [JointVelocityLimits(-1.0, 1.0, joints=[4, 1]), JointPositionLimits(
            paper.Q_MIN[[0, 6]], paper.Q_MAX[[0, 6]], joints=[6, 0], gain=3.0)],
        "own-margin": [JointPositionLimits(paper.Q_MIN, paper.Q_MAX), _OwnMargin(-1.0, 1.0)],
    }[layout]
    cs = ConstraintSet(blocks).bind(robot)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = paper.Q0_CASE_I + rng.uniform(-2.0, 2.0, 7)  # some rows violated: negative margins
        dq = rng.uniform(-1.5, 1.5, 7)
        robot.update(q, dq)
        expected = np.concatenate([b.margin(robot, q, dq, 0.3) for b in cs.blocks])
        np.testing.assert_array_equal(cs.margins(q, dq, 0.3), expected)
        out = np.full(cs.size, np.nan)
        assert cs.margins(q, dq, 0.3, out=out) is out
        np.testing.assert_array_equal(out, expected)
    assert (expected < 0).any() and (expected > 0).any()
    q[0] = np.nan  # a NaN state gives a NaN margin (np.minimum's rule), not a number
    margins = cs.margins(q, dq, 0.3)
    np.testing.assert_array_equal(np.isnan(margins), np.isnan(np.concatenate([b.margin(robot, q, dq, 0.3)
                                                                                for b in cs.blocks])))
    assert np.isnan(margins).any()


class _Float32Position(Task):
    """The tool's position task with every term as float32 (and J in Fortran order): the loop's numpy path."""

    dim = 3

    def __init__(self, robot):
        super().__init__(robot)
        self.inner = FramePositionTask(robot, "tool")

    def evaluate(self):
        x, J, drift = self.inner.evaluate()
        return x.astype(np.float32), np.asfortranarray(J.astype(np.float32)), drift.astype(np.float32)


@pytest.mark.parametrize("task_kind", ["float64", "float32"])
def test_the_loops_compiled_packing_equals_numpy_and_other_dtypes_take_numpys_path(task_kind):
    """The buffer the resolver reads: x, J, J̇q̇, x_d, ẋ_d, ẍ_d, e as given; ė = ẋ_d − J q̇ (rounding aside)."""
    class Check(LoopObserver):
        def __init__(self):
            self.samples = 0

        def on_sample(self, k, s):
            x, J, drift = (np.asarray(a, dtype=float) for a in task.evaluate())
            x_d, dx_d, ddx_d = trajectory(s.t)
            for value, expected in ((s.x, x), (s.J, J), (s.Jdot_dq, drift), (s.x_d, x_d), (s.dx_d, dx_d),
                                    (s.ddx_d, ddx_d), (s.e, x_d - x)):
                np.testing.assert_array_equal(value, expected)
            scale = np.abs(dx_d) + np.abs(J) @ np.abs(s.dq)
            np.testing.assert_array_less(np.abs(s.de - (dx_d - J @ s.dq)), 1e-15 * scale + 1e-300)
            self.samples += 1

    robot = paper_arm()
    task = FramePositionTask(robot, "tool") if task_kind == "float64" else _Float32Position(robot)
    q0 = np.array([0.1, -0.5, 0.2, 1.2, 0.1, 0.6, 0.0])
    trajectory = QuinticCircle.through(np.asarray(task.value(q0), dtype=float), 0.05, duration=0.05)
    check = Check()
    run_loop(robot, task, trajectory, _Damped(), ConstraintSet([]).bind(robot), q0, np.zeros(7), 1e-3, 30,
             observers=(check,))
    assert check.samples == 31


@pytest.mark.parametrize("frame", ["A_tool", "B_tool"])
def test_sphere_rows_from_the_joint_jacobians_equal_pinocchios_frame_jacobian(frame):
    """A = −s uᵀ J_p with J_p built from ⁰J equals the row from getFrameJacobian; c, k_c, τ, τ̇ and the margin
    equal (50) written with Pinocchio's frame velocity and drift."""
    robot = paper_dual_arm()
    rng = np.random.default_rng(11)
    center = [0.3, -0.2, 0.6]
    for block in (SphereConstraint(frame, center, 0.4, gain=2.0), KeepOutSphere(frame, center, 0.1)):
        cs = ConstraintSet([block]).bind(robot)
        for _ in range(5):
            q, dq = rng.uniform(-2.0, 2.0, 14), rng.uniform(-1.0, 1.0, 14)
            robot.update(q, dq)
            cs.evaluate(q, dq, 0.0)
            fid = robot.frame_id(frame)
            Jp = pin.getFrameJacobian(robot.model, robot.data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            delta = robot.data.oMf[fid].translation - block.center
            dist = np.linalg.norm(delta)
            u, s = delta / dist, block._sign
            v = Jp @ dq
            a0 = robot.frame_drift(fid).linear
            scale = max(1.0, np.abs(Jp).max())
            np.testing.assert_allclose(cs.A[0], -s * u @ Jp, rtol=0, atol=1e-14 * scale)
            np.testing.assert_allclose(cs.c[0], -s * u @ v, rtol=0, atol=1e-13 * scale)
            np.testing.assert_allclose(cs.kc[0], -s * ((v @ v - (u @ v) ** 2) / dist + u @ a0), rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(cs.tau[0], block.gain * s * (block.radius - dist), rtol=1e-14, atol=1e-15)
            np.testing.assert_allclose(cs.dtau[0], block.gain * cs.c[0], rtol=1e-15, atol=0)
            np.testing.assert_allclose(cs.margins(q, dq, 0.0), [s * (block.radius - dist)], rtol=1e-14, atol=1e-15)
