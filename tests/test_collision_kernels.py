"""The compiled distance rows (:mod:`redres.numerics.pair_rows`) against the Python form they replace.

:class:`_Reference` is :class:`NearestPairs` as first written (slots read
from numpy arrays, each row's arithmetic on lists of floats, 38f1a26); both
run at the same states and must give the same pairs and distances, and the
same gradients, rates and drifts to round-off: spheres and capsules on links
and in the world, two arms' capsules (witness points sliding on both sides),
parallel capsules (H of rank one), boxes and meshes (GJK), obstacles on paths.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from redres.collision import NearestPairs, Obstacle, add_obstacles, capsule_geometry, link_pairs, self_collision_pairs
from redres.collision.distance import _rows, _views
from redres.collision.geometry import urdf_collision_geometry
from redres.robots import example_robot, paper_arm, paper_dual_arm
from redres_studies.paper import Q0_CASE_I, Q0_CASE_II_A, Q0_CASE_II_B

_CORE_FLOOR, _EMPTY, _RANK_TOL = 1e-9, -1, 1e-10


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _quadratic_pinv(h11, h12, h22, w1, w2):
    tr = h11 + h22
    if tr <= 0.0:
        return 0.0
    det = h11 * h22 - h12 * h12
    if det > _RANK_TOL * tr * tr:
        return (h22 * w1 * w1 - 2.0 * h12 * w1 * w2 + h11 * w2 * w2) / det
    return (h11 * w1 * w1 + 2.0 * h12 * w1 * w2 + h22 * w2 * w2) / (tr * tr)


class _Reference(NearestPairs):
    """The plain form: ``compute``, ``_row`` and ``_sliding`` as first written; records each ``_sliding``."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._joint_int = [tuple(int(j) for j in p) for p in self._joint]
        self._moving = {}  # geometry id → (ṗ, p̈) at this t
        self.sliding = []  # (number of sliding witnesses, H taken as rank one) of each _sliding call

    def compute(self, robot, dq, t=0.0):
        gm, gd = self.geometry, self.data
        for gid, path, rotation in self._paths:
            p, v, a = (np.asarray(x, dtype=float).reshape(3) for x in path(t))
            gm.geometryObjects[gid].placement = pin.SE3(rotation, p)
            self._moving[gid] = (v.tolist(), a.tolist())
        pin.updateGeometryPlacements(self.model, robot.data, gm, gd)
        self.distance.fill(self.activation)
        self.gradient.fill(0.0)
        self.rate.fill(0.0)
        self.drift.fill(0.0)
        J, data, slots = robot.data.J, robot.data, self.pair
        off = []
        for r in range(self.rows):
            k = int(slots[r])
            if k == _EMPTY:
                continue
            pin.computeDistance(gm, gd, k)
            res = gd.distanceResults[k]
            if res.min_distance <= self.activation:
                self._row(r, k, res.min_distance, res, J, data, dq)
                off.append(k)
            else:
                slots[r] = _EMPTY
        for k in off:
            gd.deactivateCollisionPair(k)
        while len(off) < self._npairs:
            k = int(pin.computeDistances(gm, gd))
            res = gd.distanceResults[k]
            d = res.min_distance
            if not d <= self.activation:
                break
            free = np.flatnonzero(slots == _EMPTY)
            r = int(free[0]) if free.size else int(np.argmax(self.distance))
            if not free.size and not d < self.distance[r]:
                break
            self._row(r, k, d, res, J, data, dq)
            gd.deactivateCollisionPair(k)
            off.append(k)
        for k in off:
            gd.activateCollisionPair(k)
        return self

    def _row(self, r, k, d, res, J, data, dq):
        n = res.normal.tolist()
        (r1, r2), (j1, j2) = self._radius[k], self._joint_int[k]
        p1, p2 = res.getNearestPoint1().tolist(), res.getNearestPoint2().tolist()
        c1 = [p1[i] - r1 * n[i] for i in range(3)]
        c2 = [p2[i] + r2 * n[i] for i in range(3)]
        x1, x2 = _cross(c1, n), _cross(c2, n)
        mask = self._pair_mask[k]
        JW = np.array([n + x1, n + x2]) @ J
        g = JW[1] * mask[1] - JW[0] * mask[0]
        V = ((mask * dq) @ J.T).tolist()
        w1, w2 = V[0][3:], V[1][3:]
        wc1, wc2 = _cross(w1, c1), _cross(w2, c2)
        v1 = [V[0][i] + wc1[i] for i in range(3)]
        v2 = [V[1][i] + wc2[i] for i in range(3)]
        drift = moving = 0.0
        for side, (j, x, w, v, sign) in enumerate(((j1, x1, w1, v1, -1.0), (j2, x2, w2, v2, 1.0))):
            if j:
                a = data.oMi[j].act(data.a[j]).vector.tolist()
                drift += sign * (_dot(n, a[:3]) + _dot(x, a[3:]) + _dot(n, _cross(w, v)))
            elif self._moving:
                motion = self._moving.get(int(self._gid[k, side]))
                if motion is not None:
                    v[:] = motion[0]
                    drift += sign * _dot(n, motion[1])
                    moving += sign * _dot(n, motion[0])
        if self._analytic[k]:
            phi = max(d + r1 + r2, _CORE_FLOOR)
            dd = [v2[i] - v1[i] for i in range(3)]
            nd = _dot(n, dd)
            perp = [dd[i] - nd * n[i] for i in range(3)]
            drift += _dot(perp, perp) / phi
            if self._half[k, 0] or self._half[k, 1]:
                drift -= self._sliding(k, n, (c1, c2), (w1, w2), [x / phi for x in perp], phi)
        self.distance[r], self.gradient[r], self.rate[r], self.drift[r], self.pair[r] = d, g, g @ dq + moving, drift, k

    def _sliding(self, k, n, cores, omegas, ndot, phi):
        U, w = [], []
        for side, sign in ((0, -1.0), (1, 1.0)):
            half = self._half[k, side]
            if half == 0.0:
                continue
            placement = self.data.oMg[int(self._gid[k, side])]
            e = placement.rotation[:, 2].tolist()
            o = placement.translation.tolist()
            c = cores[side]
            s = e[0] * (c[0] - o[0]) + e[1] * (c[1] - o[1]) + e[2] * (c[2] - o[2])
            if abs(s) < half * (1.0 - 1e-9) - 1e-12:
                u = [sign * x for x in e]
                U.append(u)
                w.append(_dot(ndot, u) + sign * _dot(n, _cross(omegas[side], e)))
        pu = [[u[i] - _dot(u, n) * n[i] for i in range(3)] for u in U]
        if len(U) == 2:
            h11, h12, h22 = (_dot(pu[a], pu[b]) / phi for a, b in ((0, 0), (0, 1), (1, 1)))
            self.sliding.append((2, not h11 * h22 - h12 * h12 > _RANK_TOL * (h11 + h22) ** 2))
            return _quadratic_pinv(h11, h12, h22, w[0], w[1])
        self.sliding.append((len(U), False))
        if not U:
            return 0.0
        h = _dot(pu[0], pu[0]) / phi
        return w[0] * w[0] / h if h > 0.0 else 0.0


def _pair_of_blocks(robot, geom, pairs, rows, activation=2.0, paths=None):
    return (NearestPairs(robot, geom, pairs, rows, activation, paths),
            _Reference(robot, geom, pairs, rows, activation, paths))


def _assert_same(fast, ref, robot, q, dq, t=0.0):
    """Both at (q, q̇, t): the same pairs and distances, the same rows to round-off."""
    robot.update(q, dq)
    fast.compute(robot, dq, t)
    ref.compute(robot, dq, t)
    np.testing.assert_array_equal(fast.pair, ref.pair)
    np.testing.assert_array_equal(fast.distance, ref.distance)
    for name in ("gradient", "rate", "drift"):
        expected = getattr(ref, name)
        np.testing.assert_allclose(getattr(fast, name), expected, rtol=1e-12,
                                   atol=1e-13 * max(1.0, np.abs(expected).max()), err_msg=name)


def _walk(fast, ref, robot, q0, rng, steps=12, spread=0.3, speed=2.0, times=None):
    """A random walk of states near q0 (the slots keep and change pairs along it)."""
    q = np.array(q0, dtype=float)
    for i in range(steps):
        q = q + rng.uniform(-spread, spread, robot.n) / 4
        _assert_same(fast, ref, robot, q, rng.uniform(-speed, speed, robot.n), 0.0 if times is None else times[i])


def test_spheres_against_link_capsules(rng):
    robot = paper_arm()
    robot.update(Q0_CASE_I, np.zeros(7))
    elbow = robot.data.oMi[4].translation
    balls = [Obstacle(f"ball{i}", "sphere", (0.05 + 0.02 * i,), elbow + rng.uniform(-0.3, 0.3, 3)) for i in range(4)]
    geom = add_obstacles(capsule_geometry(robot), balls)
    fast, ref = _pair_of_blocks(robot, geom, link_pairs(geom, "joint", [b.name for b in balls]), rows=3,
                                activation=0.4)
    _walk(fast, ref, robot, Q0_CASE_I, rng, steps=20)
    assert any(n == 1 for n, _ in ref.sliding)  # a witness inside a link's segment


def test_two_arms_capsules_slide_on_both_sides(rng):
    """Arm A's links against arm B's (every pair a row, states all over), and one arm's links against its own."""
    robot = paper_dual_arm()
    geom = capsule_geometry(robot)
    fast, ref = _pair_of_blocks(robot, geom, link_pairs(geom, "A_", "B_"), rows=8, activation=5.0)
    for _ in range(12):
        _assert_same(fast, ref, robot, rng.uniform(-2.0, 2.0, 14), rng.uniform(-2.0, 2.0, 14))
    assert (2, False) in ref.sliding  # both witnesses inside their segments, H of rank two
    fast, ref = _pair_of_blocks(robot, geom, self_collision_pairs(robot, geom), rows=3, activation=5.0)
    _walk(fast, ref, robot, np.concatenate((Q0_CASE_II_A, Q0_CASE_II_B)), rng, steps=10, spread=0.1)


def test_parallel_capsules_take_the_rank_one_branch(rng):
    """A world capsule beside the forearm's middle, parallel to it or turned by θ about their common normal.

    Parallel, coal puts a witness at a segment's end (one slides); at θ = 1e-5
    both slide and H is of rank one to the tolerance; at θ = 1e-3 of rank two.
    """
    seen = set()
    for theta in (0.0, 1e-5, 1e-3):
        robot = paper_arm()
        geom = capsule_geometry(robot)
        robot.update(Q0_CASE_I, np.zeros(7))
        link = geom.geometryObjects[geom.getGeometryId("joint5_link0")]
        M = robot.data.oMi[link.parentJoint] * link.placement
        normal = M.rotation[:, 0]
        rail = Obstacle("rail", "capsule", (0.03, 0.5 * link.geometry.halfLength), M.translation + 0.2 * normal,
                        pin.exp3(theta * normal) @ M.rotation)
        geom = add_obstacles(geom, [rail])
        fast, ref = _pair_of_blocks(robot, geom, [("joint5_link0", "rail"), ("joint3_link0", "rail")], rows=2)
        for _ in range(3):
            _assert_same(fast, ref, robot, Q0_CASE_I, rng.uniform(-2.0, 2.0, 7))
        seen.update(ref.sliding)
    assert {(1, False), (2, True), (2, False)} <= seen


def test_boxes_and_meshes_keep_the_frozen_witness_drift(rng):
    robot = paper_arm()
    robot.update(Q0_CASE_I, np.zeros(7))
    elbow = robot.data.oMi[4].translation
    crates = [Obstacle("crate", "box", (0.2, 0.1, 0.3), elbow + [0.0, 0.0, -0.4]),
              Obstacle("wall", "box", (0.05, 1.0, 1.0), elbow + [0.4, 0.0, 0.0])]
    geom = add_obstacles(capsule_geometry(robot), crates)
    fast, ref = _pair_of_blocks(robot, geom, link_pairs(geom, "joint", ["crate", "wall"]), rows=3)
    _walk(fast, ref, robot, Q0_CASE_I, rng, steps=8, spread=0.1)
    panda = example_robot("panda")
    geom = add_obstacles(urdf_collision_geometry(panda),
                         [Obstacle("ball", "sphere", (0.05,), [0.5, 0.0, 0.3]),
                          Obstacle("box", "box", (0.1, 0.2, 0.1), [0.3, 0.3, 0.5])])
    links = [g.name for g in geom.geometryObjects if g.parentJoint > 0]
    fast, ref = _pair_of_blocks(panda, geom, [(a, b) for a in links for b in ("ball", "box")], rows=4)
    _walk(fast, ref, panda, pin.neutral(panda.model), rng, steps=6, spread=0.2)


def test_obstacles_on_paths(rng):
    robot = paper_arm()
    robot.update(Q0_CASE_I, np.zeros(7))
    start = robot.data.oMi[4].translation + np.array([0.05, -0.02, -0.25])

    def path(offset):
        def p(t):
            return (start + offset + 0.05 * np.array([np.sin(2 * t), np.cos(2 * t), t]),
                    0.1 * np.array([np.cos(2 * t), -np.sin(2 * t), 0.5]),
                    0.2 * np.array([-np.sin(2 * t), -np.cos(2 * t), 0.0]))
        return p

    obstacles = [Obstacle("ball", "sphere", (0.08,), start), Obstacle("bar", "capsule", (0.04, 0.3), start),
                 Obstacle("still", "sphere", (0.05,), start + [0.0, 0.2, 0.0])]
    geom = add_obstacles(capsule_geometry(robot), obstacles)
    paths = {"ball": path(np.zeros(3)), "bar": path(np.array([0.1, 0.1, 0.1]))}
    pairs = link_pairs(geom, "joint", ["ball", "bar", "still"])
    for candidates in (pairs, [(b, a) for a, b in pairs]):  # the obstacles as objects 2, then as objects 1
        fast, ref = _pair_of_blocks(robot, geom, candidates, rows=4, paths=paths)
        _walk(fast, ref, robot, Q0_CASE_I, rng, steps=10, spread=0.1, times=rng.uniform(0.0, 3.0, 10))
    assert fast._joint[0, 0] == 0 and fast._joint[0, 1] > 0


def test_views_follow_updates_and_new_data_and_a_copy_stands_in_otherwise(rng):
    robot = paper_arm()
    geom = add_obstacles(capsule_geometry(robot), [Obstacle("ball", "sphere", (0.05,), [0.5, 0.3, 0.4])])
    fast, ref = _pair_of_blocks(robot, geom, link_pairs(geom, "joint", ["ball"]), rows=2)
    views = fast._views
    assert views.live
    for _ in range(2):
        q, dq = rng.uniform(-2.0, 2.0, 7), rng.uniform(-2.0, 2.0, 7)
        _assert_same(fast, ref, robot, q, dq)
        for j in range(robot.model.njoints):
            np.testing.assert_array_equal(views.placements[j], robot.data.oMi[j].homogeneous[:3].ravel(order="F"))
            np.testing.assert_array_equal(views.drifts[j], robot.data.a[j].vector)
        for g in range(len(geom.geometryObjects)):
            np.testing.assert_array_equal(views.frames[g], fast.data.oMg[g].homogeneous[:3].ravel(order="F"))
    robot.data = robot.model.createData()  # e.g. a copy of the robot: the old views are stale
    _assert_same(fast, ref, robot, q + 0.1, dq)
    assert fast._views.data is robot.data
    parts = [(np.arange(9.0).reshape(3, 3), np.arange(3.0)), (np.ones((3, 3)), np.zeros(3))]  # not end to end
    rows, live = _rows(parts)
    assert not live
    np.testing.assert_array_equal(rows, [np.r_[np.arange(9.0).reshape(3, 3).ravel(order="F"), np.arange(3.0)],
                                         np.r_[np.ones(9), np.zeros(3)]])
    assert _views(robot.data, fast.data).live
