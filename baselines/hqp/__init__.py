"""``hqp``, the hierarchical QP of Kanoun, Lamiraux and Wieber, and its cascade of QPs.

- :mod:`.resolver`: :class:`HQPResolver`, a step's levels (task, constraints) and their order;
- :mod:`.cascade`: the lexicographic cascade (:func:`solve_hierarchy`, :func:`solve_hierarchy_detailed`);
- :mod:`.levels`: a level's data, validation and slack (:class:`Level`, :func:`level_slack`);
- :mod:`.buffers`: the cascade's arrays kept between calls;
- :mod:`.kernels`: the cascade's compiled element-wise steps (numba).

The names users import from ``redres_baselines.hqp`` are re-exported here.
"""

from .cascade import HierarchySolution, Level, level_slack, solve_hierarchy, solve_hierarchy_detailed
from .resolver import PRIORITIES, HQPResolver

__all__ = ["Level", "solve_hierarchy", "solve_hierarchy_detailed", "HierarchySolution", "level_slack",
           "HQPResolver", "PRIORITIES"]
