"""The witness points of a run's distance rows, for its replay: the nearest points of each row's pair.

A run's record describes each :class:`~redres.constraints.DistanceConstraint`
(its candidate pairs of geometry object names, ``d_safe``, its rows and
activation distance) and draws its balls fixed in the world, but does not
hold the link capsules. :func:`witness_points` rebuilds the geometry the way
the studies build it (:func:`redres.collision.capsule_geometry` at its
default radius, plus those balls), computes with coal the distance of every
candidate pair at each replayed configuration, and keeps, per sample, the
``rows`` nearest pairs within the activation distance with their witness
points p₁ (on the pair's first object) and p₂ (on the second).

The rebuilt geometry is an assumption, so it is checked against the run: at
every replayed sample, ``min(nearest rebuilt distance, activation) − d_safe``
must equal the smallest logged margin of the block's rows (an inactive row
logs ``activation − d_safe``) to :data:`WITNESS_CHECK`. A block that fails
the check, or that the record cannot rebuild (other collision shapes,
obstacles that move), gets no witness points, and the reason is returned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import InputError

__all__ = ["WITNESS_CHECK", "Witnesses", "witness_points"]

#: How far [m] the rebuilt nearest distance may be from the logged margin for the witness points to be drawn.
WITNESS_CHECK = 1e-6


@dataclass
class Witnesses:
    """The witness points of one distance block over the replayed samples.

    ``p1``, ``p2`` (K, rows, 3) [m, world]: the nearest points of each row's pair (row 0 the nearest),
    ``active`` (K, rows): whether the row had a pair within the activation distance (else p₁ = p₂ = 0).
    """

    name: str
    p1: np.ndarray
    p2: np.ndarray
    active: np.ndarray


def _geometry(robot, record: dict, pairs: list[list[str]]):
    """The rebuilt geometry model with the candidate pairs as collision pairs, or the reason it cannot be."""
    from ..collision import Obstacle, add_obstacles, capsule_geometry

    geometry = capsule_geometry(robot)
    names = {name for pair in pairs for name in pair}
    balls = [o for o in record.get("obstacles") or []
             if o.get("frame") is None and o.get("type") == "sphere" and o.get("name") in names]
    add_obstacles(geometry, [Obstacle(o["name"], "sphere", (float(o["radius"]),), tuple(o["center"])) for o in balls])
    missing = sorted(n for n in names if not geometry.existGeometryName(n))
    if missing:
        return None, f"objects {missing[:3]} are not link capsules or balls of the record"
    for a, b in pairs:
        geometry.addCollisionPair(pin.CollisionPair(geometry.getGeometryId(a), geometry.getGeometryId(b)))
    return geometry, ""


def _block(robot, record: dict, block: dict, configs: np.ndarray, margins: np.ndarray | None):
    """The :class:`Witnesses` of one described distance block, or the reason there are none."""
    if block.get("moving"):
        return f"its obstacles {block['moving']} move (their paths are not in the record)"
    if margins is None:
        return "the log has no margins for its rows"
    geometry, why = _geometry(robot, record, block.get("pairs") or [])
    if geometry is None:
        return why
    rows, activation, d_safe = int(block.get("size", 1)), float(block["activation"]), float(block["d_safe"])
    model, data, gdata = robot.model, robot.model.createData(), pin.GeometryData(geometry)
    K = len(configs)
    p1, p2, active = np.zeros((K, rows, 3)), np.zeros((K, rows, 3)), np.zeros((K, rows), dtype=bool)
    nearest = np.full(K, activation)
    for k, q in enumerate(configs):
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geometry, gdata)
        found = []
        for i in range(len(geometry.collisionPairs)):
            result = pin.computeDistance(geometry, gdata, i)
            if result.min_distance <= activation:
                found.append((result.min_distance, result.getNearestPoint1(), result.getNearestPoint2()))
        found.sort(key=lambda f: f[0])
        for r, (_, a, b) in enumerate(found[:rows]):
            p1[k, r], p2[k, r], active[k, r] = a, b, True
        if found:
            nearest[k] = min(found[0][0], activation)
    logged = np.isfinite(margins).all(axis=1)  # samples after a run's end log no margins
    gap = np.where(logged, np.abs((nearest - d_safe) - np.where(logged[:, None], margins, 0.0).min(axis=1)), 0.0)
    if not logged.any() or not np.all(gap <= WITNESS_CHECK):
        worst = int(np.argmax(gap))
        return (f"the rebuilt geometry's nearest distance differs from the logged margin by {gap[worst]:.3g} m "
                f"at replayed sample {worst} (a geometry the record cannot rebuild)")
    return Witnesses(str(block.get("name", "distance")), p1, p2, active)


def witness_points(robot, record: dict, frame, rows: np.ndarray, configs: np.ndarray
                   ) -> tuple[list[Witnesses], dict[str, str]]:
    """The witness points of every distance block of ``record`` at the replayed samples.

    ``frame``: the run log as a DataFrame (its ``margin:<row>`` columns); ``rows`` (K,) the replayed
    row indices; ``configs`` (K, nq) their configurations. Returns the drawn blocks and, per block
    name, ``"drawn"`` or why not.
    """
    drawn, said = [], {}
    for block in record.get("constraints") or []:
        if block.get("type") != "DistanceConstraint":
            continue
        name = str(block.get("name", "distance"))
        columns = [f"margin:{name}[{i}]" for i in range(int(block.get("size", 1)))]
        margins = frame[columns].to_numpy(dtype=float)[rows] if all(c in frame for c in columns) else None
        try:
            found = _block(robot, record, block, configs, margins)
        except (InputError, KeyError, TypeError, ValueError) as exc:  # a record this version cannot read
            found = f"its description cannot be read ({exc!r})"
        if isinstance(found, Witnesses):
            drawn.append(found)
            said[name] = "drawn"
        else:
            said[name] = f"not drawn: {found}"
    return drawn, said
