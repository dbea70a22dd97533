"""Collision geometry and distances through coal (via Pinocchio), for distance constraints.

- :mod:`.geometry`: capsules for DH arms, a URDF's collision geometry,
  obstacles, candidate pairs;
- :mod:`.distance`: :class:`NearestPairs`, the nearest candidate pairs with
  their distances, gradients and rates (one coal call per row);
- :mod:`.kernels`: the compiled arithmetic of a row (numba).

The constraint itself is :class:`redres.constraints.DistanceConstraint`.
"""

from .distance import NearestPairs
from .geometry import (
    DH_LINK_RADIUS,
    Obstacle,
    add_obstacles,
    capsule_geometry,
    link_pairs,
    self_collision_pairs,
    shape_core,
    urdf_collision_geometry,
)

__all__ = [
    "NearestPairs",
    "DH_LINK_RADIUS",
    "Obstacle",
    "add_obstacles",
    "capsule_geometry",
    "link_pairs",
    "self_collision_pairs",
    "shape_core",
    "urdf_collision_geometry",
]
