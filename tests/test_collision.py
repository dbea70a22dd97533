"""Distance constraints through coal: distances, gradients and rates against independent values."""

import coal
import numpy as np
import pinocchio as pin
import pytest

from redres.collision import (
    NearestPairs,
    Obstacle,
    add_obstacles,
    capsule_geometry,
    link_pairs,
    self_collision_pairs,
    urdf_collision_geometry,
)
from redres.constraints import ConstraintSet, DistanceConstraint
from redres.errors import InputError
from redres.robots import example_robot, paper_arm, paper_dual_arm
from redres_studies.paper import Q0_CASE_I, Q0_CASE_II_A, Q0_CASE_II_B

H = 1e-6


def _arm_with(obstacles):
    robot = paper_arm()
    geom = add_obstacles(capsule_geometry(robot), obstacles)
    return robot, geom


def _elbow(robot, q):
    robot.update(q, np.zeros(robot.n))
    return robot.data.oMi[4].translation.copy()


def _rows(block, robot, q, dq):
    robot.update(q, dq)
    t = block.evaluate(robot, q, dq, 0.0)
    return t.tau / block.gain, t.A.copy(), t.c.copy(), t.kc.copy()


def _check_derivatives(block, robot, q, dq, grad_tol=1e-6, rate_tol=1e-5):
    f, A, c, kc = _rows(block, robot, q, dq)
    G = np.column_stack([(_rows(block, robot, q + H * e, dq)[0] - _rows(block, robot, q - H * e, dq)[0]) / (2 * H)
                         for e in np.eye(robot.n)])
    np.testing.assert_allclose(A, G, atol=grad_tol)
    np.testing.assert_allclose(c, A @ dq, atol=1e-12)
    kc_fd = (_rows(block, robot, q + H * dq, dq)[2] - _rows(block, robot, q - H * dq, dq)[2]) / (2 * H)
    np.testing.assert_allclose(kc, kc_fd, atol=rate_tol)
    return f


def _coal_distance(robot, geom, a, b, q):
    """coal's own distance of two objects of ``geom`` at q, placed here from Pinocchio's joint placements."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    out = []
    for name in (a, b):
        obj = geom.geometryObjects[geom.getGeometryId(name)]
        M = data.oMi[obj.parentJoint] * obj.placement
        out.append((obj.geometry, coal.Transform3s(M.rotation, M.translation)))
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    return coal.distance(out[0][0], out[0][1], out[1][0], out[1][1], request, result)


def test_distance_equals_coals_and_the_closed_form_for_a_sphere():
    robot = paper_arm()
    centre = _elbow(robot, Q0_CASE_I) + np.array([0.05, -0.02, -0.2])
    robot, geom = _arm_with([Obstacle("ball", "sphere", (0.08,), centre),
                             Obstacle("crate", "box", (0.2, 0.1, 0.3), centre + np.array([0.3, 0.1, 0.1]))])
    pairs = link_pairs(geom, "joint", ["ball", "crate"])
    near = NearestPairs(robot, geom, pairs, rows=len(pairs), activation=10.0)
    robot.update(Q0_CASE_I, np.zeros(7))
    near.compute(robot, np.zeros(7))
    assert np.all(np.diff(near.distance) >= 0)  # nearest first
    for d, (a, b) in zip(near.distance, near.pair_names(), strict=True):
        assert d == pytest.approx(_coal_distance(robot, geom, a, b, Q0_CASE_I), abs=1e-9)
    # the ball against the forearm capsule in closed form: segment point nearest to the centre
    k = near.pair_names().index(("joint5_link0", "ball"))
    obj = geom.geometryObjects[geom.getGeometryId("joint5_link0")]
    M = robot.data.oMi[obj.parentJoint] * obj.placement
    e, h = M.rotation[:, 2], obj.geometry.halfLength
    s = np.clip(e @ (centre - M.translation), -h, h)
    closed = np.linalg.norm(centre - (M.translation + s * e)) - obj.geometry.radius - 0.08
    assert near.distance[k] == pytest.approx(closed, abs=1e-9)


@pytest.mark.parametrize("gap", [None, 1e-3, 1e-5])
def test_link_to_sphere_gradient_and_drift_match_central_differences(gap, rng):
    """A ball below the elbow: where it is (≈ 0.1 m away), and moved along the normal to ``gap`` [m]."""
    robot = paper_arm()
    centre = _elbow(robot, Q0_CASE_I) + np.array([0.05, -0.02, -0.25])
    if gap is not None:  # move the ball along the normal: its distance to the capsule drops by as much
        robot, geom = _arm_with([Obstacle("ball", "sphere", (0.08,), centre)])
        near = NearestPairs(robot, geom, link_pairs(geom, "joint", ["ball"]), 1, 1.0)
        robot.update(Q0_CASE_I, np.zeros(7))
        near.compute(robot, np.zeros(7))
        normal = near.data.distanceResults[int(near.pair[0])].normal
        centre = centre - (near.distance[0] - gap) * normal
    robot, geom = _arm_with([Obstacle("ball", "sphere", (0.08,), centre)])
    block = DistanceConstraint(geom, link_pairs(geom, "joint", ["ball"]), 0.0, rows=2, activation=1.0)
    block.bind(robot)
    f = _check_derivatives(block, robot, Q0_CASE_I, rng.uniform(-0.5, 0.5, 7))
    if gap is not None:
        assert f[0] == pytest.approx(gap, abs=1e-9)
    for _ in range(2):
        _check_derivatives(block, robot, Q0_CASE_I + rng.uniform(-0.002, 0.002, 7), rng.uniform(-0.5, 0.5, 7))


def test_arm_to_arm_capsules_and_self_pairs_match_central_differences(rng):
    """Capsule ↔ capsule (both witness points sliding inside their segments) and pairs on one chain."""
    robot = paper_dual_arm()
    geom = capsule_geometry(robot)
    pairs = link_pairs(geom, "A_", "B_")
    block = DistanceConstraint(geom, pairs, 0.0, rows=3, activation=5.0, name="arms")
    own = DistanceConstraint(geom, self_collision_pairs(robot, geom), 0.0, rows=2, activation=5.0, name="self")
    q0 = np.concatenate((Q0_CASE_II_A, Q0_CASE_II_B))
    for b in (block, own):
        b.bind(robot)
        for _ in range(2):
            _check_derivatives(b, robot, q0 + rng.uniform(-0.05, 0.05, 14), rng.uniform(-0.5, 0.5, 14))
    assert all(p[0].startswith("A_") and p[1].startswith("B_") for p in block.pair_names())


def test_box_gradient_to_the_gjk_tolerance(rng):
    robot = paper_arm()
    centre = _elbow(robot, Q0_CASE_I) + np.array([0.0, 0.0, -0.4])
    robot, geom = _arm_with([Obstacle("crate", "box", (0.2, 0.2, 0.1), centre)])
    block = DistanceConstraint(geom, link_pairs(geom, "joint", ["crate"]), 0.0, activation=1.0)
    block.bind(robot)
    q = Q0_CASE_I + rng.uniform(-0.01, 0.01, 7)
    f, A, _, _ = _rows(block, robot, q, np.zeros(7))
    G = np.column_stack([(_rows(block, robot, q + 1e-4 * e, np.zeros(7))[0]
                          - _rows(block, robot, q - 1e-4 * e, np.zeros(7))[0]) / 2e-4 for e in np.eye(7)])
    np.testing.assert_allclose(A, G, atol=1e-4)
    assert f[0] > 0


def test_inactive_rows_are_harmless_and_margins_reuse_the_evaluation():
    robot = paper_arm()
    robot, geom = _arm_with([Obstacle("ball", "sphere", (0.05,), [2.0, 2.0, 2.0])])
    block = DistanceConstraint(geom, link_pairs(geom, "joint", ["ball"]), 0.05, rows=2, activation=0.3)
    cs = ConstraintSet([block]).bind(robot)
    dq = np.full(7, 0.3)
    robot.update(Q0_CASE_I, dq)
    cs.evaluate(Q0_CASE_I, dq, 0.0)
    np.testing.assert_array_equal(cs.A, 0.0)
    np.testing.assert_array_equal(cs.c, 0.0)
    np.testing.assert_allclose(cs.tau, 0.25)  # k (activation − d_safe)
    np.testing.assert_allclose(cs.margins(Q0_CASE_I, dq, 0.0), 0.25)
    assert block.pair_names() == [None, None]


def test_bad_input_is_named():
    robot = paper_arm()
    robot, geom = _arm_with([Obstacle("ball", "sphere", (0.05,), [1.0, 0.0, 0.0])])
    with pytest.raises(InputError, match="'nope'"):
        DistanceConstraint(geom, [("joint1_link0", "nope")], 0.02).bind(robot)
    with pytest.raises(InputError, match="1 candidate pair"):
        DistanceConstraint(geom, [("joint1_link0", "ball")], 0.02, rows=2).bind(robot)
    with pytest.raises(InputError, match="twice"):
        DistanceConstraint(geom, [("joint1_link0", "ball"), ("ball", "joint1_link0")], 0.02).bind(robot)
    with pytest.raises(InputError, match="activation"):
        DistanceConstraint(geom, [("joint1_link0", "ball")], 0.1, activation=0.05)
    with pytest.raises(InputError, match="d_safe"):
        DistanceConstraint(geom, [("joint1_link0", "ball")], -0.1)
    with pytest.raises(InputError, match="pairs"):
        DistanceConstraint(geom, "joint1_link0", 0.1)
    with pytest.raises(InputError, match="shape"):
        Obstacle("cone", "cone", (1.0,), [0, 0, 0])
    with pytest.raises(InputError, match="size"):
        Obstacle("b", "box", (1.0,), [0, 0, 0])
    with pytest.raises(InputError, match="prefix|starts with"):
        link_pairs(geom, "Z_", ["ball"])
    with pytest.raises(InputError, match="not loaded from a URDF"):
        urdf_collision_geometry(robot)


def test_urdf_collision_geometry_gives_distances():
    robot = example_robot("panda")
    geom = add_obstacles(urdf_collision_geometry(robot), [Obstacle("ball", "sphere", (0.05,), [0.5, 0.0, 0.3])])
    links = [g.name for g in geom.geometryObjects if g.parentJoint > 0]
    block = DistanceConstraint(geom, [(name, "ball") for name in links], 0.0, activation=2.0)
    block.bind(robot)
    q = pin.neutral(robot.model)
    robot.update(q, np.zeros(robot.n))
    f = block.evaluate(robot, q, np.zeros(robot.n), 0.0).tau / block.gain
    a, b = block.pair_names()[0]
    assert f[0] == pytest.approx(_coal_distance(robot, geom, a, b, q), abs=1e-6)


def test_the_distance_row_cost_is_measured_beside_the_vjwln_step():
    from redres_studies.paper.distance_cost import distance_row_cost

    out = distance_row_cost(pairs=20, repeat=3, rounds=2)
    assert out["distance_row_us"] > 0 and out["vjwln_table4_us"] > 0
    assert out["ratio"] == pytest.approx(out["distance_row_us"] / out["vjwln_table4_us"])


def test_rows_keep_their_pair_while_it_stays_near_and_the_nearest_displaces_the_farthest():
    robot = paper_arm()
    elbow = _elbow(robot, Q0_CASE_I)
    robot, geom = _arm_with([Obstacle("east", "sphere", (0.05,), elbow + [0.25, 0.0, 0.0]),
                             Obstacle("west", "sphere", (0.05,), elbow - [0.25, 0.0, 0.0])])
    pairs = [("joint3_link0", "east"), ("joint3_link0", "west")]

    def order(near, q):
        robot.update(q, np.zeros(7))
        near.compute(robot, np.zeros(7))
        return [p[1] if p else None for p in near.pair_names()], near.distance.copy()

    sticky = NearestPairs(robot, geom, pairs, 2, 1.0)
    first, _ = order(sticky, Q0_CASE_I)
    shifted = None
    for dq1 in (0.4, -0.4):
        q = Q0_CASE_I + np.array([dq1, 0, 0, 0, 0, 0, 0])
        fresh, _ = order(NearestPairs(robot, geom, pairs, 2, 1.0), q)
        if fresh != first:
            shifted = q
            break
    assert shifted is not None  # turning the shoulder swaps which ball is nearer
    kept, d = order(sticky, shifted)
    assert kept == first and d[0] > d[1]  # the rows kept their pairs, now farthest first
    one = NearestPairs(robot, geom, pairs, 1, 1.0)
    assert order(one, Q0_CASE_I)[0] == first[:1]
    assert order(one, shifted)[0] == first[1:]  # one row: the nearer pair displaces the farther


def test_a_moving_ball_enters_the_rate_and_the_drift(rng):
    """The ball moves along p(t); c = ḋ (∂d/∂t included) and v̇ = A q̈ + k_c + τ̇ against the exact motion."""
    robot = paper_arm()
    start = _elbow(robot, Q0_CASE_I) + np.array([0.05, -0.02, -0.25])

    def path(t):
        w = 2.0
        return (start + 0.05 * np.array([np.sin(w * t), np.cos(w * t), t]),
                0.05 * np.array([w * np.cos(w * t), -w * np.sin(w * t), 1.0]),
                0.05 * np.array([-w * w * np.sin(w * t), -w * w * np.cos(w * t), 0.0]))

    robot, geom = _arm_with([Obstacle("ball", "sphere", (0.08,), start)])
    block = DistanceConstraint(geom, link_pairs(geom, "joint", ["ball"]), 0.0, rows=2, activation=1.0, gain=1.5,
                               paths={"ball": path})
    block.bind(robot)
    q, dq, ddq = Q0_CASE_I + rng.uniform(-0.01, 0.01, 7), rng.uniform(-0.5, 0.5, 7), rng.uniform(-2, 2, 7)
    t, h = 0.3, 1e-5

    def terms(s):
        qs, dqs = q + s * dq + 0.5 * s * s * ddq, dq + s * ddq
        robot.update(qs, dqs)
        return block.evaluate(robot, qs, dqs, t + s)

    def f(s):
        return terms(s).tau / block.gain

    def v(s):
        out = terms(s)
        return out.c + out.tau

    now = terms(0.0)
    np.testing.assert_allclose(now.c, (f(h) - f(-h)) / (2 * h), atol=1e-7)  # ḋ with the ball's motion
    np.testing.assert_allclose((v(h) - v(-h)) / (2 * h), now.A @ ddq + now.kc + now.dtau, atol=1e-5)
    with pytest.raises(InputError, match="not an object fixed in the world"):
        DistanceConstraint(geom, link_pairs(geom, "joint", ["ball"]), 0.0, paths={"joint1_link0": path}).bind(robot)


def test_the_distance_block_fills_the_stacked_terms_and_margins_in_place():
    """Proposition 1's terms from the nearest rows (c = ḋ, A = ∇d, k_c = d̈₀, τ = k f, τ̇ = k ḋ), the margins
    reusing the evaluation at the same q and t only, and a slot that empties reverting to an inactive row."""
    robot, geom = _arm_with([Obstacle("ball", "sphere", (0.05,), [0.45, 0.45, 0.75])])  # near links 3 and 5
    block = DistanceConstraint(geom, link_pairs(geom, "joint", ["ball"]), 0.03, rows=2, activation=0.4, gain=3.0)
    cs = ConstraintSet([block]).bind(robot)
    calls = []
    compute = block.nearest.compute
    block.nearest.compute = lambda *a: calls.append(a) or compute(*a)
    rng = np.random.default_rng(4)
    q, dq = Q0_CASE_I.copy(), rng.uniform(-0.5, 0.5, 7)
    robot.update(q, dq)
    cs.evaluate(q, dq, 0.0)
    near = block.nearest
    assert (near.pair >= 0).all()  # both rows hold a pair
    np.testing.assert_array_equal(cs.c, near.rate)
    np.testing.assert_array_equal(cs.A, near.gradient)
    np.testing.assert_array_equal(cs.kc, near.drift)
    np.testing.assert_array_equal(cs.tau, 3.0 * (near.distance - 0.03))
    np.testing.assert_array_equal(cs.dtau, 3.0 * near.rate)
    terms = block.evaluate(robot, q, dq, 0.0)
    for name in ("c", "A", "kc", "tau", "dtau"):
        np.testing.assert_array_equal(getattr(terms, name), getattr(cs, name))
    calls.clear()
    np.testing.assert_array_equal(cs.margins(q, dq, 0.0), near.distance - 0.03)
    assert not calls  # the same q and t: the evaluation's distances
    far = q.copy()
    far[0] += np.pi  # the arm turned away from the ball
    robot.update(far, dq)
    margins = cs.margins(far, dq, 0.0)
    assert len(calls) == 1 and (near.pair == -1).all()
    np.testing.assert_array_equal(margins, 0.4 - 0.03)
    np.testing.assert_array_equal(near.gradient, 0.0)
    np.testing.assert_array_equal(near.rate, 0.0)
    np.testing.assert_array_equal(near.drift, 0.0)
    cs.margins(far, dq, 0.5)
    assert len(calls) == 2  # another t (a ball could move): computed again
