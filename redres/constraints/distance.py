"""Distance constraints on collision geometry: ``d(q) ≥ d_safe`` through Proposition 1.

The distances, their gradients and rates come from coal through Pinocchio
(:class:`redres.collision.NearestPairs`: link ↔ obstacle, link ↔ link, arm ↔
arm, for the candidate pairs given).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from ..collision import NearestPairs
from ..collision.distance import object_pair
from ..errors import InputError
from ..kinematics import Robot
from ..numerics.pair_rows import distance_terms_into
from ..validation import MAX_ROWS, positive_integer, positive_number
from .base import Constraint, ConstraintKind, ConstraintTerms, proposition1_gain

__all__ = ["DistanceConstraint"]


class DistanceConstraint(Constraint):
    """The ``rows`` nearest candidate pairs keep ``d ≥ d_safe`` [m], through Proposition 1.

    The rows hold the ``rows`` nearest candidate ``pairs`` (object names of
    ``geometry``), each pair keeping its row while it stays near (slots, see
    :mod:`redres.collision.distance`: a row's pair changes only when it
    leaves the activation distance or when more pairs than rows are near at
    once, so give as many rows as pairs can be near together).
    Row i is ``f_i = d_i − d_safe ≥ 0`` with gain k:
    ``c = ḋ = ∇d q̇``, ``A = ∇d``, ``k_c = d̈ at q̈ = 0``, ``τ = k f``,
    ``τ̇ = k ḋ``, thresholds ``[0, +inf)`` (kind ``POSITION``). The maths of
    the gradient and the drift are in :mod:`redres.collision.distance`.

    Broad phase and a fixed row count: only pairs nearer than ``activation``
    [m] become rows. A row without such a pair is *inactive*: it reports
    ``f = activation − d_safe`` with ``c = A = k_c = 0``, a harmless value
    (far inside its threshold, nothing to steer; resolvers see a fixed
    number of rows for the whole run). The value is continuous when a pair
    enters (its distance is then ``activation``), but its rate jumps from 0 to
    ḋ; with Proposition 1 the virtual variable ``ḋ + k (d − d_safe)`` must
    still be ≥ 0 then, so choose ``activation ≥ d_safe + v_max / k`` for an
    approach speed up to v_max [m/s] (default: ``d_safe + 0.2 m``).

    ``margin`` is ``d_i − d_safe`` [m] per row (< 0: closer than d_safe; a
    negative d is a penetration depth).

    Parameters
    ----------
    geometry : a ``pin.GeometryModel`` of the robot and its obstacles
        (:mod:`redres.collision`); copied at :meth:`bind`.
    pairs : candidate pairs of object names, at least ``rows``.
    d_safe : the safety distance [m], ≥ 0.
    activation : the activation distance [m], > d_safe (None: d_safe + 0.2).
    rows : number of rows (nearest pairs), ≥ 1.
    gain : Proposition-1 gain k > 0 [1/s].
    paths : obstacle name → its motion ``t -> (p, ṗ, p̈)`` [m, m/s, m/s²] for
        obstacles that move (see :class:`~redres.collision.NearestPairs`).
        Then ``f`` depends on t too: ``c`` is the whole ḋ (∂d/∂t included,
        as :class:`~redres.constraints.ConstraintKind` asks) and ``k_c`` the
        whole d̈ at q̈ = 0 (the rate terms (37)–(38) only enter as
        ``k_c + τ̇``); ``τ`` stays ``k f``.
    name : the block's name.

    Raises
    ------
    InputError
        For bad numbers, no pairs, or (at :meth:`bind`) unknown objects.
    """

    family = "collision"
    kind = ConstraintKind.POSITION

    def __init__(self, geometry, pairs: Sequence[tuple[str, str]], d_safe: float, *,
                 activation: float | None = None, rows: int = 1, gain: float = 1.0,
                 paths: Mapping[str, Callable] | None = None, name: str = "distance"):
        if not isinstance(name, str):
            raise InputError(f"a constraint name must be a string, got {name!r}")
        import pinocchio as pin

        if not isinstance(geometry, pin.GeometryModel):
            raise InputError(f"{name}: geometry must be a pinocchio.GeometryModel, got {type(geometry).__name__}")
        if isinstance(pairs, (str, bytes)) or not all(
                isinstance(p, (tuple, list)) and len(p) == 2 and all(isinstance(x, str) for x in p) for p in pairs):
            raise InputError(f"{name}: pairs must be a list of (name, name) object pairs, got {pairs!r}")
        self.name = name
        self.geometry, self.pairs = geometry, [object_pair(p) for p in pairs]
        self.paths = dict(paths or {})
        self.d_safe = positive_number(d_safe, f"{name}: d_safe [m]", allow_zero=True)
        act = self.d_safe + 0.2 if activation is None else positive_number(activation, f"{name}: activation [m]")
        if not act > self.d_safe:
            raise InputError(f"{name}: activation must be above d_safe = {self.d_safe} m, got {activation}")
        self.activation = float(act)
        self.size = positive_integer(rows, f"{name}: rows", maximum=MAX_ROWS)
        self.gain = proposition1_gain(gain, name)
        self.bounds = (np.zeros(self.size), np.full(self.size, np.inf))
        self.lower, self.upper = np.zeros(self.size), np.full(self.size, np.inf)

    def bind(self, robot: Robot) -> None:
        """Build the pairs' private geometry data for ``robot`` (once per run)."""
        super().bind(robot)
        self.nearest = NearestPairs(robot, self.geometry, self.pairs, self.size, self.activation, self.paths)
        self._q, self._t = b"", None  # the q (as bytes) and t of the last evaluation (margin reuses it)

    def _compute(self, robot, q, dq, t):
        self.nearest.compute(robot, dq, t)
        self._q, self._t = q.tobytes(), t  # the state evaluated, for margin_into's reuse
        return self.nearest

    def evaluate(self, robot, q, dq, t):
        """Terms of Proposition 1 on ``d − d_safe`` for the nearest pairs at (q, q̇)."""
        terms = ConstraintTerms(np.empty(self.size), np.empty((self.size, robot.n)), np.empty(self.size),
                                np.empty(self.size), np.empty(self.size))
        self.evaluate_into(robot, q, dq, t, terms.c, terms.A, terms.kc, terms.tau, terms.dtau)
        return terms

    def evaluate_into(self, robot, q, dq, t, c, A, kc, tau, dtau):
        """:meth:`evaluate`'s terms written into ``c``, ``kc``, ``tau``, ``dtau`` (rows,) and ``A`` (rows, n)."""
        p = self._compute(robot, q, dq, t)
        distance_terms_into(p.distance, p.gradient, p.rate, p.drift, self.d_safe, self.gain, c, A, kc, tau, dtau)

    def margin(self, robot, q, dq, t):
        """``d_i − d_safe`` (rows,) [m] (reuses the evaluation at the same q)."""
        out = np.empty(self.size)
        self.margin_into(robot, q, dq, t, out)
        return out

    def margin_into(self, robot, q, dq, t, out):
        """:meth:`margin` written into ``out`` (rows,)."""
        if t != self._t or q.tobytes() != self._q:  # not the q and t of the last evaluation
            self._compute(robot, q, dq, t)
        np.subtract(self.nearest.distance, self.d_safe, out=out)

    def world_spheres(self) -> list[dict]:
        """The spheres fixed in the world among the geometry's objects (for replays): name, center [m], radius [m]."""
        import coal

        out = []
        for obj in self.geometry.geometryObjects:
            if obj.parentJoint == 0 and isinstance(obj.geometry, coal.Sphere):
                out.append({"type": "sphere", "name": obj.name, "center": obj.placement.translation.tolist(),
                            "radius": float(obj.geometry.radius)})
        return out

    def drawing(self) -> list[dict]:
        """The balls fixed in the world (:meth:`world_spheres`), frame None."""
        return [{**sphere, "frame": None} for sphere in self.world_spheres()]

    def pair_names(self) -> list[tuple[str, str] | None]:
        """The pair of each row at the last evaluation (None: inactive row)."""
        return self.nearest.pair_names()

    def describe(self):
        """The base description plus pairs, d_safe [m], activation [m] and gain [1/s]."""
        return {**super().describe(), "pairs": [list(p) for p in self.pairs], "d_safe": self.d_safe,
                "activation": self.activation, "gain": self.gain, "moving": sorted(self.paths)}
