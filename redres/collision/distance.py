"""The nearest candidate pairs of a geometry model: distances from coal, gradients and rates.

:class:`NearestPairs` holds a private copy of a ``pin.GeometryModel`` whose
collision pairs are exactly the candidate pairs. Each evaluation:

1. ``pin.updateGeometryPlacements`` (from the joint placements of
   :meth:`redres.kinematics.Robot.update`). The rows are *slots*: a pair
   in a slot keeps it from one evaluation to the next (one
   ``pin.computeDistance`` each) while it stays within the activation
   distance; then ``pin.computeDistances`` over the other pairs (coal
   computes all of them in one C++ call and returns the nearest) fills a
   free slot with the nearest, or displaces the farthest row when it is
   nearer than that row, and again until nothing nearer is within the
   activation distance. Pairs farther than the activation distance are not
   read in Python at all: that is the broad phase, and it keeps the Python
   cost per row, not per pair. Slots matter for Proposition 1: a row that
   jumped from one pair to another would jump in ḋ (its virtual variable
   with it); a slot changes pair only when the pair leaves the activation
   distance, or when more pairs than rows are near at once (give enough
   rows: as many as pairs can be near together).
2. For each row, with coal's witness points p₁, p₂ and unit normal n (from
   object 1 to object 2, ``d = nᵀ(p₂ − p₁)``, negative when the shapes
   overlap), the gradient

       ∇d = nᵀ (J_c₂ − J_c₁)        (1, n)

   where J_c is the Jacobian of a point fixed on the object's joint at the
   witness point, read from the world-frame joint Jacobians (``data.J``):
   ``nᵀ J_c = nᵀ J_v + (c × n)ᵀ J_ω`` over the joints that move the
   object. (Any point of the line through the witness points along n gives
   the same row.) The rate is ``ḋ = ∇d q̇``.
3. The drift ``d̈ at q̈ = 0`` (the ``k_c`` of Proposition 1), exactly for
   spheres and capsules, seen as a point or a segment (the *core*) swept by
   a radius r: with the core points ``c₁ = p₁ − r₁ n``, ``c₂ = p₂ + r₂ n``,
   their distance φ = d + r₁ + r₂, their velocities ċᵢ and drift
   accelerations aᵢ as points fixed on their bodies, δ̇ = ċ₂ − ċ₁ and
   P = I − nnᵀ,

       d̈₀ = ‖P δ̇‖²/φ + nᵀ(a₂ − a₁) − wᵀ H⁺ w,

   the last term for the witness points that slide along a segment (inside
   it, not at an end): with u₁ = −e₁, u₂ = e₂ (the segments' unit axes),
   ``H = Uᵀ P U / φ`` and ``wᵢ = ṅᵀuᵢ + nᵀu̇ᵢ``, ``ṅ = P δ̇ / φ``,
   ``u̇ᵢ = ωᵢ × uᵢ`` (the optimality condition nᵀuᵢ = 0 followed in time).
   For other shapes (boxes, meshes) only ``nᵀ(a₂ − a₁)`` is kept: the
   witness points and the normal are frozen over the step (an
   approximation; their distance is coal's GJK, to its tolerance).

Within one pair the witness points can jump too (two capsules turning
parallel, a sphere passing a segment's end): the distance stays continuous
and its gradient is then one of the one-sided limits.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..kinematics import Robot
from .geometry import shape_core

__all__ = ["NearestPairs", "object_pair"]

_CORE_FLOOR = 1e-9  # [m] floor of the core distance φ in the 1/φ terms
_EMPTY = -1
_RANK_TOL = 1e-10  # a 2x2 H with det < _RANK_TOL·tr² is taken as rank one (parallel segments)


def object_pair(pair) -> tuple[str, str]:
    """``pair`` as a (name, name) tuple of two geometry object names; InputError otherwise."""
    if isinstance(pair, str) or not isinstance(pair, Sequence) or len(pair) != 2 \
            or not all(isinstance(x, str) for x in pair):
        raise InputError(f"distance: a pair must be two geometry object names, got {pair!r}")
    return pair[0], pair[1]


def _cross(a, b) -> list[float]:
    """A × b of two 3-vectors given as sequences of floats (a list)."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _quadratic_pinv(h11: float, h12: float, h22: float, w1: float, w2: float) -> float:
    """``wᵀ H⁺ w`` for the symmetric positive semi-definite 2×2 H = [[h11, h12], [h12, h22]]."""
    tr = h11 + h22
    if tr <= 0.0:
        return 0.0
    det = h11 * h22 - h12 * h12
    if det > _RANK_TOL * tr * tr:
        return (h22 * w1 * w1 - 2.0 * h12 * w1 * w2 + h11 * w2 * w2) / det
    return (h11 * w1 * w1 + 2.0 * h12 * w1 * w2 + h22 * w2 * w2) / (tr * tr)  # rank one: H⁺ = H / tr²


class NearestPairs:
    """The ``rows`` nearest of the candidate ``pairs`` of ``geometry``, within ``activation``, in slots.

    Parameters
    ----------
    robot : the robot whose model ``geometry`` was built on.
    geometry : a ``pin.GeometryModel`` (robot links and obstacles); copied.
    pairs : candidate pairs of object names (e.g. from
        :func:`~redres.collision.link_pairs`), at least ``rows`` of them.
    rows : how many nearest pairs to report (fixed per run).
    activation : pairs farther than this [m] are not reported.
    paths : obstacle name → its motion, a callable ``t -> (p, ṗ, p̈)`` (3,) each
        [m, m/s, m/s²] (e.g. a redres trajectory): the obstacle's origin moves
        along it (its rotation stays), and ``rate`` and ``drift`` then hold
        the whole ḋ and d̈ (at q̈ = 0), the obstacle's motion included.

    After :meth:`compute`: ``distance`` (rows,) [m], ``gradient`` (rows, n)
    [m/rad], ``rate`` (rows,) [m/s], ``drift`` (rows,) [m/s²] and ``pair``
    (rows,) the candidate index (−1: a free slot; its row is then left at
    ``activation``, zero gradient, rate and drift). On the first call (or
    after :meth:`clear`) the rows are filled nearest first.

    Raises
    ------
    InputError
        For unknown object names, an object on a joint the robot does not
        have, fewer candidate pairs than rows, or a pair of one object with itself.
    """

    def __init__(self, robot: Robot, geometry: pin.GeometryModel, pairs: Sequence[tuple[str, str]],
                 rows: int, activation: float, paths: Mapping[str, Callable] | None = None):
        model = robot.model
        gm = geometry.clone()
        gm.removeAllCollisionPairs()
        names = [g.name for g in gm.geometryObjects]
        pairs = [object_pair(p) for p in pairs]
        if len(pairs) < rows:
            raise InputError(f"distance: {len(pairs)} candidate pair(s) for {rows} row(s); expected at least {rows}")
        for obj in gm.geometryObjects:
            if obj.parentJoint >= model.njoints:
                raise InputError(f"geometry object {obj.name!r} is on joint {obj.parentJoint}, "
                                 f"but the robot has {model.njoints - 1} joints: built for another model?")
        ids: list[tuple[int, int]] = []
        for a, b in pairs:
            for x in (a, b):
                if x not in names:
                    raise InputError(f"distance: unknown geometry object {x!r} (objects: {names})")
            if a == b:
                raise InputError(f"distance: the pair ({a!r}, {b!r}) is one object with itself")
            cp = pin.CollisionPair(gm.getGeometryId(a), gm.getGeometryId(b))
            if gm.existCollisionPair(cp):
                raise InputError(f"distance: the pair ({a!r}, {b!r}) is given twice")
            gm.addCollisionPair(cp)
            cp = gm.collisionPairs[len(ids)]
            ids.append((cp.first, cp.second))  # Pinocchio orders each pair (first < second)
        self.names = [(names[i], names[j]) for i, j in ids]
        self.model, self.geometry, self.data = model, gm, pin.GeometryData(gm)
        self.rows, self.activation, self.n = int(rows), float(activation), robot.n
        self._gid = np.array(ids, dtype=int)
        self._joint = np.array([[gm.geometryObjects[i].parentJoint for i in p] for p in ids], dtype=int)
        cores = [[shape_core(gm.geometryObjects[i]) for i in p] for p in ids]
        self._radius = np.array([[c[0] for c in p] for p in cores])
        self._half = np.array([[c[1] for c in p] for p in cores])
        self._analytic = np.array([all(c[2] for c in p) for p in cores])
        self._mask = np.zeros((model.njoints, robot.n))  # the joints that move each joint's body
        for j in range(1, model.njoints):
            for k in model.supports[j]:
                if k > 0:
                    idx = model.joints[k].idx_v
                    self._mask[j, idx:idx + model.joints[k].nv] = 1.0
        self._joint_int = [tuple(int(j) for j in p) for p in self._joint]
        self._pair_mask = self._mask[self._joint]  # (pairs, 2, n)
        self.distance = np.full(rows, self.activation)
        self.gradient = np.zeros((rows, robot.n))
        self.rate, self.drift = np.zeros(rows), np.zeros(rows)
        self.pair = np.full(rows, _EMPTY)
        self._npairs = len(ids)
        self._paths = []  # (geometry id, path, rotation) of the moving obstacles
        for obstacle, path in dict(paths or {}).items():
            if obstacle not in names or gm.geometryObjects[gm.getGeometryId(obstacle)].parentJoint != 0:
                raise InputError(f"distance: a path is given for {obstacle!r}, which is not an object fixed in "
                                 f"the world (objects: {names})")
            if not callable(path):
                raise InputError(f"distance: the path of {obstacle!r} must be callable t -> (p, dp, ddp), got {path!r}")
            gid = gm.getGeometryId(obstacle)
            self._paths.append((gid, path, gm.geometryObjects[gid].placement.rotation.copy()))
        self._motion: dict[int, tuple[list[float], list[float]]] = {}  # geometry id → (ṗ, p̈) at this t

    def compute(self, robot: Robot, dq: np.ndarray, t: float = 0.0) -> NearestPairs:
        """Fill the rows at the state of ``robot`` (updated at (q, q̇)); returns self.

        Rows are slots that keep their pair from one call to the next while
        the pair stays within the activation distance and among the ``rows``
        nearest (see the class docstring). ``t`` [s] places the moving obstacles.
        """
        gm, gd = self.geometry, self.data
        for gid, path, rotation in self._paths:
            p, v, a = (np.asarray(x, dtype=float).reshape(3) for x in path(t))
            gm.geometryObjects[gid].placement = pin.SE3(rotation, p)
            self._motion[gid] = (v.tolist(), a.tolist())
        pin.updateGeometryPlacements(self.model, robot.data, gm, gd)
        self.distance.fill(self.activation)
        self.gradient.fill(0.0)
        self.rate.fill(0.0)
        self.drift.fill(0.0)
        J, data, slots = robot.data.J, robot.data, self.pair
        off = []
        for r in range(self.rows):  # the pairs already in a slot: one coal call each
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
        while len(off) < self._npairs:  # the nearest other pairs fill free slots, or displace the farthest row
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

    def _row(self, r: int, k: int, d: float, res, J: np.ndarray, data, dq: np.ndarray) -> None:
        # 3-vectors as lists of floats: numpy's per-call cost dominates on vectors this small
        n = res.normal.tolist()
        (r1, r2), (j1, j2) = self._radius[k], self._joint_int[k]
        p1, p2 = res.getNearestPoint1().tolist(), res.getNearestPoint2().tolist()
        c1 = [p1[i] - r1 * n[i] for i in range(3)]
        c2 = [p2[i] + r2 * n[i] for i in range(3)]
        x1, x2 = _cross(c1, n), _cross(c2, n)
        mask = self._pair_mask[k]  # (2, n): the joints that move each object
        JW = np.array([n + x1, n + x2]) @ J  # nᵀJ_v + (c × n)ᵀJ_ω of each object (2, n)
        g = JW[1] * mask[1] - JW[0] * mask[0]
        V = ((mask * dq) @ J.T).tolist()  # spatial velocities [v_O; ω] of both objects (2, 6)
        w1, w2 = V[0][3:], V[1][3:]
        wc1, wc2 = _cross(w1, c1), _cross(w2, c2)
        v1 = [V[0][i] + wc1[i] for i in range(3)]
        v2 = [V[1][i] + wc2[i] for i in range(3)]
        drift = moving = 0.0  # nᵀ(a₂ − a₁): a = a_O + α × c + ω × ċ, nᵀ(α × c) = αᵀ(c × n)
        for side, (j, x, w, v, sign) in enumerate(((j1, x1, w1, v1, -1.0), (j2, x2, w2, v2, 1.0))):
            if j:
                a = data.oMi[j].act(data.a[j]).vector.tolist()  # spatial drift, world frame
                drift += sign * (_dot(n, a[:3]) + _dot(x, a[3:]) + _dot(n, _cross(w, v)))
            elif self._motion:
                motion = self._motion.get(int(self._gid[k, side]))
                if motion is not None:  # a moving obstacle: it translates, ω = 0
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

    def _sliding(self, k, n, cores, omegas, ndot, phi) -> float:
        """``wᵀ H⁺ w`` of the witness points that slide inside a segment (module docstring)."""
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
            if abs(s) < half * (1.0 - 1e-9) - 1e-12:  # inside the segment: the witness slides
                u = [sign * x for x in e]
                U.append(u)
                w.append(_dot(ndot, u) + sign * _dot(n, _cross(omegas[side], e)))
        if not U:
            return 0.0
        pu = [[u[i] - _dot(u, n) * n[i] for i in range(3)] for u in U]  # P u
        if len(U) == 1:
            h = _dot(pu[0], pu[0]) / phi
            return w[0] * w[0] / h if h > 0.0 else 0.0
        return _quadratic_pinv(_dot(pu[0], pu[0]) / phi, _dot(pu[0], pu[1]) / phi, _dot(pu[1], pu[1]) / phi,
                               w[0], w[1])

    def clear(self) -> None:
        """Empty every slot (the next :meth:`compute` fills them nearest first)."""
        self.pair.fill(_EMPTY)

    def pair_names(self) -> list[tuple[str, str] | None]:
        """The object names of each row's pair after :meth:`compute` (None: no pair within activation)."""
        return [self.names[k] if k != _EMPTY else None for k in self.pair]
