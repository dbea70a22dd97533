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

Steps 2 and 3 are one compiled call per row
(:func:`redres.numerics.pair_rows.pair_row_into`), fed with coal's result
and with views of Pinocchio's data made once (``data.J``, the joint
placements ``oMi`` and drift accelerations ``a``, the geometry placements
``oMg``): Python reads coal's witness points and keeps the slots.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.lib.stride_tricks import as_strided

from ..errors import InputError
from ..kinematics import Robot
from ..numerics.pair_rows import pair_row_into
from .geometry import shape_core

__all__ = ["NearestPairs", "object_pair"]

_EMPTY = -1


def object_pair(pair) -> tuple[str, str]:
    """``pair`` as a (name, name) tuple of two geometry object names; InputError otherwise."""
    if isinstance(pair, str) or not isinstance(pair, Sequence) or len(pair) != 2 \
            or not all(isinstance(x, str) for x in pair):
        raise InputError(f"distance: a pair must be two geometry object names, got {pair!r}")
    return pair[0], pair[1]


class _Views(NamedTuple):
    """Pinocchio's arrays a row reads (layouts in :mod:`.kernels`), made once per data."""

    data: object  # the robot's Pinocchio data viewed
    J: np.ndarray  # (6, n) data.J, the world joint Jacobians
    placements: np.ndarray  # (njoints, 12) data.oMi
    drifts: np.ndarray  # (njoints, 6) data.a (local frames, at q̈ = 0)
    frames: np.ndarray  # (nobjects, 12) the geometry data's oMg
    live: bool  # every array views Pinocchio's memory (else some are copies, read again at each compute)


def _address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


def _rows(elements: Sequence[tuple[np.ndarray, ...]]) -> tuple[np.ndarray, bool]:
    """The elements' parts side by side, one row each (elements, width), and whether that is a view.

    ``elements[i]`` are the numpy views of element i's parts (an SE3's
    rotation and translation, a Motion's vector), each flattened in memory
    (column-major) order. When every element's parts lie end to end, one
    stride from the previous element's (a C++ ``std::vector`` of Pinocchio's
    fixed-size objects), the rows are a read-only view of that memory,
    following every update; otherwise a copy.
    """
    width = sum(p.size for p in elements[0])
    first = elements[0][0]
    start = _address(first)
    stride = _address(elements[1][0]) - start if len(elements) > 1 else 8 * width
    viewable = stride >= 8 * width
    for i, parts in enumerate(elements):
        at = start + i * stride
        for p in parts:
            viewable = viewable and p.dtype == np.float64 and p.flags.f_contiguous and _address(p) == at
            at += p.nbytes
    if viewable:
        return as_strided(first, (len(elements), width), (stride, 8), writeable=False), True
    return np.array([np.concatenate([p.ravel(order="F") for p in parts]) for parts in elements]), False


def _views(data, geometry_data: pin.GeometryData) -> _Views:
    """The :class:`_Views` of a robot's Pinocchio ``data`` and of the geometry data."""
    placements, live_oMi = _rows([(M.rotation, M.translation) for M in data.oMi])
    drifts, live_a = _rows([(m.vector,) for m in data.a])
    frames, live_oMg = _rows([(M.rotation, M.translation) for M in geometry_data.oMg])
    J = data.J
    live = live_oMi and live_a and live_oMg and _address(J) == _address(data.J)
    return _Views(data, J, placements, drifts, frames, live)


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
            ids.append((cp.first, cp.second))  # as Pinocchio stores the pair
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
        self._motion = np.zeros((len(names), 6))  # [ṗ; p̈] of each object at this t (zero but on a path)
        gd = self.data
        self._results = [gd.distanceResults[k] for k in range(len(ids))]  # coal's results, live
        self._normals = [res.normal for res in self._results]  # (3,) views of their normals
        self._views = _views(robot.data, gd)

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
            self._motion[gid, :3], self._motion[gid, 3:] = v, a
        pin.updateGeometryPlacements(self.model, robot.data, gm, gd)
        views = self._views
        if views.data is not robot.data or not views.live:  # new data (or copies): read it again
            views = self._views = _views(robot.data, gd)
        activation, results = self.activation, self._results
        slots, dist = self.pair.tolist(), [activation] * self.rows  # each row's pair and distance, as Python
        off = []
        for r in range(self.rows):  # the pairs already in a slot: one coal call each
            k = slots[r]
            if k == _EMPTY:
                continue
            pin.computeDistance(gm, gd, k)
            d = results[k].min_distance
            if d <= activation:
                self._row(r, k, d, views, dq)
                dist[r] = d
                off.append(k)
            else:
                slots[r] = self.pair[r] = _EMPTY
        for k in off:
            gd.deactivateCollisionPair(k)
        while len(off) < self._npairs:  # the nearest other pairs fill free slots, or displace the farthest row
            k = int(pin.computeDistances(gm, gd))
            d = results[k].min_distance
            if not d <= activation:
                break
            if _EMPTY in slots:
                r = slots.index(_EMPTY)
            else:
                r = max(range(self.rows), key=dist.__getitem__)  # the first farthest, as np.argmax
                if not d < dist[r]:
                    break
            self._row(r, k, d, views, dq)
            slots[r] = self.pair[r] = k
            dist[r] = d
            gd.deactivateCollisionPair(k)
            off.append(k)
        for k in off:
            gd.activateCollisionPair(k)
        if len(off) < self.rows:  # the free slots' rows: at the activation distance, nothing to steer
            for r in range(self.rows):
                if slots[r] == _EMPTY:
                    self.distance[r] = activation
                    self.gradient[r].fill(0.0)
                    self.rate[r] = self.drift[r] = 0.0
        return self

    def _row(self, r: int, k: int, d: float, views: _Views, dq: np.ndarray) -> None:
        """Row r from coal's result of pair k at distance d: one call of the kernel (:mod:`.kernels`)."""
        res = self._results[k]
        pair_row_into(k, r, d, self._normals[k], res.getNearestPoint1(), res.getNearestPoint2(), self._radius,
                      self._half, self._analytic, self._joint, self._gid, self._pair_mask, views.J, dq,
                      views.placements, views.drifts, views.frames, self._motion,
                      self.distance, self.gradient, self.rate, self.drift)

    def clear(self) -> None:
        """Empty every slot (the next :meth:`compute` fills them nearest first)."""
        self.pair.fill(_EMPTY)

    def pair_names(self) -> list[tuple[str, str] | None]:
        """The object names of each row's pair after :meth:`compute` (None: no pair within activation)."""
        return [self.names[k] if k != _EMPTY else None for k in self.pair]
