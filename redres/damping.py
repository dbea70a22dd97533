"""The variable damping of eq. (13) (Chiaverini, Egeland, Kanestrom).

``λ² = (1 − σ/ε) λ_max²`` when σ < ε, else 0, with σ the smallest eigenvalue
of the task Gram matrix (σ̃²_min of (13)), ε the threshold and λ_max the
largest damping. Shared by every method that inverts a task Gram matrix
(vjwln, DLS, GPM, GWLN, nested projection): one compiled function
(:mod:`redres.kernels`), callable from Python and from the kernels alike.
"""

from __future__ import annotations

from .kernels import variable_damping

__all__ = ["variable_damping"]
