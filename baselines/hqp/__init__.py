"""``hqp``, the hierarchical QP of Kanoun, Lamiraux and Wieber, and its cascade of QPs.

- :mod:`.resolver`: :class:`HQPResolver`, a step's levels (task, constraints) and their order;
- :mod:`.cascade`: the lexicographic cascade (:func:`solve_hierarchy`, :func:`solve_hierarchy_detailed`);
- :mod:`.levels`: a level's data, validation and slack (:class:`Level`, :func:`level_slack`);
- :mod:`.buffers`: the cascade's arrays kept between calls;
- :mod:`.kernels`: the cascade's compiled element-wise steps (numba).

``redres_baselines.hqp`` exports the resolver; the cascade's names are :mod:`.cascade`'s.
"""

from .resolver import PRIORITIES, HQPResolver

__all__ = ["HQPResolver", "PRIORITIES"]
