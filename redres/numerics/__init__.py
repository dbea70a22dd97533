"""The compiled code and the LAPACK calls of redres, in one place.

- :mod:`.kernels`: the control step's compiled kernels (vjwln's weights and
  WLN solves, the damped least norm, the loop's integrator step);
- :mod:`.lapack`: the small dense solves, eigenvalues and SVDs the Python
  side of the resolvers calls;
- :mod:`.linalg`: SVD splits (pseudo-inverse, null space, rank) and the damped
  least norm built on the two modules above;
- :mod:`.frame_maps`: frame-origin Jacobians and rates on views of Pinocchio's data;
- :mod:`.loop_terms`: the loop's other terms (the quintic circle, the joint
  boxes' terms and margins, the packing of a sample's terms for the resolver);
- :mod:`.pair_rows`: the gradient, rate and drift of one distance row from coal's witness points.

Everything here is numba-compiled (``cache=True``: once per machine) or a thin
call of LAPACK, holds no state and validates nothing: the callers build
consistent inputs once per run. Each fast path is tested against the plain
numpy form of the same equations (``tests/test_fast_paths.py``,
``tests/test_loop_fast_paths.py``, ``tests/test_collision_kernels.py``).
"""
