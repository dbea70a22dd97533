"""The nearest candidate pairs of a geometry model: distances from coal, gradients and rates.

:class:`NearestPairs` holds a private copy of a ``pin.GeometryModel`` whose
collision pairs are exactly the candidate pairs. Each evaluation:

1. ``pin.updateGeometryPlacements`` (from the joint placements of
   :meth:`redres.kinematics.Robot.update`), then ``pin.computeDistances``:
   coal computes every candidate pair in one C++ call and returns the
   nearest; only the ``rows`` nearest pairs are ever read in Python (the
   next nearest by deactivating the found pair and asking again). Pairs
   farther than the activation distance are not read at all: that is the
   broad phase, and it keeps the Python cost per row, not per pair.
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

The nearest pair changes where two pairs are equally near: the row stays
continuous there, its gradient jumps (the minimum of smooth distances).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..kinematics import Robot
from .geometry import shape_core

__all__ = ["NearestPairs"]

_CORE_FLOOR = 1e-9  # [m] floor of the core distance φ in the 1/φ terms
_EMPTY = -1
_RANK_TOL = 1e-10  # a 2x2 H with det < _RANK_TOL·tr² is taken as rank one (parallel segments)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A × b for two (3,) vectors (np.cross costs ten times more on small vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _quadratic_pinv(H: np.ndarray, w: np.ndarray) -> float:
    """``wᵀ H⁺ w`` for a symmetric positive semi-definite H of size 1 or 2."""
    if H.shape[0] == 1:
        return float(w[0] * w[0] / H[0, 0]) if H[0, 0] > 0.0 else 0.0
    tr = H[0, 0] + H[1, 1]
    det = H[0, 0] * H[1, 1] - H[0, 1] * H[1, 0]
    if tr <= 0.0:
        return 0.0
    if det > _RANK_TOL * tr * tr:
        return float((H[1, 1] * w[0] * w[0] - 2.0 * H[0, 1] * w[0] * w[1] + H[0, 0] * w[1] * w[1]) / det)
    return float(w @ H @ w) / (tr * tr)  # rank one: H⁺ = H / tr²


class NearestPairs:
    """The ``rows`` nearest of the candidate ``pairs`` of ``geometry``, within ``activation``.

    Parameters
    ----------
    robot : the robot whose model ``geometry`` was built on.
    geometry : a ``pin.GeometryModel`` (robot links and obstacles); copied.
    pairs : candidate pairs of object names (e.g. from
        :func:`~redres.collision.link_pairs`), at least ``rows`` of them.
    rows : how many nearest pairs to report (fixed per run).
    activation : pairs farther than this [m] are not reported.

    After :meth:`compute`: ``distance`` (rows,) [m], ``gradient`` (rows, n)
    [m/rad], ``rate`` (rows,) [m/s], ``drift`` (rows,) [m/s²] and ``pair``
    (rows,) the candidate index (−1: no pair within the activation distance;
    its row is then left at ``activation``, zero gradient, rate and drift).

    Raises
    ------
    InputError
        For unknown object names, an object on a joint the robot does not
        have, fewer candidate pairs than rows, or a pair of one object with itself.
    """

    def __init__(self, robot: Robot, geometry: pin.GeometryModel, pairs: Sequence[tuple[str, str]],
                 rows: int, activation: float):
        model = robot.model
        gm = geometry.clone()
        gm.removeAllCollisionPairs()
        names = [g.name for g in gm.geometryObjects]
        pairs = [tuple(p) for p in pairs]
        if len(pairs) < rows:
            raise InputError(f"distance: {len(pairs)} candidate pair(s) for {rows} row(s); expected at least {rows}")
        for obj in gm.geometryObjects:
            if obj.parentJoint >= model.njoints:
                raise InputError(f"geometry object {obj.name!r} is on joint {obj.parentJoint}, "
                                 f"but the robot has {model.njoints - 1} joints: built for another model?")
        ids = []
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
        self.distance = np.full(rows, self.activation)
        self.gradient = np.zeros((rows, robot.n))
        self.rate, self.drift = np.zeros(rows), np.zeros(rows)
        self.pair = np.full(rows, _EMPTY)

    def compute(self, robot: Robot, dq: np.ndarray) -> NearestPairs:
        """Fill the rows at the state of ``robot`` (updated at (q, q̇)); returns self."""
        gm, gd = self.geometry, self.data
        pin.updateGeometryPlacements(self.model, robot.data, gm, gd)
        self.distance.fill(self.activation)
        self.gradient.fill(0.0)
        self.rate.fill(0.0)
        self.drift.fill(0.0)
        self.pair.fill(_EMPTY)
        off = []
        J = robot.data.J
        for r in range(self.rows):
            k = int(pin.computeDistances(gm, gd))
            res = gd.distanceResults[k]
            d = res.min_distance
            if not d <= self.activation:
                break
            self._row(r, k, d, res, J, robot.data, dq)
            if r + 1 < self.rows:
                gd.deactivateCollisionPair(k)
                off.append(k)
        for k in off:
            gd.activateCollisionPair(k)
        return self

    def _point_motion(self, joint: int, c: np.ndarray, J: np.ndarray, data, dq: np.ndarray):
        """Velocity (3,), angular velocity (3,) and drift acceleration (3,) of a point c fixed on ``joint``."""
        if joint == 0:
            z = np.zeros(3)
            return z, z, z
        V = J @ (self._mask[joint] * dq)
        w = V[3:]
        v = V[:3] + _cross(w, c)
        a = data.oMi[joint].act(data.a[joint])  # spatial drift acceleration, world frame
        acc = a.linear + _cross(a.angular, c) + _cross(w, v)
        return v, w, acc

    def _row(self, r: int, k: int, d: float, res, J: np.ndarray, data, dq: np.ndarray) -> None:
        n = np.asarray(res.normal, dtype=float)
        (r1, r2), (j1, j2) = self._radius[k], (int(j) for j in self._joint[k])
        c1 = res.getNearestPoint1() - r1 * n
        c2 = res.getNearestPoint2() + r2 * n
        nJ = n @ J[:3]
        g = self._mask[j2] * (nJ + _cross(c2, n) @ J[3:]) - self._mask[j1] * (nJ + _cross(c1, n) @ J[3:])
        v1, w1, a1 = self._point_motion(j1, c1, J, data, dq)
        v2, w2, a2 = self._point_motion(j2, c2, J, data, dq)
        ddelta = v2 - v1
        drift = n @ (a2 - a1)
        if self._analytic[k]:
            phi = max(d + r1 + r2, _CORE_FLOOR)
            perp = ddelta - n * (n @ ddelta)
            drift += perp @ perp / phi
            drift -= self._sliding(k, n, c1, c2, w1, w2, perp / phi, phi)
        self.distance[r], self.gradient[r], self.rate[r], self.drift[r], self.pair[r] = d, g, g @ dq, drift, k

    def _sliding(self, k, n, c1, c2, w1, w2, ndot, phi) -> float:
        """``wᵀ H⁺ w`` of the witness points that slide inside a segment (module docstring)."""
        U, dU = [], []
        for side, (c, w, sign) in enumerate(((c1, w1, -1.0), (c2, w2, 1.0))):
            half = self._half[k, side]
            if half == 0.0:
                continue
            placement = self.data.oMg[int(self._gid[k, side])]
            e = placement.rotation[:, 2]
            s = e @ (c - placement.translation)
            if abs(s) < half * (1.0 - 1e-9) - 1e-12:  # inside the segment: the witness slides
                U.append(sign * e)
                dU.append(sign * _cross(w, e))
        if not U:
            return 0.0
        U, dU = np.array(U), np.array(dU)
        wv = U @ ndot + dU @ n
        UP = U - np.outer(U @ n, n)
        return _quadratic_pinv(UP @ UP.T / phi, wv)

    def pair_names(self) -> list[tuple[str, str] | None]:
        """The object names of each row's pair after :meth:`compute` (None: no pair within activation)."""
        return [self.names[k] if k != _EMPTY else None for k in self.pair]
